"""The 6-DOF control chain: thrust and attitude mapping, the attitude and rate loops, and their
closed-loop behaviour on a rigid-body model of the default 250-class quad written here.

The model (independent of the flight software's mixer): diagonal inertia
I = diag(5.86e-3, 5.86e-3, 7.03e-3) kg·m² (the simulated plant's, fsw.control.params), four
rotors at the PX4 quad X positions with first-order lag τ_m = 0.03 s on their speed, thrust
k_f·ω² and reaction torque k_m·ω² with speeds in [0, ω_max] (the torque limit), Euler's equation
with the gyroscopic term ω × Iω, integrated with 0.25 ms steps. The controller samples the true
attitude and rates every 10 ms and holds its commands in between (the 100 Hz base tick).
"""
from __future__ import annotations

import math
import random

import pytest
from scipy.optimize import minimize_scalar

from fsw import quaternion as quat
from fsw.control.attitude import (AttitudeController, AttitudeGains, ControlChain, RateController, RateGains,
                                  ThrustAttitudeMapper, ThrustMapConfig, rate_p_for_bandwidth)
from fsw.control.mixer import MixerInput, QuadGeometry, QuadMixer
from fsw.control.params import PARAMS as CONTROL_PARAMS
from fsw.params import PARAM_TABLE

TICK_S = 0.01
INERTIA = (5.86e-3, 5.86e-3, 7.03e-3)
TAU_MOTOR_S = 0.03
MASS_KG = 1.2
HOVER_N = MASS_KG * 9.80665
GEOMETRY = QuadGeometry()
# PX4 quad X in FLU: (x, y, spin), spin +1 = CW seen from above (reaction torque +z).
ROTORS = ((+1, -1, -1), (-1, +1, -1), (+1, +1, +1), (-1, -1, +1))


def _params() -> dict[str, float]:
    values = {name: p.default for name, p in PARAM_TABLE.items()}
    values.update({p.name: p.default for p in CONTROL_PARAMS})
    return values


class _QuadRotation:
    """Rotational dynamics of the quad with lagged, saturating rotors (the module docstring)."""

    def __init__(self, q0: quat.Quat = quat.IDENTITY, tau_s: float = TAU_MOTOR_S) -> None:
        self.q = q0
        self.w = [0.0, 0.0, 0.0]
        hover_speed = math.sqrt(HOVER_N / 4 / GEOMETRY.k_f)
        self.speeds = [hover_speed] * 4
        self.tau_s = tau_s

    def torque_nm(self) -> tuple[float, float, float]:
        g = GEOMETRY
        tx = ty = tz = 0.0
        for (sx, sy, spin), speed in zip(ROTORS, self.speeds):
            thrust = g.k_f * speed * speed
            tx += sy * g.arm_y_m * thrust
            ty -= sx * g.arm_x_m * thrust
            tz += spin * g.k_m * speed * speed
        return tx, ty, tz

    def advance(self, commands, duration_s: float, h: float = 0.00025) -> None:
        targets = [min(max(u, 0.0), 1.0) * GEOMETRY.omega_max_rps for u in commands]
        for _ in range(round(duration_s / h)):
            self.speeds = [s + h * (t - s) / self.tau_s for s, t in zip(self.speeds, targets)]
            tau = self.torque_nm()
            w, i = self.w, INERTIA
            gyro = (w[1] * i[2] * w[2] - w[2] * i[1] * w[1], w[2] * i[0] * w[0] - w[0] * i[2] * w[2],
                    w[0] * i[1] * w[1] - w[1] * i[0] * w[0])
            self.w = [w[k] + h * (tau[k] - gyro[k]) / i[k] for k in range(3)]
            mid = [(a + b) * 0.5 * h for a, b in zip(w, self.w)]
            self.q = quat.normalize(quat.mul(self.q, quat.from_rotation_vector(*mid)))


