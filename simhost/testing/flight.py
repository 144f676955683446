"""A flight that a test steers in simulated time, in the style of ArduPilot's autotest and
F Prime's integration-test API: start a scenario (with faults), then wait on states, events and
faults with deadlines in simulated seconds, and inject faults as it flies.

    flight = Flight("scenarios/mission_single.toml", faults=["gps:off:0@26.5"])
    fault = flight.assert_fault(detector="heartbeat", within_s=30)
    t_s = flight.await_state("SAFE_MODE", within_s=2)
    summary = flight.fly_to_end()

Interface (times in simulated seconds, ``vehicle`` a vehicle id, default 0):

- waits: ``await_state(state, within_s)``, ``await_event(kind, within_s, where=...)``,
  ``assert_fault(detector=, fault_id=, source=, within_s=)``, ``await_until(what, test, within_s)``,
  ``await_time(t_s)``, ``fly_to_end()`` (the JSON summary). A deadline counts from the flight's time
  when the wait starts; a missed one raises AssertionError saying what happened instead (the states
  visited, the faults latched).
- ``inject(spec)``: a fault from now (a spec text without ``@T``, e.g. ``"gps:off"`` or
  ``"v1/baro:off:2+3"``), or at a later time, through the vehicle's fault injector, as
  MAV_CMD_INJECT_FAILURE does; recorded in the summary's ``faults_injected`` and as a ``harness``
  event ``fault_injected``.
- what happened: ``t_s`` (the time of the next tick), ``state()``, ``states()``, ``faults()``,
  ``record`` (simhost.record.FlightRecord), ``case`` (the simhost.case.Case flown).
- ``close()`` (idempotent; also ``with Flight(...) as flight:``) releases endpoints, buses and
  processes; ``closed`` tells whether it has been.

Every wait steps the lockstep runner one 100 Hz base tick at a time, so nothing here reads the wall
clock and the same case flies the same way on any host.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Iterable

from simhost.case import Case
from simhost.faults.spec import FaultSpec, FaultSpecError, check_plant, check_vehicle, parse_fault
from simhost.fleet import MavlinkOptions
from simhost.record import RecordEvent
from simhost.runner import LockstepRunner, transport_refusal
from simhost.sinks.summary import build_summary, without_wall_clock

__all__ = ["Flight", "summary_without_wall_clock"]

_EPS_S = 1e-9     # ticks accumulate float error: a deadline "at" a tick is met on it


def summary_without_wall_clock(path) -> dict:
    """A JSON summary file without its wall-clock fields (simhost.sinks.summary.WALL_CLOCK_FIELDS): what
    two runs of one seed must share."""
    return without_wall_clock(json.loads(Path(path).read_text()))


def fault_matches(fault: dict, detector: str | None, fault_id: str | None, source: str | None) -> bool:
    """Whether a recorded fault (its event data: fault_id, detector, source, t_s, reason) matches; None
    matches anything. ``source`` matches the fault's source, its instance or its kind: ``"gps"`` and
    ``"gps1"`` both match ``"gps1:pos"``."""
    if detector is not None and fault["detector"] != detector:
        return False
    if fault_id is not None and fault["fault_id"] != fault_id:
        return False
    if source is None:
        return True
    head = fault["source"].split(":", 1)[0]
    return source in (fault["source"], head, head.rstrip("0123456789"))


def describe_fault(fault: dict) -> str:
    """One recorded fault as a line: ``t=26.81 s HB_TIMEOUT detector=heartbeat source=gps1 (reason)``."""
    return (f"t={fault['t_s']:.2f} s {fault['fault_id']} detector={fault['detector']} "
            f"source={fault['source']} ({fault['reason']})")


class Flight:
    """One lockstep run of a case, stepped by its waits; see the module docstring."""

    def __init__(self, scenario: str | Path = "scenarios/mission_single.toml", *,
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
        self._fault_cursor = 0    # fault events before it have been consumed by an assert_fault
        self.summary: dict | None = None
        self._finished = False
        self.injected: list[FaultSpec] = []            # the faults inject() added, in order
        self.on_step: list[Callable[[], None]] = []   # called after every tick (a GCS reading its socket)

    def __enter__(self) -> "Flight":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def t_s(self) -> float:
        return self.runner.t_s

    @property
    def closed(self) -> bool:
        """True once the run is over for this flight: closed, or flown to its end."""
        return self._finished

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

    # -- waits ------------------------------------------------------------------------------------------
    def await_until(self, what: str, test: Callable[[], object | None], within_s: float,
                    missed: Callable[[], str] | None = None) -> object:
        """Step until ``test`` returns something other than None (0.0 s is a time found, not a miss).
        ``missed``: what the failure says happened instead (default: the states and the faults' ids)."""
        deadline = self.t_s + within_s
        while True:
            found = test()
            if found is not None:
                return found
            if self.t_s > deadline + _EPS_S:
                seen = missed() if missed is not None else \
                    f"states {self.states()}, faults {[f['fault_id'] for f in self.faults()]}"
                raise AssertionError(f"{what} not seen within {within_s} s (by t = {self.t_s:.2f} s); {seen}")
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

    def assert_fault(self, detector: str | None = None, fault_id: str | None = None, source: str | None = None,
                     *, within_s: float, vehicle: int = 0) -> dict:
        """Step until vehicle ``vehicle``'s flight software latches a fault matching ``detector``,
        ``fault_id`` and ``source`` (None: any; ``source`` also matches by instance or kind, "gps"
        for "gps1:pos"), at most ``within_s`` simulated seconds from now; the fault (fault_id,
        detector, source, t_s [s], reason). Faults are consumed in order: a second call finds a later
        fault than the first returned. A miss fails listing every fault the vehicle latched."""
        if not within_s >= 0:
            raise ValueError(f"assert_fault: within_s={within_s!r} is not a time >= 0 s")
        wanted = ", ".join(f"{k}={v!r}" for k, v in
                           (("detector", detector), ("fault_id", fault_id), ("source", source)) if v is not None)

        def found():
            faults = self.faults(vehicle)
            for i in range(self._fault_cursor, len(faults)):
                if fault_matches(faults[i], detector, fault_id, source):
                    self._fault_cursor = i + 1
                    return faults[i]
            return None

        def missed() -> str:
            faults = self.faults(vehicle)
            seen = "\n  ".join(describe_fault(f) for f in faults) if faults else "none"
            return f"states {self.states(vehicle)}; faults seen:\n  {seen}"
        return self.await_until(f"v{vehicle} fault matching {wanted or 'anything'}", found, within_s, missed)

    def await_time(self, t_s: float) -> None:
        """Fly on until simulated time ``t_s``."""
        while self.t_s < t_s - _EPS_S:
            self._step()

    def fly_to_end(self) -> dict:
        """Fly to the scenario's end and return its JSON summary."""
        while self._running:
            self._step()
        self._finished = True
        self.summary = build_summary(self.runner.finish())
        return self.summary

    # -- faults ----------------------------------------------------------------------------------------
    def inject(self, spec: str | FaultSpec) -> FaultSpec:
        """Add a fault to the running flight: a spec text without ``@T`` starts now (``"gps:off"``,
        ``"v0/gyro:stuck:1+2.5"``: 2.5 s from now), one with ``@T`` or a :class:`FaultSpec` at its own
        time, which may not be in the past. The vehicle's injector applies it from the next tick, as
        it does a MAV_CMD_INJECT_FAILURE request; a spec the run cannot carry (no such vehicle, a
        motor on the point mass, a CAN fault without a bus) raises FaultSpecError. The spec added."""
        if self._finished or not self._running:
            raise AssertionError(f"inject({spec!r}): the run is over (at {self.t_s:.2f} s)")
        now_s = round(self.t_s, 6)
        if isinstance(spec, str) and "@" not in spec:
            head, plus, duration = spec.strip().partition("+")
            spec = f"{head}@{now_s:g}{plus}{duration}"
        fault = parse_fault(spec) if isinstance(spec, str) else spec
        if fault.t_start_s < self.t_s - self.runner.dt_s / 2:
            raise FaultSpecError(fault.describe(), f"starts at {fault.t_start_s:g} s, before the flight's time "
                                                   f"{now_s:g} s (leave out '@T' to inject it now)")
        scenario = self.case.scenario
        check_vehicle(fault, scenario.n_vehicles)
        check_plant(fault, scenario.plant, str(scenario.path))
        refusal = transport_refusal(fault, self.runner.bus, self.runner.fsw_process)   # a CAN fault in memory
        if refusal is not None:
            raise FaultSpecError(fault.describe(), refusal)
        world = self.runner.world
        world.injectors[world.vehicle_ids.index(fault.vehicle)].add(fault)
        self.record.faults_injected.append(fault.to_dict())
        self.record.event(self.t_s, fault.vehicle, "harness", "fault_injected", fault.describe(), fault.to_dict())
        self.injected.append(fault)
        return fault

    # -- what happened ---------------------------------------------------------------------------------
    def states(self, vehicle: int = 0) -> list[str]:
        return ["IDLE"] + [e.data["dst"] for e in self.record.events_of("transition", "fsw", vehicle)
                           if e.data["dst"] != e.data["src"]]

    def faults(self, vehicle: int = 0) -> list[dict]:
        return [e.data for e in self.record.events_of("fault", "fsw", vehicle)]
