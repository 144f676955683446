"""Control allocation for an X quad: collective thrust and body torques → four motor commands.

Frames, order and signs. Body FLU (x forward, y left, z up). Motor order is PX4's quad X
(PX4-Autopilot src/lib/mixer/MultirotorMixer/geometries/quad_x.toml, the airframe reference's
"Quadrotor x"); the spin is as seen from above:

====  ============  ==========================  ======  ===============================
 #     position      (x, y) FLU                  spin    reaction torque on the body (z)
====  ============  ==========================  ======  ===============================
 1     front right   (+PX, −PY)                  CCW     −KM·T₁ (clockwise)
 2     rear left     (−PX, +PY)                  CCW     −KM·T₂
 3     front left    (+PX, +PY)                  CW      +KM·T₃ (counter-clockwise)
 4     rear right    (−PX, −PY)                  CW      +KM·T₄
====  ============  ==========================  ======  ===============================

A rotor's thrust T_i (N, along body +z) gives the torque r_i × T_i·ẑ = (y_i·T_i, −x_i·T_i, 0),
and its drag torque opposes its spin: a CCW rotor pushes the body clockwise (−z). So

    F  = Σ T_i,   τ_x = Σ y_i T_i,   τ_y = −Σ x_i T_i,   τ_z = Σ σ_i·KM·T_i    (σ = −1 CCW, +1 CW)

Positive τ_x rolls right (left side up), positive τ_y pitches nose down, positive τ_z yaws left.

Normalised torque (what the rate loop produces, PX4's convention): 1 on an axis is that axis's
full authority τ_max, the torque with the two motors on one side at full thrust and the other
two off: τ_max,x = 2·PY·CT, τ_max,y = 2·PX·CT, τ_max,z = 2·KM·CT (CT the thrust at full command).
A unit normalised torque moves each motor's thrust fraction by ±0.5.

Saturation (PX4's sequential desaturation, priorities roll/pitch > collective > yaw):

1. roll/pitch alone: if their spread over the motors exceeds the whole [0, 1] range, they are
   scaled down together (direction kept) to fit; otherwise they are kept exactly;
2. collective: shifted as little as possible so that collective + roll/pitch fit in [0, 1]. With
   MC_AIRMODE 0 (PX4's default) it may only be lowered; if it would have to rise, roll/pitch
   are scaled down instead (at low throttle, as PX4 does, so a vehicle on the ground does
   not spin up its motors to chase a torque). MC_AIRMODE 1 lets it rise too;
3. yaw: scaled down (never up, never in sign) to the largest fraction that keeps every motor in
   [0, 1]; the collective and roll/pitch are left as they are. Yaw is given up first because a
   quad has little yaw authority and needs none to stay upright.

The motor command u_i ∈ [0, 1] is then the inverse of the thrust model
thrust fraction = (1 − f)·u + f·u² with f = THR_MDL_FAC (PX4's); with f = 1, u is the rotor
speed as a fraction of ω_max, thrust being k_f·ω² (k_f = CT/ω_max²), and that is what the ESC
frames carry.

Interface: ``QuadMixer(QuadGeometry)``; ``mix(MixerInput) -> MixerOutput``;
``unmix(thrusts_n) -> (collective_n, torque_nm)`` (the effectiveness, for checks and for the
allocated torque); ``QuadGeometry.from_params(params)``. MixerInput/MixerOutput are slotted,
not frozen, dataclasses (read-only by convention; frozen ones cost about 2 µs more each).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

Vec3 = tuple[float, float, float]
Motors = tuple[float, float, float, float]

# Per motor (PX4 order 1..4): sign of x, sign of y, spin sign σ (+1 CW seen from above, −1 CCW).
_X_SIGN: Motors = (1.0, -1.0, 1.0, -1.0)
_Y_SIGN: Motors = (-1.0, 1.0, 1.0, -1.0)
_SPIN: Motors = (-1.0, -1.0, 1.0, 1.0)


@dataclass(frozen=True, slots=True)
class QuadGeometry:
    """The X quad as plain numbers (defaults: the 1.2 kg 250-class quad of fsw.control.params).

    ``arm_x_m``/``arm_y_m``: each rotor's |x| and |y| from the centre of mass (m, FLU);
    ``thrust_max_n``: one rotor's thrust at full command (N); ``km_m``: reaction torque per newton
    of thrust (m, = k_m/k_f); ``omega_max_rps``: rotor speed at full command (rad/s);
    ``thrust_model_factor``: THR_MDL_FAC; ``airmode``: MC_AIRMODE (0 or 1)."""

    arm_x_m: float = 0.08839
    arm_y_m: float = 0.08839
    thrust_max_n: float = 5.8784
    km_m: float = 0.011011
    omega_max_rps: float = 2570.0
    thrust_model_factor: float = 1.0
    airmode: int = 0

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> QuadGeometry:
        return cls(arm_x_m=float(params["CA_ROTOR_PX"]), arm_y_m=float(params["CA_ROTOR_PY"]),
                   thrust_max_n=float(params["CA_ROTOR_CT"]), km_m=float(params["CA_ROTOR_KM"]),
                   omega_max_rps=float(params["MOT_W_MAX"]),
                   thrust_model_factor=float(params["THR_MDL_FAC"]), airmode=int(params["MC_AIRMODE"]))

    @property
    def k_f(self) -> float:
        """Thrust coefficient T = k_f·ω² (N/(rad/s)²)."""
        return self.thrust_max_n / (self.omega_max_rps * self.omega_max_rps)

    @property
    def k_m(self) -> float:
        """Reaction-torque coefficient Q = k_m·ω² (N·m/(rad/s)²)."""
        return self.km_m * self.k_f

    @property
    def torque_max_nm(self) -> Vec3:
        """Full authority per axis (N·m): the unit of the normalised torque."""
        return (2.0 * self.arm_y_m * self.thrust_max_n, 2.0 * self.arm_x_m * self.thrust_max_n,
                2.0 * self.km_m * self.thrust_max_n)

    def motor_positions_m(self) -> tuple[tuple[float, float], ...]:
        """(x, y) of motors 1..4, FLU (m)."""
        return tuple((sx * self.arm_x_m, sy * self.arm_y_m) for sx, sy in zip(_X_SIGN, _Y_SIGN))


@dataclass(slots=True)
class MixerInput:
    """``collective_n``: total thrust wanted along body z (N); ``torque_norm``: roll, pitch, yaw
    torque (FLU) normalised to the axis's full authority (:attr:`QuadGeometry.torque_max_nm`)."""

    collective_n: float
    torque_norm: Vec3