def _fly_attitude_step(q_desired: quat.Quat, duration_s: float, tau_s: float = TAU_MOTOR_S):
    """Attitude loop + rate loop + mixer against the model; returns [(t, q, w)] per tick."""
    p = _params()
    att = AttitudeController(AttitudeGains.from_params(p))
    rate = RateController(RateGains.from_params(p), TICK_S)
    mixer = QuadMixer(QuadGeometry.from_params(p))
    plant = _QuadRotation(tau_s=tau_s)
    saturated = (False, False, False)
    trace = []
    for k in range(round(duration_s / TICK_S)):
        rate_sp = att.update(plant.q, q_desired).rate_sp_rps
        torque = rate.step(rate_sp, tuple(plant.w), saturated).torque_norm
        out = mixer.mix(MixerInput(HOVER_N, torque))
        saturated = out.saturated_axes
        plant.advance(out.commands, TICK_S)
        trace.append(((k + 1) * TICK_S, plant.q, tuple(plant.w)))
    return trace


def _step_metrics(times, values, target):
    """10–90 % rise time (s), overshoot (fraction of the step), last time outside ±2 % (s)."""
    t10 = next(t for t, v in zip(times, values) if v >= 0.1 * target)
    t90 = next(t for t, v in zip(times, values) if v >= 0.9 * target)
    overshoot = (max(values) - target) / target
    outside = [t for t, v in zip(times, values) if abs(v - target) > 0.02 * abs(target)]
    return t90 - t10, overshoot, max(outside)


# ----------------------------------------------------------------- thrust and attitude mapping

def _mapper() -> ThrustAttitudeMapper:
    return ThrustAttitudeMapper(ThrustMapConfig.from_params(_params()))


def test_desired_body_z_is_parallel_to_the_force():
    """For forces within the tilt limit, the desired attitude's body z axis is F/|F|, and at that
    attitude the collective is |F|."""
    rng = random.Random(2)
    mapper = _mapper()
    for _ in range(300):
        tilt = rng.uniform(0.0, math.radians(44.0))
        azimuth = rng.uniform(-math.pi, math.pi)
        mag = rng.uniform(2.0, 25.0)
        f = (mag * math.sin(tilt) * math.cos(azimuth), mag * math.sin(tilt) * math.sin(azimuth), mag * math.cos(tilt))
        sp = mapper.map(f, rng.uniform(-math.pi, math.pi), quat.IDENTITY)
        z = quat.z_axis(sp.q_desired)
        assert z == pytest.approx(tuple(c / mag for c in f), abs=1e-12)
        assert not sp.tilt_limited
        at_target = mapper.map(f, 0.0, sp.q_desired)
        assert at_target.collective_n == pytest.approx(min(mag, 4 * GEOMETRY.thrust_max_n), rel=1e-12) \
            or at_target.collective_n == pytest.approx(0.12 * 4 * GEOMETRY.thrust_max_n)


def test_tilt_limit_holds_and_keeps_the_lean_direction():
    """A force tilted beyond MPC_TILTMAX_AIR (45°), or pointing below the horizon, gives a desired
    tilt of exactly 45° leaning the same way; straight down or zero gives level. Never inverted."""
    mapper = _mapper()
    limit = math.radians(_params()["MPC_TILTMAX_AIR"])
    for f in ((10.0, 0.0, 3.0), (-4.0, 6.0, 0.0), (3.0, -3.0, -8.0)):
        sp = mapper.map(f, 0.3, quat.IDENTITY)
        assert sp.tilt_limited
        assert sp.tilt_rad == pytest.approx(limit, abs=1e-12)
        z = quat.z_axis(sp.q_desired)
        assert math.atan2(z[1], z[0]) == pytest.approx(math.atan2(f[1], f[0]), abs=1e-12)
    for f in ((0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (1e-9, 0.0, 0.0)):
        sp = mapper.map(f, 0.3, quat.IDENTITY)
        assert quat.z_axis(sp.q_desired) == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)
        assert all(math.isfinite(c) for c in sp.q_desired)


