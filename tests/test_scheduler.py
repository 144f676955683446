"""Tests of the rate-group scheduler: divisors and run order, exact tick times, the clocks,
cycle slips (hang fault, overrun, late start), execution-time telemetry and the executives."""
from __future__ import annotations

import os

import pytest

from fsw.scheduler import (
    RateGroup,
    RateGroupDriver,
    SimClock,
    WallClock,
    WallClockExecutive,
    lateness_stats,
    rate_divisor,
    standard_rate_groups,
)


class FakeTime:
    """A scripted time source: members advance it by their cost; each read adds ``read_step_s``
    so a busy-spin on it terminates."""

    def __init__(self, read_step_s: float = 0.0) -> None:
        self.now_s = 0.0
        self.read_step_s = read_step_s

    def __call__(self) -> float:
        self.now_s += self.read_step_s
        return self.now_s

    def sleep(self, duration_s: float) -> None:
        self.now_s += duration_s


def recorder(log: list, label: str):
    """A member that appends ``(label, t_s)`` to ``log``."""
    return lambda t_s: log.append((label, t_s))


def costing(timer: FakeTime, costs_s: list[float]):
    """A member whose n-th call takes ``costs_s[n]`` seconds on ``timer``."""
    calls = iter(costs_s)

    def member(t_s: float) -> None:
        timer.now_s += next(calls)

    return member


def run_lockstep(driver: RateGroupDriver, clock: SimClock, n_ticks: int, first_tick: int = 0) -> int:
    """What a lockstep host does: base ticks ``first_tick ..`` each after advancing ``clock`` to its time;
    the next tick, so calls chain. ValueError (from the clock) if it is already past a tick's time."""
    for k in range(first_tick, first_tick + n_ticks):
        clock.advance_to(driver.time_of_tick(k))
        driver.tick(k)
    return first_tick + n_ticks


def run_wall_clock(driver: RateGroupDriver, clock: WallClock, duration_s: float, stop=lambda: False) -> dict:
    """What the flight computer does free-running (fsw.computer): ``driver`` ticked on a
    WallClockExecutive whose grid starts now, for ``duration_s``; the run's lateness_stats, with
    ``stopped_early``."""
    executive = WallClockExecutive(clock, driver.base_period_s, epoch_s=clock.now_s())

    def tick(k: int, t_s: float, late_s: float) -> bool:
        driver.tick(k, lateness_s=late_s)
        return True

    run = executive.run(tick, stop, first_tick=0, end_tick=round(duration_s * driver.base_rate_hz))
    groups = [(g.name, round(driver.base_rate_hz / g.rate_hz)) for g in driver.groups]
    return {**lateness_stats(run, driver.base_period_s, groups), "stopped_early": run.ended_by == "stop",
            "next_tick": run.next_tick}


def standard_driver_logging(log: list) -> RateGroupDriver:
    groups = standard_rate_groups(
        [("a", recorder(log, "100a")), ("b", recorder(log, "100b"))],
        [("c", recorder(log, "50"))],
        [("d", recorder(log, "10"))],
        [("e", recorder(log, "1"))],
    )
    return RateGroupDriver(100.0, groups)


def test_each_group_runs_at_its_rate_over_one_second():
    """Over base ticks 0..99 at 100 Hz, the 100/50/10/1 Hz groups run 100/50/10/1 times."""
    log: list = []
    run_lockstep(standard_driver_logging(log), SimClock(), 100)
    counts = {label: sum(1 for entry, _ in log if entry == label) for label in ("100a", "50", "10", "1")}
    assert counts == {"100a": 100, "50": 50, "10": 10, "1": 1}


def test_groups_run_fastest_first_and_members_in_declared_order():
    """At tick 0 every group runs, highest rate first whatever the declared group order,
    and each group's members run in their declared order."""
    log: list = []
    groups = standard_rate_groups(
        [("a", recorder(log, "100a")), ("b", recorder(log, "100b"))],
        [("c", recorder(log, "50"))],
        [("d", recorder(log, "10"))],
        [("e", recorder(log, "1"))],
    )
    driver = RateGroupDriver(100.0, tuple(reversed(groups)))
    ran = driver.tick(0)
    assert ran == ("rg_100hz", "rg_50hz", "rg_10hz", "rg_1hz")
    assert [label for label, _ in log] == ["100a", "100b", "50", "10", "1"]


