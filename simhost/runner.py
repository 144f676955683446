"""The lockstep runner: the world, the radio and every vehicle's flight software on one simulated clock.

:class:`LockstepRunner` is the world loop (:class:`simhost.loop.loop.Loop`) with a lockstep
transport (in memory, virtual CAN, or one process per vehicle: :mod:`simhost.fleet`) and, by
default, the :class:`~simhost.loop.clock.Lockstep` clock policy (``fsil serve`` passes
:class:`~simhost.loop.clock.Paced`). One base tick at a time (:meth:`LockstepRunner.step`), so
tests can wait on states and events in simulated time. The tick itself is described in
:mod:`simhost.loop.world`.

:func:`fly_case` ``(case, *, bus="direct", rerun=None, sinks=()) -> FlightRecord`` flies one
:class:`~simhost.case.Case` to its end in lockstep, with ``rerun`` a ``.rrd`` path to keep the run's
rerun recording there (the campaign's per-run recording; :mod:`simhost.sinks.rerun_sink`), and
``sinks`` any other outputs (ended before it returns).

Nothing here reads the wall clock except to report the run's real-time factor.
"""
from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Sequence

from fsw.launch import launch
from simhost.can.plants import bus_refusal
from simhost.faults.spec import FaultSpec, FaultSpecError
from simhost.fleet import DirectFleet, MavlinkOptions, ProcessFleet, VirtualBusFleet
from simhost.fsw_process import FswProcesses, FswProcessOptions
from simhost.loop.clock import ClockPolicy, Lockstep
from simhost.loop.loop import Loop, ProgressFn
from simhost.loop.transport import Transport
from simhost.loop.world import Operator, Sensed, World, build_geometry, start_positions, vehicle_configs
from simhost.record import FlightRecord
from simhost.scenario.model import Scenario
from simhost.sinks.base import Sink, SinkSet

if TYPE_CHECKING:
    from pathlib import Path

    from simhost.case import Case

__all__ = ["LockstepRunner", "Operator", "fly_case", "ProgressFn", "Sensed", "build_geometry", "start_positions",
           "vehicle_configs"]


def transport_refusal(spec: FaultSpec, bus: str, fsw_process: bool) -> str | None:
    """Why the transport cannot carry out ``spec``, or None: simhost's ground station (``gcs`` faults)
    reaches in-process flight software only, not a ``python -m fsw`` process; a CAN fault (``can``) needs
    a CAN bus, which the direct, in-memory transport does not have."""
    if spec.unit == "gcs" and fsw_process:
        return ("gcs faults act on simhost's ground station, which reaches in-process flight software only: "
                "fly without --fsw-process")
    if spec.unit == "can" and bus == "direct" and not fsw_process:
        return ("can faults act on the vehicle's CAN bus, and --bus direct hands the flight software its inputs "
                "in memory, with no bus: fly it --bus virtual or --fsw-process")
    return None


def _refuse_transport_faults(faults: tuple[FaultSpec, ...], bus: str, fsw_process: bool, path: str) -> None:
    """Refuse (FaultSpecError, ``fsil run`` exits 2) a fault the transport cannot carry out
    (:func:`transport_refusal`)."""
    for spec in faults:
        reason = transport_refusal(spec, bus, fsw_process)
        if reason is not None:
            raise FaultSpecError(spec.describe(), f"{path}: {reason}")


