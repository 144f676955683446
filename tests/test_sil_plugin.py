"""fsil's pytest plugin (simhost.testing.pytest_plugin) and the harness it hands out (simhost.testing.Flight),
run the way a user's suite runs them: a small test file of theirs, flown by pytest's ``pytester``.

The plugin is loaded with ``-p no:fsil -p simhost.testing.pytest_plugin``: the checkout under test, not
whatever fsil the venv has installed (whose entry point would register it a second time)."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from simhost.faults.spec import FaultSpecError
from simhost.testing import Flight

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "scenarios" / "mission_single.toml"
PLUGIN = ("-p", "no:fsil", "-p", "simhost.testing.pytest_plugin")

USER_SUITE = '''
"""A user's suite: mission_single loses both GPS receivers at 26.5 s."""
FLIGHTS = []


def test_gps_loss_is_caught_and_ends_in_safe_mode(sil):
    """The heartbeat monitor latches the silent receivers, and the vehicle is in SAFE_MODE soon after."""
    flight = sil("scenarios/mission_single.toml", seed=1, faults=["gps:off:0@26.5"])
    FLIGHTS.append(flight)
    fault = flight.assert_fault(detector="heartbeat", source="gps", within_s=30)
    assert fault["fault_id"] == "HB_TIMEOUT" and 26.5 < fault["t_s"] < 27.0
    t_s = flight.await_state("SAFE_MODE", within_s=2)
    assert fault["t_s"] <= t_s < fault["t_s"] + 2
    print(f"FAULT {fault['source']} {fault['t_s']:.2f} SAFE_MODE {t_s:.2f}")


def test_every_flight_was_closed_at_teardown():
    """The flight of the test before is closed, though that test never closed it."""
    assert [f.closed for f in FLIGHTS] == [True]
'''

FAILING_SUITE = '''
FLIGHTS = []


def test_waits_for_a_detector_that_never_fires(sil):
    FLIGHTS.append(sil("scenarios/mission_single.toml", faults=["gps:off:0@26.5"]))
    FLIGHTS[0].await_time(27.5)
    FLIGHTS[0].assert_fault(detector="kalman", within_s=0.5)


def test_the_failed_tests_flight_was_closed():
    assert [f.closed for f in FLIGHTS] == [True]
'''

INSTALLED_SUITE = '''
def test_takeoff(sil):
    assert 0.0 < sil("scenarios/mission_single.toml").await_state("TAKEOFF", within_s=10) < 10
