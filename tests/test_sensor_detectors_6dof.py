"""The 6-DOF quad's sensor detectors (issue 9): the frozen-gyro check, the magnetometer field check,
the magnetometer's isolation handle on the attitude filter, and the mag recovery rule."""
import math

import numpy as np
import pytest

from fsw.estimation.attitude_component import EstimateAttitude
from fsw.estimation.gyro_check import GYRO_FROZEN_FAULT_ID, GYRO_FROZEN_SAMPLES, GyroFreezeCheck
from fsw.estimation.mag_check import (MAG_CHECK_SAMPLES, MAG_INCLINATION_FAULT_ID, MAG_STRENGTH_FAULT_ID,
                                      MagCheckConfig, MagFieldCheck)
from fsw import quaternion as quat
from fsw.fdir.component import RecoveryDispatch
from fsw.fdir.fault import Fault
from fsw.fdir.manager import FdirManager
from fsw.fdir.recovery import ActionKind, RecoveryAction
from fsw.interface import FswInputs, ImuSample, MagSample, SensorFrames
from fsw.params import ParamStore
from fsw.ports import AttitudePort, EventLog, InputPort, NavPort

DT_S = 0.01
GYRO_SIGMA_RPS = 8.7e-4          # the simulated gyro's per-sample white noise at 100 Hz (SIM_GYR_ND)
ICD_GYRO_LSB_RPS = 1e-4          # the CAN ICD's gyro resolution (fsw/icd/fsil.dbc, IMU1_GYRO)
FIELD_FLU = (0.2, 0.0, -0.44)    # a level, east-facing quad's field in body (gauss, 63° inclination)


def _imu(instance: int, k: int, gyro) -> ImuSample:
    return ImuSample(instance, k * DT_S, k, (0.0, 0.0, 9.80665), tuple(float(g) for g in gyro))


class _Reports:
    def __init__(self) -> None:
        self.reports = []

    def handle(self, t_s, report) -> None:
        self.reports.append(report)


def test_a_noisy_gyro_quantised_as_on_the_bus_never_looks_frozen():
    """Two IMUs for 10 minutes at 100 Hz, white noise 8.7e-4 rad/s quantised to the ICD's 1e-4 rad/s,
    at rest (the worst case: no motion to change the values): no fault (expected rate < 1e-40 per sample)."""
    rng = np.random.default_rng(9)
    check = GyroFreezeCheck()
    for k in range(60_000):
        for instance in (1, 2):
            gyro = np.round(rng.normal(0.0, GYRO_SIGMA_RPS, 3) / ICD_GYRO_LSB_RPS) * ICD_GYRO_LSB_RPS
            assert check.book(k * DT_S, _imu(instance, k, gyro)) is None


def test_a_frozen_gyro_with_a_live_counter_is_caught_at_its_tenth_identical_sample():
    """Values frozen from sample 100 on (the counter still rising): the fault comes with the 10th
    bit-identical sample, 0.09 s after the last good one, named IMU_GYRO_FROZEN on imu1, and only once."""
    rng = np.random.default_rng(1)
    check = GyroFreezeCheck()
    frozen = None
    faults = []
    for k in range(200):
        gyro = rng.normal(0.0, GYRO_SIGMA_RPS, 3) if k < 100 else frozen
        if k == 99:
            frozen = gyro
        fault = check.book(k * DT_S, _imu(1, k, gyro))
        if fault is not None:
            faults.append(fault)
    assert [(f.fault_id, f.source) for f in faults] == [(GYRO_FROZEN_FAULT_ID, "imu1")]
    assert faults[0].t_s == pytest.approx((99 + GYRO_FROZEN_SAMPLES - 1) * DT_S)


def test_the_exact_zero_gyro_of_a_noiseless_simulation_at_rest_is_not_a_fault():
    """A noiseless simulated gyro at rest reads (0, 0, 0) exactly for ever: exempt (no real gyro does)."""
    check = GyroFreezeCheck()
    assert all(check.book(k * DT_S, _imu(1, k, (0.0, 0.0, 0.0))) is None for k in range(1000))


def test_one_frozen_imu_does_not_implicate_the_other():
    """imu2 frozen, imu1 noisy: the fault names imu2 only."""
    rng = np.random.default_rng(2)
    check = GyroFreezeCheck()
    frozen = (1e-3, -2e-3, 5e-4)
    faults = [f for k in range(50) for f in (check.book(k * DT_S, _imu(1, k, rng.normal(0, GYRO_SIGMA_RPS, 3))),
                                              check.book(k * DT_S, _imu(2, k, frozen))) if f is not None]
    assert [f.source for f in faults] == ["imu2"]


