"""Free-running flight: the simulator on the wall clock, each flight computer on its own (``--clock wall``).

As on a rig whose flight computer cannot be paused, there is no SYNC/ACK handshake: the simulator
publishes the sensors in real time at their own rates, the flight computers (``python -m fsw
--clock wall``, one process per vehicle) run their rate groups on their WallClock and answer when
they are ready, and each side takes what has arrived when it ticks.

Interface
---------
- :class:`FreeRunner` ``(scenario, seed=None, extra_faults=(), capture_buses=False, options=None, mavlink=None,
  stop=None)``;
  ``run(progress=None) -> FlightRecord``: the same record as :class:`~simhost.runner.LockstepRunner`
  (the summary sink, the plot and the candump read it unchanged), plus ``record.final[vid]
  ["free_running"]`` per vehicle and ``record.free_running`` for the run (below).
- :data:`GENERAL_PURPOSE_HOST_PARAMS`: the timing allowances for a host that is not real-time (below).
- :class:`FreeRunOptions` (``dead_after_s``, ``realtime``, ``rt_priority``, ``can_bus``).
- :class:`FreeRunningFleet`: the free-running transport (:class:`simhost.loop.transport.Transport`).
- :func:`stalls_beyond_allowances` ``(record.free_running, params) -> list[str]``.
- :func:`format_free_running` ``(record.free_running) -> str``: the lines ``fsil run --clock wall
  --fsw-process`` prints under its table (simhost.cli flies it; ``--clock wall`` without
  ``--fsw-process`` is refused there: the in-process flight software has no clock of its own).

The simulator's loop is the world loop (:class:`simhost.loop.loop.Loop`) with the
:class:`~simhost.loop.clock.FreeRunning` clock policy (base tick k, simulated time ``t_k = k ·
0.01 s`` = wall time since the loop started; its docstring states the late-tick rule) and the
:class:`FreeRunningFleet` transport:
the world senses (:mod:`simhost.loop.world`); the :class:`~fsw.rig.RigTick` k (radio frames
delivered, operator commands due, rate-group hangs) goes to each flight computer, then the samples
on CAN (:class:`~simhost.can.freerun.CanFreeRun`); the actuator commands that arrived are drained
and the RigReports received so far taken (telemetry, events, acks and radio frames for the
record); the row is recorded and the plant steps with the commands held. The run ends at the
scenario's end condition or its duration.

Time alignment. Both sides count base ticks of 0.01 s from the simulator's start: the flight
computer waits for the first RigTick and takes the earliest ``arrival − tick · 0.01 s`` of the
RigTicks it receives as the simulator's tick-0 epoch on its own clock (the two processes share the
host's monotonic clock, so the offset does not drift; the min filter discards late pipe
deliveries). Its tick k runs 5 ms (half a period) after that epoch plus ``k · 0.01 s`` and carries
``t_s = k · 0.01 s``, so a sample stamped with validity tick k by the simulator is fused at the
same time by the estimator as in lockstep. Nominally the flight computer's tick k sees the samples
of the simulator's tick k, and the plant flies over ``[t_k, t_k+1)`` the command of the flight
computer's tick k−1: one base tick (10 ms) of actuator delay, where lockstep has none.

Tolerated lateness (what the flight software does with it; defaults of the parameter table):

- Sensor samples that arrive late are fused at their validity time while they are within the
  estimator's replay window (``EKF_HORIZON`` 0.5 s after the IMU clock); older ones are dropped. A
  GPS fix is already 0.15 s old when delivered, so it may come 0.35 s late.
- A simulator stall makes the sensors silent: an IMU is unhealthy after ``EKF_IMU_TOUT`` (50 ms)
  and its heartbeat times out after 60 ms (period + max(1.5 periods, ``FD_SNS_JIT_MIN`` 50 ms));
  baro 70 ms, GPS and battery 250 ms. A stall beyond that is a sensor fault (failover, then
  EMERGENCY), which is right for a rig: the samples did stop.
- The flight computer's own stalls skip ticks (no burst): each skipped cycle tick is a slip of its
  rate group; the 100 Hz group misses its watchdog deadline (``FD_WDG_MISSES`` = 3) when 40 ms pass
  between two of its cycles, i.e. 3 skipped base ticks raise WDG_MISSED (EMERGENCY).
- On a general-purpose host these are a flight computer's allowances for a process that is not one:
  the host freezes every process at once (measured on 2-core CI VMs: 30-170 ms, several times in
  a 40 s flight), and each freeze is a stall of both sides that the defaults call a sensor and a
  software fault. :data:`GENERAL_PURPOSE_HOST_PARAMS` widens exactly the timing allowances to
  0.3 s (IMU and baro timeouts, the sensor heartbeat jitter floor, the late-sample bound, 30 watchdog misses: a stall of
  up to 29 base ticks, 0.29 s, is ridden out; it stays inside EKF_HORIZON, so every late sample is
  still fused): ``fsil run --clock wall --fsw-process --param EKF_IMU_TOUT=0.3 --param
  EKF_BARO_TOUT=0.35 --param FD_SNS_JIT_MIN=0.3 --param FD_SNS_LAT=0.3 --param FD_WDG_MISSES=30``. The price is a real
  sensor loss or hang found after 0.3 s instead of 50 ms; the detectors themselves are tested in
  lockstep, at the defaults.
- The simulator side: an actuator command that has not arrived by the simulator's tick is held
  (the vehicle keeps its last command, as an ESC keeps its last set-point; zero thrust before the
  first); the ticks flown on a held command are counted. A vehicle that sends no command for
  ``dead_after_s`` wall seconds (default 10), or whose process dies, stops the run with
  :class:`~simhost.fsw_process.FswProcessError`.

Reported (``record.free_running``, also in the JSON summary's ``free_running``):
``simulator`` (the loop's tick lateness: ticks, late_ticks — more than one period late —,
p50/p99/max s), ``can`` (frames sent, received, dropped, commands received, samples unsent) and
``vehicles[vid]`` = ``record.final[vid]["free_running"]``: ``fsw_clock`` (the flight computer's
RigFinal clock: ticks run and skipped, lateness p50/p99/max, execution time, slips per rate group,
phase), ``commands_per_tick`` (how many ACT_CMD arrived per simulator tick: "0", "1", "2", ...),
``held_ticks`` and ``held_max_run`` (ticks flown on a held command, the longest run of them), and
``report_lag_ticks`` (simulator tick minus the tick of the latest RigReport: p50, max; 1 nominal);
and ``beyond_allowances`` (:func:`stalls_beyond_allowances`: the stalls longer than the launch
parameters tolerate, as text; ``fsil run`` then prints the wider allowances to fly with).
``record.final[vid]["scheduler"]`` holds the rate groups' own slip counts as in lockstep (there,
only the software-hang fault slips: the FSW's tick does not pass the wall-clock lateness to its
rate-group driver; the clock's slips are in ``fsw_clock``).

Wall time: this module reads it for pacing, lateness and the dead-vehicle timeout only.
Determinism does not survive free-running: the same seed gives the same wind and sensor noise, but
which command flies which tick depends on the host's scheduling.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from fsw.interface import ActuatorCmd
from fsw.params import ParamStore
from fsw.rig import RigReport, RigTick
from simhost.can.freerun import ActuatorArrival, CanFreeRun
from simhost.can.plants import bus_refusal
from simhost.faults.spec import FaultSpec, FaultSpecError
from simhost.fleet import CanTap, MavlinkOptions
from simhost.fsw_process import FswProcessError, FswProcesses, FswProcessOptions
from simhost.loop.clock import FreeRunning
from simhost.loop.loop import Loop, ProgressFn
from simhost.loop.transport import FleetTick, TickInputs
from simhost.loop.world import World, vehicle_configs
from simhost.record import FlightRecord
from simhost.scenario.model import Scenario
from simhost.sinks.base import SinkSet

# Launch parameters for flying free-running on a host that is not real-time (see the docstring):
# every timing allowance 0.3 s, still inside the estimator's replay window EKF_HORIZON (0.5 s).
GENERAL_PURPOSE_HOST_PARAMS: Mapping[str, float] = MappingProxyType({
    "EKF_IMU_TOUT": 0.3,      # s, IMU silent this long: unhealthy (default 0.05)
    "EKF_BARO_TOUT": 0.35,    # s, baro (default 0.2)
    "FD_SNS_JIT_MIN": 0.3,    # s, heartbeat allowance floor: IMU 0.31 s, baro 0.32 s, GPS 0.4 s
    "FD_WDG_MISSES": 30,      # 100 Hz group: 30 missed deadlines (default 3)
    "FD_SNS_LAT": 0.3,        # s, a sample this late on arrival raises HB_LATENCY (default 0.05): a frozen host's
                              # frames all arrive late by the freeze
})


@dataclass(frozen=True, slots=True)
class FreeRunOptions:
    """``dead_after_s``: wall seconds without an actuator command after which a vehicle's flight
    computer is declared dead (also how long it may wait for the first rig message).
    ``can_bus``: a ``--can`` template for a rig's own buses (:func:`simhost.can.transports.rig_buses`).
    ``realtime``: run the simulator's threads at SCHED_FIFO ``rt_priority`` where permitted (the
    flight computers ask for it themselves, at their WallClock's priority 50)."""

    dead_after_s: float = 10.0
    realtime: bool = True
    rt_priority: int = 40
    can_bus: str | None = None     # the rig's own buses (FswProcessOptions.can_bus); None: a private hub


