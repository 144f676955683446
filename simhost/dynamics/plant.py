"""The plant interface: what the world loop needs of a vehicle model, vectorised over the N vehicles.

A plant states its own layouts, so the loop, the fleets and the record never assume a state size
or an actuator size:

- :class:`StateLayout`: the named column ranges of its N×S ``state`` (units and frames named).
  Every plant has ``pos_m`` and ``vel_mps`` (ENU, m and m/s) and exposes them as ``pos`` and
  ``vel``: N×3 *views* of ``state``, so the world's hard constraints
  (:meth:`simhost.world.geometry.Geometry.enforce`) act on the state in place.
- :class:`ActuatorLayout`: the command it takes per vehicle (``ActuatorCmd.kind``, the labels and
  unit of its M values), N×M per tick, held over the plant step (zero-order hold).
- :meth:`Plant.imu_truth` ``(dt_s) -> ImuTruth``: what an ideal IMU strapped to the body reads over
  the base tick just ended (specific force and body rates, body FLU); called once per base tick.
- :meth:`Plant.rotor_thrust_n` ``(command) -> N``: the total rotor thrust per vehicle (N) that
  the battery carries under ``command``.
- ``step`` returns None, or a :class:`ContactReport` when the plant meets the ground itself (the
  rigid body: touchdowns and crashes, which the world records as events).

Optional members, read through the helpers below so a plant without them still fits:

- an ``attitude_q`` field in ``state_layout`` (N×4, scalar first, body FLU → world ENU): the plant
  has an attitude (:func:`attitude_q`), and the world gives its vehicles a magnetometer;
- ``extra_layout`` (a :class:`StateLayout` of the N×E array ``extra``): outputs that are not state
  (the rigid body's rotor speeds). Every state field but ``pos_m``/``vel_mps`` and every extra
  field is recorded as a channel of its own name (:func:`recorded_fields`).

A rigid-body plant (state [p, v, q, ω], four motor commands) fits the same interface: its
``imu_truth`` rotates the specific force into the body frame and reports ω; the loop is unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

GRAVITY_MPS2 = 9.80665
# Specific force = acceleration − gravity; gravity is (0, 0, −g) in ENU, so add this.
GRAVITY_UP_MPS2 = np.array([0.0, 0.0, GRAVITY_MPS2])


@dataclass(frozen=True, slots=True)
class StateField:
    """Columns ``start:stop`` of a plant's state: ``name`` (a record channel name where there is one),
    its ``unit`` and ``frame``."""

    name: str
    start: int
    stop: int
    unit: str
    frame: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "columns": [self.start, self.stop], "unit": self.unit, "frame": self.frame}


@dataclass(frozen=True, slots=True)
class StateLayout:
    """A plant's N×size state, field by field (contiguous, in column order)."""

    fields: tuple[StateField, ...]

    @property
    def size(self) -> int:
        return self.fields[-1].stop if self.fields else 0

    def field(self, name: str) -> StateField:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(f"no state field {name!r} in {[f.name for f in self.fields]}")

    def to_dict(self) -> list[dict[str, Any]]:
        return [f.to_dict() for f in self.fields]


@dataclass(frozen=True, slots=True)
class ActuatorLayout:
    """The command a plant takes per vehicle: ``kind`` (the flight software's ``ActuatorCmd.kind``:
    "thrust", "velocity", next "motors"), one label per value, and their ``unit``."""

    kind: str
    labels: tuple[str, ...]
    unit: str

    @property
    def size(self) -> int:
        return len(self.labels)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "labels": list(self.labels), "unit": self.unit}


# The point-mass and kinematic plants' state: position then velocity, ENU.
PV_STATE = StateLayout((StateField("pos_m", 0, 3, "m", "ENU"), StateField("vel_mps", 3, 6, "m/s", "ENU")))


@dataclass(frozen=True, slots=True)
class ImuTruth:
    """What an ideal IMU reads over the base tick just ended, per vehicle (N×3 each, body FLU):
    specific force (m/s², acceleration minus gravity: (0, 0, +9.80665) at rest) and body rates (rad/s)."""

    specific_force_mps2: np.ndarray
    body_rate_rps: np.ndarray


