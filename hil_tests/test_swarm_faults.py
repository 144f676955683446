"""One broken vehicle in a swarm: the swarm campaign (campaigns/swarm.toml) as pytest cases, over the campaign engine.

The campaign breaks vehicle 1 of debris3d (seven point masses in a wedge through the debris, in gusts) with each
fault class the point mass has, at 20 s, and each run must end as the fault catalogue derives from the recovery
policy (``expect = "catalog"``: the broken vehicle's detector, latency bound, recovery and final phase) with
``others_complete`` (every other vehicle reaches every waypoint with no collision or crash during its mission and
never enters SAFE_MODE). The campaign file is the one place that says what flies and how it is shortened (the
mission cut to three waypoints, each run ended once every vehicle is decided: ``simhost.case.Case``), and the
engine the one thing that flies and judges it (``simhost.campaign``), so this file restates neither: each test
flies its cases with :func:`~simhost.campaign.engine.run_campaign` and asserts that every run PASSed.

Why both exist: ``make campaign`` flies the whole campaign with ``fsil campaign campaigns/swarm.toml`` (its table,
report and JUnit file); ``make test`` flies the smoke tier here (:data:`SMOKE`, one class per defect the matrix
found, two flights), and ``pytest -m campaign hil_tests/test_swarm_faults.py`` any other class, one
test each, for whoever wants the swarm's classes as pytest cases.

Found (issue 8, fixed): the others collided in the wedge while v1 descended in SAFE_MODE still in their consensus
graph (formation membership on the radio); a hung 100 Hz group flew its last thrust command away (the ESCs'
signal-loss failsafe). Found here (issue 11, fixed): a follower whose radio died held where it was for the rest of
the flight (now it returns home once its leader has been silent for FORM_LDR_TOUT); the catalogue expected a
swarm mission to end in WAYPOINT_TRACK where it ends returning home (the scenarios' missions end in a return).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from simhost.campaign.engine import Options, run_campaign
from simhost.campaign.executors import LocalPool
from simhost.campaign.loader import load_campaign

SWARM = load_campaign(Path(__file__).resolve().parents[1] / "campaigns" / "swarm.toml")
CLASSES = [c.row["entry"] for c in SWARM.cases]
NAMES = {c.row["entry"]: c.name for c in SWARM.cases}

# make test flies these (two debris3d flights of 40 s simulated, at once): a silent vehicle on a 50 Hz tick
# (defect 1 of issue 8) and a SAFE_MODE vehicle still on the radio (formation membership). No healthy IMU (coast on
# GPS and baro), SAFE_MODE's descent off the debris and the follower that lost its radio (its formation link): make
# campaign, with every other class (the suite's 10 minutes).
SMOKE = ("task hang 50 Hz", "gps off both")
SMOKE_ENTRIES = {c.row["entry"] for c in SWARM.cases if c.name.split("/")[1].split("@")[0] in SMOKE}


def _params():
    return [pytest.param(entry, id=NAMES[entry].split("/")[1].split("@")[0].replace(" ", "_"),
                         marks=[] if entry in SMOKE_ENTRIES else [pytest.mark.campaign]) for entry in CLASSES]


@pytest.fixture(scope="module")
def rows(request, tmp_path_factory) -> dict[str, dict]:
    """The result rows of the classes selected in this session (the smoke tier in make test), flown once for the
    module on two local workers."""
    selected = {item.callspec.params["entry"] for item in request.session.items
                if item.module is request.module and hasattr(item, "callspec") and "entry" in item.callspec.params}
    cases = [c for c in SWARM.cases if c.row["entry"] in selected]
    home = tmp_path_factory.mktemp("swarm")
    result = run_campaign(dataclasses.replace(SWARM, cases=cases), LocalPool(2), Options(db=home / "results.sqlite"))
    assert len(result.rows) == len(cases)
    return {r["case"]["entry"]: r for r in result.rows}


def test_smoke_tier_names_shipped_classes():
    """Every smoke class is a class of the campaign file (a renamed entry would silently drop out of make test)."""
    assert len(SMOKE_ENTRIES) == len(SMOKE)


@pytest.mark.parametrize("entry", _params())
def test_the_broken_vehicle_ends_as_expected_and_the_others_complete(rows, entry):
    """v1 ends as the catalogue derives from the policy (detector, latency bound, recovery, final phase); the six
    others reach every waypoint with no collision, no crash and no SAFE_MODE (the failures say what differed)."""
    row = rows[entry]
    assert (row["name"], row["outcome"], row["failures"]) == (row["name"], "PASS", [])
    assert row["summary"]["faults_injected"][0]["vehicle"] == 1
