"""With every accelerometer garbage the navigator stops predicting with them and coasts on GPS and baro.

Found by hil_tests/test_swarm_faults.py (issue 8): ``v1/accel:garbage:0@20`` (both IMUs) was never
detected as an IMU fault; the garbage prediction made both GPS lanes' innovations fail, FDIR isolated
the GPS and then the baro, and v1's SAFE_MODE descent flew on the garbage IMU alone (1.7 km up).
Now an IMU whose specific force exceeds EKF_IMU_ACC_MAX in 5 of its last 10 samples is reported
(an ``imu<i>:acc`` innovation of infinite NIS, which FDIR latches at once), the navigator stops
using it, takes back its inputs since its first out-of-range sample, and predicts on zero
acceleration with the process noise EKF_CST_ACC_NSD, fused with the GPS and the baro.
"""
from __future__ import annotations

import math

import numpy as np

from fsw.estimation.navigator import Navigator, NavigatorConfig
from fsw.estimation.params import PARAMS
from fsw.fdir.kalman import KalmanConfig as DetectorConfig
from fsw.fdir.kalman import KalmanDetector
from fsw.fdir.params import PARAMS as FDIR_PARAMS
from fsw.interface import BaroSample, GpsFix, ImuSample, SensorFrames

DT_S = 0.01
GARBAGE_AT_S = 3.0
G = 9.80665
FULL_SCALE_MPS2 = 16 * G


def fly(duration_s: float, seed: int = 1):
    """A vehicle moving east at 2 m/s at 10 m, both IMUs garbage (uniform ±16 g per axis) from
    GARBAGE_AT_S, two honest GPS at 10 Hz and a baro at 50 Hz; the solutions, the truths and the
    innovations, with FDIR's windowed NIS detector run on them."""
    params = {p.name: p.default for p in PARAMS}
    nav = Navigator(NavigatorConfig.from_params(params))
    detector = KalmanDetector(DetectorConfig.from_params({p.name: p.default for p in FDIR_PARAMS}))
    rng = np.random.default_rng(seed)
    out, faults = [], []
    for k in range(1, int(duration_s / DT_S) + 1):
        t = k * DT_S
        pos, vel = np.array([2.0 * t, 0.0, 10.0]), np.array([2.0, 0.0, 0.0])
        imu = []
        for inst in (1, 2):
            if t >= GARBAGE_AT_S:
                f = tuple(rng.uniform(-FULL_SCALE_MPS2, FULL_SCALE_MPS2, 3))
            else:
                f = tuple(np.array([0.0, 0.0, G]) + 0.05 * rng.standard_normal(3))
            imu.append(ImuSample(inst, t, k, f, (0.0, 0.0, 0.0)))
        gps = tuple(GpsFix(inst, t, k // 10, tuple(pos + 0.3 * rng.standard_normal(3)),
                           tuple(vel + 0.05 * rng.standard_normal(3)), 3, 12, 0.8, 1.2, 0.07)
                    for inst in (1, 2)) if k % 10 == 0 else ()
        baro = (BaroSample(1, t, k // 2, float(pos[2] + 0.3 * rng.standard_normal())),) if k % 2 == 0 else ()
        sol = nav.step(t, SensorFrames(tuple(imu), gps, baro))
        for inn in sol.innovations:
            fault = detector.update(inn.source, t, inn.nis, inn.dof)
            if fault is not None:
                faults.append(fault)
                if fault.source.startswith("imu"):
                    nav.enable(fault.source, False)   # FDIR's isolation
        out.append((t, sol, pos, vel))
    return out, faults


def test_garbage_accelerometers_are_reported_and_the_estimate_coasts_on_gps_and_baro():
    """Both IMUs are reported (NIS_IMU_ACC) within 0.1 s; no GPS or baro channel fails; for 10 s
    after the fault the estimate stays within 1 m and 0.5 m/s of the truth, on no IMU."""
    flight, faults = fly(GARBAGE_AT_S + 10.0)
    imu_faults = [f for f in faults if f.fault_id == "NIS_IMU_ACC"]
    assert sorted(f.source for f in imu_faults) == ["imu1", "imu2"], faults
    assert all(f.t_s - GARBAGE_AT_S <= 0.1 for f in imu_faults), imu_faults
    assert [f for f in faults if not f.source.startswith("imu")] == []
    after = [(sol, pos, vel) for t, sol, pos, vel in flight if t >= GARBAGE_AT_S + 0.1]
    assert all(sol.primary_imu is None for sol, _, _ in after)
    pos_err = max(float(np.linalg.norm(sol.pos_m - pos)) for sol, pos, _ in after)
    vel_err = max(float(np.linalg.norm(sol.vel_mps - vel)) for sol, _, vel in after)
    assert pos_err < 1.0 and vel_err < 0.5, (pos_err, vel_err)


def test_a_single_out_of_range_sample_is_not_a_fault():
    """Fewer than 5 of 10 samples beyond EKF_IMU_ACC_MAX (a kinematic plant's velocity step shows
    two of ≈ 16 g) are used as they are and report nothing."""
    nav = Navigator(NavigatorConfig.from_params({p.name: p.default for p in PARAMS}))
    for k in range(1, 50):
        f = (160.0, 0.0, G) if k in (20, 22) else (0.0, 0.0, G)
        sol = nav.step(k * DT_S, SensorFrames((ImuSample(1, k * DT_S, k, f, (0.0, 0.0, 0.0)),), (), ()))
        assert not any(inn.source.startswith("imu") for inn in sol.innovations)
    assert math.isfinite(nav.config.imu_accel_max_mps2)
