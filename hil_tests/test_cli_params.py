"""`fsil run --param NAME=VALUE`: a launch parameter laid over the scenario's [fsw.params], checked first.

The behaviour used: a rate group that stops cycling for D seconds misses about D / period of its
deadlines, and the watchdog faults after FD_WDG_MISSES of them in a row (fsw.fdir.watchdog). A 0.3 s
hang of the 50 Hz group misses ~15: more than the default 3, fewer than 30.
"""
import json

import pytest

from harness import summary_without_wall_clock
from simhost.cli import main

SCENARIO = "scenarios/mission_single.toml"
SHORT_HANG = ["--fault", "task:hang:50@30+0.3"]


def _fly(tmp_path, name, *extra):
    out = tmp_path / f"{name}.json"
    status = main(["run", SCENARIO, "--quiet", "--json", str(out), *extra])
    return status, json.loads(out.read_text())


@pytest.mark.parametrize("text, reason", [
    ("FD_WDG_MISSES", "expected NAME=VALUE"),
    ("=3", "expected NAME=VALUE"),
    ("NO_SUCH_PARAM=1", "unknown parameter 'NO_SUCH_PARAM'"),
    ("FD_WDG_MISSES=2.5", "not a whole number"),
    ("FD_WDG_MISSES=1000", "outside [1, 100]"),
    ("EKF_IMU_TOUT=fast", "not a number"),
    ("EKF_IMU_TOUT=nan", "outside"),
])
def test_a_bad_param_is_refused_before_anything_flies(text, reason, tmp_path, capsys):
    """A malformed, unknown, non-integer INT32 or out-of-range --param: exit 2, the text and the reason
    on stderr, and no summary written (nothing flew)."""
    out = tmp_path / "never.json"
    assert main(["run", SCENARIO, "--quiet", "--json", str(out), "--param", text]) == 2
    err = capsys.readouterr().err
    assert f"--param {text}" in err and reason in err
    assert not out.exists()


def test_serve_refuses_a_bad_param_too(capsys):
    """`fsil serve --param` takes the same check: exit 2 with the reason."""
    assert main(["serve", SCENARIO, "--param", "FD_WDG_MISSES=0"]) == 2
    assert "outside [1, 100]" in capsys.readouterr().err


def test_the_watchdog_allowance_comes_from_the_command_line(tmp_path):
    """The same 0.3 s hang of rg_50hz: with the default FD_WDG_MISSES = 3 the watchdog latches WDG_MISSED
    and the flight ends in SAFE_MODE; with --param FD_WDG_MISSES=30 the group's ~15 missed deadlines
    stay under the allowance and the mission completes. The summary names the value it flew with,
    next to the scenario's own [fsw.params]."""
    status, default = _fly(tmp_path, "default", *SHORT_HANG)
    assert status == 1
    assert default["vehicles"][0]["first_fault"]["fault_id"] == "WDG_MISSED"
    assert "SAFE_MODE" in default["vehicles"][0]["states"]
    assert "FD_WDG_MISSES" not in default["params"]

    status, wide = _fly(tmp_path, "wide", *SHORT_HANG, "--param", "FD_WDG_MISSES=30")
    assert status == 0, [c for c in wide["checks"] if not c["passed"]]
    assert wide["vehicles"][0]["faults"] == []
    assert wide["params"] == {**default["params"], "FD_WDG_MISSES": 30.0}


def test_a_param_reaches_a_flight_computer_in_its_own_process(tmp_path):
    """--param travels in the launch configuration to `python -m fsw`: the hang that trips the default
    watchdog passes under FD_WDG_MISSES=30 there too, with the same summary as in one process."""
    wide = ["--param", "FD_WDG_MISSES=30", *SHORT_HANG]
    assert _fly(tmp_path, "one", "--bus", "virtual", *wide)[0] == 0
    assert _fly(tmp_path, "many", "--fsw-process", *wide)[0] == 0
    assert summary_without_wall_clock(tmp_path / "one.json") == summary_without_wall_clock(tmp_path / "many.json")