'''


def _user_dir(pytester: pytest.Pytester, suite: str) -> None:
    """A user's repository: pytest.ini at its root, the scenario in scenarios/, the tests in suite/."""
    pytester.makeini("[pytest]\n")
    (pytester.path / "scenarios").mkdir()
    (pytester.path / "scenarios" / MISSION.name).write_text(MISSION.read_text())
    (pytester.path / "suite").mkdir()
    (pytester.path / "suite" / "test_user.py").write_text(suite)
    pytester.chdir()


def test_a_user_suite_flies_a_fault_and_asserts_on_its_detection(pytester, monkeypatch):
    """The user's tests pass run from their suite/ directory (the scenario read from pytest's rootdir):
    both GPS receivers' heartbeats time out between 26.5 s and 27 s, SAFE_MODE follows within 2 s, and
    the fixture closed the flight at teardown."""
    _user_dir(pytester, USER_SUITE)
    monkeypatch.chdir(pytester.path / "suite")
    result = pytester.runpytest(*PLUGIN, "-s", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=2)
    result.stdout.fnmatch_lines(["*FAULT gps1 26.* SAFE_MODE 2*"])


def test_the_readmes_example_passes(pytester):
    """The README's example suite (section "Your own tests with fsil's pytest plugin") passes as written."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Your own tests with fsil's pytest plugin", 1)[1]
    example = section.split("```python\n", 1)[1].split("```", 1)[0]
    _user_dir(pytester, example)
    result = pytester.runpytest(*PLUGIN, "-p", "no:cacheprovider", "suite")
    result.assert_outcomes(passed=2)


def test_a_missed_fault_fails_with_the_faults_seen(pytester):
    """assert_fault for a detector that never fires fails saying what it waited for, until when, and
    every fault the vehicle latched; the report adds the flight's story (states, faults); the failed
    test's flight is closed all the same."""
    _user_dir(pytester, FAILING_SUITE)
    result = pytester.runpytest(*PLUGIN, "-p", "no:cacheprovider", "suite")
    result.assert_outcomes(failed=1, passed=1)
    result.stdout.fnmatch_lines([
        "*AssertionError: v0 fault matching detector='kalman' not seen within 0.5 s (by t = 28.01 s); states *; faults seen:",
        "*t=26.* s HB_TIMEOUT detector=heartbeat source=gps1 (gps1 silent for *",
        "*t=26.* s HB_TIMEOUT detector=heartbeat source=gps2 (gps2 silent for *",
        "*fsil flights*",
        "*mission_single (seed 1, faults ?'v0/gps:off:0@26.5'?) at t = 28.01 s",   # ?: fnmatch reads [] as a set
        "*v0: states IDLE > PRE_ARM > ARMED > TAKEOFF > CRUISE > WAYPOINT_TRACK > EMERGENCY > SAFE_MODE; faults*",
    ])


def test_a_fault_injected_now_is_the_fault_scheduled_for_then():
    """inject("gps:off:0") at 26.5 s is the scenario's gps:off:0@26.5: the same faults latched at the same
    simulated times, for the same reasons; the injection is in faults_injected and the record's events."""
    with Flight(MISSION, faults=["gps:off:0@26.5"]) as scheduled, Flight(MISSION) as live:
        expected = [scheduled.assert_fault(source="gps", within_s=28.0) for _ in range(2)]
        live.await_time(26.5)
        spec = live.inject("gps:off:0")
        assert spec.describe() == "v0/gps:off:0@26.5"
        assert [live.assert_fault(source="gps", within_s=1.0) for _ in range(2)] == expected
        assert live.record.faults_injected == [spec.to_dict()]
        assert [(e.t_s, e.detail) for e in live.record.events_of("fault_injected", "harness", 0)] == \
               [(pytest.approx(26.5), "v0/gps:off:0@26.5")]


def test_inject_refuses_a_fault_the_run_cannot_carry():
    """A start in the past, a vehicle the run lacks and a motor on the point mass are refused, each
    naming the spec and the reason; nothing is injected."""
    with Flight(MISSION) as flight:
        flight.await_time(1.0)
        with pytest.raises(FaultSpecError, match=r"v0/gps:off:0@0\.5: starts at 0\.5 s, before the flight's time 1 s"):
            flight.inject("gps:off:0@0.5")
        with pytest.raises(FaultSpecError, match="vehicle v3 does not exist"):
            flight.inject("v3/gps:off")
        with pytest.raises(FaultSpecError, match="no motors"):
            flight.inject("motor:off:1")
        assert flight.injected == [] and flight.record.faults_injected == []


def test_assert_fault_needs_a_time():
    """A negative deadline is bad input, refused before the flight steps."""
    with Flight(MISSION) as flight:
        with pytest.raises(ValueError, match=r"within_s=-1 is not a time >= 0 s"):
            flight.assert_fault(detector="heartbeat", within_s=-1)
        assert flight.t_s == 0.0


def test_the_plugin_is_the_pytest11_entry_point_fsil():
    """pyproject.toml registers the plugin module under pytest's pytest11 group as fsil, and the module
    provides the sil fixture."""
    entry_points = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    assert entry_points["pytest11"] == {"fsil": "simhost.testing.pytest_plugin"}
    from simhost.testing import pytest_plugin
    assert callable(pytest_plugin.sil)


def test_the_entry_point_loads_the_plugin_with_no_p_option(pytester, monkeypatch):
    """Installed, the plugin needs no ``-p``: a distribution on the path with pyproject's pytest11 entry
    points (as the wheel's entry_points.txt has them) gives a user's suite ``sil``, and pytest's header
    names the distribution among its plugins."""
    table = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]["pytest11"]
    dist = pytester.path / "site" / "fsil_probe-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fsil-probe\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[pytest11]\n" + "".join(f"{k} = {v}\n" for k, v in table.items()))
    _user_dir(pytester, INSTALLED_SUITE)
    monkeypatch.setenv("PYTHONPATH", f"{pytester.path / 'site'}:{ROOT}")
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider", "suite")
    result.assert_outcomes(passed=1)
    result.stdout.fnmatch_lines(["plugins: *fsil-probe-0.1*"])


def test_loading_the_plugin_does_not_load_the_simulator():
    """Every pytest run where fsil is installed loads the plugin: it imports pytest alone until a test
    asks for sil (no numpy, no simhost.runner in a fresh interpreter)."""
    code = ("import sys, simhost.testing.pytest_plugin; "
            "print(sorted(m for m in ('numpy', 'simhost.runner', 'fsw') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=ROOT, env={"PYTHONPATH": str(ROOT)})
    assert out.stdout.strip() == "[]"
