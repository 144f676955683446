"""The MAVLink link of one vehicle: what every protocol of the endpoint shares.

Interface:
- :class:`VehicleSnapshot`: what the endpoint reads from the vehicle each call.
- :class:`VehiclePort`: the only way the endpoint reaches the flight software. ``command``
  answers at once with ``(accepted, reason)``, or with an int ticket when the flight software
  decides later (on its next tick); the port then calls the endpoint's ``resolve``.
- :class:`Link` ``(vehicle_id, port, origin, gcs_host, gcs_port, bind_port, tap)``: the UDP socket
  bound on 127.0.0.1, the pymavlink encoder (``mav``, system ``vehicle_id + 1``, component 1,
  MAVLink 2) whose every packet goes to ``gcs_host:gcs_port`` and to ``tap("out", t_s, data)``,
  ``counters``, the simulated time of the current call (``now_s``), the vehicle's snapshot
  (``take_snapshot()`` reads the port, ``snapshot()`` the last one read) and the STATUSTEXT queue
  (``queue_text`` / ``flush_texts``; ``text`` does both). Texts longer than 50 bytes go out in
  MAVLink 2 chunks (``id`` and ``chunk_seq``), cut at :data:`STATUSTEXT_MAX_BYTES`.
- ``receive()``: every pending datagram's messages addressed to this system (or to all), each
  datagram parsed on its own (a truncated packet cannot swallow the next one); bad data and foreign
  targets are counted, not returned.
- The MAVLink constants the protocols share (MAV_RESULT, MAV_SEVERITY) and small helpers
  (``clamp_int``, ``remaining_pct``, ``time_boot_ms``, ``global_int``).

Times are simulated seconds; positions go out as WGS-84 about the origin (:mod:`fsw.mavlink.geo`).
"""
from __future__ import annotations

import math
import socket
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink2

from fsw.mavlink.geo import GeoOrigin, enu_to_lla

Vec3 = tuple[float, float, float]
Tap = Callable[[str, float, bytes], None]

# MAV_RESULT
RESULT_ACCEPTED, RESULT_TEMP_REJECTED, RESULT_DENIED, RESULT_UNSUPPORTED, RESULT_FAILED = 0, 1, 2, 3, 4
# MAV_SEVERITY
SEV_CRITICAL, SEV_WARNING, SEV_INFO = 2, 4, 6
TEXT_SPACING_S = 1.0          # a stream's bad input: one STATUSTEXT per reason per simulated second

MAX_DATAGRAMS_PER_POLL = 10_000
STATUSTEXT_MAX_BYTES = 200   # longer texts are cut (4 chunks of 50)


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
    # The raw-sensor and estimator streams (fsw.interface.Telemetry's fields of the same names):
    imu_accel_mps2: Vec3 | None = None        # body FLU, m/s²
    imu_gyro_rps: Vec3 | None = None          # body FLU, rad/s
    baro_alt_m: float | None = None           # above home, m
    mag_gauss: Vec3 | None = None             # body FLU, gauss
    gps_accuracy: tuple[float, float, float] | None = None   # 1-σ horizontal, vertical (m), speed (m/s)
    nav_pos_var_m2: Vec3 | None = None        # ENU, m²
    nav_vel_var_m2ps2: Vec3 | None = None     # ENU, m²/s²
    nis_ratios: tuple[tuple[str, float], ...] = ()   # per innovation channel: windowed NIS / threshold
    v_cmd_enu_mps: Vec3 | None = None         # the guidance's velocity set-point (ENU, m/s)
    attitude_target_q: tuple[float, float, float, float] | None = None   # body FLU -> ENU (the quad)
    body_rate_target_rps: Vec3 | None = None  # FLU, rad/s (the quad)
    thrust_target: float | None = None        # collective over the rotors' maximum, 0..1 (the quad)
    offboard: bool = False                    # flying offboard set-points (PX4's OFFBOARD)
    manual: str = ""                          # flying the sticks: "posctl" (PX4's POSCTL) or "altctl" (ALTCTL)
    orbit: Any = None                         # orbiting: the fsw.interface.OrbitStatus flown (PX4's POSCTL.ORBIT)
    follow: bool = False                      # following a target (PX4's AUTO.FOLLOW_TARGET)
    heading_sp_rad: float | None = None       # the heading an orbit or follow-me steers (ENU rad)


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

    def offboard_setpoint(self, setpoint: Any) -> None: ...   # an fsw.interface.OffboardSetpoint, for the next tick

    def manual_control(self, sticks: Any) -> None: ...        # an fsw.interface.ManualSticks, for the next tick

    def orbit(self, request: Any) -> tuple[bool, str] | int: ...   # an fsw.interface.OrbitRequest (DO_ORBIT)

    def follow_target(self, fix: Any) -> None: ...   # an fsw.interface.FollowTargetFix, for the next tick

    def set_geofence(self, zones: tuple[Any, ...]) -> None: ...   # fsw.interface.FenceZone s (ENU m); () clears

    def set_rally(self, points_enu_m: tuple[Vec3, ...]) -> None: ...   # rally points (ENU m); () clears


@dataclass(slots=True)
class EndpointCounters:
    """Datagram and message counts since start (mutable, owned by one endpoint)."""

    datagrams_in: int = 0
    datagrams_out: int = 0
    messages_in: int = 0
    bad_data: int = 0          # garbage bytes or CRC failures
    truncated: int = 0         # datagrams ending inside a packet
    ignored_target: int = 0    # messages addressed to another system


class _UdpWriter:
    """The file-like sink pymavlink writes packed messages into."""

    def __init__(self, link: Link) -> None:
        self.link = link

    def write(self, data: bytes) -> None:
        self.link.send_datagram(bytes(data))


