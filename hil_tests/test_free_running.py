"""Free-running flight (``fsil run --clock wall --fsw-process``): mission_single in real time, no SYNC/ACK.

The flight computer runs its rate groups on its own WallClock, the simulator publishes the sensors
on the wall clock, and each side takes what has arrived. The tolerances are those of
``simhost/freerun.py``: the flight software rides out a simulator stall up to the IMU timeout
(EKF_IMU_TOUT, 50 ms) and its own stalls up to two skipped base ticks; three skipped ticks make
its 100 Hz group miss FD_WDG_MISSES = 3 watchdog deadlines. A host that freezes longer than that
trips the flight software's FDIR, which is then the right answer: the test checks that answer and
flies again (up to three flights; one must pass). Measured on a shared 2-core VM: every process,
even an idle SCHED_FIFO loop, froze for 30-170 ms about once a minute, so about one flight in two
met such a freeze.
"""
import json

import pytest

from simhost.cli import main

pytestmark = pytest.mark.realtime   # wall-clock timing: run alone (see the Makefile)

SCENARIO = "scenarios/mission_single.toml"
PERIOD_S = 0.01
SIM_STALL_TOLERATED_S = 0.05     # EKF_IMU_TOUT: longer, and the IMUs are unhealthy
FSW_SKIP_RUN_TOLERATED = 2       # 3 skipped base ticks: WDG_MISSED on rg_100hz
TIMING_FAULTS = {"WDG_MISSED", "HB_TIMEOUT"}
FLIGHTS = 3                      # another flight only after a host stall beyond the tolerance
FULL_SEQUENCE = ["IDLE", "PRE_ARM", "ARMED", "TAKEOFF", "CRUISE", "WAYPOINT_TRACK", "RETURN_TO_HOME", "LAND",
                 "IDLE"]


def _fly(tmp_path, n):
    path = tmp_path / f"free{n}.json"
    status = main(["run", SCENARIO, "--clock", "wall", "--fsw-process", "--quiet", "--json", str(path)])
    return status, json.loads(path.read_text())


def _stalls(free):
    """What went beyond the tolerated lateness in this flight, as text (empty: nothing)."""
    sim, clock = free["simulator"], free["vehicles"]["0"]["fsw_clock"]
    out = []
    if sim["lateness_max_s"] > SIM_STALL_TOLERATED_S:
        out.append(f"simulator {1000 * sim['lateness_max_s']:.0f} ms late")
    if clock["skipped_max_run"] > FSW_SKIP_RUN_TOLERATED:
        out.append(f"flight computer skipped {clock['skipped_max_run']} ticks in a row")
    return ", ".join(out)


def _assert_reported(summary):
    """The free-running figures are in the summary and describe a real-time run at 100 Hz."""
    free = summary["free_running"]
    sim, vehicle = free["simulator"], free["vehicles"]["0"]
    clock = vehicle["fsw_clock"]
    ticks = round(summary["sim_time_s"] / PERIOD_S)
    assert sim["ticks"] == ticks and 0.9 < summary["realtime_factor"] < 1.1
    assert sim["lateness_p50_s"] < PERIOD_S and clock["lateness_p50_s"] < PERIOD_S
    assert clock["ticks"] + clock["skipped_ticks"] >= ticks - 2 and clock["aligned_to"] == "rig"
    assert set(clock["slips"]) == {"rg_100hz", "rg_50hz", "rg_10hz", "rg_1hz"}
    # Nominally the simulator's tick k sees the flight computer's tick k-1: one report and one command.
    assert vehicle["report_lag_ticks"]["p50"] == 1.0
    assert vehicle["commands_per_tick"]["1"] > 0.9 * ticks and vehicle["held_ticks"] < 0.05 * ticks


def test_mission_single_flies_free_running(tmp_path):
    """Free-running, mission_single arms, flies its four waypoints, returns and lands within 1.5 m of home
    below 1.5 m/s with no fault: every check passes. A flight whose host stalled beyond the tolerated
    lateness must show only the flight software's timing faults (watchdog, sensor heartbeat) and end on
    the ground; then it is flown again."""
    seen = []
    for n in range(FLIGHTS):
        status, summary = _fly(tmp_path, n)
        _assert_reported(summary)
        vehicle = summary["vehicles"][0]
        if summary["passed"]:
            assert status == 0
            assert vehicle["waypoints_reached"] == 4 and vehicle["states"] == FULL_SEQUENCE
            return
        stalls = _stalls(summary["free_running"])
        failed = [c["name"] for c in summary["checks"] if not c["passed"]]
        assert stalls, f"free-running flight failed {failed} within the tolerated lateness"
        assert {f["fault_id"] for f in vehicle["faults"]} <= TIMING_FAULTS, vehicle["faults"]
        assert not vehicle["airborne_at_end"]
        seen.append(f"flight {n}: {stalls}; failed {failed}")
    raise AssertionError(f"every flight hit a host stall beyond the tolerated lateness: {seen}")


def test_wall_clock_needs_the_flight_software_in_its_own_process(capsys):
    """`fsil run --clock wall` without --fsw-process is refused (exit 2), naming --fsw-process."""
    assert main(["run", SCENARIO, "--clock", "wall", "--quiet"]) == 2
    assert "--fsw-process" in capsys.readouterr().err
