"""The lockstep runner: the world, the radio and every vehicle's flight software on one simulated clock.

Each 100 Hz base tick k (t_k = k/100, computed from the integer):

1. the monitors measure the true state at t_k (contacts, waypoint progress);
2. for every vehicle, in id order: its sensors sample the true state, its fault
   injector filters the frames (and applies due plant and task faults), the operator's
   due commands are added, and its flight software ticks on those inputs alone;
3. the radio takes the frames sent and delivers them on the next tick;
4. the sample is written to the flight record;
5. on plant ticks the plant integrates with the commands held (at physics_hz: every
   other tick at 50 Hz, sub-stepped above 100 Hz), wind drawn per plant step, and the
   hard constraints apply (ground contacts are recorded with their impact speed).

Nothing here reads the wall clock except to report the run's real-time factor.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from fsw.interface import Command, Corridor, FailureRequest, RecoveryRuleSpec, SphereObstacle, VehicleConfig
from fsw.launch import BASE_RATE_HZ, launch
from fsw.params import ParamStore
from simhost.dynamics.kinematic import KinematicPlant
from simhost.dynamics.point_mass import GRAVITY_MPS2, PointMassPlant
from simhost.faults.injectors import FaultInjector
from simhost.faults.spec import FaultSpec, Px4Unsupported, from_px4
from simhost.fleet import DirectFleet, FleetTick, MavlinkOptions, ProcessFleet, VirtualBusFleet
from simhost.fsw_process import FswProcesses, FswProcessOptions
from simhost.radio import RadioLink
from simhost.record import FlightRecord
from simhost.scenario.model import OperatorCommand, Scenario
from simhost.sensors.gps import GpsAtmosphere
from simhost.sensors.suite import SensorSuite, SensorSuiteConfig
from simhost.wind.gauss_markov import CalmWind, GaussMarkovWind
from simhost.world.geometry import CorridorWalls, World
from simhost.world.monitors import ContactMonitor, WaypointMonitor

ProgressFn = Callable[[float, float], None]


def start_positions(scenario: Scenario) -> np.ndarray:
    """Each vehicle's start (N×3, ENU m): the leader's start plus its offset, the wedge facing the first waypoint."""
    heading = scenario.waypoints_m[0] - scenario.start_m
    heading[2] = 0.0
    fwd = heading / np.linalg.norm(heading) if np.linalg.norm(heading) > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    frame = np.column_stack([fwd, up, np.cross(fwd, up)])  # formation x, y, z in ENU
    return scenario.start_m + scenario.offsets_m @ frame.T


def vehicle_configs(scenario: Scenario) -> list[VehicleConfig]:
    """What each vehicle is told before flight: the mission upload."""
    offsets = tuple((vid, tuple(scenario.offsets_m[vid].tolist())) for vid in scenario.vehicle_ids)
    obstacles = tuple(SphereObstacle(o.center_m, o.radius_m) for o in scenario.obstacles)
    corridor = (Corridor(scenario.corridor.x_half_m, scenario.corridor.y_half_m)
                if scenario.corridor is not None else None)
    waypoints = tuple(tuple(w.tolist()) for w in scenario.waypoints_m)
    recovery = (tuple(RecoveryRuleSpec(r.detector, r.fault_id, r.source_kind, r.escalation)
                      for r in scenario.recovery) if scenario.recovery is not None else None)
    return [VehicleConfig(vehicle_id=vid, leader_id=scenario.leader_id, waypoints_m=waypoints,
                          guidance=scenario.guidance, control=scenario.control,
                          formation_offsets_m=offsets, obstacles=obstacles, corridor=corridor,
                          recovery=recovery)
            for vid in scenario.vehicle_ids]


def build_world(scenario: Scenario) -> World:
    centers = np.array([o.center_m for o in scenario.obstacles], dtype=float).reshape(-1, 3)
    radii = np.array([o.radius_m for o in scenario.obstacles], dtype=float)
    c = scenario.corridor
    walls = CorridorWalls(c.x_half_m, c.y_half_m, c.clamp_m) if c is not None else None
    return World(centers, radii, walls, scenario.ground, scenario.vehicle_radius_m)


@dataclass(slots=True)
class Sensed:
    """The world's inputs of one tick: per vehicle its filtered sensor frames, the rate-group hangs
    due and the operator's commands; the monitors' (obstacle, wall, separation) clearances."""

    frames: list
    hangs: list[tuple]
    commands: list[tuple]
    clearances: tuple


class Operator:
    """The scenario's operator script: each command goes out on the first base tick at or after its time."""

    def __init__(self, commands: tuple[OperatorCommand, ...], vehicle_ids: list[int]) -> None:
        self._due = sorted(commands, key=lambda c: c.at_s)
        self._ids = vehicle_ids
        self._seq = 0

    def due(self, t_s: float) -> dict[int, list[Command]]:
        out: dict[int, list[Command]] = {}
        while self._due and self._due[0].at_s <= t_s + 1e-9:
            c = self._due.pop(0)
            for vid in ([c.vehicle] if c.vehicle is not None else self._ids):
                self._seq += 1
                out.setdefault(vid, []).append(Command(c.command, self._seq))
        return out


