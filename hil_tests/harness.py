"""A flight that a test steers in simulated time, in the style of ArduPilot's autotest and
F Prime's integration-test API: start a scenario (with faults), then wait on states and
events with deadlines in simulated seconds.

    flight = Flight("scenarios/mission_single.toml", faults=["gps:off:0@20"])
    t = flight.await_state("SAFE_MODE", within_s=25)
    summary = flight.fly_to_end()

Every wait steps the lockstep runner one 100 Hz base tick at a time and fails with what
happened instead (the states visited, the faults latched) if the deadline passes first.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Iterable

from simhost.case import Case
from simhost.faults.spec import FaultSpec
from simhost.fleet import MavlinkOptions
from simhost.record import RecordEvent
from simhost.runner import LockstepRunner
from simhost.sinks.summary import build_summary, without_wall_clock


def summary_without_wall_clock(path) -> dict:
    """A JSON summary file without its wall-clock fields (simhost.sinks.summary.WALL_CLOCK_FIELDS): what
    two runs of one seed must share."""
    return without_wall_clock(json.loads(Path(path).read_text()))


GOLDEN_DIR = Path(__file__).resolve().parent.parent / "tests" / "golden"


def golden_summary(case: str) -> dict:
    """The stored golden summary ``tests/golden/<case>.json`` (already without its wall-clock fields).
    ``tests/test_golden_memory.py`` and ``hil_tests/test_golden_bus.py`` prove that the code flies it, so
    a test that needs that flight compares with the file instead of flying it again."""
    return json.loads((GOLDEN_DIR / f"{case}.json").read_text())


class Flight:
    def __init__(self, scenario: str = "scenarios/mission_single.toml", *,
                 faults: Iterable[str | FaultSpec] = (), seed: int | None = None,
                 params: dict[str, float] | None = None, mavlink: MavlinkOptions | None = None,
                 operator: bool = True, fsw_process: bool = False) -> None:
        """``mavlink``: open the vehicles' MAVLink endpoints; ``operator=False`` drops the
        scenario's operator script (the vehicles wait for commands, as under ``fsil serve``).
        What is flown is ``self.case`` (simhost.case.Case, from these keyword arguments)."""
        self.case = Case.of(scenario, seed=seed, faults=faults, params=params, operator=operator)
        self.runner = LockstepRunner(self.case.scenario, seed=self.case.seed, extra_faults=self.case.extra_faults,
                                     mavlink=mavlink, fsw_process=fsw_process)
        self.record = self.runner.start()
        self._running = True
        self._cursor = 0          # events before it have been consumed by an await_event
        self.summary: dict | None = None
        self._finished = False
        self.on_step: list[Callable[[], None]] = []   # called after every tick (a GCS reading its socket)

    @property
    def t_s(self) -> float:
        return self.runner.t_s

    def state(self, vehicle: int = 0) -> str | None:
        """The flight phase vehicle ``vehicle`` reported on the last tick run; None before the first tick
        (the world's boot telemetry until then is not a report of the flight software)."""
        if self.runner.k == 0:
            return None
        return self.runner.telemetry[vehicle].state

    def _step(self) -> None:
        if not self._running:
            raise AssertionError(f"the run ended at {self.t_s:.2f} s (its duration or end condition)")
        self._running = self.runner.step()
        for hook in self.on_step:
            hook()

    def close(self) -> None:
        """End the run (endpoints, buses and processes released); idempotent."""
        self._running = False
        if self.summary is None and not self._finished:
            self._finished = True
            self.runner.finish()

    def await_until(self, what: str, test: Callable[[], object | None], within_s: float) -> object:
        """Step until ``test`` returns something other than None (0.0 s is a time found, not a miss)."""
        deadline = self.t_s + within_s
        while True:
            found = test()
            if found is not None:
                return found
            if self.t_s > deadline + 1e-9:
                raise AssertionError(f"{what} not seen within {within_s} s (by t = {self.t_s:.2f} s); "
                                     f"states {self.states()}, faults {[f['fault_id'] for f in self.faults()]}")
            self._step()

    def await_state(self, state: str, within_s: float, vehicle: int = 0) -> float:
        """Step until vehicle ``vehicle`` reports ``state``, at most ``within_s`` simulated seconds
        from now; the simulated time it did."""
        # The telemetry read after a step is the tick just run, at t_s - dt (0.0 s after the first step).
        return self.await_until(f"v{vehicle} in {state}",
                                lambda: self.t_s - self.runner.dt_s if self.state(vehicle) == state else None,
                                within_s)

    def await_event(self, kind: str, within_s: float, vehicle: int = 0,
                    where: Callable[[RecordEvent], bool] = lambda e: True) -> RecordEvent:
        """Step until an event of ``kind`` from ``vehicle`` matching ``where`` is in the record,
        after the last one an earlier await_event returned (events are consumed in order)."""
        def found():
            events = self.record.events
            for i in range(self._cursor, len(events)):
                e = events[i]
                if e.kind == kind and e.vehicle_id == vehicle and where(e):
                    self._cursor = i + 1
                    return e
            return None
        return self.await_until(f"v{vehicle} event {kind}", found, within_s)

    def await_time(self, t_s: float) -> None:
        """Fly on until simulated time ``t_s``."""
        while self.t_s < t_s - 1e-9:
            self._step()

    def fly_to_end(self) -> dict:
        """Fly to the scenario's end and return its JSON summary."""
        while self._running:
            self._step()
        self._finished = True
        self.summary = build_summary(self.runner.finish())
        return self.summary

    def states(self, vehicle: int = 0) -> list[str]:
        return ["IDLE"] + [e.data["dst"] for e in self.record.events_of("transition", "fsw", vehicle)
                           if e.data["dst"] != e.data["src"]]

    def faults(self, vehicle: int = 0) -> list[dict]:
        return [e.data for e in self.record.events_of("fault", "fsw", vehicle)]