def test_odd_ticks_run_only_the_base_rate_group():
    """Tick 1 is a multiple of no divisor but 1, so only the 100 Hz group runs."""
    driver = RateGroupDriver(100.0, standard_rate_groups())
    assert driver.tick(1) == ("rg_100hz",)
    assert driver.tick(10) == ("rg_100hz", "rg_50hz", "rg_10hz")


def test_rates_must_divide_the_base_rate():
    """A rate is accepted exactly when base_rate / rate is a whole number ≥ 1."""
    for rate_hz, divisor in ((100.0, 1), (50.0, 2), (25.0, 4), (20.0, 5), (10.0, 10), (1.0, 100)):
        assert rate_divisor(100.0, rate_hz) == divisor
    for bad_hz in (30.0, 40.0, 3.0, 200.0, 0.0, -10.0):
        with pytest.raises(ValueError):
            rate_divisor(100.0, bad_hz)
    with pytest.raises(ValueError):
        RateGroupDriver(100.0, [RateGroup("rg_30hz", 30.0, [])])


def test_tick_time_is_exact_from_the_integer():
    """t_s handed to members is exactly k / base_rate for every tick, even where summing
    the period would have drifted (0.01 added 100 times is not 1.0 in binary floating point)."""
    accumulated = 0.0
    for _ in range(100):
        accumulated += 0.01
    assert accumulated != 1.0
    log: list = []
    driver = RateGroupDriver(100.0, [RateGroup("rg", 100.0, [("m", recorder(log, "m"))])])
    clock = SimClock()
    run_lockstep(driver, clock, 1000)
    assert [t for _, t in log] == [k / 100.0 for k in range(1000)]
    assert log[100][1] == 1.0
    assert clock.now_s() == 999 / 100.0
    big_k = 360_000_003  # about 41 days at 100 Hz
    driver.tick(big_k)
    assert log[-1][1] == big_k / 100.0


def test_lockstep_chains_from_the_returned_tick():
    """run_lockstep returns the next tick, and a second call continues from it."""
    log: list = []
    driver = RateGroupDriver(100.0, [RateGroup("rg", 100.0, [("m", recorder(log, "m"))])])
    clock = SimClock()
    next_tick = run_lockstep(driver, clock, 5)
    assert next_tick == 5
    assert run_lockstep(driver, clock, 3, first_tick=next_tick) == 8
    assert [t for _, t in log] == [k / 100.0 for k in range(8)]


def test_sim_clock_refuses_to_go_backwards():
    """advance_to an earlier time raises ValueError and leaves the clock unchanged; the
    same time is allowed; run_lockstep cannot rewind a clock that is already ahead."""
    clock = SimClock()
    clock.advance_to(2.5)
    clock.advance_to(2.5)
    with pytest.raises(ValueError):
        clock.advance_to(2.49)
    assert clock.now_s() == 2.5
    driver = RateGroupDriver(100.0, standard_rate_groups())
    with pytest.raises(ValueError):
        run_lockstep(driver, clock, 1, first_tick=0)


def test_hung_group_slips_once_per_missed_tick_and_strokes_nothing():
    """A hung 50 Hz group counts one slip per group tick while hung, runs no member and
    strokes nothing; after resume() it runs and strokes again with the tick's name and time."""
    strokes: list = []
    runs: list = []
    group = RateGroup("rg_50hz", 50.0, [("m", recorder(runs, "m"))],
                      on_cycle_complete=lambda name, t_s: strokes.append((name, t_s)))
    driver = RateGroupDriver(100.0, [group])
    clock = SimClock()
    k = run_lockstep(driver, clock, 10)          # ticks 0..9: 5 cycles
    group.hang()
    k = run_lockstep(driver, clock, 20, first_tick=k)   # ticks 10..29: 10 group ticks hung
    assert group.telemetry.cycle_slips == 10
    assert len(strokes) == len(runs) == 5
    group.resume()
    run_lockstep(driver, clock, 10, first_tick=k)       # ticks 30..39: 5 cycles
    tlm = group.telemetry
    assert (tlm.ticks, tlm.cycles, tlm.cycle_slips) == (20, 10, 10)
    assert strokes[5:] == [("rg_50hz", k_ / 100.0) for k_ in range(30, 40, 2)]


