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
- ``send_autopilot_version()``;
- ``handlers()``: TIMESYNC requests answered (tc1 the simulated time in ns, ts1 echoed).

Attitude and body rates go out in NED/FRD (:mod:`fsw.mavlink.frames`): ATTITUDE and ATTITUDE_QUATERNION
from the 6-DOF vehicle's quaternion, or for the point mass (no attitude) the one its thrust and velocity
heading imply (rates zero); SERVO_OUTPUT_RAW and ATTITUDE_TARGET only for a vehicle that has motors and an
attitude loop (the snapshot's ``motor_outputs`` / ``attitude_target_q``); ACTUATOR_OUTPUT_STATUS for every
vehicle, the point mass's with no active output (its command is a thrust vector, not actuators).
SCALED_IMU and RAW_IMU (PX4 has both streams, off by default on its MAVSDK link; MAVSDK's
``set_rate_scaled_imu`` / ``set_rate_raw_imu`` turn them on) carry the primary IMU's latest frame in
SCALED_IMU's units (mG, mrad/s, mgauss: there is no ADC model, so RAW_IMU's "raw" values are those).
Velocities NED.
MISSION_CURRENT comes from the mission protocol (:mod:`fsw.mavlink.mission`).
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink2

from fsw import quaternion as quat
from fsw.interface import GRAVITY_MPS2
from fsw.mavlink import frames, modes
from fsw.mavlink.geo import enu_to_ned
from fsw.mavlink.guided import send_orbit_status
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

# The streamed messages and their default rates: PX4's on the MAVSDK link (measured on PX4 SITL 1.18, SIH
# quad, /work/shared/reference/mavsdk-autopilot-contract.md "Real PX4, measured here"; docs/architecture.md
# has the table beside PX4's). SET_MESSAGE_INTERVAL changes them, REQUEST_MESSAGE sends one now.
STREAM_RATES_HZ: Mapping[int, float] = MappingProxyType({
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: 1.0,
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 8.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    M.MAVLINK_MSG_ID_ORBIT_EXECUTION_STATUS: 2.0,     # while orbiting only (fsw.mavlink.guided)
    # The 6-DOF vehicle only (nothing goes out for the point mass). PX4's onboard-mode defaults
    # (mavlink_main.cpp, the mode of SITL's MAVSDK link): ATTITUDE_QUATERNION 50 Hz,
    # SERVO_OUTPUT_RAW_0 10 Hz. PX4 streams ACTUATOR_OUTPUT_STATUS in no mode by default; MAVSDK's
    # telemetry.actuator_output_status() reads it and would wait forever, so it goes at
    # SERVO_OUTPUT_RAW's 10 Hz.
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 10.0,
    # Off by default (0), as PX4 on the MAVSDK link; SET_MESSAGE_INTERVAL turns them on.
    M.MAVLINK_MSG_ID_SCALED_IMU: 0.0,
    M.MAVLINK_MSG_ID_RAW_IMU: 0.0,
})
SIX_DOF_ONLY = frozenset({M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, M.MAVLINK_MSG_ID_ATTITUDE_TARGET})
# SCALED_IMU / RAW_IMU units: MAVLink's milli-g, mrad/s, milligauss, centi-degrees Celsius
MILLI_G_PER_MPS2 = 1000.0 / GRAVITY_MPS2
# PX4's PWM convention for SERVO_OUTPUT_RAW: motor command u in [0, 1] -> 1000 + 1000·u µs.
PWM_MIN_US, PWM_SPAN_US = 1000, 1000
HOVER_THROTTLE = 0.5     # PX4's MPC_THR_HOVER default: what VFR_HUD shows for the point mass in a hover
# Below this horizontal speed the point mass keeps its last heading (the velocity's is noise).
HEADING_MIN_SPEED_MPS = 0.5
# POSITION_TARGET_LOCAL_NED type_mask: the guidance commands a velocity only (position, acceleration, yaw and
# yaw rate ignored: POSITION_TARGET_TYPEMASK bits 0-2, 6-8, 10, 11).
VELOCITY_SETPOINT_MASK = 0b1101_1100_0111
# HIGHRES_IMU fields_updated: accel, gyro (bits 0-5), abs_pressure (9), pressure_alt (11), temperature (12),
# and the magnetometer (6-8) where there is one.
IMU_FIELDS, MAG_FIELDS, BARO_FIELDS = 0x3F, 0x1C0, 0x1A00
# ESTIMATOR_STATUS flags: attitude, horizontal and vertical velocity, relative and absolute horizontal and
# absolute vertical position (ESTIMATOR_STATUS_FLAGS bits 0-5); GPS glitch (bit 15) while no GPS aids it.
ESTIMATOR_SOLUTION_FLAGS, ESTIMATOR_GPS_GLITCH = 0x3F, 0x8000


