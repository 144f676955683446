"""The 6-DOF quad X flown in the loop: mission_6dof (rigid-body plant, four motors, the flight software's
attitude estimation, attitude and rate loops and mixer) through every flight phase, in lockstep in memory.

Same seed, same summary, bit for bit: its golden summaries (tests/golden/mission_6dof_seed{1,7}_memory.json,
checked by tests/test_golden_memory.py in a fresh process). ``make test`` flies the nominal mission at seeds 2–4
for false alarms (seeds 1 and 7 are the golden flights, which raise nothing either; three, for the suite's 10
minutes); ``make campaign`` at twenty (issue 9's figure), and campaigns/nominal.toml a hundred.
"""
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary

SCENARIO = "scenarios/mission_6dof.toml"
PHASES = ["IDLE", "PRE_ARM", "ARMED", "TAKEOFF", "CRUISE", "WAYPOINT_TRACK", "RETURN_TO_HOME", "LAND", "IDLE"]
SEEDS = {"smoke": range(2, 5), "campaign": range(1, 21)}


@pytest.fixture(scope="module")
def flight():
    record = LockstepRunner(load_scenario(SCENARIO)).run()
    return record, build_summary(record)


def _tilt_deg(q: np.ndarray) -> np.ndarray:
    """The angle between body z and world up (deg) of unit quaternions (w, x, y, z), body FLU → world ENU."""
    x, y = q[..., 1], q[..., 2]
    return np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))


def test_mission_6dof_flies_every_phase_and_touches_down_softly(flight):
    """IDLE → PRE_ARM → ARMED → TAKEOFF → CRUISE → WAYPOINT_TRACK → RETURN_TO_HOME → LAND → IDLE, all four
    waypoints, every check passing, no fault, no crash, and a touchdown under 1 m/s (issue 9)."""
    _, s = flight
    v = s["vehicles"][0]
    assert s["passed"], [c for c in s["checks"] if not c["passed"]]
    assert v["states"] == PHASES
    assert v["waypoints_reached"] == v["waypoints_total"] == 4
    assert v["faults"] == [] and v["crashes"] == []
    assert v["last_touchdown_speed_mps"] < 1.0


def test_the_quad_tilts_to_fly_and_stays_within_its_tilt_limit(flight):
    """The rigid body really flies on its attitude: cruising in 2 m/s gusts it tilts by several degrees, and
    never beyond MPC_TILTMAX_AIR (45°) plus the attitude loop's overshoot allowance (10 %)."""
    record, _ = flight
    tilt = _tilt_deg(record["attitude_q"][:, 0])
    assert tilt.max() > 5.0
    assert tilt.max() < 45.0 * 1.10


def test_the_quads_rotors_hover_at_the_speed_its_weight_needs(flight):
    """Mid-flight the four rotors' mean squared speed carries the weight: Σ k_f·ω² ≈ m·g within the gusts'
    and manoeuvres' share (±25 %), averaged over the cruise."""
    from simhost.dynamics.quadx import GRAVITY_MPS2, QuadParams
    record, _ = flight
    quad = QuadParams()
    t = record.times
    cruise = (t > 15.0) & (t < 35.0)
    thrust_n = quad.k_f * (record["rotor_speed_rps"][cruise, 0] ** 2).sum(axis=1)
    assert thrust_n.mean() == pytest.approx(quad.mass_kg * GRAVITY_MPS2, rel=0.25)


def _fly(seed: int) -> dict:
    s = build_summary(LockstepRunner(load_scenario(SCENARIO), seed=seed).run())
    v = s["vehicles"][0]
    return {"seed": seed, "passed": s["passed"], "faults": v["faults"], "nis": v["max_nis_ratio"],
            "touchdown_mps": v["last_touchdown_speed_mps"], "final": v["final_state"]}


@pytest.mark.parametrize("tier", ["smoke", pytest.param("campaign", marks=pytest.mark.campaign)])
def test_nominal_mission_6dof_raises_no_fault(tier):
    """Seeds 2–4 (1–20 in the campaign): no fault of any detector, every check passing, back in IDLE, and
    every windowed NIS under its threshold."""
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        runs = list(pool.map(_fly, SEEDS[tier]))
    worst = max(runs, key=lambda r: r["nis"])
    print(f"\nlargest windowed NIS / threshold over {len(runs)} flights: {worst['nis']:.3f} (seed {worst['seed']});"
          f" touchdowns {min(r['touchdown_mps'] for r in runs):.2f}-{max(r['touchdown_mps'] for r in runs):.2f} m/s")
    assert [(r["seed"], r["faults"]) for r in runs if r["faults"]] == []
    assert all(r["passed"] and r["final"] == "IDLE" for r in runs)
    assert worst["nis"] < 1.0