def test_execution_time_telemetry_is_exact_with_a_fake_timer():
    """With a scripted cost timer, per-member and whole-cycle max and last times are the
    exact scripted costs; the cycle maximum is not the sum of the member maxima."""
    timer = FakeTime()
    group = RateGroup("rg", 10.0,
                      [("a", costing(timer, [0.5, 0.25])), ("b", costing(timer, [0.125, 0.25]))],
                      cost_timer=timer)
    group.cycle(0.0)
    group.cycle(0.1)
    tlm = group.telemetry
    assert tlm.member_max_time_s == (("a", 0.5), ("b", 0.25))
    assert tlm.max_time_s == 0.625
    assert tlm.last_time_s == 0.5
    # the totals a benchmark's breakdown reads: every cycle's cost summed, per member and whole
    assert tlm.member_total_time_s == (("a", 0.75), ("b", 0.375))
    assert tlm.total_time_s == 1.125


def test_overrun_is_a_slip_only_under_the_wall_clock():
    """A cycle that takes longer than its period (1 s at 10 Hz) is no slip in lockstep,
    where simulated time stands still, but is one under the wall clock."""
    timer = FakeTime()
    lockstep = RateGroup("rg", 10.0, [("slow", costing(timer, [1.0]))], cost_timer=timer)
    lockstep.cycle(0.0)
    assert lockstep.telemetry.cycle_slips == 0
    wall = RateGroup("rg", 10.0, [("slow", costing(timer, [1.0]))], cost_timer=timer)
    assert wall.cycle(0.0, lateness_s=0.0) is True
    assert (wall.telemetry.cycles, wall.telemetry.cycle_slips) == (1, 1)


def test_start_more_than_one_period_late_is_a_slip():
    """Under the wall clock a start later than one period (0.1 s at 10 Hz) is a slip; a
    start later than zero but within the period is not; either way the lateness is kept."""
    timer = FakeTime()
    group = RateGroup("rg", 10.0, [("fast", costing(timer, [0.001, 0.001]))], cost_timer=timer)
    group.cycle(0.0, lateness_s=0.09)
    assert group.telemetry.cycle_slips == 0
    group.cycle(0.1, lateness_s=0.11)
    assert group.telemetry.cycle_slips == 1
    assert group.telemetry.last_lateness_s == 0.11


def test_wall_clock_sleep_until_sleeps_then_spins_to_the_deadline():
    """sleep_until sleeps once to deadline − margin and spins the rest; a passed deadline
    returns without sleeping."""
    fake = FakeTime(read_step_s=1e-5)
    sleeps: list[float] = []

    def sleep(duration_s: float) -> None:
        sleeps.append(duration_s)
        fake.sleep(duration_s)

    clock = WallClock(spin_margin_s=1e-3, time_source=fake, sleep=sleep)
    clock.sleep_until(0.5)
    assert len(sleeps) == 1
    assert sleeps[0] == pytest.approx(0.5 - 1e-3, abs=1e-4)
    assert 0.5 <= clock.now_s() < 0.5 + 1e-4
    clock.sleep_until(0.2)
    assert len(sleeps) == 1


