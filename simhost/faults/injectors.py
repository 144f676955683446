"""The fault injector: one per vehicle, between its sensor models and its flight software.

Interface: ``FaultInjector(vehicle_id, specs, seed)``; each tick the harness calls
``filter(t_s, frames) -> SensorFrames`` (t_s = simulated s), ``plant_faults(t_s)``
(battery capacity losses due, each once), ``motor_health(t_s)`` (each motor's
:class:`MotorHealth` at t_s, or None when the vehicle has no motor fault) and
``task_faults(t_s)`` (rate-group hangs and resumes due), or all at once in that order with
``apply(t_s, frames, target)``, ``target`` a :class:`FaultTarget` that carries out the plant,
motor and rate-group actions.
The lockstep (:mod:`simhost.can.lockstep`) calls ``can_frames(tick, direction, frames)`` for the CAN
bus faults (:mod:`simhost.faults.can`; ``has_can_fault`` says whether the vehicle has any).
``log`` holds the (t_s, spec, "start"/"end") transitions for the flight record and
``injected`` the specs as dicts for the summary's ``faults_injected``. Specs for other
vehicles are left to their own injectors.

The injector knows no fault type: for each spec it builds the effect object the registry
(:data:`simhost.faults.catalog.CATALOG`) names for its unit and type, and dispatches on the
effect's kind (:mod:`simhost.faults.effects`, where each effect's semantics are stated):

- frame effects act on the frames of their unit's stream; a frame passes the effects
  active at its time of validity t (t_start ≤ t < t_start + D, not cleared), in their
  ``order``, then joins its stream's delivery queue (a stream never reorders);
- plant effects give their :class:`PlantFault` once, when due;
- motor effects act on each motor they name while active (not cleared), in start order;
- task effects hang their rate group, overlapping hangs of one group merged;
- clear effects (``ok``) end the earlier faults of their unit.

The IMU publishes accel and gyro in one frame: value effects (stuck, garbage, wrong) act on
the unit's own field only (a stuck field also freezes the frame counter); delivery effects
(off, slow, delayed, intermittent) of either unit act on the whole frame.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterable, Literal

from fsw.interface import SensorFrames
from simhost.faults.can import CanEffect
from simhost.faults.catalog import CATALOG
from simhost.faults.effects import (
    HEALTHY_MOTOR,
    ClearEffect,
    Effect,
    EffectContext,
    FaultTarget,
    Frame,
    FrameEffect,
    InFlight,
    InjectorConfig,
    LinkEffect,
    MotorEffect,
    MotorHealth,
    PlantEffect,
    PlantFault,
    RateGroupHang,
    TaskFault,
    WindEffect,
)
from simhost.faults.registry import FaultRegistry, MotorInstances
from simhost.faults.spec import FaultSpec

__all__ = ["FaultInjector", "FaultTarget", "FaultTransition", "InjectorConfig", "MotorHealth", "PlantFault",
           "TaskFault"]

_KINDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SensorFrames))   # imu, gps, baro, battery, mag, esc
_RELEASE_EPS_S = 1e-9    # ticks accumulate float error; a frame due "at" a tick is released on it


@dataclass(frozen=True, slots=True)
class FaultTransition:
    """A fault starting or ending at its scheduled time t_s (s). An effect without a duration
    (``ok``, battery ``wrong``) has a start only."""

    t_s: float
    spec: FaultSpec
    event: Literal["start", "end"]

    def to_dict(self) -> dict[str, Any]:
        return {"t_s": self.t_s, "event": self.event, "spec": self.spec.describe()}


class _DeliveryQueue:
    """Per sensor stream (frame kind, instance): the last raw frame, and the frames held for
    delivery, released in the order they were queued once due."""

    def __init__(self) -> None:
        self._last_raw: dict[tuple[str, int], Frame] = {}
        self._held: list[tuple[float, int, str, Frame]] = []      # (release_s, seq, kind, frame)
        self._last_release_s: dict[tuple[str, int], float] = {}
        self._seq = 0

    @property
    def holding(self) -> bool:
        return bool(self._held)

    def last_raw(self, kind: str, instance: int) -> Frame | None:
        return self._last_raw.get((kind, instance))

    def remember(self, kind: str, raw: Frame) -> None:
        self._last_raw[(kind, raw.instance)] = raw

    def enqueue(self, kind: str, frame: Frame, delay_s: float) -> None:
        stream_key = (kind, frame.instance)
        release_s = frame.t_s + delay_s
        release_s = max(release_s, self._last_release_s.get(stream_key, -math.inf))   # never reorder a stream
        self._last_release_s[stream_key] = release_s
        self._held.append((release_s, self._seq, kind, frame))
        self._seq += 1

    def release(self, t_s: float) -> SensorFrames:
        due = [h for h in self._held if h[0] <= t_s + _RELEASE_EPS_S]
        self._held = [h for h in self._held if h[0] > t_s + _RELEASE_EPS_S]
        out: dict[str, list[Frame]] = {kind: [] for kind in _KINDS}
        for _, _, kind, frame in sorted(due, key=lambda h: h[1]):
            out[kind].append(frame)
        return SensorFrames(**{kind: tuple(frames) for kind, frames in out.items()})  # type: ignore[arg-type]


class FaultInjector:
    """Applies one vehicle's faults through their effect objects; see the module docstring."""

    def __init__(self, vehicle_id: int, specs: Iterable[FaultSpec], seed: int,
                 config: InjectorConfig | None = None, registry: FaultRegistry = CATALOG) -> None:
        self.vehicle_id = vehicle_id
        self._registry = registry
        self._context = EffectContext(seed, vehicle_id, config or InjectorConfig())
        self._effects: list[Effect] = []       # in the order the specs came; an effect's index is its place
        self._now_s = -math.inf
        self._log: list[FaultTransition] = []
        self._logged: set[tuple[int, str]] = set()
        self._hung: dict[int, bool] = {}         # rate group (Hz) -> hung
        self._task_last_s = -math.inf
        self._delivery = _DeliveryQueue()
        self._tick_s = 0.01                       # the lockstep tick the CAN faults count in (s)
        for spec in specs:
            if spec.vehicle == vehicle_id:
                self._build(spec)
        self._index()

    # -- public --------------------------------------------------------------------------------

    @property
    def specs(self) -> tuple[FaultSpec, ...]:
        return tuple(e.spec for e in self._effects)

    @property
    def log(self) -> tuple[FaultTransition, ...]:
        return tuple(self._log)

    @property
    def injected(self) -> tuple[dict[str, Any], ...]:
        """This vehicle's specs as JSON dicts, in start-time order."""
        return tuple(e.spec.to_dict() for e in self._order)

    def add(self, spec: FaultSpec) -> None:
        """Add a fault during the run (e.g. from MAVLink INJECT_FAILURE); it may not start in the past."""
        if spec.vehicle != self.vehicle_id:
            raise ValueError(f"{spec.describe()} is for vehicle {spec.vehicle}, not {self.vehicle_id}")
        if spec.t_start_s < self._now_s:
            raise ValueError(f"{spec.describe()} starts before the current time {self._now_s} s")
        self._build(spec)
        self._index()

    def apply(self, t_s: float, frames: SensorFrames, target: FaultTarget) -> SensorFrames:
        """One tick: the plant actions and rate-group hangs due carried out on ``target``, then the
        frames the flight software receives (as :meth:`plant_faults`, :meth:`task_faults`, :meth:`filter`)."""
        plant = self.plant_faults(t_s)
        health = self.motor_health(t_s)
        for action in plant + self.task_faults(t_s):
            action.act_on(target)
        if health is not None:
            target.set_motor_health(health)
        return self.filter(t_s, frames)

    def filter(self, t_s: float, frames: SensorFrames) -> SensorFrames:
        """The frames the flight software receives at tick t_s, given what the sensors produced."""
        self._advance(t_s)
        if not self._frame_effects and not self._delivery.holding:
            for kind in _KINDS:
                for frame in getattr(frames, kind):
                    self._delivery.remember(kind, frame)
            return frames
        for kind in _KINDS:
            for frame in getattr(frames, kind):
                self._take(kind, frame)
        return self._delivery.release(t_s)

    def plant_faults(self, t_s: float) -> tuple[PlantFault, ...]:
        """Plant actions due by t_s not returned before (battery ``wrong``: capacity loss, once)."""
        self._advance(t_s)
        due = (effect.due(t_s) for effect in self._plant_effects)
        return tuple(fault for fault in due if fault is not None)

    def motor_health(self, t_s: float) -> tuple[MotorHealth, ...] | None:
        """Each motor's health at t_s (PX4 order), or None if this vehicle has no motor fault at all
        (the plant is then left alone). Healthy again once every motor fault has ended."""
        self._advance(t_s)
        if not self._motor_effects:
            return None
        health = [HEALTHY_MOTOR] * self._motor_count
        for effect in self._motor_effects:
            if not effect.in_window(t_s):
                continue
            for motor in range(1, self._motor_count + 1):
                if effect.names(motor) and not self._cleared(effect, motor, t_s):
                    health[motor - 1] = effect.on_motor(health[motor - 1])
        return tuple(health)

    def has_link_fault(self, unit: str) -> bool:
        """Whether any fault of this vehicle acts on link ``unit`` ("gcs", "radio")."""
        return any(e.spec.unit == unit for e in self._link_effects)

    def link_up(self, t_s: float, unit: str) -> bool:
        """Whether link ``unit`` carries anything at t_s: no active (uncleared) link fault on it."""
        self._advance(t_s)
        return not any(e.spec.unit == unit and e.in_window(t_s) and not self._cleared(e, e.spec.instance, t_s)
                       and not e.carries(t_s) for e in self._link_effects)

    @property
    def has_can_fault(self) -> bool:
        """Whether any fault of this vehicle acts on its CAN bus (unit ``can``)."""
        return bool(self._can_effects)

    @property
    def can_effects(self) -> tuple:
        """This vehicle's CAN effects, in the order they see the frames (for inspection)."""
        return tuple(self._can_effects)

    def can_frames(self, tick: int, direction: int, frames: list) -> list:
        """The CAN frames (python-can messages, SYNC and ACK excluded) of lockstep tick ``tick`` that cross
        the bus in ``direction`` (:data:`simhost.faults.can.SIM_TO_FC` or ``FC_TO_SIM``), given those sent:
        every CAN effect naming the direction sees them in its ``order``, told whether it is active at
        t = tick · 0.01 s (in its window, not cleared), so one that holds frames releases them after it ends."""
        t_s = tick * self._tick_s
        self._advance(t_s)
        for effect in self._can_effects:
            if direction in effect.directions():
                active = effect.in_window(t_s) and not self._cleared(effect, direction, t_s)
                frames = effect.on_frames(tick, direction, frames, active)
        return frames

    def wind(self, t_s: float) -> tuple[float, float, float] | None:
        """The wind (ENU m/s) this vehicle's active wind faults add at plant time t_s, or None if it has
        no wind fault at all (the plant's wind is then left alone)."""
        if not self._wind_effects:
            return None
        extra = [0.0, 0.0, 0.0]
        for effect in self._wind_effects:
            if effect.in_window(t_s) and not self._cleared(effect, effect.spec.instance, t_s):
                for axis, value in enumerate(effect.on_wind(t_s)):
                    extra[axis] += value
        return extra[0], extra[1], extra[2]

    def task_faults(self, t_s: float) -> tuple[TaskFault, ...]:
        """Rate-group hangs and resumes whose time came in (previous call, t_s], in time order."""
        self._advance(t_s)
        due: list[TaskFault] = []
        for rate_hz in sorted({h.spec.instance for h in self._hangs}, reverse=True):
            group = [h for h in self._hangs if h.spec.instance == rate_hz]
            changes, self._hung[rate_hz] = RateGroupHang.changes(group, self._hung.get(rate_hz, False),
                                                                 self._task_last_s, t_s)
            due.extend(changes)
        self._task_last_s = max(self._task_last_s, t_s)
        return tuple(sorted(due, key=lambda f: f.t_s))

    # -- schedule ------------------------------------------------------------------------------

    def _build(self, spec: FaultSpec) -> None:
        registration = self._registry.lookup(spec.unit, spec.type)
        if registration is None:
            raise ValueError(f"{spec.describe()}: no effect is registered for {spec.unit}:{spec.type}")
        unit = self._registry.unit(spec.unit)
        self._effects.append(registration.effect(spec, unit, self._context, len(self._effects)))

    def _index(self) -> None:
        """Rebuild the lookups after the effect list changed."""
        self._order = sorted(self._effects, key=lambda e: e.key)
        self._by_kind: dict[str, list[FrameEffect]] = {}
        self._clears: dict[str, list[ClearEffect]] = {}
        for effect in self._order:
            if isinstance(effect, FrameEffect):
                self._by_kind.setdefault(effect.unit.frame_kind or "", []).append(effect)
            elif isinstance(effect, ClearEffect):
                self._clears.setdefault(effect.spec.unit, []).append(effect)
        self._frame_effects = bool(self._by_kind)
        self._plant_effects = [e for e in self._order if isinstance(e, PlantEffect)]
        self._motor_effects = [e for e in self._order if isinstance(e, MotorEffect)]
        rules = {e.unit.instances for e in self._motor_effects}
        self._motor_count = max((r.count for r in rules if isinstance(r, MotorInstances)), default=0)
        self._hangs = [e for e in self._order if isinstance(e, RateGroupHang)]
        self._link_effects = [e for e in self._order if isinstance(e, LinkEffect)]
        self._wind_effects = [e for e in self._order if isinstance(e, WindEffect)]
        self._can_effects = sorted((e for e in self._order if isinstance(e, CanEffect)), key=lambda e: (e.order, e.key))
        self._schedule = self._transitions()

    def _cleared(self, effect: Effect, instance: int, t_s: float) -> bool:
        """Whether a later ``ok`` on the same unit has cleared ``effect`` on this instance by t_s."""
        return any(c.clears(effect, instance, t_s) for c in self._clears.get(effect.spec.unit, ()))

    def _end_s(self, effect: Effect) -> float | None:
        """When ``effect`` ends on every instance it names: its duration, or an ok covering all of them."""
        ends = [] if effect.spec.t_end_s is None else [effect.spec.t_end_s]
        ends += [e for c in self._clears.get(effect.spec.unit, ()) if (e := c.ends(effect)) is not None]
        return min(ends) if ends else None

    def _transitions(self) -> list[tuple[float, tuple[float, int], int, str]]:
        out = []
        for effect in self._order:
            out.append((effect.spec.t_start_s, effect.key, 0, "start"))
            end_s = None if effect.lasting else self._end_s(effect)
            if end_s is not None:
                out.append((end_s, effect.key, 1, "end"))
        return sorted(out)

    def _advance(self, t_s: float) -> None:
        """Log every transition scheduled up to t_s not logged yet, in time order."""
        self._now_s = max(self._now_s, t_s)
        for when_s, (_, i), _, event in self._schedule:
            if when_s <= t_s and (i, event) not in self._logged:
                self._logged.add((i, event))
                self._log.append(FaultTransition(when_s, self._effects[i].spec, event))  # type: ignore[arg-type]

    # -- frames --------------------------------------------------------------------------------

    def _take(self, kind: str, raw: Frame) -> None:
        """Pass one sensor frame through the effects active on it, then queue it unless one dropped it."""
        instance = raw.instance
        active = [e for e in self._by_kind.get(kind, ())
                  if e.names(instance) and e.in_window(raw.t_s) and not self._cleared(e, instance, raw.t_s)]
        flight = InFlight(raw, self._delivery.last_raw(kind, instance))
        passed = all(effect.on_frame(flight) for effect in sorted(active, key=lambda e: (e.order, e.key)))
        self._delivery.remember(kind, raw)
        if passed:
            self._delivery.enqueue(kind, flight.frame, flight.delay_s)
