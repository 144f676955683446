"""The wall-clock executive: the loop that feeds base ticks to the flight software on the wall clock.

- :class:`WallClockExecutive`: the flight computer's free-running loop (``python -m fsw --clock
  wall``, :mod:`fsw.computer`), whose docstring states the one late-tick rule of flight software
  on the wall clock; :func:`lateness_stats` summarises a run of it (:class:`ExecutiveRun`).

In lockstep there is no executive of the flight software's own: the host calls
``FlightSoftware.tick`` once per base tick (in memory, or one tick per CAN SYNC in
:mod:`fsw.computer`), and simulated time is all there is, so nothing is ever late.

Members always receive the tick's nominal time ``t_s = k / base_rate_hz`` (s), never the
wall time at which they happen to run; lateness is telemetry, not an input.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from fsw.scheduler.clock import WallClock

# A tick of the wall-clock executive: (k, t_s = k · period_s, lateness_s) -> False to end the run.
TickFn = Callable[[int, float, float], bool]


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
