"""A PX4-compatible MAVLink 2 endpoint for one vehicle (protocol core, not yet wired).

Interface:
- :class:`VehicleSnapshot`: what the endpoint reads from the vehicle each call.
- :class:`VehiclePort`: the only way the endpoint reaches the flight software. ``command``
  answers at once with ``(accepted, reason)``, or with an int ticket when the flight software
  decides later (on its next tick); the port then calls :meth:`MavlinkEndpoint.resolve`.
- :class:`MavlinkEndpoint`: ``poll(t_s)`` handles every pending datagram,
  ``update(t_s)`` sends the streams due at simulated time ``t_s``, ``resolve(ticket, accepted,
  reason)`` acks a deferred command, ``keepalive(wall_s)`` sends a HEARTBEAT if none went out in
  the last :data:`KEEPALIVE_S` wall seconds (a paced run calls it from a timer so MAVSDK's 3 s
  link-lost timeout never fires while a tick runs late), ``close()``.
  ``counters`` (:class:`EndpointCounters`) counts datagrams and rejects.

Link: plain UDP bound on 127.0.0.1:``bind_port`` (0 = ephemeral, see ``bound_port``),
sending every datagram to ``gcs_host:gcs_port`` (PX4 SITL's 14580+i -> 14540+i).
System id ``vehicle_id + 1``, component 1, MAVLink 2. Each datagram in or out is
given to ``tap(direction, t_s, data)`` with direction "in" or "out".

Times are simulated seconds (``t_s``); a paced runner should call ``update`` on
wall-clock time as well so MAVSDK keeps seeing heartbeats (3 s link-lost timeout).
Positions go out as WGS-84 about the origin (:mod:`fsw.mavlink.geo`); velocities NED.
Attitude and body rates go out in NED/FRD (:mod:`fsw.mavlink.frames`): ATTITUDE from the 6-DOF
vehicle's quaternion, or for the point mass (no attitude) from its thrust and velocity heading;
ATTITUDE_QUATERNION, SERVO_OUTPUT_RAW and ACTUATOR_OUTPUT_STATUS only for a vehicle that has an
attitude / motors (the snapshot's ``attitude_q`` / ``motor_outputs``).
Parameters are sent as MAV_PARAM_TYPE_REAL32, or INT32 (bits in the float field, as PX4) for the
table's integer parameters; a PARAM_SET of either type is accepted for either. An accepted PARAM_SET
is answered with the PARAM_VALUE (twice: the answer, then PX4's change broadcast); for a launch-only
parameter (``ParamDef.launch_only``, PX4's reboot_required) a STATUSTEXT (INFO) follows:
"NAME: applies at the next launch" (one chunk: at most 48 bytes).
STATUSTEXT longer than 50 bytes goes out in MAVLink 2 chunks (``id`` and ``chunk_seq``).
"""
from __future__ import annotations

import math
import socket
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink2

from fsw.mavlink import frames, modes
from fsw.mavlink.geo import GeoOrigin, enu_to_lla, enu_to_ned, lla_to_enu
from fsw.guidance.mission import BACK_TO_DEFAULT
from fsw.params import LAUNCH_ONLY, PARAM_TABLE

Vec3 = tuple[float, float, float]
Tap = Callable[[str, float, bytes], None]

# MAV_RESULT
RESULT_ACCEPTED, RESULT_TEMP_REJECTED, RESULT_DENIED, RESULT_UNSUPPORTED, RESULT_FAILED = 0, 1, 2, 3, 4
# MAV_MISSION_RESULT
MISSION_ACCEPTED, MISSION_ERROR, MISSION_UNSUPPORTED_FRAME, MISSION_UNSUPPORTED = 0, 1, 2, 3
MISSION_NO_SPACE, MISSION_INVALID_PARAM1, MISSION_INVALID_PARAM2 = 4, 6, 7
MISSION_INVALID_PARAM5, MISSION_INVALID_PARAM6, MISSION_INVALID_PARAM7 = 10, 11, 12
MISSION_INVALID_SEQUENCE = 13
# MAV_SEVERITY
SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6

PARAM_TYPE_REAL32, PARAM_TYPE_INT32 = 9, 6
_INT_PARAM_TYPES = frozenset({1, 2, 3, 4, 5, 6})   # uint8..int32: value packed bit-for-bit in the float

CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
FLIGHT_SW_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | 255   # reported as PX4 1.14.0 release

MISSION_MAX_ITEMS = 500
MISSION_NAV_WITH_POSITION = frozenset({16, 22})       # NAV_WAYPOINT, NAV_TAKEOFF: go to the port
MISSION_COMMANDS = frozenset({16, 22, 20, 178, 21})   # + NAV_RTL, DO_CHANGE_SPEED, NAV_LAND
FRAME_GLOBAL_ABS = frozenset({0, 5})                  # GLOBAL, GLOBAL_INT: z is AMSL
FRAME_GLOBAL_REL = frozenset({3, 6})                  # GLOBAL_RELATIVE_ALT(_INT): z above home
FRAME_MISSION = 2
# DO_CHANGE_SPEED: param1 speed type (0 air, 1 ground: both the horizontal cruise speed of a multicopter;
# 2 climb, 3 descent: not adjustable here), param2 m/s, -1 no change, -2 back to the default.
SPEED_TYPES_CRUISE, SPEED_TYPES = frozenset({0, 1}), frozenset({0, 1, 2, 3})
SPEED_NO_CHANGE, SPEED_DEFAULT = -1.0, -2.0      # the flight software limits the rest to MPC_XY_VEL_MAX

# MAV_STATE_* stay in modes; MAV_SYS_STATUS_SENSOR bits:
SENSOR_GYRO, SENSOR_ACCEL, SENSOR_MAG, SENSOR_BARO, SENSOR_GPS = 0x1, 0x2, 0x4, 0x8, 0x20
MISSION_STATE_NONE, MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE = 1, 2, 3, 5
MISSION_TRANSFER_TIMEOUT_S = 5.0
MAX_DATAGRAMS_PER_POLL = 10_000
KEEPALIVE_S = 0.5            # wall seconds without a HEARTBEAT before keepalive() sends one
STATUSTEXT_MAX_BYTES = 200   # longer texts are cut (4 chunks of 50)
_TIME_EPS_S = 1e-9          # so that k * 0.01 s ticks meet a stream grid built by addition

