"""The world of a run: everything physical and the flight record, stepped one base tick at a time.

:class:`World` ``(scenario, seed=None, extra_faults=(), capture_buses=False)`` holds the plant
(:class:`simhost.dynamics.plant.Plant`), the wind, the geometry and its monitors, every vehicle's
sensors and fault injector, the radio, the operator's script and the flight record. It knows
nothing of how the flight software is reached (:mod:`simhost.loop.transport`) nor of the wall
clock (:mod:`simhost.loop.clock`). Base tick k (``t_k = k · 0.01 s``, from the integer), as
:class:`simhost.loop.loop.Loop` drives it:

1. :meth:`World.sense` ``(t)``: the monitors measure the true state (contacts, waypoint progress);
   for every vehicle, in id order, its sensors sample the true state (the plant's IMU truth and
   rotor thrust), its fault injector filters the frames (and applies due plant and task faults);
   the operator's due commands are added. :meth:`World.tick_inputs` adds the radio frames
   delivered on this tick.
2. (the transport carries them to the flight software and brings back its answers)
3. :meth:`World.take` ``(t, answer)``: the actuator commands the plant flies from now, through
   each vehicle's ESCs (:class:`simhost.dynamics.esc.Esc`: a set-point whose freshness sequence
   has not advanced for ESC_TIMEOUT_S is cut to zero, world event ``esc_timeout``); the
   INJECT_FAILURE requests (to the injector from the next tick) and MAVLink traffic (to the bus
   log); the flight software's events, acks and telemetry to the record; the radio frames sent,
   delivered on the next tick to the vehicles in range.
4. :meth:`World.record_row` ``(t, sensed)``: the flight record's sample at t_k.
5. :meth:`World.step_plant` ``(k, t)``: on plant ticks the plant integrates with the commands
   held (at physics_hz: every other tick at 50 Hz, sub-stepped above 100 Hz), wind drawn per plant
   step, and the hard constraints apply (ground contacts recorded with their impact speed: the
   point mass's ``ground_contact``; the rigid body, which meets the ground itself, reports
   ``touchdown`` and ``crash`` through its :class:`~simhost.dynamics.plant.ContactReport`).

A plant with an attitude (an ``attitude_q`` state field: the rigid body of a ``plant = "rigid_body"``
scenario) gives each vehicle a magnetometer, sampled with the true attitude; its vehicles are told
``airframe = "quad_x"`` (:data:`AIRFRAMES`). The plant's fields beyond position and velocity are
recorded as channels of their own (:func:`simhost.dynamics.plant.recorded_fields`).
6. :meth:`World.advance`: k + 1, and the end condition (:attr:`World.running`).

:meth:`World.finish` ``(rate_groups)`` writes each vehicle's final state and the injectors' logs.
Nothing here reads the wall clock.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from fsw.interface import (Command, Corridor, FailureAnswer, FailureRequest, FswOutputs, NeighborMsg, RecoveryRuleSpec,
                           SensorFrames, SphereObstacle, Telemetry, VehicleConfig)
from fsw.launch import BASE_RATE_HZ
from fsw.params import ParamStore
from simhost.dynamics.esc import Esc
from simhost.dynamics.kinematic import KinematicPlant
from simhost.dynamics.plant import ContactReport, Plant, recorded_field, recorded_fields
from simhost.dynamics.point_mass import PointMassPlant
from simhost.dynamics.quadx import QuadParams
from simhost.dynamics.rigid_body import RigidBodyPlant
from simhost.faults.catalog import CATALOG
from simhost.faults.injectors import FaultInjector
from simhost.faults.spec import FaultSpec, Px4Unsupported, from_px4
from simhost.loop.transport import FleetTick, Hangs, TickInputs
from simhost.radio import RadioLink
from simhost.record import NIS_PREFIX, FlightRecord
from simhost.scenario.model import OperatorCommand, Scenario
from simhost.sensors.gps import GpsAtmosphere
from simhost.sensors.suite import SensorSuite, SensorSuiteConfig
from simhost.wind.gauss_markov import CalmWind, GaussMarkovWind
from simhost.world.geometry import CorridorWalls, Geometry
from simhost.world.monitors import ContactMonitor, WaypointMonitor

# What the record shows for a vehicle whose flight software has not answered yet: it boots IDLE,
# disarmed, on the ground, with no estimate (free-running, the first rows come before any report).
BOOT_TELEMETRY = Telemetry(state="IDLE", armed=False, landed=True, nav_pos_m=None, nav_vel_mps=None,
                           v_des_mps=np.zeros(3), v_consensus_mps=np.zeros(3), v_cmd_mps=np.zeros(3),
                           wp_index=0, mission_complete=False, neighbor_count=0, battery_remaining=None,
                           primary_fault=None, nis_max_ratio=0.0)


# What the flight software is told it flies (VehicleConfig.airframe), per scenario plant: the point
# mass and the corridor's velocity loop take a vector command; the rigid body four motor commands.
# Flight phases a vehicle leaves only on the ground (Scenario.end_when_decided): fsw's SAFE_MODE, and EMERGENCY,
# which the machine leaves for SAFE_MODE on its next step unless the group that runs it is hung.
DECIDED_PHASES = ("SAFE_MODE", "EMERGENCY")
AIRFRAMES = {"point_mass": "point_mass", "kinematic": "point_mass", "rigid_body": "quad_x"}


@runtime_checkable
class MotorHealthHook(Protocol):
    """A plant whose motors can fail (the rigid body): the hook the ``motor`` faults act through."""

    def set_motor_health(self, index: int, running: Sequence[bool], thrust_fraction: Sequence[float]) -> None: ...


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
    airframe = AIRFRAMES[scenario.plant]
    return [VehicleConfig(vehicle_id=vid, leader_id=scenario.leader_id, waypoints_m=waypoints,
                          guidance=scenario.guidance, control=scenario.control,
                          formation_offsets_m=offsets, obstacles=obstacles, corridor=corridor,
                          recovery=recovery, airframe=airframe)
            for vid in scenario.vehicle_ids]


def build_geometry(scenario: Scenario) -> Geometry:
    """The scenario's obstacles, corridor walls and ground."""
    centers = np.array([o.center_m for o in scenario.obstacles], dtype=float).reshape(-1, 3)
    radii = np.array([o.radius_m for o in scenario.obstacles], dtype=float)
    c = scenario.corridor
    walls = CorridorWalls(c.x_half_m, c.y_half_m, c.clamp_m) if c is not None else None
    return Geometry(centers, radii, walls, scenario.ground, scenario.vehicle_radius_m)