class _VehicleTally:
    """One vehicle's free-running counts, as seen from the simulator."""

    def __init__(self, started_s: float) -> None:
        self.commands_per_tick: dict[int, int] = {}
        self.held_ticks = 0
        self.held_max_run = 0
        self._held_run = 0
        self._flown = False                 # a first command has arrived
        self.last_arrival_s = started_s      # wall s (the transport's clock)
        self.report_lags: list[int] = []
        self.reports = 0

    def command(self, arrival: ActuatorArrival, wall_s: float) -> None:
        n = arrival.arrived
        self.commands_per_tick[n] = self.commands_per_tick.get(n, 0) + 1
        if n:
            self._flown = True
            self.last_arrival_s = wall_s
            self._held_run = 0
        elif self._flown:
            self.held_ticks += 1
            self._held_run += 1
            self.held_max_run = max(self.held_max_run, self._held_run)

    @property
    def flown(self) -> bool:
        """A first actuator command has arrived."""
        return self._flown

    def reported(self, k: int, reports: list[RigReport]) -> None:
        self.reports += len(reports)
        if reports:
            self.report_lags.append(k - reports[-1].tick)

    def summary(self, fsw_clock: dict) -> dict:
        lags = np.asarray(self.report_lags) if self.report_lags else np.zeros(1, dtype=int)
        return {"fsw_clock": dict(fsw_clock),
                "commands_per_tick": {str(n): c for n, c in sorted(self.commands_per_tick.items())},
                "held_ticks": self.held_ticks, "held_max_run": self.held_max_run,
                "report_lag_ticks": {"p50": float(np.percentile(lags, 50.0)), "max": int(lags.max()),
                                     "min": int(lags.min())},
                "reports": self.reports}