def test_yaw_setpoint_is_respected():
    """The desired body x axis points along heading ψ (ENU: 0 east, counter-clockwise): level,
    yaw_enu(q_d) = ψ; tilted, the horizontal projection of body x is along (cos ψ, sin ψ)."""
    mapper = _mapper()
    for psi in (0.0, 1.0, math.pi / 2, -2.5, 3.1):
        level = mapper.map((0.0, 0.0, HOVER_N), psi, quat.IDENTITY)
        assert quat.yaw_enu(level.q_desired) == pytest.approx(psi, abs=1e-12)
        tilted = mapper.map((3.0, -2.0, HOVER_N), psi, quat.IDENTITY)
        x_b = quat.rotate(tilted.q_desired, (1.0, 0.0, 0.0))
        assert math.atan2(x_b[1], x_b[0]) == pytest.approx(psi, abs=1e-9)


def test_collective_is_the_force_along_the_current_thrust_axis():
    """Collective = F·z_b of the current attitude: |F|·cos α when tilted α from F, and the floor
    MPC_THR_MIN·4·CT when that is less (a force pointing down, or a vehicle far from upright)."""
    mapper = _mapper()
    f = (0.0, 0.0, 15.0)
    for alpha in (0.0, 0.2, 0.6):
        sp = mapper.map(f, 0.0, quat.from_euler_enu(alpha, 0.0, 0.0))
        assert sp.collective_n == pytest.approx(15.0 * math.cos(alpha), rel=1e-12)
    floor = _params()["MPC_THR_MIN"] * 4 * GEOMETRY.thrust_max_n
    assert mapper.map((0.0, 0.0, -3.0), 0.0, quat.IDENTITY).collective_n == pytest.approx(floor)
    assert mapper.map((0.0, 0.0, 500.0), 0.0, quat.IDENTITY).collective_n == pytest.approx(4 * GEOMETRY.thrust_max_n)


# --------------------------------------------------------------------------- attitude loop

def test_attitude_error_gives_rate_setpoints_with_the_right_sign_and_gain():
    """A small roll error of ε asks for a roll rate MC_ROLL_P·ε toward the set-point; a small pure
    yaw error asks for MC_YAW_P·ε (the yaw weight's shrinking is compensated); no error, no rate."""
    p = _params()
    att = AttitudeController(AttitudeGains.from_params(p))
    eps = math.radians(1.0)
    assert att.update(quat.IDENTITY, quat.IDENTITY).rate_sp_rps == (0.0, 0.0, 0.0)
    roll = att.update(quat.IDENTITY, quat.from_euler_enu(eps, 0.0, 0.0)).rate_sp_rps
    assert roll[0] == pytest.approx(p["MC_ROLL_P"] * eps, rel=1e-3)
    assert roll[1:] == pytest.approx((0.0, 0.0), abs=1e-12)
    back = att.update(quat.from_euler_enu(eps, 0.0, 0.0), quat.IDENTITY).rate_sp_rps
    assert back[0] == pytest.approx(-p["MC_ROLL_P"] * eps, rel=1e-3)
    yaw = att.update(quat.IDENTITY, quat.from_euler_enu(0.0, 0.0, eps)).rate_sp_rps
    assert yaw[2] == pytest.approx(p["MC_YAW_P"] * eps, rel=1e-3)


