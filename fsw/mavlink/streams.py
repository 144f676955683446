"""The telemetry streams of one vehicle's MAVLink endpoint, at PX4's rates (PX4: src/modules/mavlink,
``mavlink_main.cpp`` configure_streams for the rates of the onboard/SITL link, ``streams/*.hpp`` for
each message's fields).

Interface: :class:`Streams` ``(link)``:
- ``send_due(t_s, snap)``: every stream whose time has come, on its own grid (after a stall one send
  and the grid restarts: no burst);
- ``set_interval(msg_id, interval_us) -> MAV_RESULT``: SET_MESSAGE_INTERVAL (−1 stops the stream, 0
  restores its default, else the interval in µs); UNSUPPORTED for a message not streamed;
- ``request(msg_id, snap) -> (MAV_RESULT, send or None)``: REQUEST_MESSAGE for a streamed message
  (TEMP_REJECTED for HOME_POSITION before home is set; DENIED for a 6-DOF-only message the vehicle
  cannot report);
- ``send_heartbeat(snap, wall_s=None)`` and ``last_heartbeat_wall_s`` (the endpoint's keepalive);
- ``send_autopilot_version()``.

Attitude and body rates go out in NED/FRD (:mod:`fsw.mavlink.frames`): ATTITUDE from the 6-DOF
vehicle's quaternion, or for the point mass (no attitude) from its thrust and velocity heading;
ATTITUDE_QUATERNION, SERVO_OUTPUT_RAW and ACTUATOR_OUTPUT_STATUS only for a vehicle that has an
attitude / motors (the snapshot's ``attitude_q`` / ``motor_outputs``). Velocities NED.
MISSION_CURRENT comes from the mission protocol (:mod:`fsw.mavlink.mission`).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink2

from fsw.mavlink import frames, modes
from fsw.mavlink.geo import enu_to_ned
from fsw.mavlink.link import (RESULT_ACCEPTED, RESULT_DENIED, RESULT_TEMP_REJECTED, RESULT_UNSUPPORTED, Link,
                              Vec3, VehicleSnapshot, clamp_int, remaining_pct, time_boot_ms)

if TYPE_CHECKING:
    from fsw.mavlink.mission import MissionProtocol

M = mavlink2
CAPABILITIES = (mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
FLIGHT_SW_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | 255   # reported as PX4 1.14.0 release
AUTOPILOT_VERSION_ID = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION

# MAV_SYS_STATUS_SENSOR bits
SENSOR_GYRO, SENSOR_ACCEL, SENSOR_MAG, SENSOR_BARO, SENSOR_GPS = 0x1, 0x2, 0x4, 0x8, 0x20
_TIME_EPS_S = 1e-9          # so that k * 0.01 s ticks meet a stream grid built by addition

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


@dataclass(slots=True)
class _Stream:
    interval_s: float
    default_interval_s: float
    next_due_s: float = 0.0


class Streams:
    """The streams of one endpoint; see the module docstring."""

    def __init__(self, link: Link, mission: MissionProtocol) -> None:
        self.link = link
        self.mission = mission
        self._streams = {msg_id: _Stream(1.0 / hz, 1.0 / hz) for msg_id, hz in STREAM_RATES_HZ.items()}
        self.last_heartbeat_wall_s = -math.inf
        self._point_mass_heading_rad = 0.0   # NED, from north clockwise: the last velocity heading
        self._senders: dict[int, Callable[[VehicleSnapshot], None]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.send_heartbeat, M.MAVLINK_MSG_ID_SYS_STATUS: self._send_sys_status,
            M.MAVLINK_MSG_ID_ATTITUDE: self._send_attitude,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._send_global_position,
            M.MAVLINK_MSG_ID_HOME_POSITION: self._send_home, M.MAVLINK_MSG_ID_GPS_RAW_INT: self._send_gps_raw,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._send_extended_sys_state,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self._send_battery,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: mission.send_current,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self._send_attitude_quaternion,
            M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self._send_servo_output_raw,
            M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: self._send_actuator_output_status,
        }

    # ---- the schedule ------------------------------------------------------------------------
    def send_due(self, t_s: float, snap: VehicleSnapshot) -> None:
        for msg_id, stream in self._streams.items():
            if stream.interval_s > 0.0 and t_s + _TIME_EPS_S >= stream.next_due_s:
                self._senders[msg_id](snap)
                # Stay on the stream's grid; after a stall send once and restart the grid, no burst.
                stream.next_due_s += stream.interval_s
                if stream.next_due_s <= t_s + _TIME_EPS_S:
                    stream.next_due_s = t_s + stream.interval_s

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        stream = self._streams.get(msg_id)
        if stream is None or not math.isfinite(interval_us):
            return RESULT_UNSUPPORTED
        if interval_us < 0:
            stream.interval_s = 0.0                       # -1: stop the stream
        elif interval_us == 0:
            stream.interval_s = stream.default_interval_s
        else:
            stream.interval_s = interval_us * 1e-6
        stream.next_due_s = self.link.now_s
        return RESULT_ACCEPTED

    def request(self, msg_id: int, snap: VehicleSnapshot) -> tuple[int, Callable[[], None] | None]:
        if msg_id == AUTOPILOT_VERSION_ID:
            return RESULT_ACCEPTED, self.send_autopilot_version
        if msg_id not in self._streams:
            return RESULT_UNSUPPORTED, None
        if msg_id == M.MAVLINK_MSG_ID_HOME_POSITION and snap.home_enu_m is None:
            return RESULT_TEMP_REJECTED, None
        if msg_id in SIX_DOF_ONLY and not self._has(msg_id, snap):
            return RESULT_DENIED, None      # this vehicle has no attitude / no motors to report
        return RESULT_ACCEPTED, lambda: self._senders[msg_id](snap)

    # ---- the messages ------------------------------------------------------------------------
    def send_heartbeat(self, snap: VehicleSnapshot, wall_s: float | None = None) -> None:
        # Wall time only spaces the keepalive heartbeats; nothing the vehicle decides reads it.
        self.last_heartbeat_wall_s = time.monotonic() if wall_s is None else wall_s
        row = modes.MODE_TABLE[snap.state]
        if snap.holding and snap.state in modes.HOLD_SHOWN_IN:
            row = modes.HOLD_ROW
        base_mode = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if snap.armed:
            base_mode |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        self.link.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base_mode,
                                     modes.custom_mode(row.main, row.sub), row.mav_state)

    def send_autopilot_version(self) -> None:
        self.link.mav.autopilot_version_send(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                             0, 0, self.link.system_id)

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
        self.link.mav.sys_status_send(present, present, healthy, 0, clamp_int(snap.battery_v * 1000.0, 0, 65535),
                                      -1, remaining_pct(snap), 0, 0, 0, 0, 0, 0)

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
            self.link.mav.attitude_send(time_boot_ms(snap), roll_rad, pitch_rad, yaw_rad, 0.0, 0.0, 0.0)
            return
        attitude = self._attitude_ned_frd(snap)
        if attitude is None:
            return
        q_ned_frd, (p, q, r) = attitude
        roll_rad, pitch_rad, yaw_rad = frames.euler_zyx(q_ned_frd)
        self.link.mav.attitude_send(time_boot_ms(snap), roll_rad, pitch_rad, yaw_rad, p, q, r)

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
        self.link.mav.attitude_quaternion_send(time_boot_ms(snap), w, x, y, z, p, q, r, [1.0, 0.0, 0.0, 0.0])

    def _send_servo_output_raw(self, snap: VehicleSnapshot) -> None:
        if not snap.motor_outputs:
            return
        pwm = [clamp_int(PWM_MIN_US + PWM_SPAN_US * min(max(u, 0.0), 1.0), PWM_MIN_US, PWM_MIN_US + PWM_SPAN_US)
               for u in snap.motor_outputs[:16]]
        pwm += [0] * (16 - len(pwm))        # 0: an unused channel
        self.link.mav.servo_output_raw_send(int(snap.t_s * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def _send_actuator_output_status(self, snap: VehicleSnapshot) -> None:
        if not snap.motor_outputs:
            return
        outputs = [float(u) if math.isfinite(u) else 0.0 for u in snap.motor_outputs[:32]]
        self.link.mav.actuator_output_status_send(int(snap.t_s * 1e6), len(outputs),
                                                  outputs + [0.0] * (32 - len(outputs)))

    def _send_global_position(self, snap: VehicleSnapshot) -> None:
        if snap.pos_enu_m is None:
            return
        lat, lon, alt_mm = self.link.global_int(snap.pos_enu_m)
        home_enu_m = snap.home_enu_m if snap.home_enu_m is not None else (0.0, 0.0, 0.0)
        home_alt_mm = self.link.global_int(home_enu_m)[2]
        vn, ve, vd = enu_to_ned(snap.vel_enu_mps or (0.0, 0.0, 0.0))
        hdg_cdeg = round(math.degrees(self._heading_ned(snap)) * 100.0) % 36000   # 0..35999, as PX4
        self.link.mav.global_position_int_send(time_boot_ms(snap), lat, lon, alt_mm, alt_mm - home_alt_mm,
                                               clamp_int(vn * 100, -32768, 32767), clamp_int(ve * 100, -32768, 32767),
                                               clamp_int(vd * 100, -32768, 32767), hdg_cdeg)

    def _send_home(self, snap: VehicleSnapshot) -> None:
        if snap.home_enu_m is None:
            return
        lat, lon, alt_mm = self.link.global_int(snap.home_enu_m)
        north, east, down = enu_to_ned(snap.home_enu_m)
        self.link.mav.home_position_send(lat, lon, alt_mm, north, east, down, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)

    def _send_gps_raw(self, snap: VehicleSnapshot) -> None:
        has_fix = snap.gps_fix_type >= 3 and snap.pos_enu_m is not None
        lat, lon, alt_mm = self.link.global_int(snap.pos_enu_m) if has_fix else (0, 0, 0)
        accuracy_cm = 100 if has_fix else 65535
        speed_cms = 65535
        if snap.vel_enu_mps is not None:
            speed_cms = clamp_int(math.hypot(snap.vel_enu_mps[0], snap.vel_enu_mps[1]) * 100, 0, 65534)
        self.link.mav.gps_raw_int_send(int(snap.t_s * 1e6), snap.gps_fix_type, lat, lon, alt_mm, accuracy_cm,
                                       accuracy_cm, speed_cms, 65535, clamp_int(snap.gps_sats, 0, 255))

    def _send_extended_sys_state(self, snap: VehicleSnapshot) -> None:
        self.link.mav.extended_sys_state_send(0, modes.landed_state(snap.state, snap.landed))

    def _send_battery(self, snap: VehicleSnapshot) -> None:
        voltages = [clamp_int(snap.battery_v * 1000.0, 0, 65534)] + [65535] * 9
        self.link.mav.battery_status_send(0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO,
                                          32767, voltages, -1, -1, -1, remaining_pct(snap))
