"""The executives: the loops that feed base ticks to the flight software.

- :func:`run_lockstep` advances a :class:`SimClock` to each tick's time and runs the tick;
  simulated time is all there is, so nothing is ever late.
- :class:`WallClockExecutive`: the flight computer's wall-clock loop (``python -m fsw --clock
  wall``, :mod:`fsw.computer`), whose docstring states the one late-tick rule of flight software
  on the wall clock; :func:`lateness_stats` summarises a run of it.
- :func:`run_wall_clock` runs a :class:`RateGroupDriver` on a :class:`WallClockExecutive` and
  returns :class:`WallClockTelemetry` (lateness statistics in seconds).

Members always receive the tick's nominal time ``t_s = k / base_rate_hz`` (s), never the
wall time at which they happen to run; lateness is telemetry, not an input.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fsw.scheduler.clock import DEFAULT_RT_PRIORITY, SimClock, WallClock
from fsw.scheduler.rate_group import RateGroupDriver

# A tick of the wall-clock executive: (k, t_s = k · period_s, lateness_s) -> False to end the run.
TickFn = Callable[[int, float, float], bool]


@dataclass(frozen=True, slots=True)
class WallClockTelemetry:
    """What one wall-clock run measured.

    ``ticks``: base ticks run; ``late_ticks``: ticks that started more than one base period
    after their deadline; ``lateness_p50_s`` / ``lateness_p99_s`` / ``lateness_max_s``: start
    lateness (s) over the ticks run, 0 if none ran; ``realtime``: whether SCHED_FIFO was granted;
    ``stopped_early``: ``stop()`` ended the run before ``duration_s``; ``elapsed_s``: wall
    seconds from the first deadline to the end of the last tick; ``skipped_ticks``: ticks a stall
    passed over (never run).
    """

    ticks: int
    late_ticks: int
    lateness_p50_s: float
    lateness_p99_s: float
    lateness_max_s: float
    realtime: bool
    stopped_early: bool
    elapsed_s: float
    skipped_ticks: int = 0


def run_lockstep(driver: RateGroupDriver, clock: SimClock, n_ticks: int, first_tick: int = 0) -> int:
    """Run base ticks ``first_tick .. first_tick + n_ticks - 1``, each after advancing ``clock``
    to its time. Returns the next tick index, so calls can be chained.

    ValueError (from the clock) if the clock is already past a tick's time.
    """
    if n_ticks < 0:
        raise ValueError(f"n_ticks must be non-negative, got {n_ticks}")
    for k in range(first_tick, first_tick + n_ticks):
        clock.advance_to(driver.time_of_tick(k))
        driver.tick(k)
    return first_tick + n_ticks


@dataclass(slots=True)
class ExecutiveRun:
    """What a :class:`WallClockExecutive` run did: the ticks run (ascending), each one's start
    lateness and execution time (s), the tick it would have run next, and why it ended ("stop",
    "tick" or "end")."""

    ticks_run: list[int] = field(default_factory=list)
    lateness_s: list[float] = field(default_factory=list)
    busy_s: list[float] = field(default_factory=list)
    next_tick: int = 0
    ended_by: str = ""


class WallClockExecutive:
    """Base ticks on the wall clock, on the grid ``epoch_s + phase_s + k · period_s`` of ``clock``.

    Late-tick rule (flight software on the wall clock; the only one): deadlines are absolute on
    that grid. The loop sleeps to tick k's deadline; a tick that starts late runs at once, and
    its lateness is kept. After a tick the next one is the latest grid tick already due, or the
    next one: a stall skips the ticks it passed over (no catch-up burst, as a flight computer
    cannot make up lost time with stale inputs); they never run, and each is counted as skipped
    and as a slip of every rate group whose cycle tick it was (:func:`lateness_stats`). Every
    tick k runs with its nominal time ``t_s = k · period_s``, never the wall time.

    ``align(epoch_s)`` moves the grid between ticks (the flight computer lowers it to the
    simulator's tick-0 epoch as RigTicks arrive); the next deadline uses it.
    """

    def __init__(self, clock: WallClock, period_s: float, epoch_s: float = 0.0, phase_s: float = 0.0) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.clock = clock
        self.period_s = period_s
        self.epoch_s = epoch_s
        self.phase_s = phase_s

    def align(self, epoch_s: float) -> None:
        self.epoch_s = epoch_s

    def first_due(self) -> int:
        """The first grid tick whose deadline has not passed yet (0 at the earliest)."""
        elapsed_s = self.clock.now_s() - self.epoch_s - self.phase_s
        return max(0, -int(-elapsed_s // self.period_s))

    def _latest_due(self) -> int:
        return int((self.clock.now_s() - self.epoch_s - self.phase_s) // self.period_s)

    def run(self, tick: TickFn, stop: Callable[[], bool] = lambda: False, first_tick: int | None = None,
            end_tick: int | None = None, out: ExecutiveRun | None = None) -> ExecutiveRun:
        """Run ticks from ``first_tick`` (default :meth:`first_due`) until ``stop()`` (checked before
        each tick), ``tick`` returns False (that tick counts as not run), or the next tick reaches
        ``end_tick``. The ticks run are kept in ``out`` as they run (also when ``tick`` raises)."""
        out = out if out is not None else ExecutiveRun()
        k = self.first_due() if first_tick is None else first_tick
        while True:
            out.next_tick = k
            if stop():
                out.ended_by = "stop"
                return out
            if end_tick is not None and k >= end_tick:
                out.ended_by = "end"
                return out
            deadline_s = self.epoch_s + self.phase_s + k * self.period_s
            self.clock.sleep_until(deadline_s)
            late_s = max(0.0, self.clock.now_s() - deadline_s)
            start_s = self.clock.now_s()
            if not tick(k, k * self.period_s, late_s):
                out.ended_by = "tick"
                return out
            out.busy_s.append(self.clock.now_s() - start_s)
            out.ticks_run.append(k)
            out.lateness_s.append(late_s)
            k = max(k + 1, self._latest_due())


def lateness_stats(run: ExecutiveRun, period_s: float, groups: list[tuple[str, int]]) -> dict:
    """The wall-clock executive's telemetry (s): ticks run, skipped (and the longest run of skipped
    ticks: 3 make the 100 Hz group miss FD_WDG_MISSES deadlines) and late (started more than a
    period late), start lateness and execution time percentiles, and each rate group's slips.

    ``groups``: (name, divisor) — a group runs on ticks that are multiples of its divisor. A group
    slips on each of its cycle ticks that was skipped, or started or ran more than its period
    (divisor · period_s) late or long (F Prime's cycle slip: the tick came while the previous cycle
    had not completed).
    """
    ticks_run, lateness, busy = run.ticks_run, run.lateness_s, run.busy_s
    if not ticks_run:
        return {"ticks": 0, "skipped_ticks": 0, "skipped_max_run": 0, "late_ticks": 0,
                "slips": {name: 0 for name, _ in groups}}
    ran = set(ticks_run)
    first, last = ticks_run[0], ticks_run[-1]
    skipped = [j for j in range(first, last + 1) if j not in ran]
    longest = max((b - a - 1 for a, b in zip(ticks_run, ticks_run[1:])), default=0)
    slips = {}
    for name, divisor in groups:
        limit_s = divisor * period_s
        missed = sum(1 for j in skipped if j % divisor == 0)
        over = sum(1 for k, late_s, busy_s in zip(ticks_run, lateness, busy)
                   if k % divisor == 0 and (late_s > limit_s or busy_s > limit_s))
        slips[name] = missed + over
    late, cost = sorted(lateness), sorted(busy)
    pick = lambda xs, q: xs[min(len(xs) - 1, int(q * len(xs)))]   # noqa: E731
    return {"ticks": len(ticks_run), "first_tick": first, "last_tick": last, "skipped_ticks": len(skipped),
            "skipped_max_run": longest, "late_ticks": sum(1 for x in late if x > period_s),
            "lateness_p50_s": pick(late, 0.5), "lateness_p99_s": pick(late, 0.99), "lateness_max_s": late[-1],
            "busy_p99_s": pick(cost, 0.99), "busy_max_s": cost[-1], "slips": slips}


def run_wall_clock(
    driver: RateGroupDriver,
    clock: WallClock,
    duration_s: float,
    stop: Callable[[], bool] = lambda: False,
    realtime: bool = True,
    rt_priority: int = DEFAULT_RT_PRIORITY,
) -> WallClockTelemetry:
    """Run the base ticks of ``round(duration_s × base_rate_hz)`` periods in real time, on a
    :class:`WallClockExecutive` whose grid starts now (its late-tick rule applies). Each tick runs
    ``driver.tick(k, lateness_s)``, so a group whose tick started more than one of its periods
    late counts a cycle slip.

    ``stop()`` is checked before each tick and ends the run early. With ``realtime`` the
    process asks for SCHED_FIFO at ``rt_priority`` where permitted, and its previous policy
    is restored when the run ends (also on an exception).
    """
    if duration_s < 0.0:
        raise ValueError(f"duration_s must be non-negative, got {duration_s}")
    n_ticks = round(duration_s * driver.base_rate_hz)
    granted = clock.try_realtime(rt_priority) if realtime else False
    try:
        executive = WallClockExecutive(clock, driver.base_period_s, epoch_s=clock.now_s())

        def tick(k: int, t_s: float, late_s: float) -> bool:
            driver.tick(k, lateness_s=late_s)
            return True

        run = executive.run(tick, stop, first_tick=0, end_tick=n_ticks)
        elapsed_s = clock.now_s() - executive.epoch_s
    finally:
        if granted:
            clock.release_realtime()
    return _summarise(run, n_ticks, driver.base_period_s, granted, elapsed_s)


def _summarise(run: ExecutiveRun, n_ticks: int, base_period_s: float, realtime: bool,
               elapsed_s: float) -> WallClockTelemetry:
    lateness_s = np.asarray(run.lateness_s)
    if lateness_s.size == 0:
        p50 = p99 = worst = 0.0
    else:
        p50, p99 = (float(v) for v in np.percentile(lateness_s, [50.0, 99.0]))
        worst = float(lateness_s.max())
    skipped = min(run.next_tick, n_ticks) - len(run.ticks_run)      # the grid from tick 0, less the ticks run
    return WallClockTelemetry(
        ticks=int(lateness_s.size),
        late_ticks=int(np.count_nonzero(lateness_s > base_period_s)),
        lateness_p50_s=p50,
        lateness_p99_s=p99,
        lateness_max_s=worst,
        realtime=realtime,
        stopped_early=run.ended_by == "stop",
        elapsed_s=elapsed_s,
        skipped_ticks=skipped,
    )