def test_yaw_is_weighted_down_against_tilt_and_rates_are_limited():
    """With a large tilt and yaw error together, the tilt part of the set-point is the full
    tilt correction and the yaw part is less than the unweighted gain would ask; every axis stays
    within MC_*RATE_MAX."""
    p = _params()
    gains = AttitudeGains.from_params(p)
    weighted = AttitudeController(gains)
    unweighted = AttitudeController(AttitudeGains(p=gains.p, yaw_weight=1.0, rate_max_rps=(99.0, 99.0, 99.0)))
    q_d = quat.from_euler_enu(math.radians(20.0), 0.0, math.radians(40.0))
    w = weighted.update(quat.IDENTITY, q_d)
    u = unweighted.update(quat.IDENTITY, q_d)
    assert abs(w.error_rad[2]) < abs(u.error_rad[2])
    big = weighted.update(quat.IDENTITY, quat.from_euler_enu(math.radians(80.0), 0.0, math.radians(170.0)))
    for rate, limit in zip(big.rate_sp_rps, gains.rate_max_rps):
        assert abs(rate) <= limit + 1e-12
    assert abs(big.rate_sp_rps[0]) == pytest.approx(gains.rate_max_rps[0])


# ------------------------------------------------------------------------------- rate loop

def test_rate_loop_pole_matches_its_design():
    """The rate loop is designed (fsw.control.params) as a closed loop with poles at −1/τ_m and
    −ω_c, ω_c = 25 rad/s from P = (1 − e^(−ω_c·dt))/(b·dt) and D = P·τ_m. A 0.5 rad/s roll-rate step
    (I off, so the P/D design is seen alone) on the model is fitted with the two-pole response
    1 − (a·e^(−ω t) − ω·e^(−a t))/(a − ω), a = 1/τ_m: the fitted ω is within 5 % of 25 rad/s and the
    fit's RMS residual is under 1 % of the step. The default gains are that design."""
    p = _params()
    b = GEOMETRY.torque_max_nm[0] / INERTIA[0]
    kp = rate_p_for_bandwidth(25.0, b, TICK_S)
    assert p["MC_ROLLRATE_P"] == pytest.approx(kp, rel=0.01)
    assert p["MC_ROLLRATE_D"] == pytest.approx(kp * TAU_MOTOR_S, rel=0.01)
    rate = RateController(RateGains(p=(kp, kp, 0.2), i=(0.0, 0.0, 0.0), d=(kp * TAU_MOTOR_S, kp * TAU_MOTOR_S, 0.0)))
    mixer = QuadMixer(GEOMETRY)
    plant = _QuadRotation()
    times, ys = [], []
    for k in range(40):
        torque = rate.step((0.5, 0.0, 0.0), tuple(plant.w)).torque_norm
        plant.advance(mixer.mix(MixerInput(HOVER_N, torque)).commands, TICK_S)
        times.append((k + 1) * TICK_S)
        ys.append(plant.w[0] / 0.5)
    a = 1.0 / TAU_MOTOR_S

    def cost(omega: float) -> float:
        return sum((y - (1 - (a * math.exp(-omega * t) - omega * math.exp(-a * t)) / (a - omega))) ** 2
                   for t, y in zip(times, ys))

    fit = minimize_scalar(cost, bounds=(5.0, 80.0), method="bounded")
    assert fit.x == pytest.approx(25.0, rel=0.05)
    assert math.sqrt(cost(fit.x) / len(times)) < 0.01


def test_integrator_is_clamped_and_does_not_wind_up_into_saturation():
    """A persistent rate error fills the integrator only up to MC_RR_INT_LIM; while the mixer
    reports the axis saturated in the error's direction, the integrator does not grow at all."""
    gains = RateGains()
    free = RateController(gains)
    for _ in range(2000):
        out = free.step((0.3, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert out.integral[0] == pytest.approx(gains.int_lim[0])
    held = RateController(gains)
    for _ in range(200):
        out = held.step((0.3, 0.0, 0.0), (0.0, 0.0, 0.0), saturated=(True, False, False))
    assert out.integral[0] == 0.0
    held.reset()
    assert held.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)).integral == (0.0, 0.0, 0.0)


# ---------------------------------------------------------------------- closed-loop response

