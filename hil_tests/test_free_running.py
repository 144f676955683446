"""Free-running flight (``fsil run --clock wall --fsw-process``): mission_single in real time, no SYNC/ACK.

The flight computer runs its rate groups on its own WallClock, the simulator publishes the sensors
on the wall clock, and each side takes what has arrived. The tolerances are those of
``simhost/freerun.py``. This host is not real-time: it freezes every process at once for 30-170 ms,
on the CI machine in each of three 40 s flights, and at the vehicle's defaults (EKF_IMU_TOUT 50 ms,
FD_WDG_MISSES 3) every such freeze is a sensor and watchdog fault. So the flight takes
``GENERAL_PURPOSE_HOST_PARAMS`` (every timing allowance 0.3 s: stalls of up to 29 base ticks are
ridden out). The tolerance is widened on purpose and only here: what this test checks is the
free-running loop (alignment, lateness, held commands, the mission flown), not the detectors,
which are tested in lockstep at their defaults. A host that freezes longer still trips FDIR, which
is then the right answer: the test checks that answer and flies again (up to three flights; one
must pass).
"""
import json
import os
import subprocess
import sys
from contextlib import contextmanager

import pytest

from simhost.cli import main
from simhost.freerun import GENERAL_PURPOSE_HOST_PARAMS as HOST_PARAMS

pytestmark = pytest.mark.realtime   # wall-clock timing: run alone (see the Makefile)

SCENARIO = "scenarios/mission_single.toml"
PERIOD_S = 0.01
TIMING_FAULTS = {"WDG_MISSED", "HB_TIMEOUT"}
FLIGHTS = 3                      # another flight only after a host stall beyond the tolerance
FULL_SEQUENCE = ["IDLE", "PRE_ARM", "ARMED", "TAKEOFF", "CRUISE", "WAYPOINT_TRACK", "RETURN_TO_HOME", "LAND",
                 "IDLE"]


# A host freeze, made on purpose: SIGSTOP to this process (the simulator) and every descendant (the
# flight computer) but the freezer itself, held, then SIGCONT to each, whatever happens: a
# SIGTERM, SIGHUP or SIGINT to the freezer mid-freeze raises in it, so its finally still runs, and
# a process gone meanwhile does not keep the others stopped. (Run from an interactive shell, the
# shell sees its foreground job stop and may take the terminal back: run it under make or CI.)
FREEZER = """
import os, signal, sys, time
root, delay_s, count, freeze_s, gap_s = int(sys.argv[1]), *map(float, sys.argv[2:])
def leave(signum, frame):
    raise SystemExit(1)
for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
    signal.signal(signum, leave)
def send(pids, signum):
    for pid in pids:
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass
def family():
    parents = {}
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            parents[int(pid)] = int(open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            pass
    out, todo = [], [root]
    while todo:
        out.append(todo.pop())
        todo.extend(p for p, pp in parents.items() if pp == out[-1] and p != os.getpid())
    return out
time.sleep(delay_s)
for _ in range(int(count)):
    pids = family()
    try:
        send(pids, signal.SIGSTOP)
        time.sleep(freeze_s)
    finally:
        send(pids, signal.SIGCONT)
    print(len(pids), flush=True)
    time.sleep(gap_s)
"""


@contextmanager
def _host_freezes(delay_s, count, freeze_s, gap_s):
    """Freeze this process and its children ``count`` times for ``freeze_s``, the first after ``delay_s``;
    yields a callable giving how many freezes stopped the flight computer too (two processes or more)."""
    proc = subprocess.Popen([sys.executable, "-c", FREEZER, str(os.getpid()), str(delay_s), str(count),
                             str(freeze_s), str(gap_s)], stdout=subprocess.PIPE, text=True)
    try:
        yield lambda: sum(int(line) >= 2 for line in proc.communicate(timeout=60)[0].split())
    finally:
        if proc.poll() is None:
            proc.terminate()        # handled: a freeze under way ends with SIGCONT
            proc.wait(timeout=10)


def _fly(tmp_path, n):
    path = tmp_path / f"free{n}.json"
    params = [arg for name, value in HOST_PARAMS.items() for arg in ("--param", f"{name}={value:g}")]
    status = main(["run", SCENARIO, "--clock", "wall", "--fsw-process", "--quiet", "--json", str(path), *params])
    return status, json.loads(path.read_text())


