"""The 6-DOF control chain after the LQR: thrust and attitude mapping, attitude loop, rate loop.

    LQR force F (ENU, N) ──ThrustAttitudeMapper──▶ collective (N) + desired attitude q_d
    q_d, estimated q   ──AttitudeController────▶ body-rate set-point (FLU, rad/s)
    set-point, gyro    ──RateController────────▶ normalised body torque (FLU, 1 = full authority)
    collective, torque ──QuadMixer (mixer.py)──▶ four motor commands in [0, 1]

:class:`ControlChain` runs the four at the 100 Hz base tick and feeds the mixer's saturation back
to the rate loop's anti-windup. Quaternions follow :mod:`fsw.quaternion` (w, x, y, z; body FLU →
world ENU). Yaw ψ is ENU: 0 = body x pointing east, counter-clockwise positive (north = +π/2).

**Thrust mapping.** The desired body z axis is the direction of F, its tilt from vertical limited
to MPC_TILTMAX_AIR (a force pointing down, or one too small to have a direction, gives the limit
or level, never an inverted attitude). The desired heading puts the body x axis in the vertical
plane of ψ. The collective is F·z_b with z_b the body z axis of the *current* attitude: the
thrust along the axis the vehicle has is the least-squares best approximation of F it can
produce now (|F| would push the full magnitude in the wrong direction while the attitude is still
turning), and it equals |F| once the attitude has arrived. It is clamped to
[MPC_THR_MIN·4·CT, 4·CT], so that the mixer keeps roll/pitch authority in a fast descent.

**Attitude loop** (PX4 mc_att_control's AttitudeControl::update, without its reference model):
the desired attitude is reduced to the shortest tilt from the current thrust axis to the desired
one, followed by only MC_YAW_WEIGHT of the remaining yaw; the error quaternion
q_e = q* ⊗ q_d' gives the error vector e = 2·sign(w_e)·(x_e, y_e, z_e) (sin(α/2)-scaled axis),
and the rate set-point is K ∘ e with K_yaw = MC_YAW_P / MC_YAW_WEIGHT (which restores the yaw
gain the weighting took away for small errors), plus an optional yaw-rate feed-forward,
limited per axis to MC_*RATE_MAX.

**Rate loop** (PX4 mc_rate_control's RateControl::update, without K and FF): per axis
u = P·(ω_sp − ω) + I_state − D·ω̇ (D on the measured rate's backward difference, so a step in the
set-point gives no derivative kick); the integrator grows by I·(ω_sp − ω)·dt, not at all in the
direction in which the mixer saturated that axis on the previous tick, less for large errors
(PX4's factor 1 − (e / 400 °/s)²), and is clamped to ±MC_*_INT_LIM. The output is clipped to
[−1, 1]. Its design (see fsw.control.params and :func:`rate_p_for_bandwidth`): with D = P·τ_m the
closed loop has one pole at −1/τ_m and one at −ω_c, where the sampled loop puts it at
z = 1 − P·b·dt (b = τ_max/I, the angular acceleration per unit normalised torque).

Interface: ``ThrustAttitudeMapper(ThrustMapConfig).map(force_enu_n, yaw_sp_rad, q_now) ->
ThrustAttitudeSetpoint``; ``AttitudeController(AttitudeGains).update(q, q_desired, yaw_rate_ff_rps)
-> AttitudeControlOutput``; ``RateController(RateGains, dt_s).step(rate_sp_rps, rate_rps, saturated)
-> RateControlOutput`` and ``reset()``; ``ControlChain.from_params(params).step(force_enu_n,
yaw_sp_rad, q, rate_rps) -> ControlChainOutput``. Configs are frozen dataclasses with
``from_params``; the per-tick outputs are plain (slotted, not frozen) dataclasses, to be treated as
read-only: a frozen dataclass costs about 2 µs more to build, and the chain builds six per tick.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from fsw import quaternion as quat
from fsw.control.mixer import MixerInput, MixerOutput, QuadGeometry, QuadMixer
from fsw.quaternion import Quat, Vec3

_FORCE_EPS_N = 1e-6          # below this |F| has no direction: hold level
_I_FACTOR_RATE_RPS = math.radians(400.0)   # PX4's error scale for the integrator's growth
BASE_TICK_S = 0.01


# ---------------------------------------------------------------- thrust and attitude mapping

@dataclass(frozen=True, slots=True)
class ThrustMapConfig:
    """``tilt_max_rad``: MPC_TILTMAX_AIR; ``collective_min_n`` / ``collective_max_n``: the collective's
    range (N): MPC_THR_MIN·4·CT and 4·CT."""

    tilt_max_rad: float = math.radians(45.0)
    collective_min_n: float = 0.12 * 4 * 5.8784
    collective_max_n: float = 4 * 5.8784

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> ThrustMapConfig:
        full_n = 4.0 * float(params["CA_ROTOR_CT"])
        return cls(tilt_max_rad=math.radians(float(params["MPC_TILTMAX_AIR"])),
                   collective_min_n=float(params["MPC_THR_MIN"]) * full_n, collective_max_n=full_n)


@dataclass(slots=True)
class ThrustAttitudeSetpoint:
    """``collective_n``: thrust along body z to command (N); ``q_desired``: attitude set-point;
    ``body_z_desired``: its z axis (ENU unit vector); ``tilt_rad``: its tilt from vertical;
    ``tilt_limited``: True when F was tilted further (or pointed down) and was limited."""

    collective_n: float
    q_desired: Quat
    body_z_desired: Vec3
    tilt_rad: float
    tilt_limited: bool


class ThrustAttitudeMapper:
    """F (ENU, N) and a yaw set-point (rad, ENU) → collective thrust and desired attitude."""

    def __init__(self, config: ThrustMapConfig) -> None:
        if not 0.0 < config.tilt_max_rad < math.pi / 2:
            raise ValueError(f"tilt limit must be in (0, 90°), got {math.degrees(config.tilt_max_rad)}°")
        self.config = config
        self._cos_max = math.cos(config.tilt_max_rad)
        self._sin_max = math.sin(config.tilt_max_rad)

    def map(self, force_enu_n: Vec3, yaw_sp_rad: float, q_now: Quat) -> ThrustAttitudeSetpoint:
        z_d, limited = self._body_z(force_enu_n)
        q_d = attitude_from_body_z(z_d, yaw_sp_rad)
        zb = quat.z_axis(q_now)
        along = force_enu_n[0] * zb[0] + force_enu_n[1] * zb[1] + force_enu_n[2] * zb[2]
        c = self.config
        collective = min(max(along, c.collective_min_n), c.collective_max_n)
        return ThrustAttitudeSetpoint(collective, q_d, z_d, math.acos(max(-1.0, min(1.0, z_d[2]))), limited)

    def _body_z(self, f: Vec3) -> tuple[Vec3, bool]:
        """The unit thrust direction, its tilt limited; level when F has no usable direction."""
        fx, fy, fz = f
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        if norm < _FORCE_EPS_N:
            return (0.0, 0.0, 1.0), False
        if fz >= norm * self._cos_max:
            return (fx / norm, fy / norm, fz / norm), False
        horizontal = math.hypot(fx, fy)
        if horizontal < _FORCE_EPS_N:        # straight down: no horizontal direction to lean into
            return (0.0, 0.0, 1.0), True
        s = self._sin_max / horizontal
        return (fx * s, fy * s, self._cos_max), True


def attitude_from_body_z(z_d: Vec3, yaw_rad: float) -> Quat:
    """The attitude with body z along the unit vector ``z_d`` whose body x lies in the vertical
    plane of heading ψ (ENU), PX4's bodyzToAttitude: y_c = (−sin ψ, cos ψ, 0), x = y_c × z / |…|,
    y = z × x. (x is perpendicular to y_c, so its horizontal projection points along ψ.)"""
    ycx, ycy = -math.sin(yaw_rad), math.cos(yaw_rad)
    zx, zy, zz = z_d
    xx, xy, xz = ycy * zz, -ycx * zz, ycx * zy - ycy * zx
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    if n < 1e-9:   # z_d horizontal along y_c: cannot happen under a tilt limit < 90°
        return quat.from_two_vectors((0.0, 0.0, 1.0), z_d)
    xx, xy, xz = xx / n, xy / n, xz / n
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    return quat.from_dcm(((xx, yx, zx), (xy, yy, zy), (xz, yz, zz)))


# ---------------------------------------------------------------------------- attitude loop

@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """``p``: MC_ROLL_P, MC_PITCH_P, MC_YAW_P (rad/s per rad); ``yaw_weight``: MC_YAW_WEIGHT;
    ``rate_max_rps``: MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX (in rad/s here)."""

    p: Vec3 = (6.0, 6.0, 2.8)
    yaw_weight: float = 0.4
    rate_max_rps: Vec3 = (math.radians(220.0), math.radians(220.0), math.radians(200.0))

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> AttitudeGains:
        return cls(p=(float(params["MC_ROLL_P"]), float(params["MC_PITCH_P"]), float(params["MC_YAW_P"])),
                   yaw_weight=float(params["MC_YAW_WEIGHT"]),
                   rate_max_rps=tuple(math.radians(float(params[n])) for n in
                                      ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")))


@dataclass(slots=True)
class AttitudeControlOutput:
    """``rate_sp_rps``: body-rate set-point (FLU, rad/s); ``error_rad``: the (yaw-weighted) attitude
    error vector 2·sin(α/2)·axis in body FLU (rad for small errors)."""

    rate_sp_rps: Vec3
    error_rad: Vec3


class AttitudeController:
    """Quaternion-error attitude control with the yaw weighted down (PX4's form)."""

    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains
        w = min(max(gains.yaw_weight, 0.0), 1.0)
        self._yaw_w = w
        # Compensate the weighting's shrinking of the yaw error (PX4 setProportionalGain).
        k_yaw = gains.p[2] / w if w > 1e-4 else gains.p[2]
        self._k = (gains.p[0], gains.p[1], k_yaw)

    def update(self, q: Quat, q_desired: Quat, yaw_rate_ff_rps: float = 0.0) -> AttitudeControlOutput:
        """``q``: estimated attitude; ``q_desired``: set-point; ``yaw_rate_ff_rps``: a world-up yaw
        rate to feed forward (rad/s)."""
        qd = self._yaw_weighted(q, q_desired)
        qe = quat.canonical(quat.mul(quat.conj(q), qd))
        e = (2.0 * qe[1], 2.0 * qe[2], 2.0 * qe[3])
        k = self._k
        rate = [k[0] * e[0], k[1] * e[1], k[2] * e[2]]
        if yaw_rate_ff_rps != 0.0:
            up = quat.world_z_in_body(q)
            rate = [r + u * yaw_rate_ff_rps for r, u in zip(rate, up)]
        lim = self.gains.rate_max_rps
        return AttitudeControlOutput(
            (min(max(rate[0], -lim[0]), lim[0]), min(max(rate[1], -lim[1]), lim[1]),
             min(max(rate[2], -lim[2]), lim[2])), e)

    def _yaw_weighted(self, q: Quat, qd: Quat) -> Quat:
        """q_d reduced to the full tilt correction plus MC_YAW_WEIGHT of the yaw correction."""
        ez, ez_d = quat.z_axis(q), quat.z_axis(qd)
        red = quat.from_two_vectors(ez, ez_d)
        if abs(red[0]) < 1e-5:
            # Thrust axes opposite (a half turn, w = 0, about an arbitrary axis): the full
            # attitude error already gives a consistent rotation (PX4 does the same).
            return qd
        red = quat.mul(red, q)                           # q with its thrust axis turned onto ez_d
        dyaw = quat.canonical(quat.mul(quat.conj(red), qd))   # what is left: a rotation about body z
        w = self._yaw_w
        half = w * math.acos(min(1.0, max(-1.0, dyaw[0])))
        half = math.copysign(half, dyaw[3])
        return quat.mul(red, (math.cos(half), 0.0, 0.0, math.sin(half)))


# -------------------------------------------------------------------------------- rate loop

def rate_p_for_bandwidth(omega_c_rps: float, accel_per_torque_rps2: float, dt_s: float = BASE_TICK_S) -> float:
    """The rate P gain that puts the sampled rate loop's pole at −ω_c: P = (1 − e^(−ω_c·dt)) / (b·dt),
    b the angular acceleration per unit normalised torque (τ_max/I, rad/s²)."""
    return (1.0 - math.exp(-omega_c_rps * dt_s)) / (accel_per_torque_rps2 * dt_s)


@dataclass(frozen=True, slots=True)
class RateGains:
    """Per axis (roll, pitch, yaw): ``p`` (1/(rad/s)), ``i`` (1/rad), ``d`` (s/rad) and the integrator
    limit ``int_lim`` (normalised torque); MC_*RATE_P/I/D and MC_RR/PR/YR_INT_LIM."""

    p: Vec3 = (0.125, 0.125, 0.35)
    i: Vec3 = (0.31, 0.31, 0.17)
    d: Vec3 = (0.00375, 0.00375, 0.0)
    int_lim: Vec3 = (0.3, 0.3, 0.3)

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> RateGains:
        def axes(fmt: str) -> Vec3:
            return tuple(float(params[fmt.format(a)]) for a in ("ROLL", "PITCH", "YAW"))
        return cls(p=axes("MC_{}RATE_P"), i=axes("MC_{}RATE_I"), d=axes("MC_{}RATE_D"),
                   int_lim=tuple(float(params[n]) for n in ("MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM")))


@dataclass(slots=True)
class RateControlOutput:
    """``torque_norm``: body torque (FLU) normalised to full authority, each in [−1, 1];
    ``integral``: the integrator's state (normalised torque)."""

    torque_norm: Vec3
    integral: Vec3


class RateController:
    """PID on body rates with anti-windup (module docstring), stepped once per base tick."""

    def __init__(self, gains: RateGains, dt_s: float = BASE_TICK_S) -> None:
        if dt_s <= 0.0:
            raise ValueError(f"dt must be positive, got {dt_s}")
        self.gains = gains
        self.dt_s = dt_s
        self._integral = [0.0, 0.0, 0.0]
        self._last_rate: Vec3 | None = None

    def reset(self) -> None:
        """Empty the integrator and forget the last rate (on the ground, or after a mode change)."""
        self._integral = [0.0, 0.0, 0.0]
        self._last_rate = None

    def step(self, rate_sp_rps: Vec3, rate_rps: Vec3,
             saturated: tuple[bool, bool, bool] = (False, False, False)) -> RateControlOutput:
        """``rate_sp_rps``, ``rate_rps``: set-point and measured (bias-corrected) body rates (FLU,
        rad/s); ``saturated``: the axes the mixer could not allocate in full on the last tick."""
        g, dt = self.gains, self.dt_s
        last = self._last_rate if self._last_rate is not None else rate_rps
        self._last_rate = rate_rps
        integral = self._integral
        torque = [0.0, 0.0, 0.0]
        for axis in (0, 1, 2):
            err = rate_sp_rps[axis] - rate_rps[axis]
            u = g.p[axis] * err + integral[axis] - g.d[axis] * (rate_rps[axis] - last[axis]) / dt
            torque[axis] = -1.0 if u < -1.0 else (1.0 if u > 1.0 else u)
            # Stop growing into a saturation (the mixer's, or the output clip's).
            if (saturated[axis] or u >= 1.0 or u <= -1.0) and err * u > 0.0:
                continue
            ratio = err / _I_FACTOR_RATE_RPS
            factor = 1.0 - ratio * ratio if ratio * ratio < 1.0 else 0.0
            lim = g.int_lim[axis]
            value = integral[axis] + factor * g.i[axis] * err * dt
            integral[axis] = -lim if value < -lim else (lim if value > lim else value)
        return RateControlOutput((torque[0], torque[1], torque[2]), (integral[0], integral[1], integral[2]))


# ---------------------------------------------------------------------------- the whole chain

@dataclass(slots=True)
class ControlChainOutput:
    """One tick of the chain: its set-points and the mixer's motor commands."""

    thrust_setpoint: ThrustAttitudeSetpoint
    attitude: AttitudeControlOutput
    rate: RateControlOutput
    mixer: MixerOutput


class ControlChain:
    """Mapper → attitude loop → rate loop → mixer, with the mixer's saturation fed back."""

    def __init__(self, thrust_map: ThrustMapConfig, attitude: AttitudeGains, rate: RateGains,
                 geometry: QuadGeometry, dt_s: float = BASE_TICK_S) -> None:
        self.mapper = ThrustAttitudeMapper(thrust_map)
        self.attitude = AttitudeController(attitude)
        self.rate = RateController(rate, dt_s)
        self.mixer = QuadMixer(geometry)
        self._saturated = (False, False, False)

    @classmethod
    def from_params(cls, params: Mapping[str, float], dt_s: float = BASE_TICK_S) -> ControlChain:
        return cls(ThrustMapConfig.from_params(params), AttitudeGains.from_params(params),
                   RateGains.from_params(params), QuadGeometry.from_params(params), dt_s)

    def reset(self) -> None:
        self.rate.reset()
        self._saturated = (False, False, False)

    def step(self, force_enu_n: Vec3, yaw_sp_rad: float, q: Quat, rate_rps: Vec3,
             yaw_rate_ff_rps: float = 0.0) -> ControlChainOutput:
        """``force_enu_n``: the LQR's total thrust command; ``yaw_sp_rad``: heading set-point (ENU);
        ``q``, ``rate_rps``: the attitude estimate and its bias-corrected body rates (FLU)."""
        return self._follow(self.mapper.map(force_enu_n, yaw_sp_rad, q), q, rate_rps, yaw_rate_ff_rps)

    def step_attitude(self, q_desired: Quat, thrust_frac: float, q: Quat, rate_rps: Vec3,
                      yaw_rate_ff_rps: float = 0.0) -> ControlChainOutput:
        """An attitude set-point instead of a force (offboard SET_ATTITUDE_TARGET): ``q_desired`` (body
        FLU -> ENU) and ``thrust_frac``, the collective over the rotors' maximum (0..1), clamped to the
        mapper's collective range; the attitude and rate loops and the mixer as in :meth:`step`."""
        c = self.mapper.config
        collective = min(max(thrust_frac * c.collective_max_n, c.collective_min_n), c.collective_max_n)
        z_d = quat.z_axis(q_desired)
        sp = ThrustAttitudeSetpoint(collective, q_desired, z_d, math.acos(max(-1.0, min(1.0, z_d[2]))), False)
        return self._follow(sp, q, rate_rps, yaw_rate_ff_rps)

    def _follow(self, sp: ThrustAttitudeSetpoint, q: Quat, rate_rps: Vec3,
                yaw_rate_ff_rps: float) -> ControlChainOutput:
        att = self.attitude.update(q, sp.q_desired, yaw_rate_ff_rps)
        rate = self.rate.step(att.rate_sp_rps, rate_rps, self._saturated)
        mix = self.mixer.mix(MixerInput(sp.collective_n, rate.torque_norm))
        self._saturated = mix.saturated_axes
        return ControlChainOutput(sp, att, rate, mix)