def plant_schedule(physics_hz: float) -> tuple[int, int]:
    """(plant steps per plant tick, base ticks per plant tick) at ``physics_hz``: sub-stepped above the
    100 Hz base tick, every n-th base tick below it."""
    if physics_hz >= BASE_RATE_HZ:
        return int(round(physics_hz / BASE_RATE_HZ)), 1
    return 1, int(round(BASE_RATE_HZ / physics_hz))


def build_wind(scenario: Scenario, seed: int) -> GaussMarkovWind | CalmWind:
    """The scenario's wind, one draw per plant step (N×3, ENU m/s): Gauss-Markov from ``seed``, or calm."""
    if scenario.wind.model == "gauss_markov":
        return GaussMarkovWind(scenario.vehicle_ids, scenario.wind.sigma_mps, scenario.wind.tau_s,
                               1.0 / scenario.physics_hz, seed)
    return CalmWind(len(scenario.vehicle_ids))


def build_plant(scenario: Scenario) -> Plant:
    """The scenario's plant at its start positions, at rest. The rigid body starts level, facing
    east (body x = ENU x), motors stopped, with QuadParams (the scenario's mass and drag are its
    defaults, the loader checks); at a start height of 0 it rests on the ground, as the point mass
    does. It meets the ground itself (``ground``: touchdowns, crashes, resting friction)."""
    pos0 = start_positions(scenario)
    if scenario.plant == "point_mass":
        return PointMassPlant(pos0, np.zeros_like(pos0), scenario.mass_kg, scenario.drag_nspm)
    if scenario.plant == "rigid_body":
        return RigidBodyPlant(pos0, np.zeros_like(pos0), QuadParams(), ground=scenario.ground)
    return KinematicPlant(pos0, np.zeros_like(pos0), scenario.mass_kg)


@dataclass(slots=True)
class Sensed:
    """The world's inputs of one tick: per vehicle its filtered sensor frames, the rate-group hangs
    due and the operator's commands; the monitors' (obstacle, wall, separation) clearances (m)."""

    frames: list[SensorFrames]
    hangs: list[Hangs]
    commands: list[tuple[Command, ...]]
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


