"""The attitude estimator: convergence, rotation tracking, gyro-bias estimation, the consistency
of its innovations (what the KalmanDetector tests), and its outputs for the navigation filter.

Sensors are synthesised here from a true attitude: gyro = ω + bias (+ noise), accelerometer =
q*·(0, 0, g) (+ noise), magnetometer = q*·B with B from the configured declination and
inclination (+ noise), at the 100 Hz tick.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fsw import quaternion as quat
from fsw.estimation.attitude import PARAMS, AttitudeEstimator, AttitudeEstimatorConfig, GRAVITY_MPS2
from fsw.fdir.kalman import KalmanConfig, KalmanDetector
from fsw.params import PARAM_TABLE

CONFIG = AttitudeEstimatorConfig()
DT = CONFIG.dt_s
FIELD = 0.48   # gauss, any unit will do
Q_TRUE = quat.from_euler_enu(0.1, -0.05, 1.0)


def _accel(q):
    return quat.rotate_inverse(q, (0.0, 0.0, GRAVITY_MPS2))


def _mag(q, config=CONFIG):
    return quat.rotate_inverse(q, tuple(FIELD * c for c in config.mag_field_enu))


def _error_deg(q_est, q_true) -> float:
    return math.degrees(quat.angle_between(q_est, q_true))


def test_params_match_the_config_defaults_and_are_gathered():
    """The ATT_* defaults are the config's defaults, and fsw.params gathers them as declared
    (launch-only: the estimator takes them when it is built)."""
    params = {p.name: p.default for p in PARAMS}
    assert AttitudeEstimatorConfig.from_params(params) == CONFIG
    for p in PARAMS:
        assert PARAM_TABLE[p.name] == p and p.launch_only
        assert len(p.name) <= 16 and p.min <= p.default <= p.max


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (0.0, 0.0, 1.0), (0.48, 0.6, 0.64)])
def test_converges_from_a_thirty_degree_error(axis):
    """Noiseless, at rest, started 30° off (about a tilt axis, a mixed one, the yaw axis): the
    error is below 5° at 5 s, below 1.5° from 8 s on, and below 0.15° at 60 s. (The error
    dynamics' poles are −0.34 and −0.06 1/s with the default weights: the fast one takes 30° to
    under 1° in 8 s; the bias learnt from the last 10° of the transient, ATT_BIAS_GATE, then
    unwinds on the slow one, a tail of about 1° peaking near 15 s: measured 0.8–1.1°.)"""
    est = AttitudeEstimator(CONFIG, quat.mul(Q_TRUE, quat.from_axis_angle(axis, math.radians(30.0))))
    f, m = _accel(Q_TRUE), _mag(Q_TRUE)
    errors = [_error_deg(est.step((0.0, 0.0, 0.0), f, m).q, Q_TRUE) for _ in range(6000)]
    assert errors[0] > 29.0
    assert errors[499] < 5.0
    assert max(errors[800:]) < 1.5
    assert errors[-1] < 0.15


def test_initialises_from_the_first_frames():
    """Without an initial attitude, the first accel and mag frames give it (TRIAD), exactly on
    noiseless data, whatever the attitude."""
    for q in (Q_TRUE, quat.from_euler_enu(-0.4, 0.3, -2.8), quat.from_euler_enu(2.5, 0.2, 0.0)):
        est = AttitudeEstimator(CONFIG)
        assert not est.initialised
        out = est.step((0.0, 0.0, 0.0), _accel(q), _mag(q))
        assert _error_deg(out.q, q) < 1e-6


def test_tracks_a_constant_rate_rotation():
    """Rotating at a constant (0.3, −0.2, 0.5) rad/s body rate for 30 s (one and a half turns
    about a tilted axis), noiseless, started right: the estimate stays within 0.01° of the truth,
    and its bias-corrected rates equal the true ones."""
    w = (0.3, -0.2, 0.5)
    q = Q_TRUE
    est = AttitudeEstimator(CONFIG, q)
    step = quat.from_rotation_vector(*(c * DT for c in w))
    worst = 0.0
    for _ in range(3000):
        q = quat.normalize(quat.mul(q, step))
        out = est.step(w, _accel(q), _mag(q))
        worst = max(worst, _error_deg(out.q, q))
    assert worst < 0.01
    assert out.rate_rps == pytest.approx(w, abs=1e-6)


def test_estimates_a_constant_gyro_bias():
    """A constant gyro bias of (0.01, −0.02, 0.015) rad/s, at rest, noiseless: after 80 s the bias
    estimate is within 5 % of the largest component (1e-3 rad/s) on every axis, the attitude within
    0.1°, and the corrected rates within 1e-3 rad/s of zero."""
    bias = (0.01, -0.02, 0.015)
    est = AttitudeEstimator(CONFIG, Q_TRUE)
    f, m = _accel(Q_TRUE), _mag(Q_TRUE)
    for _ in range(8000):
        out = est.step(bias, f, m)
    assert out.gyro_bias_rps == pytest.approx(bias, abs=1e-3)
    assert _error_deg(out.q, Q_TRUE) < 0.1
    assert out.rate_rps == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)


# Told the truth: white noise of the configured densities and no gyro bias (prior σ 0).
NOISE_CONFIG = AttitudeEstimatorConfig(bias_sd0_rps=0.0)


def _noisy_run(seed: int, seconds: float, gyro_stuck_after_s: float | None = None,
               hard_iron_gauss=(0.0, 0.0, 0.0), field_turn_after_s: float | None = None,
               field_turn_rad: float = 0.0):
    """Slowly rotating vehicle with white sensor noise exactly as the config assumes; optionally the gyro
    stuck at zero, a body-fixed hard-iron offset on the magnetometer, and the field turned about world up
    (same strength and dip) from ``field_turn_after_s``."""
    rng = np.random.default_rng(seed)
    sigma_f = CONFIG.acc_noise_density / math.sqrt(DT)
    sigma_g = CONFIG.gyro_noise_density / math.sqrt(DT)
    sigma_m = CONFIG.mag_noise_rel * FIELD
    w = (0.05, -0.03, 0.1)
    step = quat.from_rotation_vector(*(c * DT for c in w))
    turned = quat.conj(quat.from_axis_angle((0.0, 0.0, 1.0), field_turn_rad))
    q = Q_TRUE
    est = AttitudeEstimator(NOISE_CONFIG, q)
    outs = []
    for k in range(round(seconds / DT)):
        q = quat.normalize(quat.mul(q, step))
        n = rng.normal(size=9)
        gyro = tuple(w[i] + sigma_g * n[i] for i in range(3))
        if gyro_stuck_after_s is not None and k * DT >= gyro_stuck_after_s:
            gyro = (0.0, 0.0, 0.0)
        f = tuple(a + sigma_f * n[3 + i] for i, a in enumerate(_accel(q)))
        field_q = quat.mul(turned, q) if field_turn_after_s is not None and k * DT >= field_turn_after_s else q
        m = tuple(b + h + sigma_m * n[6 + i] for i, (b, h) in enumerate(zip(_mag(field_q), hard_iron_gauss)))
        outs.append(est.step(gyro, f, m))
    return outs


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_innovations_are_white_zero_mean_and_consistent(seed):
    """With white sensor noise of the densities it was told, over 110 s after a 10 s start: the
    mean NIS is within 5 % of the dof (2 for the accel direction, 1 for the mag heading), the
    innovations' means are within 4 standard errors of zero, their lag-1 autocorrelation is below
    0.05, and the KalmanDetector (default window and p_fa) raises no fault on them."""
    outs = _noisy_run(seed, 120.0)[1000:]
    acc_nis = np.array([o.accel.nis for o in outs])
    mag_nis = np.array([o.mag.nis for o in outs])
    assert acc_nis.mean() == pytest.approx(2.0, rel=0.05)
    assert mag_nis.mean() == pytest.approx(1.0, rel=0.05)
    mag_res = np.array([o.mag.residual_rad for o in outs])
    acc_res = np.array([o.accel.residual_rad for o in outs])
    for series in (mag_res, acc_res[:, 0], acc_res[:, 1], acc_res[:, 2]):
        assert abs(series.mean()) < 4.0 * series.std() / math.sqrt(len(series))
        assert abs(np.corrcoef(series[:-1], series[1:])[0, 1]) < 0.05
    detector = KalmanDetector(KalmanConfig())
    for k, o in enumerate(outs):
        assert detector.update("imu1:att", k * DT, o.accel.nis, o.accel.dof) is None
        assert detector.update("mag1", k * DT, o.mag.nis, o.mag.dof) is None


def test_a_stuck_gyro_shows_in_the_innovations():
    """The same flight with the gyro stuck at zero from 20 s: the estimate stops turning while the
    vehicle turns on, the accel and mag innovations grow, and the KalmanDetector fires within 1 s."""
    outs = _noisy_run(4, 30.0, gyro_stuck_after_s=20.0)
    detector = KalmanDetector(KalmanConfig())
    fired = None
    for k, o in enumerate(outs):
        for name, inn in (("imu1:att", o.accel), ("mag1", o.mag)):
            if detector.update(name, k * DT, inn.nis, inn.dof) is not None and fired is None:
                fired = k * DT
    assert fired is not None and 20.0 <= fired <= 21.0


def _heading_test_fault_time(outs) -> float | None:
    """The heading tests at 10 Hz (one in five 100 Hz frames here, as FDIR takes one in five 50 Hz
    magnetometer frames: HEADING_TEST_EVERY) through the KalmanDetector: the first fault's time, or None."""
    detector = KalmanDetector(KalmanConfig())
    for k, o in enumerate(outs):
        if k % 10 == 0 and detector.update("mag1:hdg", k * DT, o.heading_test.nis, o.heading_test.dof) is not None:
            return k * DT
    return None


