"""False alarms: FDIR that trips on ordinary wind is worse than none.

50 nominal flights of mission_single, the wind (and every sensor's noise) varied by seed,
must raise zero faults. The test prints the largest windowed-NIS/threshold ratio any of
them reached, the margin the Kalman-innovation detector keeps. ``make test`` flies seeds 2–6 (seeds 1 and 7
are its golden flights, which raise nothing either; five, for the suite's 10 minutes); ``make campaign`` all
fifty, and campaigns/nominal.toml a hundred.
"""
import os
from concurrent.futures import ProcessPoolExecutor

import pytest

from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary

SEEDS = {"smoke": range(2, 7), "campaign": range(1, 51)}


def fly(seed: int) -> dict:
    s = build_summary(LockstepRunner(load_scenario("scenarios/mission_single.toml"), seed=seed).run())
    v = s["vehicles"][0]
    return {"seed": seed, "faults": v["faults"], "nis": v["max_nis_ratio"], "final": v["final_state"],
            "passed": s["passed"]}


@pytest.mark.parametrize("tier", ["smoke", pytest.param("campaign", marks=pytest.mark.campaign)])
def test_nominal_flights_raise_no_fault(tier):
    """Seeds 2–6 (1–50 in the campaign): no fault of any detector, every flight back on the ground in IDLE,
    every windowed NIS under its threshold."""
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        runs = list(pool.map(fly, SEEDS[tier]))
    worst = max(runs, key=lambda r: r["nis"])
    print(f"\nlargest windowed NIS / threshold over {len(runs)} flights: {worst['nis']:.3f} (seed {worst['seed']})")
    faulty = [(r["seed"], [f["fault_id"] + " " + f["source"] for f in r["faults"]]) for r in runs if r["faults"]]
    assert not faulty, faulty
    assert all(r["final"] == "IDLE" and r["passed"] for r in runs)
    assert worst["nis"] < 1.0