def _component(p: ParamStore):
    fdir = FdirManager.from_params(p, check_rate_hz=100.0)
    for instance in ("imu1", "imu2", "mag1"):
        fdir.register_sensor(instance, 0.01, 0.0)
    inputs, reports = InputPort(), _Reports()
    return EstimateAttitude(p, inputs, NavPort(), AttitudePort(), fdir, reports), inputs, reports


def test_the_attitude_component_reports_a_frozen_gyro_and_fdir_fails_over_to_imu2():
    """Through EstimateAttitude and a real FdirManager: imu1's gyro frozen with its counter live gives one
    report, IMU_GYRO_FROZEN on imu1, whose decision is the imu rule's FAILOVER to imu2."""
    p = ParamStore()
    comp, inputs, reports = _component(p)
    rng = np.random.default_rng(3)
    frozen = tuple(rng.normal(0.0, GYRO_SIGMA_RPS, 3))
    for k in range(100):
        g1 = rng.normal(0.0, GYRO_SIGMA_RPS, 3) if k < 50 else frozen
        g2 = rng.normal(0.0, GYRO_SIGMA_RPS, 3)
        inputs.latest = FswInputs(k * DT_S, sensors=SensorFrames(imu=(_imu(1, k, g1), _imu(2, k, g2))))
        comp.run(k * DT_S)
    decisions = [d for r in reports.reports for d in r.decisions]
    assert [(d.fault.fault_id, d.fault.source) for d in decisions] == [(GYRO_FROZEN_FAULT_ID, "imu1")]
    assert decisions[0].actions == (RecoveryAction(ActionKind.FAILOVER, "imu2"),)


def _run_with_mag(comp: EstimateAttitude, inputs: InputPort, k: int):
    frames = SensorFrames(imu=(_imu(1, k, (1e-4 * math.sin(k), 2e-4, -1e-4)),),
                          mag=(MagSample(1, k * DT_S, k, FIELD_FLU),))
    inputs.latest = FswInputs(k * DT_S, sensors=frames)
    comp.run(k * DT_S)
    return comp.out.estimate


def test_an_isolated_magnetometer_is_not_fused_and_the_heading_uncertainty_grows():
    """With mag1 disabled its arriving frames give no heading innovation and the heading's 1-σ grows
    (gyro integration only); enabled again, the innovation is back and the 1-σ shrinks."""
    comp, inputs, _ = _component(ParamStore())
    for k in range(100):
        est = _run_with_mag(comp, inputs, k)
    assert est.mag is not None
    comp.enable("mag1", False)
    sd_before = est.heading_sd_rad
    for k in range(100, 200):
        est = _run_with_mag(comp, inputs, k)
        assert est.mag is None
    assert est.heading_sd_rad > sd_before
    sd_isolated = est.heading_sd_rad
    comp.enable("mag1", True)
    for k in range(200, 300):
        est = _run_with_mag(comp, inputs, k)
    assert est.mag is not None and est.heading_sd_rad < sd_isolated


def test_the_magnetometer_switch_refuses_what_is_not_a_magnetometer():
    """enable("imu1", False) on the attitude component is a clear error naming the source, and changes nothing."""
    comp, _, _ = _component(ParamStore())
    with pytest.raises(ValueError, match="imu1"):
        comp.enable("imu1", False)
    assert comp.is_enabled("mag1")


def test_the_default_policy_isolates_a_lost_magnetometer_and_flies_on():
    """HB_TIMEOUT on mag1 (the only one): no alternate to fail over to, so ISOLATE mag, and no
    phase action (no RTL, LAND or EMERGENCY)."""
    fdir = FdirManager.from_params(ParamStore(), check_rate_hz=100.0)
    fdir.register_sensor("mag1", 0.02, 0.0)
    report = fdir.report(Fault("HB_TIMEOUT", "heartbeat", "mag1", 30.05, "mag1 silent"))
    assert report.actions == (RecoveryAction(ActionKind.ISOLATE, "mag"),)
    assert fdir.health.is_isolated("mag")


class _Switch:
    def __init__(self) -> None:
        self.calls = []

    def enable(self, source, enabled) -> None:
        self.calls.append((source, enabled))


