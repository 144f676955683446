"""The seed's scenarios flown in the loop: debris3d (the flagship) and corridor2d."""

import json

import numpy as np
import pytest

from harness import golden_summary
from simhost.cli import main
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary, without_wall_clock


@pytest.fixture(scope="module")
def debris3d():
    rec = LockstepRunner(load_scenario("scenarios/debris3d.toml")).run()
    return rec, build_summary(rec)


def test_debris3d_flies_its_golden_summary(debris3d):
    """The flagship at seed 1 in memory flies tests/golden/debris3d_seed1_memory.json bit for bit (less the
    wall-clock fields). Checked here, on the flight the other tests read, rather than by flying it again in
    tests/test_golden_memory.py."""
    _, s = debris3d
    assert without_wall_clock(json.loads(json.dumps(s))) == golden_summary("debris3d_seed1_memory")


def test_debris3d_wedge_threads_the_field(debris3d):
    """All 7 vehicles reach the 5th waypoint with no collision and more than 0.5 m between any two."""
    _, s = debris3d
    assert s["passed"], [c for c in s["checks"] if not c["passed"]]
    assert len(s["vehicles"]) == 7
    assert all(v["waypoints_reached"] == v["waypoints_total"] == 5 for v in s["vehicles"])
    assert all(v["collisions"] == 0 for v in s["vehicles"])
    assert s["swarm"]["min_separation_m"] > 0.5
    assert all(v["min_obstacle_clearance_m"] > 0 for v in s["vehicles"])
    assert 0 < s["swarm"]["formation_rms_error_m"] < 0.5


def test_debris3d_obstacles_are_close_enough_to_matter(debris3d):
    """The debris is a test, not scenery: some vehicle passes within 1 m of some obstacle's surface."""
    _, s = debris3d
    assert min(v["min_obstacle_clearance_m"] for v in s["vehicles"]) < 1.0


# make test flies seeds 1 and 7 in the golden summaries, which pass (a third wind was the suite's 10 minutes);
# make campaign seeds 2 to 5.
@pytest.mark.parametrize("seed", [pytest.param(seed, marks=pytest.mark.campaign) for seed in (2, 3, 4, 5)])
def test_debris3d_passes_in_other_winds(seed):
    """The flagship is not tuned to one seed: it passes in the winds of other seeds too."""
    s = build_summary(LockstepRunner(load_scenario("scenarios/debris3d.toml"), seed=seed).run())
    assert s["passed"], [c for c in s["checks"] if not c["passed"]]


def test_corridor2d_reaches_its_goal_without_contact():
    """One drone on pure velocity commands reaches the goal with no wall or obstacle contact."""
    s = build_summary(LockstepRunner(load_scenario("scenarios/corridor2d.toml")).run())
    assert s["passed"], [c for c in s["checks"] if not c["passed"]]
    v = s["vehicles"][0]
    assert v["waypoints_reached"] == 1 and v["collisions"] == 0
    assert v["min_wall_clearance_m"] > 0 and v["min_obstacle_clearance_m"] > 0


# Same seed, same summary, bit for bit: the golden summaries (tests/test_golden_memory.py) fly each seed in a
# fresh process against the stored file, a stronger check than two runs in one process.
def test_another_seed_gives_other_wind(debris3d):
    """A different seed draws a different wind history (and so a different flight): its first 5 s suffice."""
    rec1, _ = debris3d
    other = LockstepRunner(load_scenario("scenarios/debris3d.toml"), seed=99)
    other.start()
    while other.step() and other.t_s < 5.0:
        pass
    rec2 = other.finish()
    n = min(rec1.n, rec2.n)
    assert not np.allclose(rec1["wind_mps"][:n], rec2["wind_mps"][:n])
    assert not np.allclose(rec1["pos_m"][:n], rec2["pos_m"][:n])


def test_wind_realises_its_sigma_in_the_loop(debris3d):
    """The wind the plant felt in debris3d has the set σ = 2 m/s (within sampling error of ~50 s × 21 axes)."""
    rec, _ = debris3d
    assert np.std(rec["wind_mps"]) == pytest.approx(2.0, rel=0.35)


def test_cli_exit_codes(tmp_path, capsys):
    """Exit 0 when the checks pass, 1 when one fails, 2 on bad input with file, key and reason."""
    assert main(["run", "scenarios/corridor2d.toml", "--quiet"]) == 0
    strict = tmp_path / "strict.toml"
    strict.write_text(open("scenarios/corridor2d.toml").read().replace(
        'metric = "goal_distance_m"\nop = "<="\nlimit = 0.6', 'metric = "goal_distance_m"\nop = "<="\nlimit = 0.0001'))
    assert main(["run", str(strict), "--quiet"]) == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(open("scenarios/corridor2d.toml").read().replace("radius_m = 0.25", "radius_m = -1"))
    assert main(["run", str(bad), "--quiet"]) == 2
    assert f"{bad}: vehicle.radius_m:" in capsys.readouterr().err
    assert main(["run", "scenarios/corridor2d.toml", "--plot", "x.svg"]) == 2
    assert main(["fly"]) == 2


def test_plot_is_written(tmp_path):
    """--plot writes a PNG figure."""
    out = tmp_path / "fig.png"
    assert main(["run", "scenarios/corridor2d.toml", "--quiet", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