class FreeRunningFleet:
    """The free-running transport: one ``python -m fsw --clock wall`` per vehicle (started by the
    constructor), no SYNC/ACK. ``fly`` sends RigTick k, publishes the sensor samples on CAN, and
    takes whatever has arrived: the latest actuator command per vehicle (held when none came) and
    the RigReports so far. A vehicle without a command for ``dead_after_s`` wall seconds, or whose
    process died, raises :class:`~simhost.fsw_process.FswProcessError`."""

    def __init__(self, processes: FswProcesses, ids: list[int], dead_after_s: float,
                 can_tap: CanTap | None = None, idle: ActuatorCmd | None = None) -> None:
        """``idle``: the command held before a vehicle's first (default zero thrust)."""
        self.processes = processes
        self.ids = ids
        self.dead_after_s = dead_after_s
        buses = processes.start()
        try:
            self.can = CanFreeRun(buses, ids, idle=idle)
        except BaseException:
            processes.close()
            raise
        self.can.tap = can_tap
        self.tallies = [_VehicleTally(0.0) for _ in ids]
        self.finals: list = []
        self._origin_s = time.monotonic()

    def start(self) -> None:
        self.processes.poll_reports()        # the readers run before any flight computer ticks
        self._origin_s = time.monotonic()

    def fly(self, k: int, inputs: TickInputs) -> FleetTick:
        self.processes.send([RigTick(k, tuple(inputs.radio_rx[i]), inputs.commands[i], tuple(inputs.hangs[i]),
                                     inputs.answers_for(i))
                             for i in range(len(self.ids))])
        self.can.publish(inputs.frames)
        wall_s = time.monotonic() - self._origin_s
        arrivals = self.can.collect()
        for i, arrival in enumerate(arrivals):
            self.tallies[i].command(arrival, wall_s)
            if wall_s - self.tallies[i].last_arrival_s > self.dead_after_s:
                raise FswProcessError(f"vehicle {self.ids[i]} flight software: no actuator command on CAN for "
                                      f"{self.dead_after_s:g} s (wall time)")
        outputs, failures, taps = [], [], []
        for i, reports in enumerate(self.processes.poll_reports()):
            self.tallies[i].reported(k, reports)
            outputs.append(tuple(report.outputs for report in reports))
            failures.append(tuple(r for report in reports for r in report.failure_requests))
            taps.append(tuple(d for report in reports for d in report.mavlink))
        # A held command is not fresh: it keeps its sequence, and the ESCs time it out.
        seqs = [a.command.seq if tally.flown else None for a, tally in zip(arrivals, self.tallies)]
        return FleetTick(np.array([a.command.value for a in arrivals]), outputs, failures, taps, seqs)

    def finish(self) -> list[list[dict]]:
        if not self.finals:
            self.finals = self.processes.stop()
        return [list(f.rate_groups) if f is not None else [] for f in self.finals]

    def close(self) -> None:
        self.processes.close()

    def report(self, record: FlightRecord) -> dict:
        """Per vehicle id: its tally and its flight computer's clock (RigFinal), also put into
        ``record.final[vid]["free_running"]``."""
        vehicles = {}
        for i, vid in enumerate(self.ids):
            final = self.finals[i] if i < len(self.finals) else None
            clock = final.clock if final is not None else {}
            vehicles[str(vid)] = record.final[vid]["free_running"] = self.tallies[i].summary(clock)
        return vehicles