M = mavlink2
# The streamed messages and their default rates (PX4's, or what MAVSDK needs; see
# /work/shared/reference/mavsdk-autopilot-contract.md). SET_MESSAGE_INTERVAL changes them.
STREAM_RATES_HZ: Mapping[int, float] = MappingProxyType({
    M.MAVLINK_MSG_ID_HEARTBEAT: 2.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    # The 6-DOF vehicle only (nothing goes out for the point mass). PX4's onboard-mode defaults
    # (mavlink_main.cpp, the mode of SITL's MAVSDK link): ATTITUDE_QUATERNION 50 Hz,
    # SERVO_OUTPUT_RAW_0 10 Hz. PX4 streams ACTUATOR_OUTPUT_STATUS in no mode by default; MAVSDK's
    # telemetry.actuator_output_status() reads it and would wait forever, so it goes at
    # SERVO_OUTPUT_RAW's 10 Hz.
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 10.0,
})
SIX_DOF_ONLY = frozenset({M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
                          M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS})
# PX4's PWM convention for SERVO_OUTPUT_RAW: motor command u in [0, 1] -> 1000 + 1000·u µs.
PWM_MIN_US, PWM_SPAN_US = 1000, 1000
# Below this horizontal speed the point mass keeps its last heading (the velocity's is noise).
HEADING_MIN_SPEED_MPS = 0.5


@dataclass(frozen=True, slots=True)
class VehicleSnapshot:
    """One read of the vehicle. ENU metres about home, m/s, volts, simulated seconds.

    ``state`` is a flight-phase name (a key of :data:`fsw.mavlink.modes.MODE_TABLE`);
    ``mission_seq`` and ``mission_items_reached`` count the port's waypoints (0-based);
    ``statustexts`` holds the (MAV_SEVERITY, text) pairs new since the previous snapshot.
    """

    t_s: float
    state: str
    armed: bool
    landed: bool
    pos_enu_m: Vec3 | None
    vel_enu_mps: Vec3 | None
    home_enu_m: Vec3 | None
    battery_v: float
    battery_remaining: float
    gps_fix_type: int
    gps_sats: int
    mission_seq: int
    mission_count: int
    mission_items_reached: tuple[int, ...]
    sensors_healthy: Mapping[str, bool]
    statustexts: tuple[tuple[int, str], ...] = ()
    holding: bool = False
    thrust_enu_n: Vec3 | None = None      # the commanded total thrust (the point-mass plant's attitude)
    # The 6-DOF vehicle only (None / empty for the point mass), as fsw.interface.Telemetry has them:
    attitude_q: tuple[float, float, float, float] | None = None   # (w, x, y, z) body FLU -> world ENU
    body_rates_rps: Vec3 | None = None                             # body FLU, rad/s
    motor_outputs: tuple[float, ...] = ()                          # [0, 1], PX4 quad-X order


class VehiclePort(Protocol):
    """What the endpoint needs from the flight software. ``params`` is a
    :class:`fsw.params.ParamStore` (``__getitem__``, ``set`` raising ParamError, ``as_dict``)."""

    params: Any

    def snapshot(self) -> VehicleSnapshot: ...

    def command(self, name: str, target_enu_m: Vec3 | None = None) -> tuple[bool, str] | int: ...

    def set_mission(self, waypoints_enu_m: tuple[Vec3, ...], leg_speeds_mps: tuple[float, ...] = (),
                    end_action: str = "rtl") -> None: ...

    def set_speed(self, speed_mps: float) -> tuple[bool, str] | int: ...

    def set_current(self, waypoint: int) -> None: ...

    def inject_failure(self, unit: int, type: int, instance: int) -> tuple[int, str] | int:
        """(MAV_RESULT, reason) at once, or a ticket: the answer comes later, through ``resolve``."""

    def gcs_heartbeat(self) -> None: ...


@dataclass(slots=True)
class EndpointCounters:
    """Datagram and message counts since start (mutable, owned by one endpoint)."""

    datagrams_in: int = 0
    datagrams_out: int = 0
    messages_in: int = 0
    bad_data: int = 0          # garbage bytes or CRC failures
    truncated: int = 0         # datagrams ending inside a packet
    ignored_target: int = 0    # messages addressed to another system


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One stored mission item, as MISSION_ITEM_INT carries it (x, y in degE7)."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float


@dataclass(slots=True)
class _Stream:
    interval_s: float
    default_interval_s: float
    next_due_s: float = 0.0


@dataclass(slots=True)
class _Upload:
    sender: tuple[int, int]
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_rx_s: float = 0.0


class _UdpWriter:
    """The file-like sink pymavlink writes packed messages into."""

    def __init__(self, endpoint: MavlinkEndpoint) -> None:
        self._endpoint = endpoint

    def write(self, data: bytes) -> None:
        self._endpoint._send_datagram(bytes(data))