@pytest.mark.parametrize("seed", [1, 2])
def test_the_heading_test_holds_a_calibrated_hard_iron_residual(seed):
    """With the simulated magnetometer's calibrated hard-iron residual (0.005 gauss per axis, fixed in the body,
    on a 0.48 gauss field) on a vehicle turning at 0.1 rad/s, the heading test's NIS averages below 1 (the
    ATT_HDG_INN_SD floor covers the offset as it turns with the body) and the KalmanDetector raises nothing in
    two minutes."""
    outs = _noisy_run(seed, 120.0, hard_iron_gauss=(0.005, -0.005, 0.005))[1000:]
    nis = np.array([o.heading_test.nis for o in outs])
    assert 0.1 < nis.mean() < 1.0
    assert _heading_test_fault_time(outs) is None


def test_a_turned_field_fails_the_heading_test_and_passes_the_field_check():
    """The field turned 15° about world up at 20 s (a disturbance that keeps its strength and dip): the
    field check (strength, inclination) passes every frame, and the heading test fires within 2 s (the
    20-sample window at 10 Hz; a 15° step, ten standard deviations, fires on its first test), before the
    filter has followed the magnetometer round."""
    from fsw.estimation.mag_check import MagCheckConfig, MagFieldCheck

    outs = _noisy_run(3, 30.0, field_turn_after_s=20.0, field_turn_rad=math.radians(15.0))
    fired = _heading_test_fault_time(outs)
    assert fired is not None and 20.0 <= fired <= 22.0
    check = MagFieldCheck(MagCheckConfig(strength_gauss=FIELD, inclination_rad=CONFIG.mag_incl_rad))
    rng_q = Q_TRUE
    for k in range(3000):
        field_q = quat.mul(quat.conj(quat.from_axis_angle((0.0, 0.0, 1.0), math.radians(15.0))), rng_q)
        assert check.failure(_mag(field_q), quat.world_z_in_body(rng_q)) is None
        rng_q = quat.normalize(quat.mul(rng_q, quat.from_rotation_vector(5e-4, -3e-4, 1e-3)))


