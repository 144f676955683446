"""The land detector (fsw/guidance/land.py): the velocity, thrust and trigger-time conditions, and the 6-DOF
vehicle's rotation condition from the estimated body rates (LNDMC_ROT_MAX)."""
import math

import numpy as np

from fsw.guidance.land import LandDetector
from fsw.params import ParamStore

DT_S = 0.01
STILL = np.zeros(3)


def _airborne(p: ParamStore) -> LandDetector:
    detector = LandDetector(p)
    detector.update(0.0, np.array([0.0, 0.0, 1.0]), pushing_up=True, pushing_down=False)
    assert not detector.landed
    return detector


def _touchdown_time(detector: LandDetector, rates, seconds: float = 2.0) -> float | None:
    """Feed a still vehicle pushing down for ``seconds``; the time of touchdown (s) or None."""
    for k in range(1, round(seconds / DT_S) + 1):
        rate = rates(k * DT_S) if callable(rates) else rates
        if detector.update(k * DT_S, STILL, pushing_up=False, pushing_down=True, rate_rps=rate):
            return k * DT_S
    return None


def test_a_still_vehicle_pushing_down_lands_after_the_trigger_time():
    """No attitude estimate (the point mass): still and pushing down from 0.01 s, landed LNDMC_TRIG_TIME later."""
    p = ParamStore()
    t = _touchdown_time(_airborne(p), None)
    assert t is not None and math.isclose(t - DT_S, p["LNDMC_TRIG_TIME"], abs_tol=1e-9)


def test_a_rotating_quad_is_not_landed_and_a_slowly_turning_one_is():
    """The estimated body rate just above LNDMC_ROT_MAX (20 deg/s) on every tick: never landed (a quad
    tipping over or spinning on the ground); just below it: landed after the trigger time, as without rates."""
    p = ParamStore()
    limit_rps = math.radians(p["LNDMC_ROT_MAX"])
    assert _touchdown_time(_airborne(p), (0.0, 1.01 * limit_rps / math.sqrt(2), 1.01 * limit_rps / math.sqrt(2))) is None
    t = _touchdown_time(_airborne(p), (0.99 * limit_rps, 0.0, 0.0))
    assert t is not None and math.isclose(t - DT_S, p["LNDMC_TRIG_TIME"], abs_tol=1e-9)


def test_a_rotation_spike_restarts_the_trigger_time():
    """A bounce (0.5 rad/s for one tick at 0.30 s) resets the timer: touchdown LNDMC_TRIG_TIME after the
    first still tick after it (0.31 s), not after the first one."""
    p = ParamStore()
    t = _touchdown_time(_airborne(p), lambda t: (0.5, 0.0, 0.0) if math.isclose(t, 0.30) else (0.0, 0.0, 0.0))
    assert t is not None and math.isclose(t, 0.31 + p["LNDMC_TRIG_TIME"], abs_tol=1e-9)