class MavlinkEndpoint:
    """One vehicle's MAVLink endpoint; see the module docstring."""

    def __init__(self, vehicle_id: int, port: VehiclePort, origin_lat_deg: float, origin_lon_deg: float,
                 origin_alt_m: float, gcs_host: str = "127.0.0.1", gcs_port: int | None = None,
                 bind_port: int | None = None, tap: Tap | None = None) -> None:
        self.vehicle_id = vehicle_id
        self.system_id = vehicle_id + 1
        self.port = port
        self.origin = GeoOrigin(origin_lat_deg, origin_lon_deg, origin_alt_m)
        self.counters = EndpointCounters()
        self._gcs_addr = (gcs_host, 14540 + vehicle_id if gcs_port is None else gcs_port)
        self._tap = tap
        self._now_s = 0.0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 14580 + vehicle_id if bind_port is None else bind_port))
        self._sock.setblocking(False)
        self._mav = mavlink2.MAVLink(_UdpWriter(self), srcSystem=self.system_id, srcComponent=1)
        self._streams = self._default_streams()
        self._last: VehicleSnapshot | None = None
        self._pending_texts: list[tuple[int, str]] = []
        self._items: tuple[MissionItem, ...] = ()
        self._upload: _Upload | None = None
        self._reached_sent: set[int] = set()
        self._last_mission_seq: int | None = None
        self._pending_acks: dict[int, tuple[int, int, int, str]] = {}   # ticket -> (command, sys, comp, name)
        self._last_heartbeat_wall_s = -math.inf
        self._text_chunk_id = 0
        self._point_mass_heading_rad = 0.0   # NED, from north clockwise: the last velocity heading
        self._param_names = tuple(sorted(port.params.as_dict()))   # index = position in name order
        self._commands = self._command_table()
        self._handlers: dict[str, Callable[[Any], None]] = {
            "COMMAND_LONG": self._on_command_long, "COMMAND_INT": self._on_command_int,
            "MISSION_COUNT": self._on_mission_count, "MISSION_ITEM_INT": self._on_mission_item_int,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
            "MISSION_REQUEST_INT": self._on_mission_request_int, "MISSION_REQUEST": self._on_mission_request,
            "MISSION_ITEM": self._on_mission_item, "MISSION_CLEAR_ALL": self._on_mission_clear_all,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
            "PARAM_REQUEST_LIST": self._on_param_request_list, "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set, "HEARTBEAT": self._on_heartbeat,
        }

    # ---- public ------------------------------------------------------------------------------
    @property
    def bound_port(self) -> int:
        """The local UDP port actually bound."""
        return int(self._sock.getsockname()[1])

    @property
    def mission_items(self) -> tuple[MissionItem, ...]:
        """The mission as last accepted over MAVLink."""
        return self._items

    def poll(self, t_s: float) -> int:
        """Read and handle every pending datagram; returns how many were read."""
        self._now_s = t_s
        n_read = 0
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, _addr = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:        # e.g. an ICMP port unreachable from an earlier send
                continue
            n_read += 1
            self._on_datagram(data)
        self._check_upload_timeout(t_s)
        return n_read

    def update(self, t_s: float) -> None:
        """Send every stream due at ``t_s``, then mission events and new status texts."""
        self._now_s = t_s
        snap = self._take_snapshot()
        for msg_id, stream in self._streams.items():
            if stream.interval_s > 0.0 and t_s + _TIME_EPS_S >= stream.next_due_s:
                self._send_stream(msg_id, snap)
                # Stay on the stream's grid; after a stall send once and restart the grid, no burst.
                stream.next_due_s += stream.interval_s
                if stream.next_due_s <= t_s + _TIME_EPS_S:
                    stream.next_due_s = t_s + stream.interval_s
        self._send_mission_events(snap)
        self._flush_texts()

    def preload_mission(self, waypoints_enu_m: tuple[Vec3, ...]) -> None:
        """The mission the vehicle was launched with, as NAV_WAYPOINT items (frame
        GLOBAL_RELATIVE_ALT_INT, z above the origin), so a ground station downloads what it flies."""
        items = []
        for seq, enu in enumerate(waypoints_enu_m):
            lat_deg, lon_deg, _ = enu_to_lla(self.origin, *enu)
            items.append(MissionItem(seq, 6, 16, 1, (0.0, 0.0, 0.0, math.nan), round(lat_deg * 1e7),
                                     round(lon_deg * 1e7), float(enu[2])))
        self._items = tuple(items)
        self._reached_sent = set()
        self._last_mission_seq = None

    def resolve(self, ticket: int, accepted: bool, reason: str, refused_result: int = RESULT_DENIED,
                text: tuple[int, str] | None = None) -> None:
        """Ack a command the port deferred: ACCEPTED, or ``refused_result`` (DENIED unless given) with a
        STATUSTEXT naming why; ``text`` (severity, text), when given, is the STATUSTEXT instead."""
        pending = self._pending_acks.pop(ticket, None)
        if pending is None:
            return
        command, sys_id, comp_id, name = pending
        if text is not None:
            self._pending_texts.append(text)
        elif not accepted:
            self._pending_texts.append((SEV_CRITICAL, f"{name} denied: {reason}" if reason else f"{name} denied"))
        self._mav.command_ack_send(command, RESULT_ACCEPTED if accepted else refused_result, 0, 0, sys_id, comp_id)
        self._flush_texts()

    def keepalive(self, wall_s: float) -> bool:
        """Send a HEARTBEAT from the last snapshot if none went out for KEEPALIVE_S wall seconds."""
        if wall_s - self._last_heartbeat_wall_s < KEEPALIVE_S:
            return False
        self._send_heartbeat(self._snapshot(), wall_s)
        return True

    def close(self) -> None:
        self._sock.close()

    # ---- transport ---------------------------------------------------------------------------
    def _send_datagram(self, data: bytes) -> None:
        self.counters.datagrams_out += 1
        if self._tap is not None:
            self._tap("out", self._now_s, data)
        try:
            self._sock.sendto(data, self._gcs_addr)
        except OSError:
            pass    # nobody listening yet; MAVLink over UDP is fire and forget

    def _on_datagram(self, data: bytes) -> None:
        self.counters.datagrams_in += 1
        if self._tap is not None:
            self._tap("in", self._now_s, data)
        # A fresh parser per datagram: a truncated packet cannot swallow the next datagram.
        parser = mavlink2.MAVLink(None, srcSystem=self.system_id, srcComponent=1)
        parser.robust_parsing = True
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:   # noqa: BLE001 - pymavlink raises assorted error types on hostile input
            self.counters.bad_data += 1
            return
        if parser.buf_len() > 0:
            self.counters.truncated += 1
        for msg in messages:
            self._on_message(msg)

    def _on_message(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.counters.bad_data += 1
            return
        self.counters.messages_in += 1
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.system_id):
            self.counters.ignored_target += 1
            return
        handler = self._handlers.get(kind)
        if handler is not None:
            handler(msg)

    # ---- snapshot and text -------------------------------------------------------------------
    def _take_snapshot(self) -> VehicleSnapshot:
        snap = self.port.snapshot()
        self._pending_texts.extend(snap.statustexts)
        self._last = snap
        return snap

    def _snapshot(self) -> VehicleSnapshot:
        return self._last if self._last is not None else self._take_snapshot()

    def _text(self, severity: int, text: str) -> None:
        self._pending_texts.append((severity, text))
        self._flush_texts()

    def _flush_texts(self) -> None:
        texts, self._pending_texts = self._pending_texts, []
        for severity, text in texts:
            data = text.encode("utf-8", "replace")[:STATUSTEXT_MAX_BYTES]
            if len(data) <= 50:
                self._mav.statustext_send(severity, data)
                continue
            # MAVLink 2 chunks: one id, chunk_seq 0.., the last chunk shorter than 50 (NUL-ended).
            self._text_chunk_id = self._text_chunk_id % 65535 + 1
            chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
            if len(chunks[-1]) == 50:
                chunks.append(b"")
            for seq, chunk in enumerate(chunks):
                self._mav.statustext_send(severity, chunk, self._text_chunk_id, seq)

    # ---- streams -----------------------------------------------------------------------------
    def _default_streams(self) -> dict[int, _Stream]:
        return {msg_id: _Stream(1.0 / hz, 1.0 / hz) for msg_id, hz in STREAM_RATES_HZ.items()}

    def _send_stream(self, msg_id: int, snap: VehicleSnapshot) -> None:
        senders: dict[int, Callable[[VehicleSnapshot], None]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._send_heartbeat, M.MAVLINK_MSG_ID_SYS_STATUS: self._send_sys_status,
            M.MAVLINK_MSG_ID_ATTITUDE: self._send_attitude,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._send_global_position,
            M.MAVLINK_MSG_ID_HOME_POSITION: self._send_home, M.MAVLINK_MSG_ID_GPS_RAW_INT: self._send_gps_raw,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._send_extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self._send_battery,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: self._send_mission_current,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._send_attitude_quaternion,
            M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self._send_servo_output_raw,
            M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: self._send_actuator_output_status,
        }
        senders[msg_id](snap)

    def _time_boot_ms(self, snap: VehicleSnapshot) -> int:
        return int(snap.t_s * 1000.0) & 0xFFFFFFFF

    def _send_heartbeat(self, snap: VehicleSnapshot, wall_s: float | None = None) -> None:
        # Wall time only spaces the keepalive heartbeats; nothing the vehicle decides reads it.
        self._last_heartbeat_wall_s = time.monotonic() if wall_s is None else wall_s
        row = modes.MODE_TABLE[snap.state]
        if snap.holding and snap.state in modes.HOLD_SHOWN_IN:
            row = modes.HOLD_ROW
        base_mode = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if snap.armed:
            base_mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        self._mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base_mode,
                                 modes.custom_mode(row.main, row.sub), row.mav_state)

    def _sensor_bits(self, snap: VehicleSnapshot) -> tuple[int, int]:
        """(present, healthy). The point-mass plant has no magnetometer: MAG follows the IMU
        so that MAVSDK's health checks can pass."""
        groups = {"imu": SENSOR_GYRO | SENSOR_ACCEL | SENSOR_MAG, "baro": SENSOR_BARO, "gps": SENSOR_GPS}
        present = SENSOR_GYRO | SENSOR_ACCEL | SENSOR_MAG | SENSOR_BARO | SENSOR_GPS
        healthy = 0
        for name in sorted(groups):
            if snap.sensors_healthy.get(name, False):
                healthy |= groups[name]
        return present, healthy

    def _send_sys_status(self, snap: VehicleSnapshot) -> None:
        present, healthy = self._sensor_bits(snap)
        self._mav.sys_status_send(present, present, healthy, 0, _clamp_int(snap.battery_v * 1000.0, 0, 65535),
                                  -1, _remaining_pct(snap), 0, 0, 0, 0, 0, 0)

    def _attitude_ned_frd(self, snap: VehicleSnapshot) -> tuple[tuple[float, float, float, float], Vec3] | None:
        """(q_NED_FRD, body rates FRD) of a vehicle with an attitude; None for the point mass or
        for an estimate that is not a finite, non-zero quaternion (then no attitude goes out)."""
        if snap.attitude_q is None:
            return None
        try:
            q_ned_frd = frames.quat_ned_frd(snap.attitude_q)
        except ValueError:
            return None
        rates = snap.body_rates_rps
        if rates is None or not all(map(math.isfinite, rates)):
            rates = (0.0, 0.0, 0.0)
        return q_ned_frd, frames.rates_frd(rates)

    def _heading_ned(self, snap: VehicleSnapshot) -> float:
        """Yaw (NED, rad, from north clockwise): the attitude's for the 6-DOF vehicle; the point
        mass's velocity heading while it moves at HEADING_MIN_SPEED_MPS or more, else its last one."""
        attitude = self._attitude_ned_frd(snap)
        if attitude is not None:
            return frames.euler_zyx(attitude[0])[2]
        v = snap.vel_enu_mps
        if v is not None and all(map(math.isfinite, v)) and math.hypot(v[0], v[1]) >= HEADING_MIN_SPEED_MPS:
            self._point_mass_heading_rad = math.atan2(v[0], v[1])
        return self._point_mass_heading_rad

    def _send_attitude(self, snap: VehicleSnapshot) -> None:
        if snap.attitude_q is None:
            yaw_rad = self._heading_ned(snap)
            roll_rad, pitch_rad = frames.heading_attitude(snap.thrust_enu_n, yaw_rad)
            self._mav.attitude_send(self._time_boot_ms(snap), roll_rad, pitch_rad, yaw_rad, 0.0, 0.0, 0.0)
            return
        attitude = self._attitude_ned_frd(snap)
        if attitude is None:
            return
        q_ned_frd, (p, q, r) = attitude
        roll_rad, pitch_rad, yaw_rad = frames.euler_zyx(q_ned_frd)
        self._mav.attitude_send(self._time_boot_ms(snap), roll_rad, pitch_rad, yaw_rad, p, q, r)

    def _has(self, msg_id: int, snap: VehicleSnapshot) -> bool:
        """Whether the vehicle has what a 6-DOF-only message reports."""
        if msg_id == M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            return self._attitude_ned_frd(snap) is not None
        return bool(snap.motor_outputs)

    def _send_attitude_quaternion(self, snap: VehicleSnapshot) -> None:
        attitude = self._attitude_ned_frd(snap)
        if attitude is None:
            return
        (w, x, y, z), (p, q, r) = attitude
        # repr_offset_q: the identity, as PX4 sends for every vehicle but a tailsitter.
        self._mav.attitude_quaternion_send(self._time_boot_ms(snap), w, x, y, z, p, q, r, [1.0, 0.0, 0.0, 0.0])

    def _send_servo_output_raw(self, snap: VehicleSnapshot) -> None:
        if not snap.motor_outputs:
            return
        pwm = [_clamp_int(PWM_MIN_US + PWM_SPAN_US * min(max(u, 0.0), 1.0), PWM_MIN_US, PWM_MIN_US + PWM_SPAN_US)
               for u in snap.motor_outputs[:16]]
        pwm += [0] * (16 - len(pwm))        # 0: an unused channel
        self._mav.servo_output_raw_send(int(snap.t_s * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def _send_actuator_output_status(self, snap: VehicleSnapshot) -> None:
        if not snap.motor_outputs:
            return
        outputs = [float(u) if math.isfinite(u) else 0.0 for u in snap.motor_outputs[:32]]
        self._mav.actuator_output_status_send(int(snap.t_s * 1e6), len(outputs), outputs + [0.0] * (32 - len(outputs)))

    def _global(self, enu_m: Vec3) -> tuple[int, int, int]:
        """ENU -> (lat degE7, lon degE7, alt mm AMSL)."""
        lat_deg, lon_deg, alt_m = enu_to_lla(self.origin, *enu_m)
        return round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1000.0)

    def _send_global_position(self, snap: VehicleSnapshot) -> None:
        if snap.pos_enu_m is None:
            return
        lat, lon, alt_mm = self._global(snap.pos_enu_m)
        home_enu_m = snap.home_enu_m if snap.home_enu_m is not None else (0.0, 0.0, 0.0)
        home_alt_mm = self._global(home_enu_m)[2]
        vn, ve, vd = enu_to_ned(snap.vel_enu_mps or (0.0, 0.0, 0.0))
        hdg_cdeg = round(math.degrees(self._heading_ned(snap)) * 100.0) % 36000   # 0..35999, as PX4
        self._mav.global_position_int_send(self._time_boot_ms(snap), lat, lon, alt_mm, alt_mm - home_alt_mm,
                                           _clamp_int(vn * 100, -32768, 32767), _clamp_int(ve * 100, -32768, 32767),
                                           _clamp_int(vd * 100, -32768, 32767), hdg_cdeg)

    def _send_home(self, snap: VehicleSnapshot) -> None:
        if snap.home_enu_m is None:
            return
        lat, lon, alt_mm = self._global(snap.home_enu_m)
        north, east, down = enu_to_ned(snap.home_enu_m)
        self._mav.home_position_send(lat, lon, alt_mm, north, east, down, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)

    def _send_gps_raw(self, snap: VehicleSnapshot) -> None:
        has_fix = snap.gps_fix_type >= 3 and snap.pos_enu_m is not None
        lat, lon, alt_mm = self._global(snap.pos_enu_m) if has_fix else (0, 0, 0)
        accuracy_cm = 100 if has_fix else 65535
        speed_cms = 65535
        if snap.vel_enu_mps is not None:
            speed_cms = _clamp_int(math.hypot(snap.vel_enu_mps[0], snap.vel_enu_mps[1]) * 100, 0, 65534)
        self._mav.gps_raw_int_send(int(snap.t_s * 1e6), snap.gps_fix_type, lat, lon, alt_mm, accuracy_cm,
                                   accuracy_cm, speed_cms, 65535, _clamp_int(snap.gps_sats, 0, 255))

    def _send_extended_sys_state(self, snap: VehicleSnapshot) -> None:
        self._mav.extended_sys_state_send(0, modes.landed_state(snap.state, snap.landed))

    def _send_battery(self, snap: VehicleSnapshot) -> None:
        voltages = [_clamp_int(snap.battery_v * 1000.0, 0, 65534)] + [65535] * 9
        self._mav.battery_status_send(0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO,
                                      32767, voltages, -1, -1, -1, _remaining_pct(snap))

    def _send_autopilot_version(self) -> None:
        self._mav.autopilot_version_send(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                         0, 0, self.system_id)

    # ---- mission progress --------------------------------------------------------------------
    def _nav_seqs(self, snap: VehicleSnapshot) -> tuple[int, ...]:
        """Item seq of each port waypoint: the uploaded NAV items with a position, or the
        identity when the mission came from launch rather than over MAVLink."""
        if self._items:
            return tuple(it.seq for it in self._items if it.command in MISSION_NAV_WITH_POSITION)
        return tuple(range(snap.mission_count))

    def _total_items(self, snap: VehicleSnapshot) -> int:
        return len(self._items) if self._items else snap.mission_count

    def _item_seq(self, snap: VehicleSnapshot, waypoint: int) -> int:
        nav = self._nav_seqs(snap)
        if not nav:
            return 0
        return nav[min(max(waypoint, 0), len(nav) - 1)]

    def _mission_state(self, snap: VehicleSnapshot) -> int:
        nav = self._nav_seqs(snap)
        if not nav:
            return MISSION_STATE_NONE
        if len(nav) - 1 in snap.mission_items_reached:      # the last waypoint (some may have been skipped)
            return MISSION_STATE_COMPLETE
        if snap.state in ("CRUISE", "WAYPOINT_TRACK") or snap.mission_items_reached:
            return MISSION_STATE_ACTIVE
        return MISSION_STATE_NOT_STARTED

    def _send_mission_current(self, snap: VehicleSnapshot) -> None:
        self._mav.mission_current_send(self._item_seq(snap, snap.mission_seq), self._total_items(snap),
                                       self._mission_state(snap))

    def _send_mission_events(self, snap: VehicleSnapshot) -> None:
        if self._last_mission_seq is not None and snap.mission_seq != self._last_mission_seq:
            self._send_mission_current(snap)
        self._last_mission_seq = snap.mission_seq
        nav = self._nav_seqs(snap)
        total = self._total_items(snap)
        for waypoint in sorted(set(snap.mission_items_reached)):
            if not 0 <= waypoint < len(nav):
                continue
            # The waypoint and the DO items that follow it (MAVSDK waits for every seq).
            end = nav[waypoint + 1] if waypoint + 1 < len(nav) else total
            for seq in range(0 if waypoint == 0 else nav[waypoint], end):
                if seq not in self._reached_sent:
                    self._reached_sent.add(seq)
                    self._mav.mission_item_reached_send(seq)

    # ---- commands ----------------------------------------------------------------------------
    def _on_command_long(self, msg: Any) -> None:
        lat, lon = msg.param5, msg.param6
        if msg.command == M.MAV_CMD_DO_REPOSITION:    # COMMAND_LONG carries degrees, COMMAND_INT degE7
            lat, lon = lat * 1e7, lon * 1e7
        self._dispatch_command(msg, (msg.param1, msg.param2, msg.param3, msg.param4, lat, lon, msg.param7))

    def _on_command_int(self, msg: Any) -> None:
        z = msg.z
        if msg.command == M.MAV_CMD_DO_REPOSITION and msg.frame in FRAME_GLOBAL_REL and math.isfinite(z):
            z += self.origin.alt_m     # above home (on the ground at the origin's altitude) -> AMSL
        elif msg.command == M.MAV_CMD_DO_REPOSITION and msg.frame not in FRAME_GLOBAL_ABS:
            self._mav.command_ack_send(msg.command, RESULT_DENIED, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
            self._text(SEV_WARNING, f"Reposition in frame {msg.frame} refused: use GLOBAL(_INT) or "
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
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda p: (RESULT_ACCEPTED, self._send_autopilot_version),
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_interval,
            M.MAV_CMD_INJECT_FAILURE: self._cmd_inject_failure,
            M.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
            M.MAV_CMD_DO_CHANGE_SPEED: self._cmd_change_speed,
        }

    def _dispatch_command(self, msg: Any, params: tuple[float, ...]) -> None:
        handler = self._commands.get(msg.command)
        result, then = handler(params) if handler is not None else (RESULT_UNSUPPORTED, None)
        if isinstance(result, _Deferred):
            self._pending_acks[result.ticket] = (msg.command, msg.get_srcSystem(), msg.get_srcComponent(),
                                                 result.name)
            self._flush_texts()
            return
        self._mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())
        if then is not None:
            then()      # a requested message follows its ack
        self._flush_texts()

    def _cmd_port(self, name: str, target_enu_m: Vec3 | None = None) -> tuple[Any, None]:
        answer = self.port.command(name, target_enu_m) if target_enu_m is not None else self.port.command(name)
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, name), None
        accepted, reason = answer
        if accepted:
            return RESULT_ACCEPTED, None
        self._pending_texts.append((SEV_CRITICAL, f"{name} denied: {reason}" if reason else f"{name} denied"))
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
        if msg_id == 148:
            return RESULT_ACCEPTED, self._send_autopilot_version
        if msg_id not in self._streams:
            return RESULT_UNSUPPORTED, None
        snap = self._take_snapshot()
        if msg_id == 242 and snap.home_enu_m is None:
            return RESULT_TEMP_REJECTED, None
        if msg_id in SIX_DOF_ONLY and not self._has(msg_id, snap):
            return RESULT_DENIED, None      # this vehicle has no attitude / no motors to report
        return RESULT_ACCEPTED, lambda: self._send_stream(msg_id, snap)

    def _cmd_reposition(self, p: tuple[float, ...]) -> tuple[Any, None]:
        """DO_REPOSITION (goto): x, y in degE7 (0 or NaN keep the current horizontal position),
        z altitude AMSL (NaN keeps the current altitude). The vehicle flies there and holds."""
        snap = self._take_snapshot()
        if snap.pos_enu_m is None:
            return RESULT_DENIED, None
        lat_e7, lon_e7, alt_m = p[4], p[5], p[6]
        here_lat, here_lon, here_alt = enu_to_lla(self.origin, *snap.pos_enu_m)
        keep_xy = not (math.isfinite(lat_e7) and math.isfinite(lon_e7)) or (lat_e7 == 0 and lon_e7 == 0)
        lat = here_lat if keep_xy else lat_e7 * 1e-7
        lon = here_lon if keep_xy else lon_e7 * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return RESULT_DENIED, None
        alt = alt_m if math.isfinite(alt_m) else here_alt
        return self._cmd_port("goto", lla_to_enu(self.origin, lat, lon, alt))

    def _cmd_change_speed(self, p: tuple[float, ...]) -> tuple[Any, None]:
        """DO_CHANGE_SPEED: the cruise speed from now until the mission's next change (PX4 in a mission).
        Air and ground speed are one for a multicopter; climb and descent speeds are not adjustable."""
        speed_type, speed = (round(p[0]) if math.isfinite(p[0]) else -1), p[1]
        if speed_type not in SPEED_TYPES_CRUISE:
            return (RESULT_UNSUPPORTED if speed_type in SPEED_TYPES else RESULT_DENIED), None
        if speed == SPEED_NO_CHANGE:
            return RESULT_ACCEPTED, None
        if not _speed_value_ok(speed):
            self._pending_texts.append((SEV_WARNING, f"Speed change refused: {speed:g} m/s"))
            return RESULT_DENIED, None
        answer = self.port.set_speed(BACK_TO_DEFAULT if speed == SPEED_DEFAULT else speed)
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, "set_speed"), None
        return (RESULT_ACCEPTED if answer[0] else RESULT_DENIED), None

    def _cmd_set_interval(self, p: tuple[float, ...]) -> tuple[int, None]:
        msg_id = round(p[0]) if math.isfinite(p[0]) else -1
        stream = self._streams.get(msg_id)
        if stream is None or not math.isfinite(p[1]):
            return RESULT_UNSUPPORTED, None
        interval_us = p[1]
        if interval_us < 0:
            stream.interval_s = 0.0                       # -1: stop the stream
        elif interval_us == 0:
            stream.interval_s = stream.default_interval_s
        else:
            stream.interval_s = interval_us * 1e-6
        stream.next_due_s = self._now_s
        return RESULT_ACCEPTED, None

    def _cmd_inject_failure(self, p: tuple[float, ...]) -> tuple[Any, None]:
        if not all(map(math.isfinite, p[:3])):
            return RESULT_DENIED, None
        if self._param("SYS_FAILURE_EN", 0.0) < 0.5:
            self._pending_texts.append((SEV_WARNING, "Failure injection disabled (SYS_FAILURE_EN = 0)"))
            return RESULT_DENIED, None
        answer = self.port.inject_failure(round(p[0]), round(p[1]), round(p[2]))
        if isinstance(answer, int) and not isinstance(answer, bool):
            return _Deferred(answer, "Failure injection"), None     # the simulator host answers
        result, reason = answer
        if reason:
            self._pending_texts.append((SEV_INFO if result == RESULT_ACCEPTED else SEV_WARNING, reason))
        return int(result), None

    def _param(self, name: str, default: float) -> float:
        try:
            return float(self.port.params[name])
        except KeyError:
            return default

    def _on_heartbeat(self, msg: Any) -> None:
        if msg.type == mavlink2.MAV_TYPE_GCS:
            self.port.gcs_heartbeat()

    # ---- missions ----------------------------------------------------------------------------
    def _mission_ack(self, sender: tuple[int, int], result: int, mission_type: int = 0) -> None:
        self._mav.mission_ack_send(sender[0], sender[1], result, mission_type)

    @staticmethod
    def _sender(msg: Any) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    def _on_mission_count(self, msg: Any) -> None:
        sender = self._sender(msg)
        if msg.mission_type != 0:
            self._mission_ack(sender, MISSION_UNSUPPORTED, msg.mission_type)
        elif msg.count > MISSION_MAX_ITEMS:
            self._mission_ack(sender, MISSION_NO_SPACE)
        elif msg.count == 0:
            self._upload = None
            self._commit_mission(())
            self._mission_ack(sender, MISSION_ACCEPTED)
        else:
            self._upload = _Upload(sender, msg.count, last_rx_s=self._now_s)
            self._mav.mission_request_int_send(sender[0], sender[1], 0, 0)

    def _on_mission_item_int(self, msg: Any) -> None:
        upload = self._upload
        if upload is None or self._sender(msg) != upload.sender:
            return
        upload.last_rx_s = self._now_s
        expected = len(upload.items)
        if msg.seq != expected:
            # A repeated item (our request was lost or late): ask again for the one we need.
            self._mav.mission_request_int_send(upload.sender[0], upload.sender[1], expected, 0)
            return
        item = MissionItem(msg.seq, msg.frame, msg.command, msg.autocontinue,
                           (msg.param1, msg.param2, msg.param3, msg.param4), msg.x, msg.y, msg.z)
        error = _item_error(item)
        if error is not None:
            self._upload = None     # the previous mission stays
            self._text(SEV_WARNING, f"Mission item {item.seq} rejected (error {error})")
            self._mission_ack(upload.sender, error)
            return
        upload.items.append(item)
        if len(upload.items) < upload.count:
            self._mav.mission_request_int_send(upload.sender[0], upload.sender[1], len(upload.items), 0)
            return
        self._upload = None
        self._commit_mission(tuple(upload.items))
        self._mission_ack(upload.sender, MISSION_ACCEPTED)

    def _on_mission_item(self, msg: Any) -> None:
        """Legacy float MISSION_ITEM: PX4 and MAVSDK use MISSION_ITEM_INT only."""
        if self._upload is not None and self._sender(msg) == self._upload.sender:
            self._upload = None
            self._mission_ack(self._sender(msg), MISSION_UNSUPPORTED)

    def _check_upload_timeout(self, t_s: float) -> None:
        if self._upload is not None and t_s - self._upload.last_rx_s > MISSION_TRANSFER_TIMEOUT_S:
            self._mission_ack(self._upload.sender, MISSION_ERROR)
            self._upload = None

    def _commit_mission(self, items: tuple[MissionItem, ...]) -> None:
        self._items = items
        self._reached_sent = set()
        self._last_mission_seq = None
        self.port.set_mission(tuple(self._item_enu(it) for it in items if it.command in MISSION_NAV_WITH_POSITION),
                              _leg_speeds(items), _end_action(items))

    def _item_enu(self, item: MissionItem) -> Vec3:
        alt_m = item.z + self.origin.alt_m if item.frame in FRAME_GLOBAL_REL else item.z
        return lla_to_enu(self.origin, item.x * 1e-7, item.y * 1e-7, alt_m)

    def _on_mission_request_list(self, msg: Any) -> None:
        sender = self._sender(msg)
        if msg.mission_type != 0:
            self._mav.mission_count_send(sender[0], sender[1], 0, msg.mission_type)
            return
        self._mav.mission_count_send(sender[0], sender[1], len(self._items), 0)

    def _on_mission_request_int(self, msg: Any) -> None:
        sender = self._sender(msg)
        if msg.mission_type != 0 or not 0 <= msg.seq < len(self._items):
            self._mission_ack(sender, MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        item = self._items[msg.seq]
        current = 1 if item.seq == self._item_seq(self._snapshot(), self._snapshot().mission_seq) else 0
        self._mav.mission_item_int_send(sender[0], sender[1], item.seq, item.frame, item.command, current,
                                        item.autocontinue, *item.params, item.x, item.y, item.z, 0)

    def _on_mission_request(self, msg: Any) -> None:
        """Legacy MISSION_REQUEST (float items): refused, as MAVSDK expects MISSION_ITEM_INT."""
        self._mission_ack(self._sender(msg), MISSION_UNSUPPORTED, msg.mission_type)

    def _on_mission_clear_all(self, msg: Any) -> None:
        if msg.mission_type != 0:
            self._mission_ack(self._sender(msg), MISSION_UNSUPPORTED, msg.mission_type)
            return
        self._upload = None
        self._commit_mission(())
        self._mission_ack(self._sender(msg), MISSION_ACCEPTED)

    def _on_mission_set_current(self, msg: Any) -> None:
        """Jump to item ``seq``: the port flies the first waypoint at or after it; the MISSION_CURRENT
        naming it goes out once the flight software has taken it (the next update). An item that
        does not exist is refused with a STATUSTEXT and the unchanged MISSION_CURRENT."""
        snap = self._snapshot()
        nav = self._nav_seqs(snap)
        waypoint = next((i for i, seq in enumerate(nav) if seq >= msg.seq), None)
        if not 0 <= msg.seq < self._total_items(snap) or waypoint is None:
            self._text(SEV_WARNING, f"Set current mission item {msg.seq}: no such waypoint")
            self._send_mission_current(snap)
            return
        self.port.set_current(waypoint)

    # ---- parameters --------------------------------------------------------------------------
    def _send_param(self, name: str) -> None:
        value = float(self.port.params[name])
        param_type = PARAM_TYPE_REAL32
        if _is_integer_param(name):     # INT32, its bits carried in the float field (PX4, MAVSDK)
            param_type = PARAM_TYPE_INT32
            value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        self._mav.param_value_send(name.encode("ascii"), value, param_type,
                                   len(self._param_names), self._param_names.index(name))

    def _on_param_request_list(self, msg: Any) -> None:
        for name in self._param_names:
            self._send_param(name)

    def _on_param_request_read(self, msg: Any) -> None:
        if msg.param_index >= 0:
            if msg.param_index < len(self._param_names):
                self._send_param(self._param_names[msg.param_index])
            return
        name = _param_id(msg.param_id)
        if name in self._param_names:
            self._send_param(name)

    def _on_param_set(self, msg: Any) -> None:
        name = _param_id(msg.param_id)
        if name not in self._param_names:
            self._text(SEV_WARNING, f"Param {name} unknown")
            return
        value = msg.param_value
        if msg.param_type in _INT_PARAM_TYPES:
            value = float(struct.unpack("<i", struct.pack("<f", value))[0])
        try:
            self.port.params.set(name, value)
        except ValueError as error:        # ParamError is a ValueError
            self._text(SEV_WARNING, f"Param refused: {error}")
            self._send_param(name)
            return
        # The answer to the PARAM_SET, then the change notification PX4 also broadcasts (MAVSDK's
        # parameter subscriptions may fire on it; its Failure plugin still does not follow a change
        # reliably, see tools/missions/README.md).
        self._send_param(name)
        self._send_param(name)
        if name in LAUNCH_ONLY:     # stored, used from the next launch (PX4's reboot_required)
            self._text(SEV_INFO, f"{name}: applies at the next launch")


# ---- helpers ---------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _Deferred:
    """A command result the port will give later (its ticket)."""

    ticket: int
    name: str


def _clamp_int(value: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        return lo
    return int(min(max(round(value), lo), hi))


def _remaining_pct(snap: VehicleSnapshot) -> int:
    return _clamp_int(snap.battery_remaining * 100.0, 0, 100)


def thrust_attitude(thrust_enu_n: Vec3 | None) -> tuple[float, float]:
    """(roll, pitch) rad, MAVLink's NED convention at yaw 0 (facing north), of a vehicle whose body
    up axis points along the thrust: the attitude the point-mass plant implies. Level when there is
    no upward thrust. Thrust toward the east rolls right (+), toward the north pitches nose down (−).
    (:func:`fsw.mavlink.frames.heading_attitude` at heading 0; ATTITUDE uses the velocity heading.)"""
    return frames.heading_attitude(thrust_enu_n, 0.0)


def _is_integer_param(name: str) -> bool:
    spec = PARAM_TABLE.get(name)
    return spec is not None and spec.integer


def _param_id(raw: Any) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, (bytes, bytearray)) else str(raw)
    return text.split("\x00", 1)[0]


def _leg_speeds(items: tuple[MissionItem, ...]) -> tuple[float, ...]:
    """The cruise speed each NAV waypoint's leg changes to (m/s; NaN none, 0 back to the default),
    from the DO_CHANGE_SPEED items met on the way to it; () when the mission changes none."""
    legs: list[float] = []
    pending = math.nan
    for item in items:
        if item.command == 178 and round(item.params[0]) in SPEED_TYPES_CRUISE:
            speed = item.params[1]
            if speed == SPEED_DEFAULT:
                pending = BACK_TO_DEFAULT
            elif speed > 0.0:
                pending = speed
        elif item.command in MISSION_NAV_WITH_POSITION:
            legs.append(pending)
            pending = math.nan
    return tuple(legs) if any(not math.isnan(v) for v in legs) else ()


def _speed_value_ok(speed: float) -> bool:
    """DO_CHANGE_SPEED's param2: a speed (finite, positive m/s), SPEED_NO_CHANGE or SPEED_DEFAULT."""
    return speed in (SPEED_NO_CHANGE, SPEED_DEFAULT) or (math.isfinite(speed) and speed > 0.0)


def _end_action(items: tuple[MissionItem, ...]) -> str:
    """What the mission does at its last waypoint, as PX4: return home if a NAV_RTL follows it, land
    there if a NAV_LAND does, otherwise hold there (PX4 loiters at the end of a mission)."""
    nav = [i for i, item in enumerate(items) if item.command in MISSION_NAV_WITH_POSITION]
    after = {item.command for item in items[nav[-1] + 1:]} if nav else set()
    if 20 in after:
        return "rtl"
    return "land" if 21 in after else "hold"


def _item_error(item: MissionItem) -> int | None:
    """The MAV_MISSION_RESULT refusing an item, or None if it is acceptable."""
    if item.command not in MISSION_COMMANDS:
        return MISSION_UNSUPPORTED
    if item.command == 178:
        if not (math.isfinite(item.params[0]) and round(item.params[0]) in SPEED_TYPES):
            return MISSION_INVALID_PARAM1
        if not _speed_value_ok(item.params[1]):
            return MISSION_INVALID_PARAM2
    if item.command in (20, 178):     # NAV_RTL, DO_CHANGE_SPEED: no position
        ok_frames = FRAME_GLOBAL_ABS | FRAME_GLOBAL_REL | {FRAME_MISSION}
        return None if item.frame in ok_frames else MISSION_UNSUPPORTED_FRAME
    if item.frame not in FRAME_GLOBAL_ABS | FRAME_GLOBAL_REL:
        return MISSION_UNSUPPORTED_FRAME
    if not -900_000_000 <= item.x <= 900_000_000:
        return MISSION_INVALID_PARAM5
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return MISSION_INVALID_PARAM6
    if not math.isfinite(item.z):
        return MISSION_INVALID_PARAM7
    return None
