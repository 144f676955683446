"""The validated scenario, as typed dataclasses (frames ENU, units SI)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fsw.interface import DEFAULT_ORIGIN_LLA


@dataclass(frozen=True)
class WindSpec:
    model: str                 # "none" | "gauss_markov"
    sigma_mps: np.ndarray      # per axis (3,)
    tau_s: np.ndarray          # per axis (3,)


@dataclass(frozen=True)
class ObstacleSpec:
    center_m: tuple[float, float, float]
    radius_m: float


@dataclass(frozen=True)
class CorridorSpec:
    x_half_m: float
    y_half_m: float
    clamp_m: float


@dataclass(frozen=True)
class CheckSpec:
    """Pass check: ``metric op limit`` with op one of <=, >=, <, >, ==."""

    name: str
    metric: str
    op: str
    limit: float


@dataclass(frozen=True)
class OperatorCommand:
    """A command the scenario's operator sends at ``at_s`` (simulated s) to one vehicle or all (None)."""

    at_s: float
    command: str
    vehicle: int | None


@dataclass(frozen=True)
class RecoveryRowSpec:
    """A recovery-policy row: faults matching detector, fault_id and source kind get escalation."""

    detector: str | None
    fault_id: str | None
    source_kind: str | None
    escalation: tuple[str, ...]


@dataclass(frozen=True)
class Scenario:
    path: str
    name: str
    description: str
    seed: int
    duration_s: float
    physics_hz: float
    end_when_complete: bool
    settle_s: float
    end_when_landed: bool
    plant: str                            # "point_mass" | "kinematic" | "rigid_body"
    mass_kg: float
    drag_nspm: float
    vehicle_radius_m: float
    guidance: str                         # "apf3d" | "apf2d"
    control: str                          # "lqr" | "velocity"
    params: dict[str, float]
    leader_id: int
    start_m: np.ndarray                   # the leader's start (ENU, m)
    offsets_m: np.ndarray                 # N×3 formation-frame offsets, vehicle i has id i
    waypoints_m: np.ndarray               # W×3
    reach_margin_m: float                 # ground truth: how much farther than the acceptance radius still counts
    wind: WindSpec
    radio_range_m: float
    ground: bool
    obstacles: tuple[ObstacleSpec, ...]
    corridor: CorridorSpec | None
    checks: tuple[CheckSpec, ...] = field(default=())
    faults: tuple = field(default=())                      # simhost.faults.FaultSpec
    operator: tuple[OperatorCommand, ...] = field(default=())
    sensor_params: dict[str, float] = field(default_factory=dict)
    recovery: tuple[RecoveryRowSpec, ...] | None = None
    origin_lla: tuple[float, float, float] = DEFAULT_ORIGIN_LLA   # home: lat deg, lon deg, alt m (WGS-84)
    serve_autostart: bool = False        # under `fsil serve`, run the [[operator]] script too
    # end_when_complete: also end (after settle_s) once every vehicle is decided: past its last waypoint,
    # in SAFE_MODE or EMERGENCY (a phase it leaves only on the ground), or flown, landed and disarmed
    end_when_decided: bool = False

    @property
    def vehicle_ids(self) -> list[int]:
        return list(range(len(self.offsets_m)))

    @property
    def n_vehicles(self) -> int:
        return len(self.offsets_m)
