"""Unit quaternions and rotations in plain floats, shared by attitude estimation and control.

Convention (the one every 6-DOF module of fsw uses):

- A quaternion is a tuple ``(w, x, y, z)``, Hamilton product, scalar first.
- The attitude ``q`` rotates body FLU vectors into world ENU: ``v_enu = q ⊗ v_flu ⊗ q*``,
  so the columns of :func:`to_dcm` ``(q)`` are the body x (forward), y (left) and z (up) axes
  written in ENU.
- Euler angles (:func:`to_euler_enu`) are the ZYX sequence about ENU/FLU: yaw ψ about world up
  (0 = body x pointing east, counter-clockwise positive, so north is +π/2), then pitch θ about
  the body y (left) axis (positive = nose down, the FLU sign), then roll φ about body x
  (positive = right side down). :func:`to_euler_ned` converts to the NED/FRD angles MAVLink wants.

Plain Python floats, not numpy: at 100 Hz per vehicle the per-call overhead of numpy on
3- and 4-vectors is larger than the arithmetic.
"""
from __future__ import annotations

import math

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


def mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a ⊗ b (apply b first, then a, when both rotate body into world)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def conj(q: Quat) -> Quat:
    """The inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def normalize(q: Quat) -> Quat:
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if n == 0.0:
        return IDENTITY
    return (w / n, x / n, y / n, z / n)


def canonical(q: Quat) -> Quat:
    """The same rotation with w >= 0 (q and −q are one rotation): the short way round."""
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def rotate(q: Quat, v: Vec3) -> Vec3:
    """q ⊗ v ⊗ q*: body → world for an attitude q."""
    w, x, y, z = q
    vx, vy, vz = v
    # v + 2w(r × v) + 2 r × (r × v), r = (x, y, z)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty,
            vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def rotate_inverse(q: Quat, v: Vec3) -> Vec3:
    """q* ⊗ v ⊗ q: world → body for an attitude q."""
    return rotate((q[0], -q[1], -q[2], -q[3]), v)


def z_axis(q: Quat) -> Vec3:
    """The body z (up) axis in world coordinates: the third column of the DCM."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def world_z_in_body(q: Quat) -> Vec3:
    """World up expressed in body coordinates: the third row of the DCM."""
    w, x, y, z = q
    return (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


def to_dcm(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    """The 3×3 rotation matrix (rows) taking body FLU vectors to world ENU: v_enu = R·v_flu."""
    w, x, y, z = q
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return ((1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
            (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
            (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)))


def from_dcm(r: tuple[Vec3, Vec3, Vec3]) -> Quat:
    """The unit quaternion of a rotation matrix (rows), w >= 0 (Shepperd's branch choice)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = r
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return canonical(normalize(q))


def from_axis_angle(axis: Vec3, angle_rad: float) -> Quat:
    """Rotation by ``angle_rad`` about the unit vector ``axis``."""
    h = 0.5 * angle_rad
    s = math.sin(h)
    return (math.cos(h), axis[0] * s, axis[1] * s, axis[2] * s)


def from_rotation_vector(rx: float, ry: float, rz: float) -> Quat:
    """exp of the rotation vector (axis × angle, rad); exact, with the small-angle series near 0."""
    theta2 = rx * rx + ry * ry + rz * rz
    if theta2 < 1e-12:
        # sin(θ/2)/θ ≈ 1/2 − θ²/48, cos(θ/2) ≈ 1 − θ²/8
        s = 0.5 - theta2 / 48.0
        return normalize((1.0 - theta2 / 8.0, rx * s, ry * s, rz * s))
    theta = math.sqrt(theta2)
    s = math.sin(0.5 * theta) / theta
    return (math.cos(0.5 * theta), rx * s, ry * s, rz * s)


def from_two_vectors(src: Vec3, dst: Vec3) -> Quat:
    """The shortest-arc rotation taking the direction of ``src`` onto that of ``dst``.

    For opposite vectors the axis is any perpendicular one (the rotation is then π either way)."""
    sx, sy, sz = src
    dx, dy, dz = dst
    ns = math.sqrt(sx * sx + sy * sy + sz * sz)
    nd = math.sqrt(dx * dx + dy * dy + dz * dz)
    if ns == 0.0 or nd == 0.0:
        return IDENTITY
    d = (sx * dx + sy * dy + sz * dz) / (ns * nd)
    cx = (sy * dz - sz * dy) / (ns * nd)
    cy = (sz * dx - sx * dz) / (ns * nd)
    cz = (sx * dy - sy * dx) / (ns * nd)
    if d < -1.0 + 1e-12:
        # Anti-parallel: rotate π about an axis perpendicular to src.
        ax, ay, az = (0.0, -sz, sy) if abs(sx) < 0.9 * ns else (-sy, sx, 0.0)
        n = math.sqrt(ax * ax + ay * ay + az * az)
        return (0.0, ax / n, ay / n, az / n)
    # q = (1 + d, c) normalised is the half-angle quaternion of the arc.
    return normalize((1.0 + d, cx, cy, cz))


def angle_between(a: Quat, b: Quat) -> float:
    """The rotation angle (rad, in [0, π]) of a* ⊗ b: how far apart two attitudes are.

    2·atan2(|vector part|, |w|) rather than 2·acos(w): acos loses half the digits near 0."""
    w, x, y, z = mul(conj(a), b)
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def yaw_enu(q: Quat) -> float:
    """Heading ψ (rad) of the body x axis about ENU up: 0 east, counter-clockwise positive."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def to_euler_enu(q: Quat) -> Vec3:
    """(roll φ, pitch θ, yaw ψ) in rad, ZYX about ENU/FLU (see the module docstring for signs)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return (roll, pitch, yaw_enu(q))


def from_euler_enu(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """Inverse of :func:`to_euler_enu`: q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr)


def to_euler_ned(q: Quat) -> Vec3:
    """(roll, pitch, yaw) in rad as MAVLink's ATTITUDE wants them (NED world, FRD body).

    FRD = FLU with y and z negated; NED = ENU with x↔y swapped and z negated. Roll is the same
    angle (right side down positive in both), pitch flips sign (nose up positive in FRD) and
    yaw_ned = π/2 − ψ_enu (0 north, clockwise positive), wrapped to (−π, π]."""
    roll, pitch, yaw = to_euler_enu(q)
    yaw_ned = math.pi / 2.0 - yaw
    yaw_ned = math.atan2(math.sin(yaw_ned), math.cos(yaw_ned))
    return (roll, -pitch, yaw_ned)