class LockstepRunner:
    """Flies a scenario on simulated time: a 100 Hz base tick, the plant at physics_hz."""

    def __init__(self, scenario: Scenario, seed: int | None = None,
                 extra_faults: tuple[FaultSpec, ...] = (), bus: str = "direct", fsw_process: bool = False,
                 mavlink: MavlinkOptions | None = None, capture_buses: bool = False,
                 process_options: FswProcessOptions | None = None) -> None:
        """``bus``: "direct" hands each vehicle its inputs in memory; "virtual" carries the sensor
        frames, SYNC, the actuator command and ACK over one python-can virtual bus per vehicle,
        encoded with the CAN ICD (radio frames and operator commands stay in memory).
        ``fsw_process``: one ``python -m fsw`` process per vehicle over a socketcand hub (the bus
        protocol of "virtual", across processes). ``mavlink``: open every vehicle's MAVLink
        endpoint. ``capture_buses``: keep every CAN frame and MAVLink datagram in the record's
        bus log (for the candump and tlog sinks)."""
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        self.dt_s = 1.0 / BASE_RATE_HZ
        if scenario.physics_hz >= BASE_RATE_HZ:
            self.substeps, self.plant_every = int(round(scenario.physics_hz / BASE_RATE_HZ)), 1
        else:
            self.substeps, self.plant_every = 1, int(round(BASE_RATE_HZ / scenario.physics_hz))
        self.dt_plant_s = 1.0 / scenario.physics_hz
        ids = scenario.vehicle_ids
        pos0 = start_positions(scenario)
        if scenario.plant == "point_mass":
            self.plant = PointMassPlant(pos0, np.zeros_like(pos0), scenario.mass_kg, scenario.drag_nspm)
        else:
            self.plant = KinematicPlant(pos0, np.zeros_like(pos0))
        if scenario.wind.model == "gauss_markov":
            self.wind = GaussMarkovWind(ids, scenario.wind.sigma_mps, scenario.wind.tau_s, self.dt_plant_s, self.seed)
        else:
            self.wind = CalmWind(len(ids))
        self.world = build_world(scenario)
        self.contacts = ContactMonitor(self.world, ids)
        self.waypoints = WaypointMonitor(scenario.waypoints_m, self._reach_radii(), ids)
        self.radio = RadioLink(len(ids), scenario.radio_range_m)
        sensor_config = SensorSuiteConfig.with_overrides(scenario.sensor_params)
        atmosphere = GpsAtmosphere(sensor_config.gps, self.seed)   # one sky for every receiver of the run
        self.sensors = [SensorSuite(vid, self.seed, sensor_config, atmosphere) for vid in ids]
        faults = tuple(scenario.faults) + tuple(extra_faults)
        self.injectors = [FaultInjector(vid, faults, self.seed) for vid in ids]
        self.operator = Operator(scenario.operator, ids)
        if fsw_process:
            bus = "socketcand"
        if bus not in ("direct", "virtual", "socketcand"):
            raise ValueError(f"bus {bus!r} is not one of direct, virtual (or socketcand with fsw_process)")
        if bus == "socketcand" and not fsw_process:
            raise ValueError("bus 'socketcand' carries the lockstep between processes: use fsw_process=True")
        if bus != "direct" and scenario.plant != "point_mass":
            # The kinematic plant changes velocity in one step: its IMU readings exceed the ICD's ±16 g.
            raise ValueError(f"bus {bus!r} needs the point_mass plant; {scenario.plant!r} flies direct only")
        self.bus = bus
        self.capture_buses = capture_buses
        self.end_conditions = True
        self._t_now = 0.0
        can_tap = self._tap_can if capture_buses else None
        configs = vehicle_configs(scenario)
        if fsw_process:
            options = process_options or FswProcessOptions()
            if mavlink is not None:
                options = dataclasses.replace(options, mavlink=True, gcs_port_base=mavlink.gcs_port_base,
                                              bind_port_base=mavlink.bind_port_base, origin_lla=mavlink.origin_lla)
            self.vehicles = []
            self.fleet = ProcessFleet(FswProcesses(configs, dict(scenario.params), options), ids, can_tap)
        else:
            self.vehicles = [launch(cfg, scenario.params) for cfg in configs]
            if bus == "virtual":
                self.fleet = VirtualBusFleet(self.vehicles, ids, f"fsil-{id(self):x}", mavlink, can_tap)
            else:
                self.fleet = DirectFleet(self.vehicles, mavlink)

    def _reach_radii(self) -> np.ndarray:
        """Ground-truth reach radius per vehicle: the acceptance radius the vehicles fly with, plus the
        slot's distance from the leader, plus the scenario's allowance for navigation error."""
        acceptance = ParamStore(self.scenario.params)["NAV_ACC_RAD"]
        return acceptance + self.scenario.reach_margin_m + np.linalg.norm(self.scenario.offsets_m, axis=1)

    def _thrust_magnitudes(self, command: np.ndarray) -> np.ndarray:
        """Total rotor thrust per vehicle (N), for the batteries."""
        if self.scenario.plant == "point_mass":
            return np.linalg.norm(command, axis=1)
        airborne = self.plant.pos[:, 2] > 0.01
        return np.where(airborne, self.scenario.mass_kg * GRAVITY_MPS2, 0.0)

    # -- stepping: start(), step() until it returns False, finish(); run() does all three ------------
    def start(self) -> FlightRecord:
        """Open the flight record; the first :meth:`step` is base tick 0."""
        sc = self.scenario
        ids = sc.vehicle_ids
        self.n_max = int(round(sc.duration_s * BASE_RATE_HZ))
        self.record = FlightRecord(scenario=sc, seed=self.seed, dt_s=self.dt_s, vehicle_ids=ids,
                                   actuator_unit="N" if sc.plant == "point_mass" else "m/s", capacity=self.n_max)
        self.record.faults_injected = [d for inj in self.injectors for d in inj.injected]
        self.k = 0
        self._rx: list[tuple] = [() for _ in ids]
        self._command = np.zeros((len(ids), 3))
        self._wind_now = self.wind.step()
        self._settle_left = int(round(sc.settle_s * BASE_RATE_HZ))
        self.telemetry: list = [None] * len(ids)
        self._prev_vel = self.plant.vel.copy()
        self._has_flown = [False] * len(ids)
        self._wall_s = 0.0
        return self.record

    @property
    def t_s(self) -> float:
        """The simulated time of the next step."""
        return self.k * self.dt_s

    def step(self) -> bool:
        """One base tick; False once the run is over (its duration, or complete and settled)."""
        if self.k >= self.n_max or self._settle_left < 0:
            return False
        wall_start = time.perf_counter()
        self._tick(self.k * self.dt_s)
        self.k += 1
        if self._done():
            self._settle_left -= 1
        self._wall_s += time.perf_counter() - wall_start
        return self.k < self.n_max and self._settle_left >= 0

    def _done(self) -> bool:
        """The scenario's end condition: every vehicle past the last waypoint (end_when_complete), or
        every vehicle that flew back on the ground and disarmed (end_when_landed)."""
        sc = self.scenario
        if not self.end_conditions:       # fsil serve runs until it is stopped
            return False
        if sc.end_when_complete and self.waypoints.all_complete:
            return True
        if sc.end_when_landed:
            for i, tm in enumerate(self.telemetry):
                self._has_flown[i] |= not tm.landed
            return all(self._has_flown) and all(tm.landed and not tm.armed for tm in self.telemetry)
        return False

    def finish(self) -> FlightRecord:
        try:
            rate_groups = self.fleet.finish()
        finally:
            self.fleet.close()
        self.record.wall_time_s = self._wall_s
        self._finish(self.record, self.telemetry, rate_groups)
        return self.record

    def close(self) -> None:
        """Release the fleet (buses, endpoints, processes) without finishing the record."""
        self.fleet.close()

    def run(self, progress: ProgressFn | None = None) -> FlightRecord:
        self.start()
        try:
            while self.step():
                if progress is not None and self.k % 500 == 0:
                    progress(self.t_s, self.scenario.duration_s)
        except BaseException:
            self.close()
            raise
        record = self.finish()
        if progress is not None:
            progress(record.sim_time_s, record.sim_time_s)
        return record

    def _tick(self, t: float) -> None:
        record, ids = self.record, self.scenario.vehicle_ids
        sensed = self.sense(t)
        answer = self.fleet.fly(self.k, sensed.frames, self._rx, sensed.commands, sensed.hangs)
        self._command[:] = answer.actuators
        self._take_answers(record, t, answer)
        sent = []
        for i, out in enumerate(answer.outputs):
            self.telemetry[i] = out.telemetry
            self._record_fsw(record, ids[i], out)
            if out.radio_tx is not None:
                sent.append(out.radio_tx)
        self._rx = self.radio.deliver(sent, self.plant.pos) if sent else [() for _ in ids]
        self.record_row(t, sensed)
        self.step_plant(self.k, t)

    # -- the world's half of a tick, shared with the free-running loop (simhost.freerun) -------------
    def sense(self, t: float) -> Sensed:
        """Monitors, then every vehicle's sensors (through its fault injector) at ``t``, and the
        operator's commands due."""
        record, ids = self.record, self.scenario.vehicle_ids
        pos, vel = self.plant.pos, self.plant.vel
        clearances = self.contacts.measure(pos)
        for ev in self.contacts.events(t, clearances[1]) + self.waypoints.update(t, pos):
            record.event(ev.t_s, ev.vehicle_id, "world", ev.kind, ev.detail)
        # The IMU reports the mean acceleration over the tick just ended (a delta-velocity, as real
        # IMUs integrate it), so the flight software's prediction over that tick matches the plant's.
        accel = (vel - self._prev_vel) / self.dt_s
        self._prev_vel = vel.copy()
        thrust = self._thrust_magnitudes(self._command)
        due = self.operator.due(t)
        self._t_now = t
        frames, hangs = [], []
        for i in range(len(ids)):
            sample = self.sensors[i].sample(t, pos[i], vel[i], accel[i], float(thrust[i]), self.dt_s)
            filtered, hung = self._apply_faults(record, i, t, sample)
            frames.append(filtered)
            hangs.append(hung)
        return Sensed(frames, hangs, [tuple(due.get(vid, ())) for vid in ids], clearances)

    def record_row(self, t: float, sensed: Sensed) -> None:
        """The flight record's sample at ``t``: true state, commands held, wind, clearances, telemetry."""
        obstacle, wall, separation = sensed.clearances
        self.record.append(t, pos_m=self.plant.pos, vel_mps=self.plant.vel, wind_mps=self._wind_now,
                           actuator=self._command, obstacle_clearance_m=obstacle, wall_clearance_m=wall,
                           separation_m=separation, **self._telemetry_channels(self.record, self.telemetry))

    def step_plant(self, k: int, t: float) -> None:
        """On plant ticks, integrate with the commands held (wind drawn per plant step); the hard
        constraints apply and ground contacts are recorded with their impact speed."""
        if k % self.plant_every != 0:
            return
        ids = self.scenario.vehicle_ids
        for _ in range(self.substeps):
            self._wind_now = self.wind.step()
            airborne = self.plant.pos[:, 2] > 0.0
            self.plant.step(self.dt_plant_s, self._command, self._wind_now)
            impact = self.world.enforce(self.plant.state)
            for i in np.nonzero(airborne & (impact > 0.0))[0]:
                self.record.event(t + self.dt_s, ids[i], "world", "ground_contact", f"{impact[i]:.3f}",
                                  {"speed_mps": float(impact[i])})

    def _apply_faults(self, record: FlightRecord, i: int, t: float, frames):
        """The injector's filtered frames and the rate-group hangs due (applied by the fleet)."""
        injector = self.injectors[i]
        for fault in injector.plant_faults(t):
            self.sensors[i].battery.apply_capacity_loss(fault.capacity_loss_fraction)
        hangs = tuple((float(f.rate_hz), f.action == "hang") for f in injector.task_faults(t))
        return injector.filter(t, frames), hangs

    def _take_answers(self, record: FlightRecord, t: float, answer: FleetTick) -> None:
        """INJECT_FAILURE requests go to the vehicle's injector from the next tick; MAVLink traffic
        to the bus log."""
        ids = self.scenario.vehicle_ids
        for i, requests in enumerate(answer.failure_requests):
            for request in requests:
                self._inject_requested(record, i, t, request)
        if self.capture_buses:
            for i, datagrams in enumerate(answer.mavlink):
                for t_s, direction, data in datagrams:
                    record.bus_log.add_mavlink(ids[i], t_s, direction, data)

    def _inject_requested(self, record: FlightRecord, i: int, t: float, request: FailureRequest) -> None:
        vid = self.scenario.vehicle_ids[i]
        spec = from_px4(request.unit, request.type, request.instance, t + self.dt_s, vehicle=vid)
        data = {"unit": request.unit, "type": request.type, "instance": request.instance}
        if isinstance(spec, Px4Unsupported):
            record.event(t, vid, "harness", "failure_refused", spec.reason, data)
            return
        self.injectors[i].add(spec)
        record.faults_injected.append(spec.to_dict())
        record.event(t, vid, "harness", "failure_requested", f"{spec.unit}:{spec.type}:{spec.instance}", data)

    def _tap_can(self, index: int, direction: str, msg) -> None:
        self.record.bus_log.add_can(self.scenario.vehicle_ids[index], self._t_now, direction,
                                    msg.arbitration_id, bytes(msg.data))

    @staticmethod
    def _record_fsw(record: FlightRecord, vid: int, out) -> None:
        for ev in out.events:
            record.event(ev.t_s, vid, "fsw", ev.kind, ev.detail, ev.data)
        for ack in out.acks:
            record.event(record.n * record.dt_s, vid, "fsw", "ack", ack.name,
                         {"accepted": ack.accepted, "reason": ack.reason, "seq": ack.seq})

    @staticmethod
    def _telemetry_channels(record: FlightRecord, telemetry: list) -> dict[str, np.ndarray]:
        nan3 = np.full(3, np.nan)
        return {
            "v_des_mps": np.array([tm.v_des_mps for tm in telemetry]),
            "v_cons_mps": np.array([tm.v_consensus_mps for tm in telemetry]),
            "v_cmd_mps": np.array([tm.v_cmd_mps for tm in telemetry]),
            "nav_pos_m": np.array([tm.nav_pos_m if tm.nav_pos_m is not None else nan3 for tm in telemetry]),
            "nav_vel_mps": np.array([tm.nav_vel_mps if tm.nav_vel_mps is not None else nan3 for tm in telemetry]),
            "battery_remaining": np.array([tm.battery_remaining if tm.battery_remaining is not None else np.nan
                                           for tm in telemetry]),
            "fsw_wp_index": np.array([tm.wp_index for tm in telemetry]),
            "neighbor_count": np.array([tm.neighbor_count for tm in telemetry]),
            "fsw_state": np.array([record.state_code(tm.state) for tm in telemetry]),
            "armed": np.array([int(tm.armed) for tm in telemetry]),
        }

    def _finish(self, record: FlightRecord, telemetry: list, rate_groups: list[list[dict]]) -> None:
        for i, vid in enumerate(self.scenario.vehicle_ids):
            tm = telemetry[i]
            groups = rate_groups[i]
            record.final[vid] = {
                "state": tm.state if tm is not None else None,
                "armed": tm.armed if tm is not None else None,
                "scheduler": {g["name"]: {"cycles": g["cycles"], "slips": g["slips"]} for g in groups},
                "rate_group_max_time_s": {g["name"]: g["max_time_s"] for g in groups},
                "battery_soc_true": self.sensors[i].battery.soc_true,
                "nis_max_ratio": tm.nis_max_ratio if tm is not None else None,
            }
        for inj in self.injectors:
            for tr in inj.log:
                record.event(tr.t_s, inj.vehicle_id, "harness", "fault_injection", tr.event, tr.to_dict())
        record.events.sort(key=lambda e: (e.t_s, e.vehicle_id))
