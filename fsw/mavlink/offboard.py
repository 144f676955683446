"""The offboard set-point inputs of one vehicle's MAVLink endpoint (PX4: src/modules/mavlink/mavlink_receiver.cpp
handle_message_set_position_target_local_ned, _set_position_target_global_int and _set_attitude_target, which
publish the offboard_control_mode and trajectory/attitude set-points that commander's OffboardChecks and the
OFFBOARD mode read).

Interface: :class:`OffboardInput` ``(link)``: ``handlers()`` for SET_POSITION_TARGET_LOCAL_NED,
SET_POSITION_TARGET_GLOBAL_INT and SET_ATTITUDE_TARGET. Each valid message becomes one
:class:`~fsw.interface.OffboardSetpoint`, converted here to fsw's frames (NED -> ENU, FRD -> FLU, yaw from
north clockwise -> from east counter-clockwise; the only place), and goes to the port's
``offboard_setpoint``. Switching to OFFBOARD is DO_SET_MODE main mode 6 (:mod:`fsw.mavlink.commands`).

What is honoured, per POSITION_TARGET_TYPEMASK (a set bit ignores that field):
- position (x, y, z each), velocity (vx, vy, vz each), acceleration (afx, afy, afz each; the force bit 512
  is refused), yaw (1024) and yaw rate (2048);
- frames MAV_FRAME_LOCAL_NED (1), LOCAL_OFFSET_NED (7: the position an offset from where the vehicle is),
  BODY_NED (8: the vectors in the heading frame, forward-right-down; the position as LOCAL_NED, MAVLink's
  definition) and BODY_OFFSET_NED (9: the position such a vector too); GLOBAL_INT position targets in
  GLOBAL(_INT) (0, 5: altitude AMSL) and GLOBAL_RELATIVE_ALT(_INT) (3, 6: above home), velocities NED;
- SET_ATTITUDE_TARGET with an attitude and a thrust (bits 128 and 64 clear; body rates optional, the yaw
  rate fed forward), on the 6-DOF quad only (the port's ``attitude_control``); tilt at most
  MPC_TILTMAX_AIR.

Bad input changes nothing: a message with NaN or infinity in a field it uses, an unknown frame, the force
bit, a value out of range (positions beyond 100 km, speeds beyond 50 m/s, accelerations beyond 50 m/s²,
a yaw rate beyond 2π rad/s, a thrust outside 0..1, a quaternion far from unit norm), nothing commanded, or
an attitude set-point on the point mass is ignored with a WARNING STATUSTEXT naming the message, the field
and the reason (at most one per reason per simulated second: a stream repeats its mistake 20 times a second).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from fsw.interface import OffboardSetpoint
from fsw.mavlink.frames import quat_enu_flu
from fsw.mavlink.geo import frd_to_flu, lla_to_enu, ned_to_enu, yaw_ned_to_enu
from fsw.mavlink.link import Link, SpacedWarnings

IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
FORCE_SET, IGNORE_YAW, IGNORE_YAW_RATE = 512, 1024, 2048
# SET_ATTITUDE_TARGET type_mask
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 64, 128

LOCAL_FRAMES = {1: "local", 7: "local_offset", 8: "body", 9: "body_offset"}
GLOBAL_FRAMES_AMSL = (0, 5)
GLOBAL_FRAMES_REL = (3, 6)
POS_MAX_M = 100_000.0
VEL_MAX_MPS = 50.0
ACC_MAX_MPS2 = 50.0
YAW_RATE_MAX_RPS = 2.0 * math.pi


class Refused(ValueError):
    """A set-point that is ignored; the message is the STATUSTEXT's reason."""


def _pick(values: tuple[float, float, float], mask: int, bits: tuple[int, int, int], what: str,
          limit: float) -> tuple | None:
    """The components the mask keeps (None where ignored), checked finite and within ``limit``."""
    kept = tuple(None if mask & bit else float(v) for v, bit in zip(values, bits))
    for name, v in zip("xyz", kept):
        if v is not None and not math.isfinite(v):
            raise Refused(f"{what} {name} is not finite")
        if v is not None and abs(v) > limit:
            raise Refused(f"{what} {name} = {v:g} beyond ±{limit:g}")
    return None if all(v is None for v in kept) else kept


def _yaw(msg: Any) -> tuple[float | None, float | None]:
    yaw = None if msg.type_mask & IGNORE_YAW else float(msg.yaw)
    rate = None if msg.type_mask & IGNORE_YAW_RATE else float(msg.yaw_rate)
    if yaw is not None and not math.isfinite(yaw):
        raise Refused("yaw is not finite")
    if rate is not None and not (math.isfinite(rate) and abs(rate) <= YAW_RATE_MAX_RPS):
        raise Refused(f"yaw_rate {rate:g} rad/s is not finite or beyond ±2π")
    return (None if yaw is None else yaw_ned_to_enu(yaw)), (None if rate is None else -rate)  # about up, not down