@dataclass(frozen=True, slots=True)
class ContactReport:
    """What the ground did to each vehicle during one ``step`` (arrays of N)."""

    touchdown: np.ndarray          # bool: came down onto the ground this step
    impact_speed_mps: np.ndarray   # downward speed at z = 0 for a touchdown (m/s); 0 elsewhere
    tilt_deg: np.ndarray           # tilt of body z from world up at the touchdown (deg); 0 elsewhere
    crashed: np.ndarray            # bool: the touchdown was a crash (too fast or too tilted)
    crash_speed_mps: float = np.inf   # the plant's limits: a touchdown faster than this (m/s) ...
    crash_tilt_deg: float = 180.0     # ... or tilted more than this (deg) is a crash


class Plant(Protocol):
    """A vehicle model vectorised over N vehicles (see the module docstring)."""

    state_layout: StateLayout
    actuator_layout: ActuatorLayout
    state: np.ndarray

    @property
    def pos(self) -> np.ndarray: ...

    @property
    def vel(self) -> np.ndarray: ...

    def step(self, dt_s: float, command: np.ndarray, wind_mps: np.ndarray) -> ContactReport | None: ...

    def imu_truth(self, dt_s: float) -> ImuTruth: ...

    def rotor_thrust_n(self, command: np.ndarray) -> np.ndarray: ...


class MeanAcceleration:
    """The mean acceleration over each base tick (m/s², ENU), from the velocity at its two ends: a
    real IMU integrates it (a delta-velocity), so the flight software's prediction over that tick
    matches the plant's. ``over(vel, dt_s)`` is called once per base tick."""

    def __init__(self, vel0_mps: np.ndarray) -> None:
        self._prev_vel = np.array(vel0_mps, dtype=float)

    def over(self, vel_mps: np.ndarray, dt_s: float) -> np.ndarray:
        accel = (vel_mps - self._prev_vel) / dt_s
        self._prev_vel = vel_mps.copy()
        return accel


def translational_imu_truth(mean_accel: MeanAcceleration, vel_mps: np.ndarray, dt_s: float) -> ImuTruth:
    """The IMU of a body without attitude (body frame = ENU, no rotation): specific force = the mean
    acceleration over the tick just ended minus gravity; body rates zero."""
    accel = mean_accel.over(vel_mps, dt_s)
    return ImuTruth(accel + GRAVITY_UP_MPS2, np.zeros_like(accel))


# The record channels the world writes from every plant already (simhost.record.VECTOR_CHANNELS).
_RECORDED_ELSEWHERE = ("pos_m", "vel_mps")


@dataclass(frozen=True, slots=True)
class RecordedField:
    """A plant field the world records as its own channel: ``field`` of the plant's ``state``
    (``source == "state"``) or of its ``extra`` outputs (``source == "extra"``)."""

    field: StateField
    source: str

    @property
    def width(self) -> int:
        return self.field.stop - self.field.start

    def read(self, plant: Plant) -> np.ndarray:
        """N×width: this field's columns now."""
        array = plant.state if self.source == "state" else plant.extra  # type: ignore[attr-defined]
        return array[:, self.field.start:self.field.stop]


def recorded_fields(plant: Plant) -> tuple[RecordedField, ...]:
    """Every state field but position and velocity, then every ``extra_layout`` field (none for
    the point mass and the kinematic plant)."""
    state = tuple(RecordedField(f, "state") for f in plant.state_layout.fields if f.name not in _RECORDED_ELSEWHERE)
    extra_layout = getattr(plant, "extra_layout", None)
    extra = tuple(RecordedField(f, "extra") for f in extra_layout.fields) if extra_layout is not None else ()
    return state + extra


def recorded_field(plant: Plant, name: str) -> RecordedField | None:
    """The plant's field ``name`` (``"attitude_q"``, the rigid body's N×4 true attitudes, scalar first,
    body FLU → world ENU; ``"rotor_speed_rps"``, its N×4 rotor speeds), or None if it has none (the
    point mass: no attitude, body = ENU, and no rotors). Its :meth:`RecordedField.read` is the view now."""
    return next((f for f in recorded_fields(plant) if f.field.name == name), None)
