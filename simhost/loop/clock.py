"""Clock policies: how the world loop advances against the wall clock, each with its one late-tick rule.

A policy (:class:`ClockPolicy`) is asked before every base tick whether, and when, the tick may
run; it never changes what a tick computes (the world runs on simulated time, ``t_k = k · 0.01 s``):

- ``start()``: just before tick 0 (after the transport has started);
- ``wait(k) -> bool``: return when tick k may run; False: stop now (the run's stop event is set);
- ``finish()``: after the last tick, also after an exception (idempotent);
- ``wall_time_s(busy_s) -> float``: the run's wall time for the record, given the wall seconds
  the ticks themselves took.

- :class:`Lockstep`: as fast as possible (``fsil run``, the tests).
- :class:`Paced` ``(speed, stop)``: tick k no earlier than ``k · 0.01 s / speed`` of wall time
  (``fsil serve``, ``--speed``).
- :class:`FreeRunning` ``(stop, realtime, rt_priority)``: the simulator on the wall clock at x1
  against free-running flight computers (``--clock wall``).

Each class's docstring states its late-tick rule; the code follows it. Also here:
:class:`TickPacer` (absolute deadlines), :class:`RealtimeThreads` (SCHED_FIFO for this process's
threads) and :func:`lateness_summary`.
"""
from __future__ import annotations

import gc
import os
import threading
import time
from typing import Callable, Protocol

import numpy as np

BASE_PERIOD_S = 0.01       # the base tick (s): fsw.launch.BASE_RATE_HZ = 100 Hz


class ClockPolicy(Protocol):
    """How the loop advances (see the module docstring)."""

    def start(self) -> None: ...

    def wait(self, k: int) -> bool: ...

    def finish(self) -> None: ...

    def wall_time_s(self, busy_s: float) -> float: ...


def _stopped(stop: threading.Event | None) -> bool:
    return stop is not None and stop.is_set()


class Lockstep:
    """As fast as possible: tick k runs as soon as tick k−1 is done.

    Late-tick rule: there is no deadline, so no tick is ever late. The record's wall time is the
    time the ticks took (not the caller's time between them). ``stop``: an optional event that ends
    the run before the next tick.
    """

    def __init__(self, stop: threading.Event | None = None) -> None:
        self.stop = stop

    def start(self) -> None:
        pass

    def wait(self, k: int) -> bool:
        return not _stopped(self.stop)

    def finish(self) -> None:
        pass

    def wall_time_s(self, busy_s: float) -> float:
        return busy_s


class Paced:
    """Paced to the wall clock at ``speed`` simulated seconds per wall second (``fsil serve``).

    Late-tick rule: tick k is due at ``origin + (k − origin_k) · 0.01 s / speed`` (absolute
    deadlines from an origin, at first the start and tick 0). A tick that is due later waits for
    its deadline (a stop ends the wait). A tick that starts late runs at once; if it is more than
    one paced period late it counts as a late tick and the pacing restarts from it (origin = now,
    origin_k = k): there is no catch-up burst, simulated time falls behind instead. A tick late by
    up to one period leaves the origin alone, so the next ticks catch up that much.
    ``late_ticks`` and ``max_lateness_s`` (wall s) report it. The record's wall time is the time
    the ticks took, as in lockstep.
    """

    def __init__(self, speed: float, stop: threading.Event | None = None,
                 time_source: Callable[[], float] = time.monotonic) -> None:
        if not speed > 0:
            raise ValueError(f"speed {speed} must be positive")
        self.speed = speed
        self.period_s = BASE_PERIOD_S / speed
        self.stop = stop if stop is not None else threading.Event()
        self._now = time_source
        self.late_ticks = 0
        self.max_lateness_s = 0.0
        self._origin_s, self._origin_k = 0.0, 0

    def start(self) -> None:
        self._origin_s, self._origin_k = self._now(), 0

    def wait(self, k: int) -> bool:
        if self.stop.is_set():
            return False
        deadline_s = self._origin_s + (k - self._origin_k) * self.period_s
        wait_s = deadline_s - self._now()
        if wait_s > 0:
            return not self.stop.wait(wait_s)
        late_s = -wait_s
        self.max_lateness_s = max(self.max_lateness_s, late_s)
        if late_s > self.period_s:
            self.late_ticks += 1
            self._origin_s, self._origin_k = self._now(), k      # no catch-up burst
        return True

    def finish(self) -> None:
        pass

    def wall_time_s(self, busy_s: float) -> float:
        return busy_s