def _assert_reported(summary):
    """The flight had the host's allowances, and the free-running figures are in the summary and describe
    a real-time run at 100 Hz."""
    free = summary["free_running"]
    sim, vehicle = free["simulator"], free["vehicles"]["0"]
    clock = vehicle["fsw_clock"]
    ticks = round(summary["sim_time_s"] / PERIOD_S)
    assert {name: summary["params"][name] for name in HOST_PARAMS} == HOST_PARAMS
    assert sim["ticks"] == ticks and 0.9 < summary["realtime_factor"] < 1.1
    assert sim["lateness_p50_s"] < PERIOD_S and clock["lateness_p50_s"] < PERIOD_S
    assert clock["ticks"] + clock["skipped_ticks"] >= ticks - 2 and clock["aligned_to"] == "rig"
    assert set(clock["slips"]) == {"rg_100hz", "rg_50hz", "rg_10hz", "rg_1hz"}
    # Nominally the simulator's tick k sees the flight computer's tick k-1: one report and one command.
    assert vehicle["report_lag_ticks"]["p50"] == 1.0
    assert vehicle["commands_per_tick"]["1"] > 0.9 * ticks and vehicle["held_ticks"] < 0.05 * ticks


def _fly_a_fair_flight(tmp_path, freezes=None):
    """Fly until a flight passes or meets no host stall beyond the allowances (up to FLIGHTS), checking
    that a failed unfair one ended in a timing fault on the ground; that flight's status and summary."""
    seen = []
    for n in range(FLIGHTS):
        if freezes is None:
            status, summary = _fly(tmp_path, n)
        else:
            with _host_freezes(*freezes) as frozen:
                status, summary = _fly(tmp_path, n)
                assert frozen() == freezes[1], "a freeze missed the flight computer"
        _assert_reported(summary)
        vehicle = summary["vehicles"][0]
        stalls = summary["free_running"]["beyond_allowances"]   # at the launch parameters (HOST_PARAMS)
        if summary["passed"] or not stalls:
            return status, summary
        failed = [c["name"] for c in summary["checks"] if not c["passed"]]
        assert {f["fault_id"] for f in vehicle["faults"]} <= TIMING_FAULTS, vehicle["faults"]
        assert not vehicle["airborne_at_end"]
        seen.append(f"flight {n}: {'; '.join(stalls)}; failed {failed}")
    raise AssertionError(f"every flight hit a host stall beyond the tolerated lateness: {seen}")


def _assert_mission_flown(status, summary):
    vehicle = summary["vehicles"][0]
    assert summary["passed"], [c for c in summary["checks"] if not c["passed"]]
    assert status == 0
    assert vehicle["waypoints_reached"] == 4 and vehicle["states"] == FULL_SEQUENCE


def test_mission_single_flies_free_running(tmp_path):
    """Free-running, with the general-purpose host's allowances, mission_single arms, flies its four
    waypoints, returns and lands within 1.5 m of home below 1.5 m/s with no fault: every check passes.
    A flight whose host stalled beyond those allowances must show only the flight software's timing
    faults (watchdog, sensor heartbeat) and end on the ground; then it is flown again."""
    _assert_mission_flown(*_fly_a_fair_flight(tmp_path))


def test_host_freezes_within_the_allowances_are_ridden_out(tmp_path):
    """Three 0.2 s freezes of the whole flight in the air (simulator and flight computer stopped together
    with SIGSTOP, as a host freezes them): the simulator is 0.2 s late and the flight computer skips
    about 20 ticks in a row each time (the plant flying its last command for several ticks meanwhile),
    and still no sensor or watchdog fault is raised and every check passes."""
    status, summary = _fly_a_fair_flight(tmp_path, freezes=(10.0, 3, 0.2, 8.0))
    free = summary["free_running"]
    assert free["simulator"]["lateness_max_s"] >= 0.19
    assert free["vehicles"]["0"]["fsw_clock"]["skipped_max_run"] >= 15
    # The plant flew on the last command meanwhile. How many of the ~20 frozen ticks did depends on
    # which side resumes first and how far the simulator's catch-up outruns the flight computer's
    # answers (measured 14-26), so the bound only shows that the hold happened.
    assert free["vehicles"]["0"]["held_max_run"] >= 5
    _assert_mission_flown(status, summary)


def test_wall_clock_needs_the_flight_software_in_its_own_process(capsys):
    """`fsil run --clock wall` without --fsw-process is refused (exit 2), naming --fsw-process."""
    assert main(["run", SCENARIO, "--clock", "wall", "--quiet"]) == 2
    assert "--fsw-process" in capsys.readouterr().err