class FreeRunner:
    """Flies a scenario against free-running flight-software processes; see the module docstring.

    The world loop with the :class:`FreeRunningFleet` transport and the
    :class:`~simhost.loop.clock.FreeRunning` clock policy; ``world`` is its
    :class:`~simhost.loop.world.World`.
    """

    def __init__(self, scenario: Scenario, seed: int | None = None, extra_faults: tuple[FaultSpec, ...] = (),
                 capture_buses: bool = False, options: FreeRunOptions | None = None,
                 mavlink: MavlinkOptions | None = None, stop: threading.Event | None = None) -> None:
        """``mavlink``: open every flight computer's MAVLink endpoint (``fsil serve --clock wall``);
        ``stop``: an event that ends the run early when set (SIGINT/SIGTERM under serve)."""
        refusal = bus_refusal(scenario.plant)
        if refusal is not None:
            raise ValueError(f"free-running flies over CAN: {scenario.path} flies the {scenario.plant} plant, "
                             f"{refusal}; it flies direct only")
        for spec in tuple(scenario.faults) + tuple(extra_faults):
            if spec.unit == "can":      # the CAN faults act on the lockstep's ticks (simhost.faults.can)
                raise FaultSpecError(spec.describe(), f"{scenario.path}: can faults act on the lockstep's ticks; "
                                                      "the free-running loop (--clock wall) does not carry them")
        self.options = options or FreeRunOptions()
        self.stop = stop
        self.world = World(scenario, seed, extra_faults, capture_buses)
        process_options = FswProcessOptions(clock="wall", wait_s=self.options.dead_after_s,
                                            can_bus=self.options.can_bus)
        if mavlink is not None:
            process_options = dataclasses.replace(process_options, mavlink=True, gcs_port_base=mavlink.gcs_port_base,
                                                  bind_port_base=mavlink.bind_port_base,
                                                  origin_lla=mavlink.origin_lla)
        self.processes = FswProcesses(vehicle_configs(scenario), dict(scenario.params), process_options)
        layout = self.world.plant.actuator_layout
        self.fleet = FreeRunningFleet(self.processes, scenario.vehicle_ids, self.options.dead_after_s,
                                      self.world.tap_can if capture_buses else None,
                                      ActuatorCmd(layout.kind, np.zeros(layout.size)))
        self.clock = FreeRunning(stop, self.options.realtime, self.options.rt_priority)
        self.loop = Loop(self.world, self.fleet, self.clock)

    @property
    def realtime(self) -> bool:
        """Whether the simulator's loop got SCHED_FIFO (set by run)."""
        return self.clock.realtime_granted

    def run(self, progress: ProgressFn | None = None, sinks: SinkSet | None = None) -> FlightRecord:
        """Fly the run (``sinks`` streamed as by :meth:`simhost.loop.loop.Loop.run`); the record's
        ``free_running`` report is complete on return, before the caller ends the sinks."""
        record = self.loop.run(progress, sinks)
        self._report(record)
        return record

    def _report(self, record: FlightRecord) -> None:
        record.free_running = {
            "clock": "wall", "base_period_s": self.world.dt_s,
            "simulator": self.clock.summary(),
            "can": dataclasses.asdict(self.fleet.can.stats),
            "vehicles": self.fleet.report(record),
        }
        record.free_running["beyond_allowances"] = stalls_beyond_allowances(
            record.free_running, ParamStore(self.world.scenario.params))