@dataclass(slots=True)
class MixerOutput:
    """``commands``: motor 1..4 commands in [0, 1] (rotor speed fraction for THR_MDL_FAC = 1);
    ``thrust_n``: each motor's thrust they give (N); ``collective_n`` and ``torque_norm``: what is
    actually allocated; ``roll_pitch_limited``/``yaw_limited``/``collective_limited``: which
    demands were cut (the rate loop's anti-windup reads ``saturated_axes``)."""

    commands: Motors
    thrust_n: Motors
    collective_n: float
    torque_norm: Vec3
    roll_pitch_limited: bool
    yaw_limited: bool
    collective_limited: bool

    @property
    def saturated_axes(self) -> tuple[bool, bool, bool]:
        """Per axis (roll, pitch, yaw): True where the torque asked for was not all allocated."""
        return (self.roll_pitch_limited, self.roll_pitch_limited, self.yaw_limited)


class QuadMixer:
    """Allocation with saturation priorities roll/pitch > collective > yaw (module docstring)."""

    def __init__(self, geometry: QuadGeometry) -> None:
        if geometry.airmode not in (0, 1):
            raise ValueError(f"MC_AIRMODE must be 0 or 1, got {geometry.airmode}")
        if not 0.0 <= geometry.thrust_model_factor <= 1.0:
            raise ValueError(f"THR_MDL_FAC must be in [0, 1], got {geometry.thrust_model_factor}")
        self.geometry = geometry
        self._thrust_max = geometry.thrust_max_n
        # A unit normalised torque moves each motor's thrust fraction by ±0.5 (see the module
        # docstring): roll by 0.5·y-sign, pitch by −0.5·x-sign, yaw by 0.5·spin, unrolled in mix.

    def mix(self, demand: MixerInput) -> MixerOutput:
        roll, pitch, yaw = demand.torque_norm
        t_max = self._thrust_max
        wanted = demand.collective_n / (4.0 * t_max)
        collective = 0.0 if wanted < 0.0 else (1.0 if wanted > 1.0 else wanted)
        # Per-motor thrust-fraction offsets, PX4 order; unrolled, with conditional expressions
        # rather than min/max calls (this runs every tick for every vehicle).
        r, p = 0.5 * roll, 0.5 * pitch
        rp = [-r - p, r + p, r - p, -r + p]
        rp, rp_scale = _fit_roll_pitch(rp, collective, self.geometry.airmode)
        lo, hi = min(rp), max(rp)
        c = -lo if collective < -lo else collective
        c = 1.0 - hi if c > 1.0 - hi else c
        base = (c + rp[0], c + rp[1], c + rp[2], c + rp[3])
        y = 0.5 * yaw
        yaw_col = (-y, -y, y, y)
        k = _yaw_scale(base, yaw_col)
        f1, f2, f3, f4 = (_clip01(base[0] - k * y), _clip01(base[1] - k * y),
                          _clip01(base[2] + k * y), _clip01(base[3] + k * y))
        command = self._command
        return MixerOutput(
            commands=(command(f1), command(f2), command(f3), command(f4)),
            thrust_n=(f1 * t_max, f2 * t_max, f3 * t_max, f4 * t_max),
            collective_n=4.0 * t_max * c,
            torque_norm=(roll * rp_scale, pitch * rp_scale, yaw * k),
            roll_pitch_limited=rp_scale < 1.0,
            yaw_limited=k < 1.0,
            collective_limited=c != wanted)

    def unmix(self, thrusts_n: Motors) -> tuple[float, Vec3]:
        """The effectiveness: motor thrusts (N) → (collective N, torque N·m FLU)."""
        g = self.geometry
        collective = sum(thrusts_n)
        tx = sum(sy * g.arm_y_m * t for sy, t in zip(_Y_SIGN, thrusts_n))
        ty = -sum(sx * g.arm_x_m * t for sx, t in zip(_X_SIGN, thrusts_n))
        tz = sum(s * g.km_m * t for s, t in zip(_SPIN, thrusts_n))
        return collective, (tx, ty, tz)

    def thrust_fraction(self, command: float) -> float:
        """The thrust model: motor command u → thrust / CT."""
        f = self.geometry.thrust_model_factor
        return (1.0 - f) * command + f * command * command

    def _command(self, fraction: float) -> float:
        """Inverse thrust model (PX4's): u = (−(1 − f) + √((1 − f)² + 4 f·x)) / (2 f)."""
        f = self.geometry.thrust_model_factor
        if f <= 0.0:
            return fraction
        if f >= 1.0:
            return math.sqrt(fraction)
        return (-(1.0 - f) + math.sqrt((1.0 - f) ** 2 + 4.0 * f * fraction)) / (2.0 * f)

    # The collective kept (in mix) is the one nearest to the one asked for with collective +
    # offset in [0, 1] for every motor: min(max(c, −min offset), 1 − max offset).


def _fit_roll_pitch(rp: list[float], collective: float, airmode: int) -> tuple[list[float], float]:
    """Scale the roll/pitch thrust-fraction offsets down (direction kept) so that some collective
    in range fits them: their spread must be ≤ 1 and, without airmode, the collective may not
    rise, so each negative offset must fit above 0 at the collective asked for."""
    lo, hi = min(rp), max(rp)
    scale = 1.0
    if hi - lo > 1.0:
        scale = 1.0 / (hi - lo)
    if airmode == 0 and lo * scale < -collective:
        scale = collective / -lo   # lo < 0 here, and collective / -lo < scale
    if scale >= 1.0:
        return rp, 1.0
    return [d * scale for d in rp], scale


def _clip01(x: float) -> float:
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def _yaw_scale(base: Motors, yaw: Motors) -> float:
    """The largest k in [0, 1] with base_i + k·yaw_i in [0, 1] for every motor (base is in range)."""
    k = 1.0
    for b, e in zip(base, yaw):
        if e > 0.0 and b + e > 1.0:
            k = min(k, (1.0 - b) / e)
        elif e < 0.0 and b + e < 0.0:
            k = min(k, -b / e)
    return k if k > 0.0 else 0.0
