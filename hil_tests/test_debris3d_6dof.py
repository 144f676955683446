"""The flagship on rigid bodies: debris3d_6dof (issue 9), the seed's seven-drone wedge, obstacles and waypoints
flown by 6-DOF quads (rigid-body plant, four motors, the flight software's attitude chain), in lockstep in memory.

Acceptance (issue 9): every vehicle reaches all five waypoints with no collision, more than 0.5 m between any two
vehicles, and no fault. One flight at seed 1 (about 35 s of wall time), shared by the tests of this module; the
other seeds checked by hand are in the scenario's header.
"""
import numpy as np
import pytest

from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary

# The seven 6-DOF quads through the debris fly about 60 s simulated (~50 s of a core): the campaign tier's
# (make campaign), so that make test keeps under 10 minutes on two cores.
pytestmark = pytest.mark.campaign

SCENARIO = "scenarios/debris3d_6dof.toml"


@pytest.fixture(scope="module")
def flight():
    record = LockstepRunner(load_scenario(SCENARIO), seed=1).run()
    return record, build_summary(record)


def test_debris3d_6dof_wedge_reaches_every_waypoint(flight):
    """All seven quads reach the 5th (last) waypoint."""
    _, s = flight
    assert len(s["vehicles"]) == 7
    assert [v["waypoints_reached"] for v in s["vehicles"]] == [5] * 7
    assert all(v["waypoints_total"] == 5 for v in s["vehicles"])


def test_debris3d_6dof_no_collision_and_separation_above_half_a_metre(flight):
    """No vehicle touches another or an obstacle, and the closest two vehicles stay more than 0.5 m apart
    (centre to centre) over the whole flight."""
    _, s = flight
    assert all(v["collisions"] == 0 for v in s["vehicles"])
    assert all(v["crashes"] == [] for v in s["vehicles"])
    assert s["swarm"]["min_separation_m"] > 0.5
    assert all(v["min_obstacle_clearance_m"] > 0 for v in s["vehicles"])


def test_debris3d_6dof_raises_no_fault(flight):
    """No detector fires on any vehicle: no radio neighbour falls silent (the wedge stays within radio range),
    no GPS innovation test fails (the attitude estimate holds through the manoeuvres), and every check of the
    scenario passes, the formation RMS error within 0.5 m among them."""
    _, s = flight
    assert [(v["id"], v["faults"]) for v in s["vehicles"] if v["faults"]] == []
    assert all(v["max_nis_ratio"] < 1.0 for v in s["vehicles"])
    assert s["passed"], [c for c in s["checks"] if not c["passed"]]


def test_debris3d_6dof_quads_fly_on_their_attitude(flight):
    """The rigid bodies really fly the wedge by tilting: every quad leans by more than 5° at some point, and none
    beyond the scenario's MPC_TILTMAX_AIR (30°) plus the attitude loop's overshoot allowance (10 %)."""
    record, _ = flight
    q = record["attitude_q"]
    tilt_deg = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2), -1.0, 1.0)))
    tilt_max_deg = record.scenario.params["MPC_TILTMAX_AIR"]
    assert tilt_max_deg == 30.0
    assert (tilt_deg.max(axis=0) > 5.0).all()
    assert tilt_deg.max() < tilt_max_deg * 1.10