class _Phase:
    def recover(self, t_s, kind, cause) -> None:
        raise AssertionError("no phase action expected")


def test_the_dispatch_isolates_the_magnetometer_in_the_attitude_filter_not_the_navigator():
    """ISOLATE mag switches mag1 off on the attitude component and leaves the navigator alone."""
    fdir = FdirManager.from_params(ParamStore(), check_rate_hz=100.0)
    fdir.register_sensor("mag1", 0.02, 0.0)
    navigator, attitude = _Switch(), _Switch()
    dispatch = RecoveryDispatch(EventLog(), navigator, _Phase(), ("imu1", "imu2", "mag1"), attitude)
    dispatch.handle(30.05, fdir.report(Fault("HB_TIMEOUT", "heartbeat", "mag1", 30.05, "mag1 silent")))
    assert attitude.calls == [("mag1", False)] and navigator.calls == []


class _Solution:
    """The navigation solution's fields the attitude component reads (not GPS-aided: no compensation)."""

    def __init__(self, primary_imu: int) -> None:
        self.primary_imu, self.initialised, self.aiding = primary_imu, False, ()


def test_after_a_failover_the_attitude_filter_runs_on_the_new_primary_imu():
    """imu1 reads a 0.5 rad/s yaw rate, imu2 none: while the navigator's primary is imu1 the estimate's
    yaw rate is 0.5 rad/s, once it is imu2 (FDIR's failover) the estimate takes imu2's 0 on the next tick."""
    comp, inputs, _ = _component(ParamStore())
    comp.nav.solution = _Solution(1)

    def step(k):
        inputs.latest = FswInputs(k * DT_S, sensors=SensorFrames(imu=(_imu(1, k, (0.0, 0.0, 0.5)),
                                                                      _imu(2, k, (0.0, 0.0, 0.0)))))
        comp.run(k * DT_S)
        return comp.out.estimate.rate_rps[2]

    assert step(0) == pytest.approx(0.5, abs=1e-6)
    comp.nav.solution = _Solution(2)
    assert step(1) == pytest.approx(0.0, abs=1e-6)


# ----------------------------------------------------------------------------- the magnetometer field check

WMM_ZURICH_ENU_GAUSS = (0.01334, 0.21523, -0.43290)   # the simulated field (simhost/sensors/mag.py)
MAG_SIGMA_GAUSS = 0.004                                # its white noise per axis (SIM_MAG_RND)


def _field_in_body(q, field_enu=WMM_ZURICH_ENU_GAUSS):
    return quat.rotate_inverse(q, field_enu)


def test_the_earths_field_passes_the_field_check_at_any_attitude():
    """The WMM field at home with noise and a calibrated hard-iron residual (0.005 gauss per axis), seen at
    500 random attitudes with the true up: no frame fails, the strength and inclination tests being
    independent of the attitude (the dip is measured against the world up in body)."""
    rng = np.random.default_rng(4)
    check = MagFieldCheck(MagCheckConfig.from_params(ParamStore()))
    bias = tuple(rng.normal(0.0, 0.005, 3))
    for k in range(500):
        q = quat.normalize(tuple(rng.normal(0.0, 1.0, 4)))
        m = tuple(b + f + n for b, f, n in zip(bias, _field_in_body(q), rng.normal(0.0, MAG_SIGMA_GAUSS, 3)))
        assert check.failure(m, quat.world_z_in_body(q)) is None
        assert check.book(k * 0.02, MagSample(1, k * 0.02, k, m), quat.world_z_in_body(q)) is None