@pytest.mark.parametrize("axis", [0, 1])
def test_ten_degree_attitude_step_meets_rise_time_and_overshoot(axis):
    """A 10° roll (or pitch) step from hover on the model, default gains: 10–90 % rise time
    between 0.12 and 0.25 s, overshoot at most 10 %, within ±2 % from 1.0 s on, and the other
    axes within 0.2°. Why these bounds: the design (fsw.control.params) makes the attitude loop
    a second-order one of ω_n = √(MC_ROLL_P·ω_c) = 12 rad/s and ζ ≈ 1 around the 25 rad/s rate
    loop, which predicts a rise near 0.2 s; the sampled loop and the rate integrator make it a
    little faster and let it overshoot a few percent (measured 0.18 s and 5 %). A 250-class quad
    flown by PX4 at 400 Hz tilts faster; 0.25 s still lets the LQR's 0.7 s velocity loop
    (K_v/m ≈ 4.7 rad/s) see the attitude loop as nearly instantaneous."""
    target = math.radians(10.0)
    euler = [0.0, 0.0, 0.0]
    euler[axis] = target
    trace = _fly_attitude_step(quat.from_euler_enu(*euler), 1.5)
    times = [t for t, _, _ in trace]
    angles = [quat.to_euler_enu(q) for _, q, _ in trace]
    rise, overshoot, last_outside = _step_metrics(times, [e[axis] for e in angles], target)
    assert 0.12 <= rise <= 0.25
    assert overshoot <= 0.10
    assert last_outside <= 1.0
    for other in {0, 1, 2} - {axis}:
        assert max(abs(e[other]) for e in angles) < math.radians(0.2)


def test_step_response_holds_with_slower_or_faster_motors():
    """The same 10° roll step with τ_m of 0.02 s and 0.05 s (PX4 SIH's) still rises within
    0.25 s and overshoots at most 15 %: the design does not hinge on the motor lag exactly."""
    target = math.radians(10.0)
    for tau in (0.02, 0.05):
        trace = _fly_attitude_step(quat.from_euler_enu(target, 0.0, 0.0), 1.5, tau_s=tau)
        rise, overshoot, _ = _step_metrics([t for t, _, _ in trace],
                                           [quat.to_euler_enu(q)[0] for _, q, _ in trace], target)
        assert rise <= 0.25
        assert overshoot <= 0.15


def test_yaw_step_settles_without_disturbing_tilt():
    """A 30° yaw step: the heading arrives within 5 % by 2.5 s, and roll and pitch stay within 0.5°
    (yaw is the weak, weighted-down axis; the tilt is kept)."""
    target = math.radians(30.0)
    trace = _fly_attitude_step(quat.from_euler_enu(0.0, 0.0, target), 3.0)
    angles = [quat.to_euler_enu(q) for _, q, _ in trace]
    late = [e[2] for (t, _, _), e in zip(trace, angles) if t >= 2.5]
    assert all(abs(y - target) <= 0.05 * target for y in late)
    assert max(max(abs(e[0]), abs(e[1])) for e in angles) < math.radians(0.5)


def test_control_chain_hovers_from_params():
    """The whole chain from the parameter table: a hover force, level and on heading, gives
    four equal motor commands whose thrust is m·g and no torque."""
    chain = ControlChain.from_params(_params())
    out = chain.step((0.0, 0.0, HOVER_N), 0.0, quat.IDENTITY, (0.0, 0.0, 0.0))
    assert out.mixer.commands[0] == out.mixer.commands[1] == out.mixer.commands[2] == out.mixer.commands[3]
    assert sum(out.mixer.thrust_n) == pytest.approx(HOVER_N, rel=1e-12)
    assert out.rate.torque_norm == (0.0, 0.0, 0.0)


def test_parameters_are_declared_once_with_valid_defaults():
    """The control PARAMS are gathered into fsw.params as declared, fit MAVLink's 16-character
    param_id, and each default lies within its range."""
    for p in CONTROL_PARAMS:
        assert PARAM_TABLE[p.name] == p
        assert len(p.name) <= 16
        assert p.min <= p.default <= p.max
    assert len({p.name for p in CONTROL_PARAMS}) == len(CONTROL_PARAMS)