class OffboardInput:
    """SET_POSITION_TARGET_* and SET_ATTITUDE_TARGET of one endpoint; see the module docstring."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self._warnings = SpacedWarnings(link)
        self.accepted = 0
        self.refused = 0

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"SET_POSITION_TARGET_LOCAL_NED": lambda m: self._take(m, self._local),
                "SET_POSITION_TARGET_GLOBAL_INT": lambda m: self._take(m, self._global),
                "SET_ATTITUDE_TARGET": lambda m: self._take(m, self._attitude)}

    def _take(self, msg: Any, decode: Callable[[Any], OffboardSetpoint]) -> None:
        try:
            setpoint = decode(msg)
        except Refused as why:
            self.refused += 1
            self._warnings.warn(f"{msg.get_type()} ignored: {why}")
            return
        self.accepted += 1
        self.link.port.offboard_setpoint(setpoint)


    def _vectors(self, msg: Any) -> tuple[tuple | None, tuple | None]:
        mask = msg.type_mask
        if mask & FORCE_SET:
            raise Refused("force set-points (type_mask bit 512) are not supported")
        vel = _pick((msg.vx, msg.vy, msg.vz), mask, (IGNORE_VX, IGNORE_VY, IGNORE_VZ), "velocity", VEL_MAX_MPS)
        acc = _pick((msg.afx, msg.afy, msg.afz), mask, (IGNORE_AX, IGNORE_AY, IGNORE_AZ), "acceleration",
                    ACC_MAX_MPS2)
        return vel, acc

    def _local(self, msg: Any) -> OffboardSetpoint:
        frame = LOCAL_FRAMES.get(msg.coordinate_frame)
        if frame is None:
            raise Refused(f"coordinate_frame {msg.coordinate_frame}: use LOCAL_NED (1), LOCAL_OFFSET_NED (7), "
                          "BODY_NED (8) or BODY_OFFSET_NED (9)")
        pos = _pick((msg.x, msg.y, msg.z), msg.type_mask, (IGNORE_X, IGNORE_Y, IGNORE_Z), "position", POS_MAX_M)
        vel, acc = self._vectors(msg)
        yaw, yaw_rate = _yaw(msg)
        body = frame in ("body", "body_offset")
        vec = frd_to_flu if body else ned_to_enu
        if pos is None and vel is None and acc is None and yaw is None and yaw_rate is None:
            raise Refused("type_mask ignores every field: nothing to fly")
        return OffboardSetpoint(
            frame=frame, pos_m=None if pos is None else (frd_to_flu if frame == "body_offset" else ned_to_enu)(pos),
            vel_mps=None if vel is None else vec(vel), acc_mps2=None if acc is None else vec(acc),
            yaw_rad=yaw, yaw_rate_rps=yaw_rate)

    def _global(self, msg: Any) -> OffboardSetpoint:
        frame = msg.coordinate_frame
        if frame not in GLOBAL_FRAMES_AMSL + GLOBAL_FRAMES_REL:
            raise Refused(f"coordinate_frame {frame}: use GLOBAL(_INT) (0, 5) or GLOBAL_RELATIVE_ALT(_INT) (3, 6)")
        mask = msg.type_mask
        origin = self.link.origin
        use_xy = not (mask & IGNORE_X and mask & IGNORE_Y)
        use_z = not mask & IGNORE_Z
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        if use_xy and (mask & IGNORE_X or mask & IGNORE_Y):
            raise Refused("latitude and longitude go together: the type_mask ignores one of them")
        if use_xy and not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise Refused(f"lat_int {msg.lat_int} / lon_int {msg.lon_int} out of range")
        alt = float(msg.alt) + (origin.alt_m if frame in GLOBAL_FRAMES_REL else 0.0)
        if use_z and not (math.isfinite(alt) and abs(alt - origin.alt_m) <= POS_MAX_M):
            raise Refused(f"alt {msg.alt:g} m is not finite or out of range")
        pos = None
        if use_xy or use_z:
            east, north, up = lla_to_enu(origin, lat if use_xy else origin.lat_deg, lon if use_xy else origin.lon_deg,
                                         alt if use_z else origin.alt_m)
            pos = (east if use_xy else None, north if use_xy else None, up if use_z else None)
        vel, acc = self._vectors(msg)
        yaw, yaw_rate = _yaw(msg)
        if pos is None and vel is None and acc is None and yaw is None and yaw_rate is None:
            raise Refused("type_mask ignores every field: nothing to fly")
        return OffboardSetpoint(frame="local", pos_m=pos, vel_mps=None if vel is None else ned_to_enu(vel),
                                acc_mps2=None if acc is None else ned_to_enu(acc), yaw_rad=yaw, yaw_rate_rps=yaw_rate)

    def _attitude(self, msg: Any) -> OffboardSetpoint:
        if not getattr(self.link.port, "attitude_control", False):
            raise Refused("this vehicle is a point mass with no attitude to set: "
                          "fly SET_POSITION_TARGET_LOCAL_NED (position or velocity)")
        mask = msg.type_mask
        if mask & ATT_IGNORE_ATTITUDE:
            raise Refused("body-rate-only set-points (type_mask bit 128) are not supported: send an attitude")
        if mask & ATT_IGNORE_THRUST:
            raise Refused("no thrust (type_mask bit 64): an attitude set-point needs one")
        q = tuple(float(c) for c in msg.q)
        norm = math.sqrt(sum(c * c for c in q))
        if not (math.isfinite(norm) and 0.9 <= norm <= 1.1):
            raise Refused(f"q {q} is not a unit quaternion")
        thrust = float(msg.thrust)
        if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
            raise Refused(f"thrust {thrust:g} outside 0..1")
        q_enu = quat_enu_flu(q)
        tilt_deg = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q_enu[1] ** 2 + q_enu[2] ** 2)))))
        tilt_max = self.link.param("MPC_TILTMAX_AIR", 45.0)
        if tilt_deg > tilt_max:
            raise Refused(f"tilt {tilt_deg:.1f}° beyond MPC_TILTMAX_AIR {tilt_max:g}°")
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        kept = _pick(rates, mask, (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE), "body rate",
                     YAW_RATE_MAX_RPS)
        body_rates = None
        if kept is not None:
            p, q_rate, r = (0.0 if v is None else v for v in kept)
            body_rates = (p, -q_rate, -r)       # FRD -> FLU
        return OffboardSetpoint(frame="local", attitude_q=q_enu, thrust=thrust, body_rates_rps=body_rates)