@pytest.mark.parametrize("field, fault_id", [
    ((0.9, 0.2, -0.9), MAG_STRENGTH_FAULT_ID),           # 1.3 gauss: a disturbance or garbage
    ((0.0, 0.0, 0.0), MAG_STRENGTH_FAULT_ID),            # a dead sensor reading zero
    ((0.48, 0.0, -0.05), MAG_INCLINATION_FAULT_ID),      # the right size, nearly horizontal (6° dip)
    ((0.0, 0.0, 0.484), MAG_INCLINATION_FAULT_ID),       # the right size, pointing up
])
def test_a_field_of_the_wrong_size_or_dip_is_a_fault_at_the_fifth_frame(field, fault_id):
    """A level quad (up = body z) sees a wrong field: the first MAG_CHECK_SAMPLES − 1 frames raise nothing,
    the MAG_CHECK_SAMPLES-th raises the fault of the failing test on mag1, under the kalman detector; later
    frames raise nothing more (one fault per instance)."""
    check = MagFieldCheck(MagCheckConfig.from_params(ParamStore()))
    up = (0.0, 0.0, 1.0)
    faults = [check.book(k * 0.02, MagSample(1, k * 0.02, k, field), up) for k in range(3 * MAG_CHECK_SAMPLES)]
    assert faults[:MAG_CHECK_SAMPLES - 1] == [None] * (MAG_CHECK_SAMPLES - 1)
    fault = faults[MAG_CHECK_SAMPLES - 1]
    assert (fault.fault_id, fault.detector, fault.source) == (fault_id, "kalman", "mag1")
    assert fault.t_s == pytest.approx((MAG_CHECK_SAMPLES - 1) * 0.02)
    assert all(f is None for f in faults[MAG_CHECK_SAMPLES:])


def test_a_wrong_frame_between_good_ones_is_not_a_fault_and_instances_count_apart():
    """Four bad frames, a good one, four bad: the run of failures restarts, no fault. mag2's bad frames do
    not add to mag1's count."""
    check = MagFieldCheck(MagCheckConfig.from_params(ParamStore()))
    up, bad, good = (0.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.2, 0.0, -0.44)
    pattern = [bad] * (MAG_CHECK_SAMPLES - 1) + [good] + [bad] * (MAG_CHECK_SAMPLES - 1)
    assert all(check.book(k * 0.02, MagSample(1, k * 0.02, k, m), up) is None for k, m in enumerate(pattern))
    assert all(check.book(k * 0.02, MagSample(2, k * 0.02, k, bad), up) is None
               for k in range(MAG_CHECK_SAMPLES - 1))


def test_the_field_check_takes_its_reference_and_tolerances_from_the_parameter_table():
    """ATT_MAG_STR, EKF2_MAG_CHK_STR, ATT_MAG_INCL and EKF2_MAG_CHK_INC become the check's settings (SI)."""
    p = ParamStore()
    p.set("ATT_MAG_STR", 0.55)
    p.set("EKF2_MAG_CHK_STR", 0.1)
    p.set("ATT_MAG_INCL", 60.0)
    p.set("EKF2_MAG_CHK_INC", 10.0)
    c = MagCheckConfig.from_params(p)
    assert (c.strength_gauss, c.strength_tol_gauss) == (0.55, 0.1)
    assert (c.inclination_rad, c.inclination_tol_rad) == (pytest.approx(math.radians(60.0)),
                                                          pytest.approx(math.radians(10.0)))
    assert MagFieldCheck(c).failure((0.0, 0.275, -0.476), (0.0, 0.0, 1.0)) is None    # 0.55 gauss at 60°


def test_the_attitude_component_reports_a_garbage_magnetometer_and_fdir_isolates_it():
    """Through EstimateAttitude and a real FdirManager: mag1's field turns to 1.5 gauss at frame 100; the first
    report is MAG_STRENGTH on mag1 at its fifth bad frame, answered by the mag rule (no other magnetometer):
    ISOLATE mag."""
    comp, inputs, reports = _component(ParamStore())
    for k in range(200):
        field = FIELD_FLU if k < 100 else (1.0, 1.0, -0.5)
        frames = SensorFrames(imu=(_imu(1, k, (1e-4 * math.sin(k), 2e-4, -1e-4)),),
                              mag=(MagSample(1, k * DT_S, k, field),))
        inputs.latest = FswInputs(k * DT_S, sensors=frames)
        comp.run(k * DT_S)
    decisions = [d for r in reports.reports for d in r.decisions]
    assert (decisions[0].fault.fault_id, decisions[0].fault.source) == (MAG_STRENGTH_FAULT_ID, "mag1")
    assert decisions[0].fault.t_s == pytest.approx((100 + MAG_CHECK_SAMPLES - 1) * DT_S)
    assert decisions[0].actions == (RecoveryAction(ActionKind.ISOLATE, "mag"),)
    # This sink records and does not isolate, so the garbage goes on being fused: the heading test fails too,
    # later, and is the only other fault (on the flight, the isolation stops both).
    assert [(d.fault.fault_id, d.fault.source) for d in decisions[1:]] == [("NIS_MAG_HDG", "mag1")]
