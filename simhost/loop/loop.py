"""The one world loop: a :class:`~simhost.loop.world.World` stepped tick by tick, a transport to the
flight software, a clock policy for when each tick runs.

:class:`Loop` ``(world, transport, clock)``: ``start() -> FlightRecord``, ``step() -> bool`` (one
base tick; False once the run is over or stopped), ``finish() -> FlightRecord``, ``close()``, and
``run(progress=None, sinks=None)`` doing all of them. Base tick k:

1. ``clock.wait(k)``: when the tick may run (False: stopped);
2. ``world.sense(t_k)``: monitors, sensors through the fault injectors, operator commands;
3. ``transport.fly(k, world.tick_inputs(sensed))``: the flight software's answers;
4. ``world.take(t_k, answers)``: actuator commands held, requests, events, telemetry, radio;
5. ``world.record_row`` and ``world.step_plant``; ``world.advance()``.

Outputs: ``run(sinks=...)`` streams the record to a :class:`~simhost.sinks.base.SinkSet` as it grows —
``start`` once the record is open, ``advance`` after every tick (a batch each ``batch_ticks`` rows) —
and leaves ``end`` to the run's owner, which calls it once its own report is complete (``fsil serve``
adds its pacing report to the summary first).

The loop reads the wall clock only to measure how long the ticks take (``busy_s``, the record's
wall time under the lockstep and paced policies).
"""
from __future__ import annotations

import time
from typing import Callable

from simhost.loop.clock import ClockPolicy
from simhost.loop.transport import Transport
from simhost.loop.world import World
from simhost.record import FlightRecord
from simhost.sinks.base import SinkSet

ProgressFn = Callable[[float, float], None]
PROGRESS_EVERY_TICKS = 500


class Loop:
    """One run: ``world`` stepped on ``clock`` through ``transport``."""

    def __init__(self, world: World, transport: Transport, clock: ClockPolicy) -> None:
        self.world = world
        self.transport = transport
        self.clock = clock
        self.busy_s = 0.0          # wall seconds the ticks took
        self.stopped = False       # the clock policy's stop ended the run
        self._closed = False

    def start(self) -> FlightRecord:
        """Open the record and start the transport and the clock; the first :meth:`step` is tick 0."""
        record = self.world.start()
        try:
            self.transport.start()
            self.clock.start()
        except BaseException:
            self.close()
            raise
        return record

    def step(self) -> bool:
        """One base tick; False once the run is over (its duration, complete and settled, or stopped)."""
        w = self.world
        if not w.running:
            return False
        if not self.clock.wait(w.k):
            self.stopped = True
            return False
        started_s = time.perf_counter()
        k, t = w.k, w.t_s
        sensed = w.sense(t)
        w.take(t, self.transport.fly(k, w.tick_inputs(sensed)))
        w.record_row(t, sensed)
        w.step_plant(k, t)
        w.advance()
        self.busy_s += time.perf_counter() - started_s
        return w.running

    def finish(self) -> FlightRecord:
        """Stop the flight software, release everything, and complete the record."""
        try:
            rate_groups = self.transport.finish()
        finally:
            self.close()
        self.world.record.wall_time_s = self.clock.wall_time_s(self.busy_s)
        return self.world.finish(rate_groups)

    def close(self) -> None:
        """Release the clock policy and the transport (buses, endpoints, processes) without finishing
        the record. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self.clock.finish()
        finally:
            self.transport.close()

    def run(self, progress: ProgressFn | None = None, sinks: SinkSet | None = None) -> FlightRecord:
        """start, step until the run is over, finish; ``progress(t_s, duration_s)`` every 5 simulated s;
        ``sinks`` started and advanced tick by tick (their ``end`` is the caller's: see the module docstring)."""
        record = self.start()
        if sinks is not None:
            sinks.start(record)
        try:
            while self.step():
                if sinks is not None:
                    sinks.advance(record)
                if progress is not None and self.world.k % PROGRESS_EVERY_TICKS == 0:
                    progress(self.world.t_s, self.world.scenario.duration_s)
        except BaseException:
            self.close()
            raise
        record = self.finish()
        if progress is not None:
            progress(record.sim_time_s, record.sim_time_s)
        return record