class LockstepRunner:
    """Flies a scenario on simulated time: a 100 Hz base tick, the plant at physics_hz."""

    def __init__(self, scenario: Scenario, seed: int | None = None,
                 extra_faults: tuple[FaultSpec, ...] = (), bus: str = "direct", fsw_process: bool = False,
                 mavlink: MavlinkOptions | None = None, capture_buses: bool = False,
                 process_options: FswProcessOptions | None = None, clock: ClockPolicy | None = None) -> None:
        """``bus``: "direct" hands each vehicle its inputs in memory; "virtual" carries the sensor
        frames, SYNC, the actuator command and ACK over one python-can virtual bus per vehicle,
        encoded with the CAN ICD (radio frames and operator commands stay in memory).
        ``fsw_process``: one ``python -m fsw`` process per vehicle over a socketcand hub (the bus
        protocol of "virtual", across processes); it is its own transport, whatever ``bus`` says.
        ``mavlink``: open every vehicle's MAVLink endpoint. ``capture_buses``: keep every CAN frame
        and MAVLink datagram in the record's bus log (for the candump and tlog sinks). ``clock``:
        the clock policy (default :class:`~simhost.loop.clock.Lockstep`)."""
        if fsw_process:
            bus = "socketcand"
        if bus not in ("direct", "virtual", "socketcand"):
            raise ValueError(f"bus {bus!r} is not one of direct, virtual (or socketcand with fsw_process)")
        if bus == "socketcand" and not fsw_process:
            raise ValueError("bus 'socketcand' carries the lockstep between processes: use fsw_process=True")
        refusal = bus_refusal(scenario.plant)
        if bus != "direct" and refusal is not None:
            raise ValueError(f"bus {bus!r}: {scenario.path} flies the {scenario.plant} plant, {refusal}; "
                             "it flies direct only")
        self.bus = bus
        _refuse_transport_faults(tuple(scenario.faults) + tuple(extra_faults), bus, fsw_process, str(scenario.path))
        self.world = World(scenario, seed, extra_faults, capture_buses)
        self.vehicles = [] if fsw_process else [launch(cfg, scenario.params) for cfg in vehicle_configs(scenario)]
        self.fleet = self._transport(fsw_process, mavlink, process_options)
        if isinstance(self.fleet, (VirtualBusFleet, ProcessFleet)):
            self.fleet.can.faults = list(self.world.injectors)      # the CAN faults act between the two ends
            self.fleet.can.actuator_mode = self.world.plant.actuator_layout.kind
        self.fsw_process = fsw_process
        self.loop = Loop(self.world, self.fleet, clock if clock is not None else Lockstep())

    def _transport(self, fsw_process: bool, mavlink: MavlinkOptions | None,
                   process_options: FswProcessOptions | None) -> Transport:
        w = self.world
        can_tap = w.tap_can if w.capture_buses else None
        if fsw_process:
            options = process_options or FswProcessOptions()
            if mavlink is not None:
                options = dataclasses.replace(options, mavlink=True, gcs_port_base=mavlink.gcs_port_base,
                                              bind_port_base=mavlink.bind_port_base, origin_lla=mavlink.origin_lla)
            processes = FswProcesses(vehicle_configs(w.scenario), dict(w.scenario.params), options)
            return ProcessFleet(processes, w.vehicle_ids, can_tap)
        if self.bus == "virtual":
            return VirtualBusFleet(self.vehicles, w.vehicle_ids, f"fsil-{id(self):x}", mavlink, can_tap)
        return DirectFleet(self.vehicles, mavlink)

    # -- what the callers read ------------------------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        return self.world.scenario

    @property
    def seed(self) -> int:
        return self.world.seed

    @property
    def dt_s(self) -> float:
        return self.world.dt_s

    @property
    def plant(self):
        return self.world.plant

    @property
    def record(self) -> FlightRecord:
        return self.world.record

    @property
    def telemetry(self) -> list:
        return self.world.telemetry

    @property
    def k(self) -> int:
        return self.world.k

    @property
    def t_s(self) -> float:
        """The simulated time of the next step."""
        return self.world.t_s

    @property
    def capture_buses(self) -> bool:
        return self.world.capture_buses

    @property
    def end_conditions(self) -> bool:
        """False: fly until the duration or a stop, whatever the scenario's end condition (fsil serve)."""
        return self.world.end_conditions

    @end_conditions.setter
    def end_conditions(self, value: bool) -> None:
        self.world.end_conditions = value

    # -- stepping: start(), step() until it returns False, finish(); run() does all three ------------
    def start(self) -> FlightRecord:
        """Open the flight record; the first :meth:`step` is base tick 0."""
        return self.loop.start()

    def step(self) -> bool:
        """One base tick; False once the run is over (its duration, or complete and settled)."""
        return self.loop.step()

    def finish(self) -> FlightRecord:
        return self.loop.finish()

    def close(self) -> None:
        """Release the fleet (buses, endpoints, processes) without finishing the record."""
        self.loop.close()

    def run(self, progress: ProgressFn | None = None, sinks: SinkSet | None = None) -> FlightRecord:
        return self.loop.run(progress, sinks)


def fly_case(case: Case, *, bus: str = "direct", rerun: str | Path | None = None,
             sinks: Sequence[Sink] = (), recording_id: str | None = None) -> FlightRecord:
    """Fly ``case`` to its end in lockstep (``bus`` "direct" or "virtual") and return its record; with
    ``rerun`` (a ``.rrd`` path) the run's recording is written there (``recording_id``: the recording's
    id, default ``SCENARIO-seedN``). ``sinks`` are fed and ended too. rerun is imported only when a
    recording is asked for."""
    outputs = list(sinks)
    if rerun is not None:
        from simhost.sinks.rerun_sink import RerunSink, RerunTarget       # rerun only when asked for
        outputs.append(RerunSink(RerunTarget("file", path=str(rerun)), recording_id=recording_id))
    runner = LockstepRunner(case.scenario, seed=case.seed, extra_faults=case.extra_faults, bus=bus,
                            capture_buses=rerun is not None and bus != "direct")
    sink_set = SinkSet(outputs)
    record = runner.run(sinks=sink_set)
    sink_set.end(record)
    return record
