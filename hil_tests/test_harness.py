"""The hil harness itself (hil_tests/harness.py): its waits report the simulated time things happened."""
from __future__ import annotations

from harness import Flight


def test_await_state_finds_a_state_reached_on_the_first_tick():
    """The first tick (t = 0 s) already reports IDLE: await_state returns 0.0 s after stepping once,
    not the next tick's time (0.0 is a time found, not a miss)."""
    flight = Flight("scenarios/mission_single.toml")
    try:
        assert flight.state() is None                   # nothing flown yet
        assert flight.await_state("IDLE", within_s=1.0) == 0.0
        assert flight.t_s == flight.runner.dt_s         # it stepped the first tick only
    finally:
        flight.close()


def test_await_state_returns_the_time_of_the_tick_that_reported_it():
    """A state reached later: the time of the tick whose telemetry showed it (one tick before t_s)."""
    flight = Flight("scenarios/mission_single.toml")
    try:
        t_s = flight.await_state("TAKEOFF", within_s=10.0)
        assert t_s == flight.t_s - flight.runner.dt_s and t_s > 0.0
        assert flight.states()[-1] == "TAKEOFF"
    finally:
        flight.close()


def test_the_harness_flies_its_case():
    """Flight's keywords become one Case (simhost.case): its seed, faults and parameters are the runner's."""
    flight = Flight("scenarios/mission_single.toml", seed=5, faults=["gps:off:1@20"], params={"FD_WDG_MISSES": 30})
    try:
        assert flight.runner.seed == flight.case.seed == 5
        assert [f.describe() for f in flight.case.faults] == ["v0/gps:off:1@20"]
        assert flight.runner.scenario.params["FD_WDG_MISSES"] == 30
    finally:
        flight.close()
