"""The flight record: one per run, every sink reads it.

Sample k holds the true state at t_k = k·dt, the commands the flight software
issued at t_k (held over [t_k, t_k+1)), the wind over that step, the world
monitors' distances at t_k, and the vehicles' own telemetry. Events from the
world (ground truth) and from the flight software are kept in time order.
Arrays are T×N(×3), ENU, SI units; vehicle i of the arrays has id
``vehicle_ids[i]``. The ``actuator`` channel is T×N×``actuator_size``: the plant's
own command layout, described in ``plant_layout`` (``{"plant": name, "state": [{name,
columns, unit, frame}], "actuator": {kind, labels, unit}}``, from
:class:`simhost.dynamics.plant.Plant`), so a sink reads any plant's record generically.

A plant with more than position and velocity adds a T×N×width channel per field
(``plant_channels``: name -> width; :func:`simhost.dynamics.plant.recorded_fields`, units and
frames in ``plant_layout["channels"]``). The rigid body's: ``attitude_q`` (T×N×4, the true
attitude quaternion w, x, y, z, body FLU → world ENU), ``body_rate_rps`` (T×N×3, rad/s, body
FLU) and ``rotor_speed_rps`` (T×N×4, rad/s, PX4 quad-X order). The point mass adds none.

From the flight software's telemetry, besides its estimate and guidance velocities: ``battery_remaining``
(0..1), ``scheduler_slips`` (T×N, cycle slips of all its rate groups so far), ``cycle_time_max_s`` (T×N,
its longest rate-group cycle so far, s, timed on the host: a wall-clock figure, as the summary's
``rate_group_max_time_s``) and one ``nis_ratio:CHANNEL`` channel (T×N) per innovation channel any vehicle
reported (``nis_ratio:gps1:pos``, ``nis_ratio:baro1``, ...; :data:`NIS_PREFIX`, names in ``nis_channels``):
the latest windowed NIS sum over its χ² threshold (1 is where the Kalman detector fires; NaN for a
vehicle without that channel, and before the channel first reported).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simhost.scenario.model import Scenario

VECTOR_CHANNELS = ("pos_m", "vel_mps", "wind_mps", "v_des_mps", "v_cons_mps", "v_cmd_mps",
                   "nav_pos_m", "nav_vel_mps")
SCALAR_CHANNELS = ("obstacle_clearance_m", "wall_clearance_m", "separation_m", "battery_remaining")
INT_CHANNELS = ("fsw_wp_index", "neighbor_count", "fsw_state", "armed", "scheduler_slips")
NAN_CHANNELS = ("cycle_time_max_s",)
NIS_PREFIX = "nis_ratio:"


@dataclass(frozen=True, slots=True)
class RecordEvent:
    t_s: float
    vehicle_id: int
    source: str        # "world" (ground truth), "fsw" (the vehicle's own report) or "harness"
    kind: str
    detail: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(slots=True)
class BusLog:
    """Every MAVLink datagram and CAN frame of a run, by vehicle id, in the order they crossed.
    Times are simulated seconds. MAVLink entries: (t_s, direction, datagram) with direction "in"
    (to the vehicle) or "out" (from it). CAN entries: (t_s, direction, arbitration_id, data) with
    direction "tx" (simulator -> flight computer) or "rx" (flight computer -> simulator); 11-bit ids."""

    mavlink: dict[int, list[tuple[float, str, bytes]]] = field(default_factory=dict)
    can: dict[int, list[tuple[float, str, int, bytes]]] = field(default_factory=dict)

    # Called ~1000x per simulated second per vehicle: check only the direction here (two compares);
    # the sinks check ids and lengths once, at the end of the run. bytes() copies a bytearray
    # (python-can's Message.data) so a later reuse of the sender's buffer cannot rewrite the log.
    def add_mavlink(self, vehicle_id: int, t_s: float, direction: str, datagram: bytes) -> None:
        if direction != "in" and direction != "out":
            raise ValueError(f"BusLog.add_mavlink: direction {direction!r} is not 'in' or 'out'")
        entries = self.mavlink.get(vehicle_id)
        if entries is None:
            entries = self.mavlink[vehicle_id] = []
        entries.append((t_s, direction, bytes(datagram)))

    def add_can(self, vehicle_id: int, t_s: float, direction: str, arbitration_id: int, data: bytes) -> None:
        if direction != "tx" and direction != "rx":
            raise ValueError(f"BusLog.add_can: direction {direction!r} is not 'tx' or 'rx'")
        entries = self.can.get(vehicle_id)
        if entries is None:
            entries = self.can[vehicle_id] = []
        entries.append((t_s, direction, arbitration_id, bytes(data)))

    @property
    def empty(self) -> bool:
        """True when no datagram and no frame was logged."""
        return not any(self.mavlink.values()) and not any(self.can.values())


@dataclass
class FlightRecord:
    scenario: Scenario
    seed: int
    dt_s: float
    vehicle_ids: list[int]
    actuator_unit: str
    capacity: int
    n: int = 0
    wall_time_s: float = 0.0
    events: list[RecordEvent] = field(default_factory=list)
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    state_names: list[str] = field(default_factory=list)     # fsw_state codes index this list
    faults_injected: list[dict[str, Any]] = field(default_factory=list)
    final: dict[int, dict[str, Any]] = field(default_factory=dict)   # per vehicle id, at the end of the run
    free_running: dict[str, Any] | None = None   # a --clock wall run's lateness report (simhost.freerun)
    bus_log: BusLog = field(default_factory=BusLog)
    actuator_size: int = 3                       # values per vehicle in the actuator channel
    plant_layout: dict[str, Any] = field(default_factory=dict)   # the plant's state and actuator layout
    plant_channels: dict[str, int] = field(default_factory=dict)  # the plant's own channels: name -> width

    def __post_init__(self) -> None:
        n_veh = len(self.vehicle_ids)
        self.t_s = np.zeros(self.capacity)
        for name in VECTOR_CHANNELS:
            self.channels[name] = np.full((self.capacity, n_veh, 3), np.nan)
        self.channels["actuator"] = np.full((self.capacity, n_veh, self.actuator_size), np.nan)
        for name in SCALAR_CHANNELS:
            self.channels[name] = np.full((self.capacity, n_veh), np.inf)
        for name in INT_CHANNELS:
            self.channels[name] = np.zeros((self.capacity, n_veh), dtype=int)
        for name in NAN_CHANNELS:
            self.channels[name] = np.full((self.capacity, n_veh), np.nan)
        for name, width in self.plant_channels.items():
            if name in self.channels:
                raise ValueError(f"plant channel {name!r} would overwrite the record's own channel")
            self.channels[name] = np.full((self.capacity, n_veh, width), np.nan)

    def __getitem__(self, channel: str) -> np.ndarray:
        """The filled part of one channel."""
        return self.channels[channel][: self.n]

    @property
    def times(self) -> np.ndarray:
        return self.t_s[: self.n]

    @property
    def sim_time_s(self) -> float:
        return self.n * self.dt_s

    @property
    def nis_channels(self) -> list[str]:
        """The innovation channels recorded (``"gps1:pos"``, ...), in the order they first reported."""
        return [name[len(NIS_PREFIX):] for name in self.channels if name.startswith(NIS_PREFIX)]

    def add_nis_channel(self, channel: str) -> str:
        """Open the T×N channel of an innovation channel seen for the first time (NaN); its record name."""
        name = NIS_PREFIX + channel
        if name not in self.channels:
            self.channels[name] = np.full((self.capacity, len(self.vehicle_ids)), np.nan)
        return name

    def append(self, t_s: float, **values: np.ndarray) -> None:
        k = self.n
        self.t_s[k] = t_s
        for name, value in values.items():
            self.channels[name][k] = value
        self.n = k + 1

    def event(self, t_s: float, vehicle_id: int, source: str, kind: str, detail: str,
              data: dict[str, Any] | None = None) -> None:
        self.events.append(RecordEvent(t_s, vehicle_id, source, kind, detail, data or {}))

    def state_code(self, name: str) -> int:
        if name not in self.state_names:
            self.state_names.append(name)
        return self.state_names.index(name)

    def events_of(self, kind: str, source: str | None = None, vehicle_id: int | None = None) -> list[RecordEvent]:
        return [e for e in self.events if e.kind == kind and (source is None or e.source == source)
                and (vehicle_id is None or e.vehicle_id == vehicle_id)]