class TickPacer:
    """Absolute wall-clock deadlines ``start + k · period_s`` (s); ``wait(k)`` sleeps to tick k's and
    returns how late it is (s). A late tick returns at once: nothing is skipped, the caller catches up.
    ``time_source`` and ``sleep`` are injectable for tests."""

    def __init__(self, period_s: float, time_source: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be positive, got {period_s}")
        self.period_s = period_s
        self._now = time_source
        self._sleep = sleep
        self._origin_s: float | None = None

    def start(self) -> None:
        self._origin_s = self._now()

    def elapsed_s(self) -> float:
        return self._now() - self._origin_s if self._origin_s is not None else 0.0

    def wait(self, k: int) -> float:
        if self._origin_s is None:
            raise RuntimeError("TickPacer.wait before start")
        deadline_s = self._origin_s + k * self.period_s
        remaining_s = deadline_s - self._now()
        if remaining_s > 0.0:
            self._sleep(remaining_s)
        return max(0.0, self._now() - deadline_s)


class RealtimeThreads:
    """SCHED_FIFO for every thread of this process where permitted (Linux, CAP_SYS_NICE or
    RLIMIT_RTPRIO), and back to the policies they had. Threads started later inherit the policy of
    the thread that starts them. ``acquire`` never raises: it returns whether it was granted."""

    def __init__(self, priority: int) -> None:
        self.priority = priority
        self._saved: dict[int, tuple[int, int]] = {}

    def acquire(self) -> bool:
        for thread in threading.enumerate():
            tid = thread.native_id
            try:
                previous = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(self.priority))
            except (AttributeError, OSError, ValueError, TypeError):
                continue                      # not permitted, or the thread has just ended
            self._saved[tid] = previous
        return bool(self._saved)

    def release(self) -> None:
        for tid, (policy, priority) in self._saved.items():
            try:
                os.sched_setscheduler(tid, policy, os.sched_param(priority))
            except (AttributeError, OSError, ValueError):
                pass                          # the thread has ended
        self._saved.clear()


def lateness_summary(lateness_s: list[float], period_s: float) -> dict:
    """Ticks, late ticks (more than one period late) and the p50/p99/max lateness (s) of a loop."""
    if not lateness_s:
        return {"ticks": 0, "late_ticks": 0, "lateness_p50_s": 0.0, "lateness_p99_s": 0.0, "lateness_max_s": 0.0}
    values = np.asarray(lateness_s)
    p50, p99 = (float(v) for v in np.percentile(values, [50.0, 99.0]))
    return {"ticks": int(values.size), "late_ticks": int(np.count_nonzero(values > period_s)),
            "lateness_p50_s": p50, "lateness_p99_s": p99, "lateness_max_s": float(values.max())}


class FreeRunning:
    """The simulator on the wall clock at x1, against flight computers that keep their own clocks.

    Late-tick rule: tick k is due at ``start + k · 0.01 s`` (absolute deadlines from the start,
    never moved). A tick that is due later sleeps to its deadline; a late tick runs at once, and
    every tick runs: after a stall the ticks run back to back until the schedule is met again (the
    plant integrates fixed steps, so simulated time catches up with the wall clock). Each tick's
    lateness is kept (``lateness_s``; :meth:`summary`: ticks, late ticks — more than one period
    late —, p50/p99/max). The run's stop event is checked before each tick. The record's wall time
    is the wall time since the start.

    While it runs the collector's heap is frozen (the world built so far lives for the run; a full
    collection over it, ~20 ms, would stall two ticks) and, with ``realtime``, every thread of the
    process runs at SCHED_FIFO ``rt_priority`` where permitted (``realtime_granted``).
    """

    def __init__(self, stop: threading.Event | None = None, realtime: bool = True, rt_priority: int = 40,
                 pacer: TickPacer | None = None) -> None:
        self.stop = stop
        self.realtime = realtime
        self.pacer = pacer if pacer is not None else TickPacer(BASE_PERIOD_S)
        self._threads = RealtimeThreads(rt_priority)
        self.realtime_granted = False
        self.lateness_s: list[float] = []
        self._frozen = False

    def start(self) -> None:
        gc.collect()
        gc.freeze()
        self._frozen = True
        self.realtime_granted = self._threads.acquire() if self.realtime else False
        self.pacer.start()

    def wait(self, k: int) -> bool:
        if _stopped(self.stop):
            return False
        self.lateness_s.append(self.pacer.wait(k))
        return True

    def finish(self) -> None:
        self._threads.release()
        if self._frozen:
            gc.unfreeze()
            self._frozen = False

    def wall_time_s(self, busy_s: float) -> float:
        return self.pacer.elapsed_s()

    def summary(self) -> dict:
        """The simulator's lateness (s) and whether it ran at SCHED_FIFO."""
        return {**lateness_summary(self.lateness_s, self.pacer.period_s), "realtime": self.realtime_granted}