def test_rotation_into_enu_for_the_navigation_filter():
    """The estimate's body-to-ENU rotation turns the accelerometer's specific force at rest into
    (0, 0, g), and its matrix is orthonormal and agrees with rotating vectors one by one."""
    est = AttitudeEstimator(CONFIG, Q_TRUE)
    out = est.step((0.0, 0.0, 0.0), _accel(Q_TRUE), _mag(Q_TRUE))
    assert out.specific_force_enu(_accel(Q_TRUE)) == pytest.approx((0.0, 0.0, GRAVITY_MPS2), abs=1e-9)
    r = np.array(out.rotation_body_to_enu)
    assert r @ r.T == pytest.approx(np.eye(3), abs=1e-12)
    v = (0.3, -1.2, 2.0)
    assert tuple(r @ np.array(v)) == pytest.approx(quat.rotate(out.q, v), abs=1e-12)


def test_a_measured_acceleration_is_compensated():
    """Accelerating at 2 m/s² east while level: told the kinematic acceleration, the estimate stays
    level (within 0.05° after 20 s); not told it, the accelerometer's tilt of atan(2/g) ≈ 11.5°
    pulls the estimate over by several degrees."""
    a_enu = (2.0, 0.0, 0.0)
    f = (2.0, 0.0, GRAVITY_MPS2)       # level, so body = ENU
    told, untold = AttitudeEstimator(CONFIG, quat.IDENTITY), AttitudeEstimator(CONFIG, quat.IDENTITY)
    m = _mag(quat.IDENTITY)
    for _ in range(2000):
        a = told.step((0.0, 0.0, 0.0), f, m, accel_enu_mps2=a_enu)
        b = untold.step((0.0, 0.0, 0.0), f, m)
    assert _error_deg(a.q, quat.IDENTITY) < 0.05
    assert _error_deg(b.q, quat.IDENTITY) > 5.0


