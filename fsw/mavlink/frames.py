"""Attitude and body rates from fsw's frames (world ENU, body FLU) to MAVLink's (world NED, body FRD).

The MAVLink edge is the only place this conversion happens (inside fsw everything is ENU/FLU).

Interface:
- :func:`quat_ned_frd` ``(q_enu_flu) -> q_ned_frd``: quaternions (w, x, y, z), Hamilton convention
  (:mod:`fsw.quaternion`), each rotating body vectors into the world (v_world = q ⊗ v_body ⊗ q*).
  The result has w ≥ 0 (q and −q are the same rotation; one sign keeps the wire stable).
- :func:`euler_zyx` ``(q_ned_frd) -> (roll, pitch, yaw)`` rad: MAVLink ATTITUDE's Tait-Bryan angles
  (yaw about down, then pitch about the new right axis, then roll about forward); yaw from north,
  clockwise, in (−π, π].
- :func:`rates_frd` ``(rates_flu) -> (p, q, r)``: body rates (rad/s) FLU -> FRD.
- :func:`heading_attitude` ``(thrust_enu_n, yaw_ned_rad) -> (roll, pitch)``: the point-mass plant's
  attitude: body up along the thrust, nose at the given heading.
"""
from __future__ import annotations

import math

from fsw import quaternion as quat

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

_S = math.sqrt(0.5)
# The rotation taking ENU coordinates to NED ones (x <-> y, z -> -z): 180° about (1, 1, 0)/√2.
Q_NED_FROM_ENU: Quat = (0.0, _S, _S, 0.0)
# The rotation taking FRD coordinates to FLU ones (y -> -y, z -> -z): 180° about body x.
Q_FLU_FROM_FRD: Quat = (0.0, 1.0, 0.0, 0.0)


def quat_ned_frd(q_enu_flu: Quat) -> Quat:
    """The attitude in MAVLink's frames.

    With v_ENU = q_ENU_FLU ⊗ v_FLU ⊗ q*, v_NED = q_NED←ENU ⊗ v_ENU ⊗ q* and
    v_FLU = q_FLU←FRD ⊗ v_FRD ⊗ q*, a body vector in FRD reaches NED through

        q_NED_FRD = q_NED←ENU ⊗ q_ENU_FLU ⊗ q_FLU←FRD,

    q_NED←ENU = (0, 1/√2, 1/√2, 0) (swap east and north, flip up), q_FLU←FRD = (0, 1, 0, 0)
    (flip right and down). The input is normalised first; the output has w ≥ 0.
    Raises ValueError for a quaternion that is not finite or has zero norm.
    """
    norm = math.sqrt(sum(c * c for c in q_enu_flu))
    if not math.isfinite(norm) or norm == 0.0:
        raise ValueError(f"attitude quaternion {q_enu_flu!r}: not finite or zero norm")
    q = quat.normalize(q_enu_flu)
    return quat.canonical(quat.mul(quat.mul(Q_NED_FROM_ENU, q), Q_FLU_FROM_FRD))


def quat_enu_flu(q_ned_frd: Quat) -> Quat:
    """The inverse of :func:`quat_ned_frd`: a MAVLink attitude (body FRD -> NED) in fsw's frames
    (body FLU -> ENU). Both frame rotations are half turns, their own inverses up to sign, so
    q_ENU_FLU = q_NED←ENU ⊗ q_NED_FRD ⊗ q_FLU←FRD as well. Raises ValueError as quat_ned_frd does."""
    return quat_ned_frd(q_ned_frd)


def euler_zyx(q: Quat) -> Vec3:
    """(roll, pitch, yaw) rad of a unit quaternion, aerospace ZYX order (MAVLink ATTITUDE):
    roll = atan2(2(wx + yz), 1 − 2(x² + y²)), pitch = asin(2(wy − zx)) clamped at ±90°,
    yaw = atan2(2(wz + xy), 1 − 2(y² + z²)). The formula is the one of
    :func:`fsw.quaternion.to_euler_enu`; it does not depend on the frames, only on the order."""
    return quat.to_euler_enu(q)


def rates_frd(rates_flu: Vec3) -> Vec3:
    """Body rates FLU -> FRD: roll rate kept, pitch and yaw rates negated (a yaw to the left,
    +z up in FLU, is a negative yawspeed about FRD's down axis)."""
    p, q, r = rates_flu
    return p, -q, -r


def heading_attitude(thrust_enu_n: Vec3 | None, yaw_ned_rad: float = 0.0) -> tuple[float, float]:
    """(roll, pitch) rad in MAVLink's convention of a body whose up axis points along the thrust
    and whose nose points at ``yaw_ned_rad`` (from north, clockwise): the point-mass plant's attitude.
    The thrust's horizontal part splits into forward f and right r components of that heading;
    roll = atan2(r, √(f² + up²)), pitch = atan2(−f, up). Level when there is no upward thrust."""
    if thrust_enu_n is None:
        return 0.0, 0.0
    east, north, up = thrust_enu_n
    if not all(map(math.isfinite, (east, north, up, yaw_ned_rad))) or up <= 0.0:
        return 0.0, 0.0
    c, s = math.cos(yaw_ned_rad), math.sin(yaw_ned_rad)
    forward, right = north * c + east * s, east * c - north * s
    return math.atan2(right, math.hypot(forward, up)), math.atan2(-forward, up)
