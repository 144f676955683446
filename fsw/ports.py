"""The ports of one vehicle's flight software: the typed data its components hand each other.

:mod:`fsw.topology` creates one instance of each port per vehicle and connects it to the
component that writes it (its producer) and to those that read it (its consumers). A port
is a plain dataclass: no component reaches into another's private members, only into the
public fields of the ports it was connected to. Each port names its producer and consumers.

=====================  =============================  ======================================
port                   producer                       consumers
=====================  =============================  ======================================
:class:`InputPort`     the tick (the host's inputs)   ingest, navigate
:class:`CommandQueue`  ingest                         commander
:class:`NavPort`       navigate                       every component after it
:class:`PhasePort`     commander (the machine)        ingest, navigate, limit values,
                                                      actuate, guidance, mission, telemetry
:class:`LandPort`      actuate (the land detector)    ingest, commander, limit values,
                                                      telemetry
:class:`GuidancePort`  guidance (50 Hz)               actuate (100 Hz), telemetry
:class:`ActuatorPort`  actuate                        limit values (tilt), the tick's outputs
                                                      (quad_x: the force set-point, read by
                                                      quad_actuate, which writes the final one)
:class:`AttitudePort`  estimate_attitude (quad_x)     navigate (the IMU's rotation into ENU),
                                                      quad_actuate, limit values, telemetry
:class:`RadioPort`     radio_out                      the tick's outputs
:class:`GpsFixPort`    ingest                         telemetry
:class:`MachineEvents` guidance, mission, actuate,    commander (its next step)
                       recovery (RTL, LAND)
:class:`EventLog`      every component                the tick's outputs
:class:`AckPort`       commander                      the tick's outputs
=====================  =============================  ======================================

Units: positions ENU m, velocities ENU m/s, thrust ENU N, times simulated seconds; attitude a
quaternion (w, x, y, z) body FLU → world ENU, body rates FLU rad/s.
The ports emptied at every tick start (``begin_tick``) hold what one tick emits.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fsw import quaternion as quat
from fsw.estimation.attitude import AttitudeEstimate
from fsw.estimation.navigator import NavSolution
from fsw.fsm import Event, State
from fsw.interface import ActuatorCmd, Command, CommandAck, FswEvent, FswInputs, GpsFix, NeighborMsg


@dataclass
class InputPort:
    """The host's inputs of the current tick (sensor frames, radio, commands, GCS heartbeats)."""

    latest: FswInputs = field(default_factory=lambda: FswInputs(0.0))


@dataclass
class CommandQueue:
    """Operator commands received and not yet decided, in arrival order."""

    pending: list[Command] = field(default_factory=list)

    def take(self) -> list[Command]:
        taken, self.pending = self.pending, []
        return taken


@dataclass
class NavPort:
    """The latest navigation solution (None before the first 100 Hz navigate step)."""

    solution: NavSolution | None = None

    @property
    def ready(self) -> bool:
        return self.solution is not None and self.solution.initialised


@dataclass
class PhasePort:
    """The flight-phase machine's current state; written only by the commander, after each event."""

    state: State = State.IDLE


@dataclass
class LandPort:
    """The land detector's verdict (it starts landed), written by actuate after each step."""

    landed: bool = True


@dataclass
class GuidancePort:
    """The 50 Hz guidance output, read by the 100 Hz actuator: v_des (the phase's or mission
    law's velocity), v_cons (the consensus term), v_cmd = v_des + v_cons (all ENU m/s), the
    waypoint index the vehicle flies toward (a follower: its leader's) and the neighbours heard."""

    v_des: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_cons: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_cmd: np.ndarray = field(default_factory=lambda: np.zeros(3))
    wp_index: int = 0
    neighbors: int = 0


@dataclass
class ActuatorPort:
    """The latest actuator command (thrust ENU N, a velocity ENU m/s, or four motor commands in
    [0, 1]); ``flying``: the command is a flight command (False: the motors-off zero command of a
    vehicle on the ground, disarmed, or in a phase that does not fly)."""

    cmd: ActuatorCmd = field(default_factory=lambda: ActuatorCmd("thrust", np.zeros(3)))
    flying: bool = False


@dataclass
class AttitudePort:
    """The latest attitude estimate of the 6-DOF vehicle (None before the first IMU frame):
    attitude, bias-corrected body rates, gyro bias, innovations (:class:`AttitudeEstimate`)."""

    estimate: AttitudeEstimate | None = None

    def specific_force_enu(self, accel_flu: tuple[float, float, float]) -> tuple[float, float, float]:
        """A body specific force (FLU, m/s²) rotated into ENU with the latest attitude estimate
        (level before there is one)."""
        if self.estimate is None:
            return accel_flu
        return quat.rotate(self.estimate.q, accel_flu)


@dataclass
class RadioPort:
    """The message this tick sends to the neighbours (None on ticks without the 50 Hz group)."""

    tx: NeighborMsg | None = None

    def begin_tick(self) -> None:
        self.tx = None


@dataclass
class GpsFixPort:
    """The latest fix per GPS receiver instance, for telemetry."""

    latest: dict[int, GpsFix] = field(default_factory=dict)


@dataclass
class MachineEvents:
    """Events for the flight-phase machine, handed to it in order by the commander's next step."""

    pending: list[tuple[Event, str]] = field(default_factory=list)

    def push(self, event: Event, reason: str) -> None:
        self.pending.append((event, reason))

    def raise_once(self, event: Event, reason: str) -> None:
        """Queue ``event`` unless it is already queued (guidance raises its events every cycle)."""
        if all(e is not event for e, _ in self.pending):
            self.pending.append((event, reason))

    def take(self) -> list[tuple[Event, str]]:
        taken, self.pending = self.pending, []
        return taken


@dataclass
class EventLog:
    """The tick's events (transitions, faults, recovery actions, home, waypoints, touchdown), in order."""

    events: list[FswEvent] = field(default_factory=list)

    def add(self, event: FswEvent) -> None:
        self.events.append(event)

    def begin_tick(self) -> None:
        self.events = []


@dataclass
class AckPort:
    """The tick's command acknowledgements, in the order the commands were decided."""

    acks: list[CommandAck] = field(default_factory=list)

    def begin_tick(self) -> None:
        self.acks = []