def isa_pressure_pa(alt_amsl_m: float) -> float:
    """The International Standard Atmosphere's static pressure (Pa) at an altitude above mean sea level
    (m): what a barometer reading that altitude measured (the simulated baro reports altitude)."""
    return 101325.0 * (1.0 - 2.25577e-5 * alt_amsl_m) ** 5.25588


def isa_temperature_c(alt_amsl_m: float) -> float:
    """The ISA temperature (°C) at an altitude above mean sea level (m): 15 °C at sea level, −6.5 K/km."""
    return 15.0 - 0.0065 * alt_amsl_m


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
        self._streams = {msg_id: _Stream(1.0 / hz if hz > 0 else 0.0, 1.0 / hz if hz > 0 else 0.0)
                         for msg_id, hz in STREAM_RATES_HZ.items()}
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
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self._send_local_position, M.MAVLINK_MSG_ID_ODOMETRY: self._send_odometry,
            M.MAVLINK_MSG_ID_HIGHRES_IMU: self._send_highres_imu, M.MAVLINK_MSG_ID_VFR_HUD: self._send_vfr_hud,
            M.MAVLINK_MSG_ID_ALTITUDE: self._send_altitude,
            M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: self._send_position_target,
            M.MAVLINK_MSG_ID_SCALED_PRESSURE: self._send_scaled_pressure,
            M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: self._send_estimator_status,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self._send_system_time,
            M.MAVLINK_MSG_ID_ATTITUDE_TARGET: self._send_attitude_target,
            M.MAVLINK_MSG_ID_SCALED_IMU: self._send_scaled_imu, M.MAVLINK_MSG_ID_RAW_IMU: self._send_raw_imu,
            M.MAVLINK_MSG_ID_ORBIT_EXECUTION_STATUS: lambda snap: send_orbit_status(self.link, snap),
        }

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"TIMESYNC": self._on_timesync}

    def _on_timesync(self, msg: Any) -> None:
        """A TIMESYNC request (tc1 = 0) is answered with this side's time (simulated, ns) in tc1 and the
        request's ts1 echoed, as PX4 does; an answer to someone else's request is ignored."""
        if msg.tc1 == 0:
            self.link.mav.timesync_send(int(round(self.link.now_s * 1e9)), msg.ts1)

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
            stream.interval_s = stream.default_interval_s     # 0: its default (off for SCALED_IMU, RAW_IMU)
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
        if msg_id == M.MAVLINK_MSG_ID_ORBIT_EXECUTION_STATUS and snap.orbit is None:
            return RESULT_DENIED, None      # not orbiting: nothing to report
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
        if snap.offboard and snap.state in modes.OFFBOARD_SHOWN_IN:
            row = modes.OFFBOARD_ROW
        if snap.state in modes.GUIDED_SHOWN_IN and (snap.orbit is not None or snap.follow):
            row = modes.ORBIT_ROW if snap.orbit is not None else modes.FOLLOW_ROW
        base_mode = modes.BASE_MODE_ORBIT if row is modes.ORBIT_ROW else modes.BASE_MODE_AUTO
        if snap.manual in modes.MANUAL_ROWS and snap.state in modes.OFFBOARD_SHOWN_IN:
            row, base_mode = modes.MANUAL_ROWS[snap.manual], modes.BASE_MODE_MANUAL[snap.manual]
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
        if snap.heading_sp_rad is not None:     # an orbit or follow-me steers the point mass's heading
            self._point_mass_heading_rad = math.remainder(math.pi / 2 - snap.heading_sp_rad, 2 * math.pi)
            return self._point_mass_heading_rad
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
        if msg_id == M.MAVLINK_MSG_ID_ATTITUDE_TARGET:
            return snap.attitude_target_q is not None
        return bool(snap.motor_outputs)

    def _orientation_ned_frd(self, snap: VehicleSnapshot) -> tuple[tuple[float, float, float, float], Vec3]:
        """(q NED/FRD, body rates FRD): the 6-DOF estimate's, or the point mass's implied attitude (ATTITUDE's
        roll and pitch from the thrust, its velocity heading) with zero rates."""
        attitude = self._attitude_ned_frd(snap)
        if attitude is not None:
            return attitude
        yaw_rad = self._heading_ned(snap)
        roll_rad, pitch_rad = frames.heading_attitude(snap.thrust_enu_n, yaw_rad)
        # fsw.quaternion's Euler composition q_z ⊗ q_y ⊗ q_x is the ZYX one whatever the frames' names
        return quat.from_euler_enu(roll_rad, pitch_rad, yaw_rad), (0.0, 0.0, 0.0)

    def _send_attitude_quaternion(self, snap: VehicleSnapshot) -> None:
        if snap.attitude_q is not None and self._attitude_ned_frd(snap) is None:
            return      # an unusable estimate is not put on the wire
        (w, x, y, z), (p, q, r) = self._orientation_ned_frd(snap)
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
        outputs = [float(u) if math.isfinite(u) else 0.0 for u in snap.motor_outputs[:32]]
        self.link.mav.actuator_output_status_send(int(snap.t_s * 1e6), len(outputs),
                                                  outputs + [0.0] * (32 - len(outputs)))

    def _send_local_position(self, snap: VehicleSnapshot) -> None:
        if snap.pos_enu_m is None:
            return
        x, y, z = enu_to_ned(snap.pos_enu_m)
        vx, vy, vz = enu_to_ned(snap.vel_enu_mps or (0.0, 0.0, 0.0))
        self.link.mav.local_position_ned_send(time_boot_ms(snap), x, y, z, vx, vy, vz)

    def _send_odometry(self, snap: VehicleSnapshot) -> None:
        """PX4's ODOMETRY: pose in LOCAL_NED, velocity in the body frame (BODY_FRD, the child frame), with the
        estimate's position and velocity variances (the covariances' diagonals; orientation's unknown: NaN)."""
        if snap.pos_enu_m is None:
            return
        x, y, z = enu_to_ned(snap.pos_enu_m)
        q, (p, q_rate, r) = self._orientation_ned_frd(snap)
        v_body = quat.rotate_inverse(q, enu_to_ned(snap.vel_enu_mps or (0.0, 0.0, 0.0)))   # NED -> FRD
        pose_cov = [math.nan] * 21
        vel_cov = [math.nan] * 21
        if snap.nav_pos_var_m2 is not None:
            e, n, u = snap.nav_pos_var_m2
            pose_cov[0], pose_cov[6], pose_cov[11] = n, e, u      # x north, y east, z down: the diagonal
        if snap.nav_vel_var_m2ps2 is not None:
            e, n, u = snap.nav_vel_var_m2ps2
            vel_cov[0], vel_cov[6], vel_cov[11] = n, e, u         # body axes: the NED variances, as PX4
        self.link.mav.odometry_send(int(snap.t_s * 1e6), M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_FRD, x, y, z, q,
                                    *v_body, p, q_rate, r, pose_cov, vel_cov, 0, M.MAV_ESTIMATOR_TYPE_NAIVE, 100)

    def _send_highres_imu(self, snap: VehicleSnapshot) -> None:
        """The primary IMU's latest frame (body FRD), the magnetometer's (the quad), and the baro's altitude as
        ISA pressure at the origin's altitude plus the baro's."""
        if snap.imu_accel_mps2 is None or snap.imu_gyro_rps is None:
            return
        acc, gyro = frames.rates_frd(snap.imu_accel_mps2), frames.rates_frd(snap.imu_gyro_rps)
        mag = frames.rates_frd(snap.mag_gauss) if snap.mag_gauss is not None else (math.nan,) * 3
        fields = IMU_FIELDS | (MAG_FIELDS if snap.mag_gauss is not None else 0)
        pressure_hpa = pressure_alt = temperature = math.nan
        if snap.baro_alt_m is not None:
            alt_amsl = self.link.origin.alt_m + snap.baro_alt_m
            pressure_hpa, pressure_alt, temperature = isa_pressure_pa(alt_amsl) / 100.0, alt_amsl, isa_temperature_c(alt_amsl)
            fields |= BARO_FIELDS
        self.link.mav.highres_imu_send(int(snap.t_s * 1e6), *acc, *gyro, *mag, pressure_hpa, 0.0, pressure_alt,
                                       temperature, fields)

    def _imu_milli(self, snap: VehicleSnapshot) -> tuple[list[int], list[int], list[int]] | None:
        """The primary IMU's latest frame (and the magnetometer's) in SCALED_IMU's units, body FRD: mG, mrad/s,
        mgauss (0 without a magnetometer)."""
        if snap.imu_accel_mps2 is None or snap.imu_gyro_rps is None:
            return None
        acc = [clamp_int(a * MILLI_G_PER_MPS2, -32768, 32767) for a in frames.rates_frd(snap.imu_accel_mps2)]
        gyro = [clamp_int(g * 1000.0, -32768, 32767) for g in frames.rates_frd(snap.imu_gyro_rps)]
        mag = ([clamp_int(b * 1000.0, -32768, 32767) for b in frames.rates_frd(snap.mag_gauss)]
               if snap.mag_gauss is not None else [0, 0, 0])
        return acc, gyro, mag

    def _imu_temperature_cdeg(self, snap: VehicleSnapshot) -> int:
        alt_amsl = self.link.origin.alt_m + (snap.baro_alt_m or 0.0)
        return clamp_int(100.0 * isa_temperature_c(alt_amsl), -32768, 32767)

    def _send_scaled_imu(self, snap: VehicleSnapshot) -> None:
        milli = self._imu_milli(snap)
        if milli is not None:
            self.link.mav.scaled_imu_send(time_boot_ms(snap), *milli[0], *milli[1], *milli[2],
                                          self._imu_temperature_cdeg(snap))

    def _send_raw_imu(self, snap: VehicleSnapshot) -> None:
        milli = self._imu_milli(snap)
        if milli is not None:
            self.link.mav.raw_imu_send(int(snap.t_s * 1e6), *milli[0], *milli[1], *milli[2], 0,
                                       self._imu_temperature_cdeg(snap))

    def _send_vfr_hud(self, snap: VehicleSnapshot) -> None:
        """Ground speed (a multicopter without an airspeed sensor: PX4 reports it for airspeed too), heading,
        throttle (the quad's collective thrust; the point mass's thrust over hover's, capped), AMSL altitude, climb."""
        if snap.pos_enu_m is None:
            return
        v = snap.vel_enu_mps or (0.0, 0.0, 0.0)
        speed = math.hypot(v[0], v[1])
        heading_deg = round(math.degrees(self._heading_ned(snap))) % 360
        self.link.mav.vfr_hud_send(speed, speed, heading_deg, clamp_int(100.0 * self._throttle(snap), 0, 100),
                                   self.link.origin.alt_m + snap.pos_enu_m[2], v[2])

    def _throttle(self, snap: VehicleSnapshot) -> float:
        """0..1: the quad's collective thrust over its rotors' maximum; the point mass's thrust scaled so that
        hovering shows PX4's default hover throttle (MPC_THR_HOVER 0.5), as its thrust has no maximum of its own."""
        if snap.thrust_target is not None:
            return snap.thrust_target
        if snap.motor_outputs or snap.thrust_enu_n is None:
            return 0.0
        weight_n = self.link.param("VEH_MASS", 1.2) * GRAVITY_MPS2
        return min(1.0, HOVER_THROTTLE * math.sqrt(sum(t * t for t in snap.thrust_enu_n)) / weight_n)

    def _send_altitude(self, snap: VehicleSnapshot) -> None:
        if snap.pos_enu_m is None:
            return
        up = snap.pos_enu_m[2]
        home_up = snap.home_enu_m[2] if snap.home_enu_m is not None else 0.0
        baro = self.link.origin.alt_m + snap.baro_alt_m if snap.baro_alt_m is not None else math.nan
        self.link.mav.altitude_send(int(snap.t_s * 1e6), baro, self.link.origin.alt_m + up, up, up - home_up,
                                    math.nan, up)     # the ground is the plane z = 0: clearance = height

    def _send_position_target(self, snap: VehicleSnapshot) -> None:
        if snap.v_cmd_enu_mps is None:
            return
        vx, vy, vz = enu_to_ned(snap.v_cmd_enu_mps)
        nan = math.nan
        self.link.mav.position_target_local_ned_send(time_boot_ms(snap), M.MAV_FRAME_LOCAL_NED, VELOCITY_SETPOINT_MASK,
                                                     nan, nan, nan, vx, vy, vz, nan, nan, nan, nan, nan)

    def _send_attitude_target(self, snap: VehicleSnapshot) -> None:
        if snap.attitude_target_q is None:
            return
        try:
            q = frames.quat_ned_frd(snap.attitude_target_q)
        except ValueError:
            return
        p, q_rate, r = frames.rates_frd(snap.body_rate_target_rps or (0.0, 0.0, 0.0))
        self.link.mav.attitude_target_send(time_boot_ms(snap), 0, q, p, q_rate, r,
                                           min(max(snap.thrust_target or 0.0, 0.0), 1.0))

    def _send_scaled_pressure(self, snap: VehicleSnapshot) -> None:
        if snap.baro_alt_m is None:
            return
        alt_amsl = self.link.origin.alt_m + snap.baro_alt_m
        self.link.mav.scaled_pressure_send(time_boot_ms(snap), isa_pressure_pa(alt_amsl) / 100.0, 0.0,
                                           clamp_int(100.0 * isa_temperature_c(alt_amsl), -32768, 32767))

    def _send_estimator_status(self, snap: VehicleSnapshot) -> None:
        """The solution's flags, each measurement kind's largest windowed NIS over its χ² threshold (PX4's test
        ratios: above 1 fails), and the 1-σ horizontal and vertical position accuracy."""
        if snap.pos_enu_m is None:
            return
        ratios = _test_ratios(snap.nis_ratios)
        gps_aided = snap.sensors_healthy.get("gps", False)
        flags = ESTIMATOR_SOLUTION_FLAGS | (0 if gps_aided else ESTIMATOR_GPS_GLITCH)
        h_acc = v_acc = math.nan
        if snap.nav_pos_var_m2 is not None:
            h_acc = math.sqrt(snap.nav_pos_var_m2[0] + snap.nav_pos_var_m2[1])
            v_acc = math.sqrt(snap.nav_pos_var_m2[2])
        self.link.mav.estimator_status_send(int(snap.t_s * 1e6), flags, ratios["vel"], ratios["pos"], ratios["baro"],
                                            ratios["hdg"], 0.0, 0.0, h_acc, v_acc)

    def _send_system_time(self, snap: VehicleSnapshot) -> None:
        # time_unix_usec 0: no UTC source (the simulated GPS carries none; MAVLink's "unknown").
        self.link.mav.system_time_send(0, time_boot_ms(snap))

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
        h_acc_mm, v_acc_mm, vel_acc_mms = 0, 0, 0     # 0: unknown (MAVLink)
        if has_fix and snap.gps_accuracy is not None:
            h, v, s = snap.gps_accuracy
            h_acc_mm, v_acc_mm = clamp_int(h * 1000.0, 0, 2**32 - 1), clamp_int(v * 1000.0, 0, 2**32 - 1)
            vel_acc_mms = clamp_int(s * 1000.0, 0, 2**32 - 1)
        # alt_ellipsoid: the geoid's separation is not modelled, so it equals the AMSL altitude.
        self.link.mav.gps_raw_int_send(int(snap.t_s * 1e6), snap.gps_fix_type, lat, lon, alt_mm, accuracy_cm,
                                       accuracy_cm, speed_cms, 65535, clamp_int(snap.gps_sats, 0, 255),
                                       alt_mm, h_acc_mm, v_acc_mm, vel_acc_mms)

    def _send_extended_sys_state(self, snap: VehicleSnapshot) -> None:
        self.link.mav.extended_sys_state_send(0, modes.landed_state(snap.state, snap.landed))

    def _send_battery(self, snap: VehicleSnapshot) -> None:
        voltages = [clamp_int(snap.battery_v * 1000.0, 0, 65534)] + [65535] * 9
        self.link.mav.battery_status_send(0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO,
                                          32767, voltages, -1, -1, -1, remaining_pct(snap))



def _test_ratios(nis_ratios: tuple[tuple[str, float], ...]) -> dict[str, float]:
    """The largest windowed NIS / threshold per measurement kind: GPS velocity, GPS position, baro, heading."""
    out = {"vel": 0.0, "pos": 0.0, "baro": 0.0, "hdg": 0.0}
    for channel, ratio in nis_ratios:
        kind = ("vel" if channel.endswith(":vel") else "pos" if channel.endswith(":pos")
                else "hdg" if channel.endswith(":hdg") else "baro" if channel.startswith("baro") else None)
        if kind is not None and math.isfinite(ratio):
            out[kind] = max(out[kind], ratio)
    return out
