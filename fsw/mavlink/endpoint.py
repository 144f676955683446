"""A PX4-compatible MAVLink 2 endpoint for one vehicle: the link and its protocols, composed.

Interface:
- :class:`MavlinkEndpoint` ``(vehicle_id, port, origin_lat_deg, origin_lon_deg, origin_alt_m,
  gcs_host="127.0.0.1", gcs_port=None, bind_port=None, tap=None)``: ``poll(t_s)`` handles every pending
  datagram, ``update(t_s)`` sends the streams due at simulated time ``t_s`` and the mission's events and
  new status texts, ``resolve(ticket, accepted, reason, refused_result, text)`` acks a deferred command,
  ``keepalive(wall_s)`` sends a HEARTBEAT if none went out in the last :data:`KEEPALIVE_S` wall seconds (a
  paced run calls it from a timer so MAVSDK's 3 s link-lost timeout never fires while a tick runs late),
  ``preload_mission(waypoints)``, ``mission_items``, ``bound_port``, ``counters``, ``close()``.
- :class:`~fsw.mavlink.link.VehicleSnapshot` and :class:`~fsw.mavlink.link.VehiclePort`: what the endpoint
  reads from the vehicle and the only way it reaches the flight software (re-exported here).

The protocols, one module each, with the PX4 source each follows named in its docstring:
:mod:`fsw.mavlink.link` (the UDP link, the encoder, the snapshot and STATUSTEXTs), :mod:`fsw.mavlink.streams`
(telemetry at PX4's rates, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE), :mod:`fsw.mavlink.commands` (COMMAND_LONG
and COMMAND_INT), :mod:`fsw.mavlink.mission` (the mission microservice and its progress, for every
mission_type) with :mod:`fsw.mavlink.fence_rally` (the FENCE and RALLY types' items),
:mod:`fsw.mavlink.parameters` (the parameter microservice), :mod:`fsw.mavlink.offboard` (the offboard
set-points: SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, SET_ATTITUDE_TARGET), :mod:`fsw.mavlink.manual` (the
sticks: MANUAL_CONTROL) and :mod:`fsw.mavlink.guided` (DO_ORBIT's parameters, FOLLOW_TARGET,
ORBIT_EXECUTION_STATUS).

Link: plain UDP bound on 127.0.0.1:``bind_port`` (0 = ephemeral, see ``bound_port``), sending every
datagram to ``gcs_host:gcs_port`` (PX4 SITL's 14580+i -> 14540+i). System id ``vehicle_id + 1``,
component 1, MAVLink 2. Each datagram in or out is given to ``tap(direction, t_s, data)`` with direction
"in" or "out". Times are simulated seconds (``t_s``); a paced runner should call ``update`` on wall-clock
time as well so MAVSDK keeps seeing heartbeats (3 s link-lost timeout).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fsw.mavlink import frames
from fsw.mavlink.commands import Commands
from fsw.mavlink.geo import GeoOrigin
from fsw.mavlink.manual import ManualInput
from fsw.mavlink.link import (RESULT_DENIED, EndpointCounters, Link, Tap, Vec3, VehiclePort,  # noqa: F401
                              VehicleSnapshot)     # VehiclePort, VehicleSnapshot: re-exported with the endpoint
from fsw.mavlink.guided import FollowTargetInput
from fsw.mavlink.mission import MissionItem, MissionProtocol
from fsw.mavlink.offboard import OffboardInput
from fsw.mavlink.parameters import Parameters
from fsw.mavlink.streams import Streams

KEEPALIVE_S = 0.5            # wall seconds without a HEARTBEAT before keepalive() sends one


class MavlinkEndpoint:
    """One vehicle's MAVLink endpoint; see the module docstring."""

    def __init__(self, vehicle_id: int, port: VehiclePort, origin_lat_deg: float, origin_lon_deg: float,
                 origin_alt_m: float, gcs_host: str = "127.0.0.1", gcs_port: int | None = None,
                 bind_port: int | None = None, tap: Tap | None = None) -> None:
        self.vehicle_id = vehicle_id
        self.system_id = vehicle_id + 1
        self.port = port
        self.origin = GeoOrigin(origin_lat_deg, origin_lon_deg, origin_alt_m)
        self.link = Link(vehicle_id, port, self.origin, gcs_host, gcs_port, bind_port, tap)
        self.mission = MissionProtocol(self.link)
        self.streams = Streams(self.link, self.mission)
        self.commands = Commands(self.link, self.streams)
        self.parameters = Parameters(self.link)
        self.offboard = OffboardInput(self.link)
        self.manual = ManualInput(self.link)
        self.follow_target = FollowTargetInput(self.link)
        self._handlers: dict[str, Callable[[Any], None]] = {
            **self.commands.handlers(), **self.mission.handlers(), **self.parameters.handlers(),
            **self.streams.handlers(), **self.offboard.handlers(), **self.manual.handlers(),
            **self.follow_target.handlers()}

    # ---- public ------------------------------------------------------------------------------
    @property
    def counters(self) -> EndpointCounters:
        return self.link.counters

    @property
    def bound_port(self) -> int:
        """The local UDP port actually bound."""
        return self.link.bound_port

    @property
    def mission_items(self) -> tuple[MissionItem, ...]:
        """The mission as last accepted over MAVLink."""
        return self.mission.items

    def poll(self, t_s: float) -> int:
        """Read and handle every pending datagram; returns how many were read."""
        self.link.now_s = t_s
        before = self.link.counters.datagrams_in
        for msg in self.link.receive():
            handler = self._handlers.get(msg.get_type())
            if handler is not None:
                handler(msg)
        self.mission.check_upload_timeout(t_s)
        return self.link.counters.datagrams_in - before

    def update(self, t_s: float) -> None:
        """Send every stream due at ``t_s``, then mission events and new status texts."""
        self.link.now_s = t_s
        snap = self.link.take_snapshot()
        self.streams.send_due(t_s, snap)
        self.mission.send_events(snap)
        self.link.flush_texts()

    def preload_mission(self, waypoints_enu_m: tuple[Vec3, ...]) -> None:
        """The mission the vehicle was launched with, so a ground station downloads what it flies."""
        self.mission.preload(waypoints_enu_m)

    def resolve(self, ticket: int, accepted: bool, reason: str, refused_result: int = RESULT_DENIED,
                text: tuple[int, str] | None = None) -> None:
        """Ack a command the port deferred (:meth:`fsw.mavlink.commands.Commands.resolve`)."""
        self.commands.resolve(ticket, accepted, reason, refused_result, text)

    def keepalive(self, wall_s: float) -> bool:
        """Send a HEARTBEAT from the last snapshot if none went out for KEEPALIVE_S wall seconds."""
        if wall_s - self.streams.last_heartbeat_wall_s < KEEPALIVE_S:
            return False
        self.streams.send_heartbeat(self.link.snapshot(), wall_s)
        return True

    def close(self) -> None:
        self.link.close()


def thrust_attitude(thrust_enu_n: Vec3 | None) -> tuple[float, float]:
    """(roll, pitch) rad, MAVLink's NED convention at yaw 0 (facing north), of a vehicle whose body
    up axis points along the thrust: the attitude the point-mass plant implies. Level when there is
    no upward thrust. Thrust toward the east rolls right (+), toward the north pitches nose down (−).
    (:func:`fsw.mavlink.frames.heading_attitude` at heading 0; ATTITUDE uses the velocity heading.)"""
    return frames.heading_attitude(thrust_enu_n, 0.0)
