"""The summary's wall-clock fields: named once (simhost.sinks.summary.WALL_CLOCK_FIELDS), named in the
README, stripped by one helper, and never asserted on by a lockstep test (timing belongs in benchmarks).
Also the table's header when a run has no real-time figure."""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from simhost.sinks.summary import WALL_CLOCK_FIELDS, format_table, without_wall_clock

ROOT = Path(__file__).resolve().parents[1]
# Wall-clock runs, whose pacing is the behaviour under test: they may assert on wall-clock figures.
WALL_CLOCK_TESTS = {"hil_tests/test_free_running.py"}


def _test_files() -> list[Path]:
    return sorted([*ROOT.glob("tests/test_*.py"), *ROOT.glob("hil_tests/test_*.py")])


def test_the_readme_names_every_wall_clock_field():
    """The README's determinism statement lists exactly WALL_CLOCK_FIELDS."""
    text = " ".join(ROOT.joinpath("README.md").read_text(encoding="utf-8").split())
    match = re.search(r"apart from its wall-clock fields: ([^.]*)\.", text)
    assert match, "README.md: no sentence 'apart from its wall-clock fields: ...'"
    assert re.findall(r"`([^`]+)`", match.group(1)) == list(WALL_CLOCK_FIELDS)


def test_wall_clock_fields_include_every_host_timed_figure():
    """rate_group_max_time_s (each rate group's longest cycle, timed on the host) is wall clock, as are
    the free-running and serve pacing reports, beside wall_time_s and realtime_factor."""
    assert set(WALL_CLOCK_FIELDS) == {"wall_time_s", "realtime_factor", "rate_group_max_time_s",
                                      "free_running", "serve"}


def test_without_wall_clock_strips_exactly_the_list():
    """The helper drops every wall-clock field present (serve only exists under fsil serve) and keeps the rest."""
    summary = {key: 1.0 for key in WALL_CLOCK_FIELDS if key != "serve"}
    summary.update(scenario="x", seed=1, vehicles=[{"scheduler": {"rg_100hz": {"cycles": 3, "slips": 0}}}])
    stripped = without_wall_clock(summary)
    assert stripped == {"scenario": "x", "seed": 1, "vehicles": summary["vehicles"]}
    assert "wall_time_s" in summary                     # a copy: the summary itself is kept whole


def test_no_test_strips_wall_clock_fields_by_itself():
    """Determinism checks strip through without_wall_clock, not their own loop over the fields."""
    strippers = [str(p.relative_to(ROOT)) for p in [*_test_files(), *ROOT.glob("hil_tests/*.py"),
                                                      *ROOT.glob("tests/golden/*.py")]
                 if "in WALL_CLOCK_FIELDS" in p.read_text(encoding="utf-8") and p.name != Path(__file__).name]
    assert strippers == []


def _wall_clock_asserts(path: Path) -> list[str]:
    """Every assert in ``path`` that reads a wall-clock field by name (``summary["realtime_factor"]``)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.Assert):
            continue
        for sub in ast.walk(node.test):
            if (isinstance(sub, ast.Subscript) and isinstance(sub.slice, ast.Constant)
                    and sub.slice.value in WALL_CLOCK_FIELDS):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: {sub.slice.value}")
    return found


def test_lockstep_tests_assert_no_wall_clock_figure():
    """A lockstep test asserts physics and logic, not how fast the host ran it (that is a benchmark)."""
    found = [hit for path in _test_files() if str(path.relative_to(ROOT)) not in WALL_CLOCK_TESTS
             for hit in _wall_clock_asserts(path)]
    assert found == []


def _summary(realtime_factor: float | None, wall_time_s: float) -> dict:
    return {"scenario": "mission_single", "seed": 1, "sim_time_s": 58.15, "wall_time_s": wall_time_s,
            "realtime_factor": realtime_factor, "checks": [], "vehicles": [],
            "swarm": {"min_separation_m": None, "formation_rms_error_m": None}, "passed": True}


@pytest.mark.parametrize("realtime_factor, wall_time_s", [(None, 0.0), (0.0, 0.0)])
def test_table_header_without_a_realtime_figure_keeps_the_run_facts(realtime_factor, wall_time_s):
    """No real-time factor (no wall time measured): only the real-time part goes, the header stays."""
    header = format_table(_summary(realtime_factor, wall_time_s)).splitlines()[0]
    assert header == "scenario mission_single  seed 1  sim 58.15 s  wall 0.00 s"


def test_table_header_with_a_realtime_figure():
    """With one, the header ends with it."""
    header = format_table(_summary(23.26, 2.5)).splitlines()[0]
    assert header == "scenario mission_single  seed 1  sim 58.15 s  wall 2.50 s  realtime x23.3"