def test_quaternion_conventions():
    """fsw.quaternion's conventions, which the estimate publishes: Euler angles round-trip; the
    DCM's columns are the body axes in ENU; yaw 0 is east and +π/2 north; MAVLink's NED angles
    flip pitch (nose up positive) and measure yaw clockwise from north; a right-side-down roll
    is positive in both."""
    rng = np.random.default_rng(9)
    for _ in range(200):
        e = (rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(-3.0, 3.0))
        q = quat.from_euler_enu(*e)
        assert quat.to_euler_enu(q) == pytest.approx(e, abs=1e-9)
        assert quat.angle_between(quat.from_dcm(quat.to_dcm(q)), q) < 1e-9
        r = np.array(quat.to_dcm(q))
        assert tuple(r[:, 0]) == pytest.approx(quat.rotate(q, (1.0, 0.0, 0.0)), abs=1e-12)
    north = quat.from_euler_enu(0.0, 0.0, math.pi / 2)
    assert quat.rotate(north, (1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
    assert quat.to_euler_ned(north)[2] == pytest.approx(0.0, abs=1e-12)
    east = quat.IDENTITY
    assert quat.to_euler_ned(east)[2] == pytest.approx(math.pi / 2)
    nose_up = quat.from_euler_enu(0.0, -0.2, 0.0)
    assert quat.rotate(nose_up, (1.0, 0.0, 0.0))[2] > 0.0
    assert quat.to_euler_ned(nose_up)[1] == pytest.approx(0.2)
    right_down = quat.from_euler_enu(0.3, 0.0, 0.0)
    assert quat.rotate(right_down, (0.0, -1.0, 0.0))[2] < 0.0      # the right side (−y FLU) goes down
    assert quat.to_euler_ned(right_down)[0] == pytest.approx(0.3)
