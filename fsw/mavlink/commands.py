"""The command protocol of one vehicle's MAVLink endpoint: COMMAND_LONG and COMMAND_INT, each acked with a
COMMAND_ACK (PX4: src/modules/mavlink/mavlink_receiver.cpp handle_message_command_*, and the commander's
answers; the MAVLink command microservice).

Interface: :class:`Commands` ``(link, streams)``:
- ``handlers()``: COMMAND_LONG, COMMAND_INT, and HEARTBEAT (a GCS's heartbeat reaches the port: the
  flight software's GCS-link watch);
- ``resolve(ticket, accepted, reason, refused_result=DENIED, text=None)``: the ack of a command the port
  deferred (it decides on its next tick, or the simulator host answers a failure injection): ACCEPTED, or
  ``refused_result`` with a STATUSTEXT naming why (``text`` replaces that STATUSTEXT).

The commands: ARM_DISARM, NAV_TAKEOFF (to MIS_TAKEOFF_ALT), NAV_LAND, NAV_RETURN_TO_LAUNCH, DO_SET_MODE
(PX4's main/sub modes, :mod:`fsw.mavlink.modes`; main mode 6 OFFBOARD is decided by the flight software,
whose refusal reads as PX4's "Switching to Offboard is currently not available"; main modes 3 POSCTL and 2
ALTCTL, the sticks of :mod:`fsw.mavlink.manual`, likewise: "Switching to Position ..."), REQUEST_MESSAGE and SET_MESSAGE_INTERVAL (the streams),
REQUEST_AUTOPILOT_CAPABILITIES, INJECT_FAILURE (DENIED unless SYS_FAILURE_EN = 1), DO_REPOSITION (COMMAND_LONG
in degrees, COMMAND_INT in degE7; fly there and hold), DO_CHANGE_SPEED and DO_ORBIT (decoded by
:mod:`fsw.mavlink.guided`, decided by the flight software). Any other id is UNSUPPORTED.
A refused command's ack follows a STATUSTEXT with the reason.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from fsw.guidance.mission import BACK_TO_DEFAULT
from fsw.mavlink import modes
from fsw.mavlink.geo import enu_to_lla, lla_to_enu
from fsw.mavlink.guided import decode_orbit
from fsw.mavlink.link import (RESULT_ACCEPTED, RESULT_DENIED, RESULT_UNSUPPORTED, SEV_CRITICAL, SEV_INFO,
                              SEV_WARNING, Link, Vec3)
from fsw.mavlink.mission import (FRAME_GLOBAL_ABS, FRAME_GLOBAL_REL, SPEED_DEFAULT, SPEED_NO_CHANGE,
                                 SPEED_TYPES, SPEED_TYPES_CRUISE, speed_value_ok)
from fsw.mavlink.streams import Streams

M = mavlink2
Handler = Callable[[tuple[float, ...]], tuple[Any, Callable[[], None] | None]]


@dataclass(frozen=True, slots=True)
class _Deferred:
    """A command result the port will give later (its ticket)."""

    ticket: int
    name: str


class Commands:
    """The command microservice of one endpoint; see the module docstring."""

    def __init__(self, link: Link, streams: Streams) -> None:
        self.link = link
        self.streams = streams
        self._pending_acks: dict[int, tuple[int, int, int, str]] = {}   # ticket -> (command, sys, comp, name)
        self._commands = self._command_table()

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"COMMAND_LONG": self._on_command_long, "COMMAND_INT": self._on_command_int,
                "HEARTBEAT": self._on_heartbeat}

    def resolve(self, ticket: int, accepted: bool, reason: str, refused_result: int = RESULT_DENIED,
                text: tuple[int, str] | None = None) -> None:
        """Ack a command the port deferred: ACCEPTED, or ``refused_result`` (DENIED unless given) with a
        STATUSTEXT naming why; ``text`` (severity, text), when given, is the STATUSTEXT instead."""
        pending = self._pending_acks.pop(ticket, None)
        if pending is None:
            return
        command, sys_id, comp_id, name = pending
        if text is not None:
            self.link.queue_text(*text)
        elif not accepted:
            self.link.queue_text(SEV_CRITICAL, f"{name} denied: {reason}" if reason else f"{name} denied")
        self.link.mav.command_ack_send(command, RESULT_ACCEPTED if accepted else refused_result, 0, 0, sys_id, comp_id)
        self.link.flush_texts()

    def _on_command_long(self, msg: Any) -> None:
        lat, lon = msg.param5, msg.param6
        if msg.command in (M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_ORBIT):  # COMMAND_LONG carries degrees, _INT degE7
            lat, lon = lat * 1e7, lon * 1e7
        self._dispatch_command(msg, (msg.param1, msg.param2, msg.param3, msg.param4, lat, lon, msg.param7))

    def _on_command_int(self, msg: Any) -> None:
        z = msg.z
        if msg.command == M.MAV_CMD_DO_REPOSITION and msg.frame in FRAME_GLOBAL_REL and math.isfinite(z):
            z += self.link.origin.alt_m     # above home (on the ground at the origin's altitude) -> AMSL
        elif msg.command == M.MAV_CMD_DO_REPOSITION and msg.frame not in FRAME_GLOBAL_ABS:
            self.link.mav.command_ack_send(msg.command, RESULT_DENIED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
            self.link.text(SEV_WARNING, f"Reposition in frame {msg.frame} refused: use GLOBAL(_INT) or "
                                    "GLOBAL_RELATIVE_ALT(_INT)")
            return
        self._dispatch_command(msg, (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x),
                                     float(msg.y), z))

    def _command_table(self) -> dict[int, Callable[[tuple[float, ...]], tuple[int, Callable[[], None] | None]]]:
        """MAV_CMD id -> handler returning (MAV_RESULT, what to send after the ack or None).
        Any id not here is acked UNSUPPORTED. A handler answering a ``_Deferred`` (the port's
        ticket) leaves the ack to :meth:`resolve`."""
        return {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm,
            M.MAV_CMD_NAV_TAKEOFF: lambda p: self._cmd_port("takeoff"),   # altitude: MIS_TAKEOFF_ALT, port-side
            M.MAV_CMD_NAV_LAND: lambda p: self._cmd_port("land"),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p: self._cmd_port("rtl"),
            M.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            M.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda p: (RESULT_ACCEPTED, self.streams.send_autopilot_version),
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_interval,
            M.MAV_CMD_INJECT_FAILURE: self._cmd_inject_failure,
            M.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._cmd_change_speed,
            M.MAV_CMD_DO_ORBIT: self._cmd_orbit,
        }

    def _dispatch_command(self, msg: Any, params: tuple[float, ...]) -> None:
        handler = self._commands.get(msg.command)
        result, then = handler(params) if handler is not None else (RESULT_UNSUPPORTED, None)
        if isinstance(result, _Deferred):
            self._pending_acks[result.ticket] = (msg.command, msg.get_srcSystem(), msg.get_srcComponent(),
                                                 result.name)
            self.link.flush_texts()
            return
        self.link.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        if then is not None:
            then()      # a requested message follows its ack
        self.link.flush_texts()

    def _cmd_port(self, name: str, target_enu_m: Vec3 | None = None) -> tuple[Any, None]:
        answer = self.link.port.command(name, target_enu_m) if target_enu_m is not None else self.link.port.command(name)
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, name), None
        accepted, reason = answer
        if accepted:
            return RESULT_ACCEPTED, None
        self.link.queue_text(SEV_CRITICAL, f"{name} denied: {reason}" if reason else f"{name} denied")
        return RESULT_DENIED, None

    def _cmd_arm(self, p: tuple[float, ...]) -> tuple[int, None]:
        # param2 21196 (force) is not honoured: the port's checks always apply.
        return self._cmd_port("arm" if round(p[0]) == 1 else "disarm")

    def _cmd_set_mode(self, p: tuple[float, ...]) -> tuple[int, None]:
        name = modes.SET_MODE_COMMANDS.get((round(p[1]), round(p[2]))) if all(map(math.isfinite, p[1:3])) else None
        if name is None:
            return RESULT_UNSUPPORTED, None
        return self._cmd_port(name)

    def _cmd_request_message(self, p: tuple[float, ...]) -> tuple[int, Callable[[], None] | None]:
        msg_id = round(p[0]) if math.isfinite(p[0]) else -1
        return self.streams.request(msg_id, self.link.take_snapshot())

    def _cmd_reposition(self, p: tuple[float, ...]) -> tuple[Any, None]:
        """DO_REPOSITION (goto): x, y in degE7 (0 or NaN keep the current horizontal position),
        z altitude AMSL (NaN keeps the current altitude). The vehicle flies there and holds."""
        snap = self.link.take_snapshot()
        if snap.pos_enu_m is None:
            return RESULT_DENIED, None
        lat_e7, lon_e7, alt_m = p[4], p[5], p[6]
        here_lat, here_lon, here_alt = enu_to_lla(self.link.origin, *snap.pos_enu_m)
        keep_xy = not (math.isfinite(lat_e7) and math.isfinite(lon_e7)) or (lat_e7 == 0 and lon_e7 == 0)
        lat = here_lat if keep_xy else lat_e7 * 1e-7
        lon = here_lon if keep_xy else lon_e7 * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return RESULT_DENIED, None
        alt = alt_m if math.isfinite(alt_m) else here_alt
        return self._cmd_port("goto", lla_to_enu(self.link.origin, lat, lon, alt))

    def _cmd_orbit(self, p: tuple[float, ...]) -> tuple[Any, None]:
        """DO_ORBIT: decoded at the edge (bad coordinates DENIED here), decided by the flight software."""
        request = decode_orbit(p, self.link.origin)
        if isinstance(request, str):
            self.link.queue_text(SEV_WARNING, f"Orbit refused: {request}")
            return RESULT_DENIED, None
        answer = self.link.port.orbit(request)
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, "orbit"), None
        return (RESULT_ACCEPTED if answer[0] else RESULT_DENIED), None

    def _cmd_change_speed(self, p: tuple[float, ...]) -> tuple[Any, None]:
        """DO_CHANGE_SPEED: the cruise speed from now until the mission's next change (PX4 in a mission).
        Air and ground speed are one for a multicopter; climb and descent speeds are not adjustable."""
        speed_type, speed = (round(p[0]) if math.isfinite(p[0]) else -1), p[1]
        if speed_type not in SPEED_TYPES_CRUISE:
            return (RESULT_UNSUPPORTED if speed_type in SPEED_TYPES else RESULT_DENIED), None
        if speed == SPEED_NO_CHANGE:
            return RESULT_ACCEPTED, None
        if not speed_value_ok(speed):
            self.link.queue_text(SEV_WARNING, f"Speed change refused: {speed:g} m/s")
            return RESULT_DENIED, None
        answer = self.link.port.set_speed(BACK_TO_DEFAULT if speed == SPEED_DEFAULT else speed)
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, "set_speed"), None
        return (RESULT_ACCEPTED if answer[0] else RESULT_DENIED), None

    def _cmd_set_interval(self, p: tuple[float, ...]) -> tuple[int, None]:
        msg_id = round(p[0]) if math.isfinite(p[0]) else -1
        return self.streams.set_interval(msg_id, p[1]), None

    def _cmd_inject_failure(self, p: tuple[float, ...]) -> tuple[Any, None]:
        if not all(map(math.isfinite, p[:3])):
            return RESULT_DENIED, None
        if self.link.param("SYS_FAILURE_EN", 0.0) < 0.5:
            self.link.queue_text(SEV_WARNING, "Failure injection disabled (SYS_FAILURE_EN = 0)")
            return RESULT_DENIED, None
        answer = self.link.port.inject_failure(round(p[0]), round(p[1]), round(p[2]))
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, "Failure injection"), None     # the simulator host answers
        result, reason = answer
        if reason:
            self.link.queue_text(SEV_INFO if result == RESULT_ACCEPTED else SEV_WARNING, reason)
        return int(result), None

    def _on_heartbeat(self, msg: Any) -> None:
        if msg.type == mavlink2.MAV_TYPE_GCS:
            self.link.port.gcs_heartbeat()