class SpacedWarnings:
    """Warnings about a stream's bad input (set-points, sticks, target fixes at tens of Hz) on ``link``: each
    text said once per TEXT_SPACING_S of simulated time (``link.now_s``), not at the stream's rate."""

    def __init__(self, link: Any) -> None:
        self.link = link
        self._said_s: dict[str, float] = {}

    def warn(self, text: str) -> None:
        last = self._said_s.get(text)
        if last is not None and self.link.now_s - last < TEXT_SPACING_S:
            return
        self._said_s[text] = self.link.now_s
        self.link.text(SEV_WARNING, text)


class Link:
    """The socket, the encoder, the snapshot and the text queue of one vehicle's endpoint."""

    def __init__(self, vehicle_id: int, port: VehiclePort, origin: GeoOrigin, gcs_host: str = "127.0.0.1",
                 gcs_port: int | None = None, bind_port: int | None = None, tap: Tap | None = None) -> None:
        self.vehicle_id = vehicle_id
        self.system_id = vehicle_id + 1
        self.port = port
        self.origin = origin
        self.counters = EndpointCounters()
        self.now_s = 0.0
        self._gcs_addr = (gcs_host, 14540 + vehicle_id if gcs_port is None else gcs_port)
        self._tap = tap
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 14580 + vehicle_id if bind_port is None else bind_port))
        self._sock.setblocking(False)
        self.mav = mavlink2.MAVLink(_UdpWriter(self), srcSystem=self.system_id, srcComponent=1)
        self._last: VehicleSnapshot | None = None
        self._pending_texts: list[tuple[int, str]] = []
        self._text_chunk_id = 0

    @property
    def bound_port(self) -> int:
        return int(self._sock.getsockname()[1])

    def close(self) -> None:
        self._sock.close()

    # ---- datagrams ---------------------------------------------------------------------------
    def send_datagram(self, data: bytes) -> None:
        self.counters.datagrams_out += 1
        if self._tap is not None:
            self._tap("out", self.now_s, data)
        try:
            self._sock.sendto(data, self._gcs_addr)
        except OSError:
            pass    # nobody listening yet; MAVLink over UDP is fire and forget

    def receive(self) -> Iterator[Any]:
        """The messages of every pending datagram that are for this system, in arrival order."""
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, _addr = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:        # e.g. an ICMP port unreachable from an earlier send
                continue
            yield from self._messages(data)

    def _messages(self, data: bytes) -> list[Any]:
        self.counters.datagrams_in += 1
        if self._tap is not None:
            self._tap("in", self.now_s, data)
        # A fresh parser per datagram: a truncated packet cannot swallow the next datagram.
        parser = mavlink2.MAVLink(None, srcSystem=self.system_id, srcComponent=1)
        parser.robust_parsing = True
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:   # noqa: BLE001 - pymavlink raises assorted error types on hostile input
            self.counters.bad_data += 1
            return []
        if parser.buf_len() > 0:
            self.counters.truncated += 1
        return [msg for msg in messages if self._for_us(msg)]

    def _for_us(self, msg: Any) -> bool:
        if msg.get_type() == "BAD_DATA":
            self.counters.bad_data += 1
            return False
        self.counters.messages_in += 1
        if getattr(msg, "target_system", 0) not in (0, self.system_id):
            self.counters.ignored_target += 1
            return False
        return True

    # ---- snapshot and text -------------------------------------------------------------------
    def take_snapshot(self) -> VehicleSnapshot:
        snap = self.port.snapshot()
        self._pending_texts.extend(snap.statustexts)
        self._last = snap
        return snap

    def snapshot(self) -> VehicleSnapshot:
        return self._last if self._last is not None else self.take_snapshot()

    def queue_text(self, severity: int, text: str) -> None:
        self._pending_texts.append((severity, text))

    def text(self, severity: int, text: str) -> None:
        self.queue_text(severity, text)
        self.flush_texts()

    def flush_texts(self) -> None:
        texts, self._pending_texts = self._pending_texts, []
        for severity, text in texts:
            data = text.encode("utf-8", "replace")[:STATUSTEXT_MAX_BYTES]
            if len(data) <= 50:
                self.mav.statustext_send(severity, data)
                continue
            # MAVLink 2 chunks: one id, chunk_seq 0.., the last chunk shorter than 50 (NUL-ended).
            self._text_chunk_id = self._text_chunk_id % 65535 + 1
            chunks = [data[i:i + 50] for i in range(0, len(data), 50)]
            if len(chunks[-1]) == 50:
                chunks.append(b"")
            for seq, chunk in enumerate(chunks):
                self.mav.statustext_send(severity, chunk, self._text_chunk_id, seq)

    # ---- units -------------------------------------------------------------------------------
    def global_int(self, enu_m: Vec3) -> tuple[int, int, int]:
        """ENU -> (lat degE7, lon degE7, alt mm AMSL)."""
        lat_deg, lon_deg, alt_m = enu_to_lla(self.origin, *enu_m)
        return round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1000.0)

    def param(self, name: str, default: float) -> float:
        """A parameter's value, or ``default`` if the table has no such name."""
        try:
            return float(self.port.params[name])
        except KeyError:
            return default


def message_sender(msg: Any) -> tuple[int, int]:
    """(system, component) of a received message."""
    return msg.get_srcSystem(), msg.get_srcComponent()


def time_boot_ms(snap: VehicleSnapshot) -> int:
    return int(snap.t_s * 1000.0) & 0xFFFFFFFF


def clamp_int(value: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        return lo
    return int(min(max(round(value), lo), hi))


def remaining_pct(snap: VehicleSnapshot) -> int:
    return clamp_int(snap.battery_remaining * 100.0, 0, 100)
