"""The ESC failsafe in the loop: a hung 100 Hz rate group (it runs ``mode`` and ``actuate``) leaves the
flight software re-sending its last actuator command; the ESCs see its freshness sequence stop and cut
the motors ESC_TIMEOUT_S later, so the vehicle falls where it was instead of flying the stale thrust off.

Flown in memory and over the CAN lockstep (where the sequence is ACT_CMD's 4-bit counter).
"""
import numpy as np
import pytest

from simhost.dynamics.esc import ESC_TIMEOUT_S
from simhost.faults import parse_fault
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario

SCENARIO = "scenarios/mission_single.toml"
HANG_AT_S = 30.0
FLY_UNTIL_S = 36.0            # the fall from cruise altitude is over within ~2 s of the cut
MAX_DRIFT_M = 15.0            # horizontal distance flown from the hang to the ground; without the ESC: km


def fly_hung(bus: str):
    runner = LockstepRunner(load_scenario(SCENARIO), extra_faults=[parse_fault(f"task:hang:100@{HANG_AT_S:g}")],
                            bus=bus)
    runner.start()
    try:
        while runner.step() and runner.t_s < FLY_UNTIL_S:
            pass
    except BaseException:
        runner.close()
        raise
    return runner.finish()


@pytest.mark.parametrize("bus", ["direct", "virtual"])
def test_hung_100hz_group_the_escs_cut_and_the_vehicle_falls(bus):
    """WDG_MISSED latches within 1 s of the hang; the ESC times out exactly ESC_TIMEOUT_S after the
    last fresh set-point (the last 100 Hz cycle before the hang); the vehicle then hits the ground
    (impact speed recorded, > 1 m/s: it fell, it did not land) within a bounded horizontal distance."""
    record = fly_hung(bus)
    wdg = [e for e in record.events_of("fault", "fsw") if e.detail == "WDG_MISSED" or
           (e.data or {}).get("fault_id") == "WDG_MISSED"]
    assert wdg and HANG_AT_S <= wdg[0].t_s <= HANG_AT_S + 1.0, [e.detail for e in record.events_of("fault")]
    cuts = record.events_of("esc_timeout", "world")
    assert len(cuts) == 1, cuts
    last_fresh_s = cuts[0].data["last_fresh_s"]
    assert HANG_AT_S - 0.02 <= last_fresh_s < HANG_AT_S
    assert cuts[0].t_s == pytest.approx(last_fresh_s + ESC_TIMEOUT_S, abs=1e-6)
    contacts = [e for e in record.events_of("ground_contact", "world") if e.t_s > cuts[0].t_s]
    assert contacts and contacts[0].data["speed_mps"] > 1.0, contacts
    t = record.times
    pos = record["pos_m"][:, 0]
    at_hang = pos[np.searchsorted(t, HANG_AT_S)]
    at_ground = pos[np.searchsorted(t, contacts[0].t_s)]
    assert at_ground[2] == pytest.approx(0.0, abs=0.5)
    assert np.linalg.norm(at_ground[:2] - at_hang[:2]) < MAX_DRIFT_M
    after = pos[np.searchsorted(t, contacts[0].t_s):]
    assert np.max(np.linalg.norm(after[:, :2] - at_hang[:2], axis=1)) < MAX_DRIFT_M