class World:
    """Everything physical of one run and its flight record; see the module docstring."""

    def __init__(self, scenario: Scenario, seed: int | None = None, extra_faults: tuple[FaultSpec, ...] = (),
                 capture_buses: bool = False, plant: Plant | None = None) -> None:
        """``capture_buses``: keep every MAVLink datagram (and, through :meth:`tap_can`, CAN frame)
        in the record's bus log. ``plant``: another plant than the scenario's (:func:`build_plant`),
        one vehicle per row, at the scenario's start positions."""
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        self.dt_s = 1.0 / BASE_RATE_HZ
        self.substeps, self.plant_every = plant_schedule(scenario.physics_hz)
        self.dt_plant_s = 1.0 / scenario.physics_hz
        ids = scenario.vehicle_ids
        self.vehicle_ids = ids
        self.plant: Plant = plant if plant is not None else build_plant(scenario)
        self.wind = build_wind(scenario, self.seed)
        self.geometry = build_geometry(scenario)
        self.contacts = ContactMonitor(self.geometry, ids)
        self.waypoints = WaypointMonitor(scenario.waypoints_m, self._reach_radii(), ids)
        self.radio = RadioLink(len(ids), scenario.radio_range_m)
        sensor_config = SensorSuiteConfig.with_overrides(scenario.sensor_params)
        self._attitude_field = recorded_field(self.plant, "attitude_q")
        self._rotor_field = recorded_field(self.plant, "rotor_speed_rps")
        if self._attitude_field is not None:       # a body with an attitude carries a magnetometer
            sensor_config = dataclasses.replace(sensor_config, mag_count=1)
        if self._rotor_field is not None:          # a plant with rotors has an ESC per rotor reporting them
            k_m = self.plant.params.k_m if isinstance(self.plant, RigidBodyPlant) else sensor_config.esc.k_m
            sensor_config = dataclasses.replace(sensor_config, esc_count=self._rotor_field.width,
                                                esc=dataclasses.replace(sensor_config.esc, k_m=k_m))
        atmosphere = GpsAtmosphere(sensor_config.gps, self.seed)   # one sky for every receiver of the run
        self.sensors = [SensorSuite(vid, self.seed, sensor_config, atmosphere) for vid in ids]
        faults = tuple(scenario.faults) + tuple(extra_faults)
        for spec in faults:      # the loader and Case refuse these first; a World given specs directly too
            if CATALOG.unit(spec.unit).part == "motors" and not isinstance(self.plant, MotorHealthHook):
                raise ValueError(f"{spec.describe()}: the {type(self.plant).__name__} has no motors "
                                 f"to fail (the {scenario.plant} plant)")
        self.injectors = [FaultInjector(vid, faults, self.seed) for vid in ids]
        self.operator = Operator(scenario.operator, ids)
        self.capture_buses = capture_buses
        self.end_conditions = True         # False: run until the duration or a stop (fsil serve)
        self.k = 0
        self.t_now_s = 0.0                 # the tick being stepped, for the bus log's CAN timestamps

    def _reach_radii(self) -> np.ndarray:
        """Ground-truth reach radius per vehicle: the acceptance radius the vehicles fly with, plus the
        slot's distance from the leader, plus the scenario's allowance for navigation error."""
        acceptance = ParamStore(self.scenario.params)["NAV_ACC_RAD"]
        return acceptance + self.scenario.reach_margin_m + np.linalg.norm(self.scenario.offsets_m, axis=1)

    # -- the run ---------------------------------------------------------------------------------------
    def start(self) -> FlightRecord:
        """Open the flight record; the next tick is base tick 0."""
        sc, ids = self.scenario, self.vehicle_ids
        layout = self.plant.actuator_layout
        self.n_ticks = int(round(sc.duration_s * BASE_RATE_HZ))
        self._plant_fields = recorded_fields(self.plant)
        plant_layout = {"plant": sc.plant, "state": self.plant.state_layout.to_dict(), "actuator": layout.to_dict()}
        if self._plant_fields:
            plant_layout["channels"] = [{**f.field.to_dict(), "source": f.source} for f in self._plant_fields]
        self.record = FlightRecord(scenario=sc, seed=self.seed, dt_s=self.dt_s, vehicle_ids=ids,
                                   actuator_unit=layout.unit, capacity=self.n_ticks, actuator_size=layout.size,
                                   plant_layout=plant_layout,
                                   plant_channels={f.field.name: f.width for f in self._plant_fields})
        self.record.faults_injected = [d for inj in self.injectors for d in inj.injected]
        self.k = 0
        self.radio_rx: list[tuple[NeighborMsg, ...]] = [() for _ in ids]
        # the answers to the INJECT_FAILURE requests of the last tick, handed over with the next tick's inputs
        self.failure_answers: list[list[FailureAnswer]] = [[] for _ in ids]
        self.command = np.zeros((len(ids), layout.size))       # the actuator commands held
        self.escs = [Esc(dt_s=self.dt_s) for _ in ids]
        self.wind_now = self.wind.step()
        self._settle_left = int(round(sc.settle_s * BASE_RATE_HZ))
        self.telemetry: list[Telemetry] = [BOOT_TELEMETRY] * len(ids)
        self._has_flown = [False] * len(ids)
        return self.record

    @property
    def t_s(self) -> float:
        """The simulated time of the next tick (s)."""
        return self.k * self.dt_s

    @property
    def running(self) -> bool:
        """False once the run is over: its duration flown, or its end condition met and settled."""
        return self.k < self.n_ticks and self._settle_left >= 0

    def advance(self) -> None:
        """The tick is done: count it, and the settling time once the end condition holds."""
        self.k += 1
        if self._done():
            self._settle_left -= 1

    def _done(self) -> bool:
        """The scenario's end condition: every vehicle past the last waypoint (end_when_complete), or
        every vehicle that flew back on the ground and disarmed (end_when_landed)."""
        sc = self.scenario
        if not self.end_conditions:
            return False
        if sc.end_when_complete and self.waypoints.all_complete:
            return True
        for i, tm in enumerate(self.telemetry):
            self._has_flown[i] |= not tm.landed
        if sc.end_when_complete and sc.end_when_decided:
            return all(self._decided(i) for i in range(len(self.telemetry)))
        if sc.end_when_landed:
            return all(self._has_flown) and all(tm.landed and not tm.armed for tm in self.telemetry)
        return False

    def _decided(self, i: int) -> bool:
        """Vehicle ``i``'s flight can no longer change its outcome: past its last waypoint, in a phase it
        leaves only on the ground (SAFE_MODE; EMERGENCY, seen at a tick's end only when the group that
        runs the machine is hung), or flown, landed and disarmed (after a return or a landing)."""
        tm = self.telemetry[i]
        return (bool(self.waypoints.reached[i] >= len(self.waypoints.waypoints)) or tm.state in DECIDED_PHASES
                or (self._has_flown[i] and tm.landed and not tm.armed))

    # -- one tick --------------------------------------------------------------------------------------
    def sense(self, t: float) -> Sensed:
        """Monitors, then every vehicle's sensors (through its fault injector) at ``t``, and the
        operator's commands due."""
        record, ids = self.record, self.vehicle_ids
        pos, vel = self.plant.pos, self.plant.vel
        clearances = self.contacts.measure(pos)
        for ev in self.contacts.events(t, clearances[1]) + self.waypoints.update(t, pos):
            record.event(ev.t_s, ev.vehicle_id, "world", ev.kind, ev.detail)
        imu = self.plant.imu_truth(self.dt_s)
        thrust = self.plant.rotor_thrust_n(self.command)
        attitude = None if self._attitude_field is None else self._attitude_field.read(self.plant)
        rotors = None if self._rotor_field is None else self._rotor_field.read(self.plant)
        due = self.operator.due(t)
        self.t_now_s = t
        frames, hangs = [], []
        for i in range(len(ids)):
            sample = self.sensors[i].sample(t, pos[i], vel[i], imu.specific_force_mps2[i], float(thrust[i]),
                                            self.dt_s, imu.body_rate_rps[i],
                                            attitude_q=None if attitude is None else attitude[i],
                                            rotor_speed_rps=None if rotors is None else rotors[i])
            filtered, hung = self._apply_faults(i, t, sample)
            frames.append(filtered)
            hangs.append(hung)
        return Sensed(frames, hangs, [tuple(due.get(vid, ())) for vid in ids], clearances)

    def tick_inputs(self, sensed: Sensed) -> TickInputs:
        """What the flight software is handed this tick: the sensed frames, commands and hangs, and
        the radio frames delivered."""
        answers = self.failure_answers
        heartbeats = self._gcs_heartbeats()
        if any(answers):
            self.failure_answers = [[] for _ in answers]
            return TickInputs(sensed.frames, self.radio_rx, sensed.commands, sensed.hangs,
                              [tuple(a) for a in answers], heartbeats)
        return TickInputs(sensed.frames, self.radio_rx, sensed.commands, sensed.hangs, gcs_heartbeats=heartbeats)

    def _gcs_heartbeats(self) -> tuple[int, ...]:
        """simhost's ground station: a vehicle with a ``gcs`` fault is flown with a ground station that
        sends it a MAVLink HEARTBEAT each whole second from t = 0 (PX4's GCS rate), so the link the fault
        breaks is up before it; a beat reaches the vehicle while its gcs link carries. Empty: no vehicle
        has a gcs fault (the flight software then sees no ground station at all, as before)."""
        if not any(inj.has_link_fault("gcs") for inj in self.injectors):
            return ()
        t = self.k * self.dt_s
        beat = self.k % BASE_RATE_HZ == 0
        return tuple(int(beat and inj.has_link_fault("gcs") and inj.link_up(t, "gcs")) for inj in self.injectors)

    def take(self, t: float, answer: FleetTick) -> None:
        """The flight software's answers of the tick at ``t`` (see the module docstring, step 3)."""
        record, ids = self.record, self.vehicle_ids
        if np.shape(answer.actuators) != self.command.shape:
            raise ValueError(self._actuator_mismatch(answer))
        self.command[:] = answer.actuators
        if answer.actuator_seqs is not None:
            self._through_escs(t, answer.actuator_seqs)
        self._take_requests(t, answer)
        sent: dict[int, NeighborMsg] = {}
        for i, outputs in enumerate(answer.outputs):
            for out in outputs:
                self._record_fsw(ids[i], out)
                if out.radio_tx is not None:
                    sent[i] = out.radio_tx
            if outputs:
                self.telemetry[i] = outputs[-1].telemetry
        self.radio_rx = self._deliver_radio(sent)

    def _actuator_mismatch(self, answer: FleetTick) -> str:
        """Why the flight software's commands cannot drive this plant (their size is not its layout's)."""
        layout = self.plant.actuator_layout
        modes = sorted({out.actuator.mode for outputs in answer.outputs for out in outputs})
        return (f"the flight software's actuator commands have shape {np.shape(answer.actuators)} "
                f"(mode {', '.join(modes) or 'unknown'}); the {self.scenario.plant} plant takes "
                f"{len(self.vehicle_ids)}×{layout.size} ({layout.kind}): is the flight software told "
                f"airframe {AIRFRAMES.get(self.scenario.plant, '?')!r} and does it fly it?")

    def _through_escs(self, t: float, seqs: Sequence[int | None]) -> None:
        """Each vehicle's command as its ESCs drive it: cut to zero once its sequence is stale."""
        for i, (esc, seq) in enumerate(zip(self.escs, seqs)):
            out = esc.update(self.k, seq, self.command[i])
            self.command[i] = out.command
            if out.cut_now:
                last_fresh_s = esc.last_fresh_tick / BASE_RATE_HZ
                self.record.event(t, self.vehicle_ids[i], "world", "esc_timeout",
                                  f"no fresh set-point since {last_fresh_s:.2f} s",
                                  {"last_fresh_s": last_fresh_s, "seq": int(seq)})

    def _deliver_radio(self, sent: dict[int, NeighborMsg]) -> list[tuple[NeighborMsg, ...]]:
        """What each vehicle receives on the next tick of the frames ``sent`` (by vehicle index) this tick;
        a vehicle whose radio link is down (a ``radio`` fault) neither transmits nor receives."""
        t = self.t_now_s
        down = {i for i, inj in enumerate(self.injectors) if inj.has_link_fault("radio") and not inj.link_up(t, "radio")}
        delivered = self.radio.deliver([sent[i] for i in sorted(sent) if i not in down], self.plant.pos)
        return [() if i in down else rx for i, rx in enumerate(delivered)]

    def record_row(self, t: float, sensed: Sensed) -> None:
        """The flight record's sample at ``t``: true state, commands held, wind, clearances, telemetry."""
        obstacle, wall, separation = sensed.clearances
        plant_channels = {f.field.name: f.read(self.plant) for f in self._plant_fields}
        self.record.append(t, pos_m=self.plant.pos, vel_mps=self.plant.vel, wind_mps=self.wind_now,
                           actuator=self.command, obstacle_clearance_m=obstacle, wall_clearance_m=wall,
                           separation_m=separation, **plant_channels, **self._telemetry_channels())

    def step_plant(self, k: int, t: float) -> None:
        """On plant ticks, integrate with the commands held (wind drawn per plant step); the hard
        constraints apply and ground contacts are recorded with their impact speed (the point mass:
        ``ground_contact``; a plant that meets the ground itself: ``touchdown`` and ``crash``)."""
        if k % self.plant_every != 0:
            return
        ids = self.vehicle_ids
        for step in range(self.substeps):
            self.wind_now = self._faulted_wind(t + step * self.dt_plant_s, self.wind.step())
            airborne = self.plant.pos[:, 2] > 0.0
            contact = self.plant.step(self.dt_plant_s, self.command, self.wind_now)
            # A plant that meets the ground itself has already stopped on it: enforce finds no
            # impact there and keeps only the corridor's walls.
            impact = self.geometry.enforce(self.plant.pos, self.plant.vel)
            for i in np.nonzero(airborne & (impact > 0.0))[0]:
                self.record.event(t + self.dt_s, ids[i], "world", "ground_contact", f"{impact[i]:.3f}",
                                  {"speed_mps": float(impact[i])})
            if isinstance(contact, ContactReport) and contact.touchdown.any():
                self._record_touchdowns(t + self.dt_s, contact)

    def _faulted_wind(self, t: float, wind: np.ndarray) -> np.ndarray:
        """The scenario's wind (N×3, ENU m/s) plus each vehicle's active wind faults (gust, turbulence) at
        plant time t; untouched (the same array) when no vehicle has a wind fault."""
        extra = [inj.wind(t) for inj in self.injectors]
        if all(e is None for e in extra):
            return wind
        wind = np.array(wind, dtype=float)
        for i, e in enumerate(extra):
            if e is not None:
                wind[i] += e
        return wind

    def _record_touchdowns(self, t: float, contact: ContactReport) -> None:
        """World events of a rigid body's ground contacts: ``touchdown`` (its downward speed at
        z = 0, m/s, and its tilt, deg) and, if the plant wrecked it, ``crash`` with the reason
        (PX4's failure detector names the same two: too hard an impact, or a tip-over)."""
        for i in np.flatnonzero(contact.touchdown):
            speed, tilt = float(contact.impact_speed_mps[i]), float(contact.tilt_deg[i])
            data = {"speed_mps": speed, "tilt_deg": tilt}
            self.record.event(t, self.vehicle_ids[i], "world", "touchdown", f"{speed:.3f} m/s, tilt {tilt:.1f} deg",
                              data)
            if contact.crashed[i]:
                if speed > contact.crash_speed_mps:
                    reason = f"impact {speed:.2f} m/s above {contact.crash_speed_mps:g} m/s"
                else:
                    reason = f"tip-over: tilt {tilt:.1f} deg above {contact.crash_tilt_deg:g} deg"
                self.record.event(t, self.vehicle_ids[i], "world", "crash", reason, {**data, "reason": reason})

    def tap_can(self, index: int, direction: str, msg) -> None:
        """A CAN frame of vehicle ``index`` crossed ("tx" to it, "rx" from it): to the bus log, at this tick's time."""
        self.record.bus_log.add_can(self.vehicle_ids[index], self.t_now_s, direction, msg.arbitration_id,
                                    bytes(msg.data))

    # -- helpers ---------------------------------------------------------------------------------------
    def _apply_faults(self, i: int, t: float, frames: SensorFrames) -> tuple[SensorFrames, Hangs]:
        """The injector's filtered frames and the rate-group hangs due (applied by the transport)."""
        injector = self.injectors[i]
        for fault in injector.plant_faults(t):
            self.sensors[i].battery.apply_capacity_loss(fault.capacity_loss_fraction)
        health = injector.motor_health(t)       # None: no motor fault on this vehicle, the plant untouched
        if health is not None:
            self.plant.set_motor_health(i, [m.running for m in health],      # type: ignore[attr-defined]
                                        [m.thrust_fraction for m in health])
        hangs = tuple((float(f.rate_hz), f.action == "hang") for f in injector.task_faults(t))
        return injector.filter(t, frames), hangs

    def _take_requests(self, t: float, answer: FleetTick) -> None:
        """INJECT_FAILURE requests go to the vehicle's injector from the next tick; MAVLink traffic
        to the bus log."""
        for i, requests in enumerate(answer.failure_requests):
            for request in requests:
                self._inject_requested(i, t, request)
        if self.capture_buses:
            for i, datagrams in enumerate(answer.mavlink):
                for t_s, direction, data in datagrams:
                    self.record.bus_log.add_mavlink(self.vehicle_ids[i], t_s, direction, data)

    def _inject_requested(self, i: int, t: float, request: FailureRequest) -> None:
        record, vid = self.record, self.vehicle_ids[i]
        spec = from_px4(request.unit, request.type, request.instance, t + self.dt_s, vehicle=vid,
                        plant=self.scenario.plant)
        data = {"unit": request.unit, "type": request.type, "instance": request.instance}
        if isinstance(spec, Px4Unsupported):
            record.event(t, vid, "harness", "failure_refused", spec.reason, data)
            self.failure_answers[i].append(FailureAnswer(request.ticket, False, spec.reason))
            return
        self.failure_answers[i].append(FailureAnswer(request.ticket, True))
        self.injectors[i].add(spec)
        record.faults_injected.append(spec.to_dict())
        record.event(t, vid, "harness", "failure_requested", f"{spec.unit}:{spec.type}:{spec.instance}", data)

    def _record_fsw(self, vid: int, out: FswOutputs) -> None:
        record = self.record
        for ev in out.events:
            record.event(ev.t_s, vid, "fsw", ev.kind, ev.detail, ev.data)
        for ack in out.acks:
            record.event(record.n * record.dt_s, vid, "fsw", "ack", ack.name,
                         {"accepted": ack.accepted, "reason": ack.reason, "seq": ack.seq})

    def _telemetry_channels(self) -> dict[str, np.ndarray]:
        record, telemetry = self.record, self.telemetry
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
            "scheduler_slips": np.array([tm.scheduler_slips for tm in telemetry]),
            "cycle_time_max_s": np.array([tm.cycle_time_max_s for tm in telemetry]),
            **self._nis_channels(),
        }

    def _nis_channels(self) -> dict[str, np.ndarray]:
        """One N-vector per innovation channel any vehicle reported this tick (NaN where one did not)."""
        record, telemetry = self.record, self.telemetry
        rows: dict[str, np.ndarray] = {}
        for i, tm in enumerate(telemetry):
            for channel, ratio in tm.nis_ratios:
                name = NIS_PREFIX + channel
                row = rows.get(name)
                if row is None:
                    record.add_nis_channel(channel)
                    row = rows[name] = np.full(len(telemetry), np.nan)
                row[i] = ratio
        return rows

    # -- the end ---------------------------------------------------------------------------------------
    def finish(self, rate_groups: list[list[dict]]) -> FlightRecord:
        """Each vehicle's final state, scheduler counts (``rate_groups``: per vehicle, each group's
        name, cycles, slips, max_time_s) and battery; the injectors' logs; events in time order."""
        record = self.record
        for i, vid in enumerate(self.vehicle_ids):
            tm = self.telemetry[i]
            groups = rate_groups[i]
            record.final[vid] = {
                "state": tm.state,
                "armed": tm.armed,
                "scheduler": {g["name"]: {"cycles": g["cycles"], "slips": g["slips"]} for g in groups},
                "rate_group_max_time_s": {g["name"]: g["max_time_s"] for g in groups},
                "battery_soc_true": self.sensors[i].battery.soc_true,
                "nis_max_ratio": tm.nis_max_ratio,
            }
        for inj in self.injectors:
            for tr in inj.log:
                record.event(tr.t_s, inj.vehicle_id, "harness", "fault_injection", tr.event, tr.to_dict())
        record.events.sort(key=lambda e: (e.t_s, e.vehicle_id))
        return record
