"""The IMU cross-check (fsw/estimation/imu_check.py) and the baro rate check (fsw/estimation/baro_check.py) on
synthetic sensor data with simhost's noise figures: which instance each blames, how soon, and that nominal
data (turn-on biases, white noise, a drifting baro offset, manoeuvres) raises nothing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fsw import quaternion as quat
from fsw.estimation.attitude import AttitudeEstimator, AttitudeEstimatorConfig
from fsw.estimation.baro_check import BaroCheckConfig, BaroRateCheck
from fsw.estimation.imu_check import AccelConsistencyCheck, GyroConsistencyCheck, ImuCheckConfig
from fsw.interface import GRAVITY_MPS2, BaroSample, GpsFix, ImuSample
from fsw.params import ParamStore

DT = 0.01                 # IMU period (s)
GPS_LAG_S = 0.15          # simhost's GPS latency
ACC_BIAS_SD = 0.05        # simhost's turn-on accelerometer bias σ per axis (m/s²)
ACC_WHITE_SD = 0.039      # per-sample accelerometer noise σ (m/s²)
GYR_BIAS_SD = 0.002       # turn-on gyro bias σ (rad/s)
GYR_WHITE_SD = 8.7e-4     # per-sample gyro noise σ (rad/s)
GPS_VEL_SD = 0.07         # GPS velocity noise σ (m/s)


def params() -> ParamStore:
    return ParamStore({})


def accel_flight(seed: int, bias_on: int | None, t_fault_s: float = 30.0, duration_s: float = 60.0):
    """A point mass weaving at up to 2 m/s² (ENU = body), two IMUs, two GPS; ``bias_on``: the IMU given
    0.5 m/s² on every axis from ``t_fault_s`` (None: nominal). Yields (t, imu frames, gps fixes due)."""
    rng = np.random.default_rng(seed)
    biases = {i: rng.normal(0.0, ACC_BIAS_SD, 3) for i in (1, 2)}
    queue: list[GpsFix] = []
    for k in range(int(duration_s / DT)):
        t = k * DT
        acc = np.array([2.0 * math.sin(0.5 * t), 1.5 * math.cos(0.3 * t), 0.5 * math.sin(0.7 * t)])
        vel = np.array([-4.0 * math.cos(0.5 * t), 5.0 * math.sin(0.3 * t), -0.5 / 0.7 * math.cos(0.7 * t)])
        frames = []
        for i in (1, 2):
            f = acc + np.array([0.0, 0.0, GRAVITY_MPS2]) + biases[i] + rng.normal(0.0, ACC_WHITE_SD, 3)
            if bias_on == i and t >= t_fault_s:
                f = f + 0.5
            frames.append(ImuSample(i, t, k, tuple(map(float, f)), (0.0, 0.0, 0.0)))
        if k % 10 == 0:
            for i in (1, 2):
                v = vel + rng.normal(0.0, GPS_VEL_SD, 3)
                queue.append(GpsFix(i, t, k, (0.0, 0.0, 0.0), tuple(map(float, v)), 3, 12, 0.8, 1.3, 0.07))
        due = [f for f in queue if f.t_s + GPS_LAG_S <= t + 1e-9]
        queue = [f for f in queue if f.t_s + GPS_LAG_S > t + 1e-9]
        yield t, tuple(frames), due


def fly_accel(seed: int, bias_on: int | None):
    check = AccelConsistencyCheck(ImuCheckConfig.from_params(params()), 1, 2, 78.5)
    for t, imu, gps in accel_flight(seed, bias_on):
        fault = check.book_imu(imu)
        for fix in gps:
            fault = fault or check.book_gps(fix, t)
        if fault is not None:
            return fault, check
    return None, check


@pytest.mark.parametrize("culprit", [1, 2])
def test_a_biased_accelerometer_is_named_within_1_2_s(culprit):
    """0.5 m/s² per axis on one IMU: the pair trips and the GPS velocity names that IMU, primary or
    standby, within 1.2 s (the GPS channels blamed the GPS for it 1.65-2.05 s after the onset)."""
    for seed in (1, 2, 3):
        fault, _ = fly_accel(seed, culprit)
        assert fault is not None and fault.fault_id == "IMU_ACC_INCONS" and fault.detector == "kalman"
        assert fault.source == f"imu{culprit}", fault.reason
        assert 30.0 < fault.t_s <= 31.2, fault.t_s


def test_nominal_accelerometers_never_trip_the_pair():
    """Turn-on biases of σ 0.05 m/s² and white noise on both, 60 s of manoeuvres, five seeds: no trip,
    and the largest filtered difference stays under the threshold with room (0.4 m/s²)."""
    for seed in range(5):
        fault, check = fly_accel(seed, None)
        assert fault is None
        assert check.pair.max_norm < 0.75 * check.config.acc_dif_mps2, (seed, check.pair.max_norm)


# -- the gyro pair on two attitude lanes -------------------------------------------------------------------

FIELD_ENU = (0.0, 0.2155, -0.433)     # gauss: the WMM field at home (north, 63.5° down)


def gyro_flight(seed: int, bias_on: int | None, t_fault_s: float = 10.0, duration_s: float = 20.0,
                garbage: bool = False):
    """A hovering quad yawing slowly (0.2 rad/s) with a gentle roll wobble; two IMUs, one magnetometer at
    50 Hz; ``bias_on``: the IMU given 0.05 rad/s on every axis (or garbage) from ``t_fault_s``."""
    rng = np.random.default_rng(seed)
    biases = {i: rng.normal(0.0, GYR_BIAS_SD, 3) for i in (1, 2)}
    q = (1.0, 0.0, 0.0, 0.0)
    for k in range(int(duration_s / DT)):
        t = k * DT
        rate = (0.1 * math.cos(1.3 * t), 0.05 * math.sin(0.9 * t), 0.2)
        q = quat.normalize(quat.mul(q, quat.from_rotation_vector(*(r * DT for r in rate))))
        up_body = quat.rotate(quat.conj(q), (0.0, 0.0, GRAVITY_MPS2))
        frames = []
        for i in (1, 2):
            g = np.array(rate) + biases[i] + rng.normal(0.0, GYR_WHITE_SD, 3)
            if bias_on == i and t >= t_fault_s:
                g = rng.uniform(-34.9, 34.9, 3) if garbage else g + 0.05
            f = np.array(up_body) + rng.normal(0.0, ACC_WHITE_SD, 3)
            frames.append(ImuSample(i, t, k, tuple(map(float, f)), tuple(map(float, g))))
        mag = None
        if k % 2 == 0:
            m = np.array(quat.rotate(quat.conj(q), FIELD_ENU)) + rng.normal(0.0, 0.004, 3)
            mag = tuple(map(float, m))
        yield t, tuple(frames), mag


def fly_gyro(seed: int, bias_on: int | None, garbage: bool = False):
    config = AttitudeEstimatorConfig.from_params(params())
    lanes = {1: AttitudeEstimator(config), 2: AttitudeEstimator(config)}
    check = GyroConsistencyCheck(ImuCheckConfig.from_params(params()), 1, 2)
    for t, imu, mag in gyro_flight(seed, bias_on, garbage=garbage):
        est = {s.instance: lanes[s.instance].step(s.gyro_rps, s.accel_mps2, mag, (0.0, 0.0, 0.0)) for s in imu}
        fault = check.book(t, imu, est[1], est[2])
        if fault is not None:
            return fault, check
    return None, check


@pytest.mark.parametrize("culprit", [1, 2])
def test_a_biased_gyro_is_named_before_the_heading_test_would_blame_the_magnetometer(culprit):
    """0.05 rad/s per axis on one gyro: named within 0.94 s, the heading test's latency when it blamed the
    magnetometer (docs/architecture.md); the heading test waits while the pair is undecided."""
    for seed in (1, 2, 3):
        fault, check = fly_gyro(seed, culprit)
        assert fault is not None and fault.fault_id == "IMU_GYR_INCONS", seed
        assert fault.source == f"imu{culprit}", fault.reason
        assert 10.0 < fault.t_s <= 10.94, fault.t_s
        assert not check.pending


def test_a_garbage_gyro_is_named_within_two_ticks():
    """Garbage over ±2000 °/s: tripped and attributed within 0.02 s (the lanes part at once)."""
    fault, _ = fly_gyro(1, 1, garbage=True)
    assert fault is not None and fault.source == "imu1" and fault.t_s <= 10.02, fault


def test_nominal_gyros_never_trip_the_pair():
    """Turn-on biases of σ 0.002 rad/s, white noise, five seeds of 20 s: no trip; the largest filtered
    difference below half the 0.02 rad/s threshold."""
    for seed in range(5):
        fault, check = fly_gyro(seed, None)
        assert fault is None and check.pair.max_norm < 0.5 * check.config.gyr_dif_rps, (seed, check.pair.max_norm)


# -- the baro rate check -----------------------------------------------------------------------------------

def fly_baro(seed: int, drift_mps: float, t_fault_s: float = 30.0, duration_s: float = 120.0):
    """Climb, level, descend (up to 1.5 m/s); a baro at 50 Hz with simhost's Gauss-Markov offset (σ 0.5 m,
    τ 300 s) and white noise (0.15 m); two GPS at 10 Hz reporting the vertical velocity (σ 0.07 m/s) 0.15 s
    late. ``drift_mps``: the baro's drift from ``t_fault_s``. The check's fault, or None, and the check."""
    rng = np.random.default_rng(seed)
    check = BaroRateCheck(BaroCheckConfig.from_params(params()), 1)
    a = math.exp(-0.02 / 300.0)
    offset = rng.normal(0.0, 0.5)
    queue: list[GpsFix] = []
    h = 0.0
    for k in range(int(duration_s / DT)):
        t = k * DT
        v = 1.5 * math.sin(0.15 * t)
        h += v * DT
        baro = ()
        if k % 2 == 0:
            offset = a * offset + 0.5 * math.sqrt(1.0 - a * a) * rng.standard_normal()
            alt = h + offset + rng.normal(0.0, 0.15) + (drift_mps * (t - t_fault_s) if t >= t_fault_s else 0.0)
            baro = (BaroSample(1, t, k, alt),)
        if k % 10 == 0:
            for i in (1, 2):
                vel = (0.0, 0.0, v + rng.normal(0.0, GPS_VEL_SD))
                queue.append(GpsFix(i, t, k, (0.0, 0.0, h), vel, 3, 12, 0.8, 1.3, 0.07))
        due = tuple(f for f in queue if f.t_s + GPS_LAG_S <= t + 1e-9)
        queue = [f for f in queue if f.t_s + GPS_LAG_S > t + 1e-9]
        fault = check.book(t, baro, due)
        if fault is not None:
            return fault, check
    return None, check


def test_a_drifting_baro_is_caught_within_9_s():
    """0.2 m/s of drift (baro:wrong) while climbing and descending: BARO_RATE on baro1 within 9 s of the
    onset (the double low pass reaches half the rate in 1.68·FD_BARO_TAU = 6.7 s)."""
    for seed in (1, 2, 3):
        fault, _ = fly_baro(seed, 0.2)
        assert fault is not None and fault.fault_id == "BARO_RATE" and fault.source == "baro1"
        assert 30.0 < fault.t_s <= 39.0, fault.t_s


def test_a_nominal_baro_stays_well_inside_the_rate_bound():
    """Ten seeds of 120 s with the offset wandering and vertical manoeuvres: no fault, and the largest
    filtered rate below 0.6 of FD_BARO_RATE."""
    for seed in range(10):
        fault, check = fly_baro(seed, 0.0)
        assert fault is None and check.max_rate_mps < 0.6 * check.config.rate_max_mps, (seed, check.max_rate_mps)


def test_a_broken_receiver_is_not_taken_for_the_reference():
    """One receiver reporting garbage vertical velocities: the receivers disagree, no pair is taken and the
    baro is not blamed."""
    check = BaroRateCheck(BaroCheckConfig.from_params(params()), 1)
    rng = np.random.default_rng(4)
    for k in range(3000):
        t = k * DT
        baro = (BaroSample(1, t, k, rng.normal(0.0, 0.15)),) if k % 2 == 0 else ()
        gps = ()
        if k % 10 == 0:
            gps = (GpsFix(1, t, k, (0.0, 0.0, 0.0), (0.0, 0.0, rng.normal(0.0, 0.07)), 3, 12, 0.8, 1.3, 0.07),
                   GpsFix(2, t, k, (0.0, 0.0, 0.0), (0.0, 0.0, rng.uniform(-100, 100)), 3, 12, 0.8, 1.3, 0.07))
        assert check.book(t, baro, gps) is None
    assert check.max_rate_mps == 0.0


def test_the_heading_test_holds_for_the_tilt_time_constant_after_a_fast_turn():
    """A 1.5 rad/s yaw for 0.5 s: no heading test while turning nor for HEADING_TEST_HOLD_S (2.5 s) after,
    then tests again (a half-thrust propeller's wobble had left 4-6 deg residuals just after each pause)."""
    from fsw.estimation.attitude import HEADING_TEST_HOLD_S
    est = AttitudeEstimator(AttitudeEstimatorConfig.from_params(params()))
    q = (1.0, 0.0, 0.0, 0.0)
    tested = []
    for k in range(600):
        t = k * DT
        yaw_rate = 1.5 if 1.0 <= t < 1.5 else 0.0
        q = quat.normalize(quat.mul(q, quat.from_rotation_vector(0.0, 0.0, yaw_rate * DT)))
        f = quat.rotate(quat.conj(q), (0.0, 0.0, GRAVITY_MPS2))
        m = quat.rotate(quat.conj(q), FIELD_ENU)
        tested.append((t, est.step((0.0, 0.0, yaw_rate), f, m, (0.0, 0.0, 0.0)).heading_test is not None))
    assert all(ok for t, ok in tested if t < 1.0)
    assert not any(ok for t, ok in tested if 1.0 <= t < 1.5 + HEADING_TEST_HOLD_S - DT)
    assert all(ok for t, ok in tested if t >= 1.5 + HEADING_TEST_HOLD_S + DT)


def test_an_undecided_gyro_pair_decides_by_its_deadline():
    """A bias just above the trip (0.016 rad/s per axis, 0.028 norm) holds the lanes near FD_IMU_ATT_DA apart:
    the check decides by GYRO_DECIDE_BY_S after the trip at the latest, so the heading test never waits longer,
    and still names the biased gyro."""
    from fsw.estimation.imu_check import GYRO_DECIDE_BY_S
    config = AttitudeEstimatorConfig.from_params(params())
    lanes = {1: AttitudeEstimator(config), 2: AttitudeEstimator(config)}
    check = GyroConsistencyCheck(ImuCheckConfig.from_params(params()), 1, 2)
    fault = None
    for t, imu, mag in gyro_flight(5, None, duration_s=20.0):
        if t >= 10.0:
            imu = (ImuSample(1, t, imu[0].counter, imu[0].accel_mps2, tuple(g + 0.016 for g in imu[0].gyro_rps)),
                   imu[1])
        est = {s.instance: lanes[s.instance].step(s.gyro_rps, s.accel_mps2, mag, (0.0, 0.0, 0.0)) for s in imu}
        fault = check.book(t, imu, est[1], est[2])
        if fault is not None:
            break
    assert fault is not None and fault.source == "imu1"
    assert fault.t_s <= check.pair.tripped_s + GYRO_DECIDE_BY_S + DT