def test_wall_clock_executive_skips_the_ticks_a_stall_passed_over():
    """With a stall of 55 ms in tick 3 (fake time, 100 Hz), the executive does not burst: ticks 4..7,
    whose deadlines passed during the stall, never run; tick 8 (due at 80 ms, 5 ms late) runs at once,
    tick 9 on time. The group slips once, on the overrun; the four skipped ticks are reported."""
    fake = FakeTime(read_step_s=1e-7)
    log: list = []

    def member(t_s: float) -> None:
        log.append(t_s)
        if len(log) == 4:
            fake.now_s += 0.055

    group = RateGroup("rg", 100.0, [("m", member)], cost_timer=fake)
    driver = RateGroupDriver(100.0, [group])
    clock = WallClock(spin_margin_s=0.0, time_source=fake, sleep=fake.sleep)
    tlm = run_wall_clock(driver, clock, 0.1)
    assert log == [k / 100.0 for k in (0, 1, 2, 3, 8, 9)]
    assert (tlm["ticks"], tlm["skipped_ticks"], tlm["skipped_max_run"], tlm["late_ticks"]) == (6, 4, 4, 0)
    assert tlm["lateness_max_s"] == pytest.approx(0.005, abs=1e-4)
    assert group.telemetry.cycle_slips == 1            # the group's own count: the overrun of tick 3
    assert tlm["slips"] == {"rg": 5}                   # the executive's: 4 skipped cycle ticks + the overrun


def test_wall_clock_executive_follows_a_realigned_grid():
    """align() moves the grid between ticks: after tick 1 the epoch moves 3 ms earlier, so tick 2 is due at
    17 ms instead of 20 ms; every tick carries t_s = k · period, never the wall time."""
    fake = FakeTime(read_step_s=1e-7)
    clock = WallClock(spin_margin_s=0.0, time_source=fake, sleep=fake.sleep)
    executive = WallClockExecutive(clock, 0.01, epoch_s=0.0)
    started: list[tuple[int, float, float]] = []

    def tick(k: int, t_s: float, late_s: float) -> bool:
        started.append((k, t_s, clock.now_s()))
        if k == 1:
            executive.align(-0.003)
        return True

    run = executive.run(tick, first_tick=0, end_tick=3)
    assert [k for k, _, _ in started] == [0, 1, 2] == run.ticks_run and run.ended_by == "end"
    assert [t for _, t, _ in started] == [0.0, 0.01, 0.02]
    assert started[2][2] == pytest.approx(0.017, abs=1e-5)


def test_wall_clock_executive_short_real_run():
    """A 0.2 s real-time run at 100 Hz covers 20 ticks (run, or skipped by a host stall) and reports
    non-negative, ordered lateness statistics."""
    log: list = []
    driver = standard_driver_logging(log)
    tlm = run_wall_clock(driver, WallClock(), 0.2)
    assert tlm["next_tick"] == 20 and tlm["ticks"] >= 10     # a host stall may skip a few
    assert tlm["ticks"] + tlm["skipped_ticks"] == tlm["last_tick"] - tlm["first_tick"] + 1
    assert not tlm["stopped_early"]
    assert 0.0 <= tlm["lateness_p50_s"] <= tlm["lateness_p99_s"] <= tlm["lateness_max_s"]
    assert driver.group("rg_100hz").telemetry.cycles == tlm["ticks"]


def test_wall_clock_executive_stops_when_asked():
    """stop() is checked before each tick: returning True after 5 ticks ends the run there."""
    log: list = []
    driver = RateGroupDriver(100.0, [RateGroup("rg", 100.0, [("m", recorder(log, "m"))])])
    tlm = run_wall_clock(driver, WallClock(), 1.0, stop=lambda: len(log) >= 5)
    assert (tlm["ticks"], tlm["stopped_early"], len(log)) == (5, True, 5)


def test_try_realtime_returns_a_bool_and_never_raises():
    """try_realtime reports whether SCHED_FIFO was granted; an impossible priority gives
    False instead of an exception; release_realtime restores the previous policy."""
    clock = WallClock()
    policy_before = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    granted = clock.try_realtime()
    clock.release_realtime()
    assert isinstance(granted, bool)
    assert clock.try_realtime(priority=10_000) is False
    if policy_before is not None:
        assert os.sched_getscheduler(0) == policy_before