def stalls_beyond_allowances(free: dict, params: ParamStore) -> list[str]:
    """The stalls of a free-running run longer than the flight software rides out at ``params``
    (its launch values): a simulator later than EKF_IMU_TOUT (the IMUs fall silent that long), a
    flight computer skipping FD_WDG_MISSES base ticks in a row (its 100 Hz watchdog), as text."""
    out = []
    imu_timeout_s, sim_late_s = params["EKF_IMU_TOUT"], free["simulator"]["lateness_max_s"]
    if sim_late_s > imu_timeout_s:
        out.append(f"simulator {1000 * sim_late_s:.0f} ms late (EKF_IMU_TOUT {1000 * imu_timeout_s:.0f} ms)")
    misses = int(params["FD_WDG_MISSES"])
    for vid, vehicle in free["vehicles"].items():
        run = vehicle["fsw_clock"].get("skipped_max_run", 0)
        if run >= misses:
            out.append(f"vehicle {vid}'s flight computer skipped {run} ticks in a row (FD_WDG_MISSES {misses})")
    return out


def format_free_running(free: dict) -> str:
    """Lines for the table: the simulator's lateness, and each flight computer's clock and commands."""
    def ms(s: float) -> str:
        return f"{1000.0 * s:.2f}"

    sim = free["simulator"]
    lines = [(f"free-running: simulator lateness p50 {ms(sim['lateness_p50_s'])} p99 {ms(sim['lateness_p99_s'])} "
              f"max {ms(sim['lateness_max_s'])} ms, {sim['late_ticks']}/{sim['ticks']} ticks late")]
    for vid, v in free["vehicles"].items():
        c = v["fsw_clock"]
        slips = sum(c.get("slips", {}).values())
        lines.append(f"  vehicle {vid}: fsw lateness p50 {ms(c.get('lateness_p50_s', 0.0))} "
                     f"p99 {ms(c.get('lateness_p99_s', 0.0))} max {ms(c.get('lateness_max_s', 0.0))} ms, "
                     f"{c.get('skipped_ticks', 0)} ticks skipped, {slips} slips; "
                     f"commands held {v['held_ticks']} ticks (longest {v['held_max_run']}), "
                     f"report lag {v['report_lag_ticks']['p50']:.0f}..{v['report_lag_ticks']['max']} ticks")
    if free.get("beyond_allowances"):
        wider = " ".join(f"--param {name}={value:g}" for name, value in GENERAL_PURPOSE_HOST_PARAMS.items())
        lines.append(f"  beyond the flight software's timing allowances: {'; '.join(free['beyond_allowances'])}")
        lines.append(f"  (a host that is not real-time freezes both sides: fly with {wider})")
    return "\n".join(lines)
