"""A frozen copy of the fault injector before its effects became one class each (git 708568d).

The reference for tests/test_fault_effects.py's equivalence test: the injector built from
effect classes must deliver the same frames, plant faults, task faults and log as this code,
for any set of specs. ``simhost/faults/injectors.py`` is copied verbatim; only its module
docstring and the ``__future__`` import (once, here) are left out. Do not edit or optimise it:
its worth is that it is the old arithmetic, draw for draw.
"""
from __future__ import annotations

# ==== simhost/faults/injectors.py (708568d) ====================================================

import bisect
import math
from dataclasses import dataclass, replace
from typing import Any, Iterable, Literal, Union

import numpy as np

from fsw.interface import BaroSample, BatterySample, GpsFix, ImuSample, SensorFrames
from simhost.faults.spec import FaultSpec
from simhost.rng import stream

Frame = Union[ImuSample, GpsFix, BaroSample, BatterySample]
Vec3 = tuple[float, float, float]

_KINDS: tuple[str, ...] = ("imu", "gps", "baro", "battery")
_KIND_OF_UNIT = {"accel": "imu", "gyro": "imu", "gps": "gps", "baro": "baro", "battery": "battery"}
_IMU_FIELD = {"accel": "accel_mps2", "gyro": "gyro_rps"}
_VALUE_STAGE = ("stuck", "garbage", "wrong")
_RELEASE_EPS_S = 1e-9    # ticks accumulate float error; a frame due "at" a tick is released on it

# Garbage ranges: what the devices could physically emit.
ACCEL_FULL_SCALE_MPS2 = 16.0 * 9.80665
GYRO_FULL_SCALE_RPS = math.radians(2000.0)
GPS_GARBAGE_POS_M = 1.0e4
GPS_GARBAGE_VEL_MPS = 100.0
GPS_MAX_SATELLITES = 32
BARO_GARBAGE_ALT_M = (-1000.0, 10000.0)


@dataclass(frozen=True, slots=True)
class InjectorConfig:
    """Fixed sizes of the delivery faults."""

    slow_divisor: int = 5          # slow: deliver 1 frame in this many
    delay_s: float = 0.5           # delayed: hold-back (s)
    burst_min_s: float = 0.2       # intermittent: shortest drop or pass burst (s)
    burst_max_s: float = 1.0       # intermittent: longest drop or pass burst (s)


@dataclass(frozen=True, slots=True)
class FaultTransition:
    """A fault starting or ending at its scheduled time t_s (s). ``ok`` has a start only,
    battery ``wrong`` too (the capacity loss is for good)."""

    t_s: float
    spec: FaultSpec
    event: Literal["start", "end"]

    def to_dict(self) -> dict[str, Any]:
        return {"t_s": self.t_s, "event": self.event, "spec": self.spec.describe()}


@dataclass(frozen=True, slots=True)
class PlantFault:
    """A plant-side action: remove ``capacity_loss_fraction`` of the remaining capacity of
    battery ``instance`` (0 = every pack) at t_s (s)."""

    t_s: float
    spec: FaultSpec
    instance: int
    capacity_loss_fraction: float


@dataclass(frozen=True, slots=True)
class TaskFault:
    """A rate group (``rate_hz``) to hang or resume at t_s (s). Overlapping hangs of one rate
    group merge: it resumes when the last of them ends."""

    t_s: float
    spec: FaultSpec
    rate_hz: int
    action: Literal["hang", "resume"]


class _Bursts:
    """Drop/pass periods from t0 on, alternating and each uniform in [lo, hi] s, first a drop."""

    def __init__(self, t0_s: float, rng: np.random.Generator, lo_s: float, hi_s: float) -> None:
        self._edges = [t0_s]
        self._rng, self._lo_s, self._hi_s = rng, lo_s, hi_s

    def dropping(self, t_s: float) -> bool:
        while self._edges[-1] <= t_s:
            self._edges.append(self._edges[-1] + float(self._rng.uniform(self._lo_s, self._hi_s)))
        period = bisect.bisect_right(self._edges, t_s) - 1
        return period >= 0 and period % 2 == 0


class FaultInjector:
    """Applies one vehicle's faults; see the module docstring for the semantics."""

    def __init__(self, vehicle_id: int, specs: Iterable[FaultSpec], seed: int,
                 config: InjectorConfig | None = None) -> None:
        self.vehicle_id = vehicle_id
        self._seed = seed
        self._config = config or InjectorConfig()
        self._garbage_rng = stream(seed, "fault-garbage", vehicle_id)
        self._specs: list[FaultSpec] = []
        self._now_s = -math.inf
        self._log: list[FaultTransition] = []
        self._logged: set[tuple[int, str]] = set()
        self._plant_done: set[int] = set()
        self._task_hung: dict[int, bool] = {}
        self._task_last_s = -math.inf
        # Per-stream state, streams keyed by (kind, instance); per-fault state by (spec index, kind, instance).
        self._last_raw: dict[tuple[str, int], Frame] = {}
        self._frozen: dict[tuple[int, str, int], Frame] = {}
        self._slow_seen: dict[tuple[int, str, int], int] = {}
        self._bursts: dict[tuple[int, str, int], _Bursts] = {}
        self._held: list[tuple[float, int, str, Frame]] = []      # (release_s, seq, kind, frame)
        self._last_release_s: dict[tuple[str, int], float] = {}
        self._seq = 0
        for spec in specs:
            if spec.vehicle == vehicle_id:
                self._specs.append(spec)
        self._index()

    # -- public --------------------------------------------------------------------------------

    @property
    def specs(self) -> tuple[FaultSpec, ...]:
        return tuple(self._specs)

    @property
    def log(self) -> tuple[FaultTransition, ...]:
        return tuple(self._log)

    @property
    def injected(self) -> tuple[dict[str, Any], ...]:
        """This vehicle's specs as JSON dicts, in start-time order."""
        return tuple(self._specs[i].to_dict() for i in self._order)

    def add(self, spec: FaultSpec) -> None:
        """Add a fault during the run (e.g. from MAVLink INJECT_FAILURE); it may not start in the past."""
        if spec.vehicle != self.vehicle_id:
            raise ValueError(f"{spec.describe()} is for vehicle {spec.vehicle}, not {self.vehicle_id}")
        if spec.t_start_s < self._now_s:
            raise ValueError(f"{spec.describe()} starts before the current time {self._now_s} s")
        self._specs.append(spec)
        self._index()

    def filter(self, t_s: float, frames: SensorFrames) -> SensorFrames:
        """The frames the flight software receives at tick t_s, given what the sensors produced."""
        self._advance(t_s)
        if not self._frame_faults and not self._held:
            self._remember(frames)
            return frames
        for kind in _KINDS:
            for frame in getattr(frames, kind):
                self._take(kind, frame)
        return self._release(t_s)

    def plant_faults(self, t_s: float) -> tuple[PlantFault, ...]:
        """Plant actions due by t_s not returned before (battery ``wrong``: capacity loss, once)."""
        self._advance(t_s)
        due: list[PlantFault] = []
        for i in self._order:
            spec = self._specs[i]
            if spec.unit == "battery" and spec.type == "wrong" and i not in self._plant_done \
                    and spec.t_start_s <= t_s:
                self._plant_done.add(i)
                due.append(PlantFault(spec.t_start_s, spec, spec.instance, float(spec.magnitude or 0.0)))
        return tuple(due)

    def task_faults(self, t_s: float) -> tuple[TaskFault, ...]:
        """Rate-group hangs and resumes whose time came in (previous call, t_s], in time order."""
        self._advance(t_s)
        due: list[TaskFault] = []
        tasks = [i for i in self._order if self._specs[i].unit == "task"]
        for rate_hz in sorted({self._specs[i].instance for i in tasks}, reverse=True):
            due.extend(self._rate_group_changes(rate_hz, [i for i in tasks if self._specs[i].instance == rate_hz],
                                                t_s))
        self._task_last_s = max(self._task_last_s, t_s)
        return tuple(sorted(due, key=lambda f: f.t_s))

    # -- schedule ------------------------------------------------------------------------------

    def _key(self, i: int) -> tuple[float, int]:
        return self._specs[i].t_start_s, i

    def _index(self) -> None:
        """Rebuild the lookups after the spec list changed."""
        self._order = sorted(range(len(self._specs)), key=self._key)
        self._by_kind: dict[str, list[int]] = {kind: [] for kind in _KINDS}
        self._oks: dict[str, list[int]] = {}
        for i in self._order:
            spec = self._specs[i]
            if spec.type == "ok":
                self._oks.setdefault(spec.unit, []).append(i)
            elif spec.unit in _KIND_OF_UNIT and not (spec.unit == "battery" and spec.type == "wrong"):
                self._by_kind[_KIND_OF_UNIT[spec.unit]].append(i)
        self._frame_faults = any(self._by_kind.values())
        self._schedule = self._transitions()

    def _cleared(self, i: int, instance: int, t_s: float) -> bool:
        """Whether a later-keyed ``ok`` on the same unit has cleared fault i on this instance by t_s."""
        return any(self._key(o) > self._key(i) and self._specs[o].t_start_s <= t_s
                   and self._specs[o].instance in (0, instance)
                   for o in self._oks.get(self._specs[i].unit, ()))

    def _active(self, kind: str, instance: int, t_s: float) -> list[tuple[int, FaultSpec]]:
        active = []
        for i in self._by_kind[kind]:
            spec = self._specs[i]
            end_s = spec.t_end_s
            if spec.instance in (0, instance) and spec.t_start_s <= t_s and (end_s is None or t_s < end_s) \
                    and not self._cleared(i, instance, t_s):
                active.append((i, spec))
        return active

    def _end_s(self, i: int) -> float | None:
        """When fault i ends on every instance it names: its duration, or an ok covering all of them."""
        spec = self._specs[i]
        ends = [] if spec.t_end_s is None else [spec.t_end_s]
        for o in self._oks.get(spec.unit, ()):
            ok = self._specs[o]
            if self._key(o) > self._key(i) and ok.instance in (0, spec.instance):
                ends.append(ok.t_start_s)
        return min(ends) if ends else None

    def _transitions(self) -> list[tuple[float, tuple[float, int], int, str]]:
        out = []
        for i in self._order:
            spec = self._specs[i]
            out.append((spec.t_start_s, self._key(i), 0, "start"))
            lasting = spec.type == "ok" or (spec.unit == "battery" and spec.type == "wrong")
            end_s = None if lasting else self._end_s(i)
            if end_s is not None:
                out.append((end_s, self._key(i), 1, "end"))
        return sorted(out)

    def _advance(self, t_s: float) -> None:
        """Log every transition scheduled up to t_s not logged yet, in time order."""
        self._now_s = max(self._now_s, t_s)
        for when_s, (_, i), _, event in self._schedule:
            if when_s <= t_s and (i, event) not in self._logged:
                self._logged.add((i, event))
                self._log.append(FaultTransition(when_s, self._specs[i], event))  # type: ignore[arg-type]

    def _rate_group_changes(self, rate_hz: int, hangs: list[int], t_s: float) -> list[TaskFault]:
        def hung_by(when_s: float) -> list[int]:
            return [i for i in hangs if self._specs[i].t_start_s <= when_s
                    and (self._specs[i].t_end_s is None or when_s < self._specs[i].t_end_s)]  # type: ignore[operator]

        edges = {self._specs[i].t_start_s for i in hangs} | {e for i in hangs if (e := self._specs[i].t_end_s) is not None}
        changes = []
        for when_s in sorted(e for e in edges if self._task_last_s < e <= t_s):
            hung = hung_by(when_s)
            if bool(hung) != self._task_hung.get(rate_hz, False):
                self._task_hung[rate_hz] = bool(hung)
                if hung:
                    changes.append(TaskFault(when_s, self._specs[hung[0]], rate_hz, "hang"))
                else:
                    ended = [i for i in hangs if self._specs[i].t_end_s == when_s]
                    changes.append(TaskFault(when_s, self._specs[ended[-1]], rate_hz, "resume"))
        return changes

    # -- frames --------------------------------------------------------------------------------

    def _remember(self, frames: SensorFrames) -> None:
        for kind in _KINDS:
            for frame in getattr(frames, kind):
                self._last_raw[(kind, frame.instance)] = frame

    def _take(self, kind: str, raw: Frame) -> None:
        """Run one sensor frame through the value faults, then the delivery faults."""
        active = self._active(kind, raw.instance, raw.t_s)
        frame = raw
        for fault_type in _VALUE_STAGE:
            for i, spec in active:
                if spec.type == fault_type:
                    frame = self._apply_value(kind, i, spec, frame)
        self._last_raw[(kind, raw.instance)] = raw
        if not self._dropped(kind, frame, active):
            self._enqueue(kind, frame, delayed=any(spec.type == "delayed" for _, spec in active))

    def _apply_value(self, kind: str, i: int, spec: FaultSpec, frame: Frame) -> Frame:
        if spec.type == "stuck":
            return self._stuck(kind, i, spec, frame)
        if spec.type == "garbage":
            return self._garbage(spec.unit, frame)
        return _wrong(spec, frame)

    def _stuck(self, kind: str, i: int, spec: FaultSpec, frame: Frame) -> Frame:
        key = (i, kind, frame.instance)
        if key not in self._frozen:
            self._frozen[key] = self._last_raw.get((kind, frame.instance), frame)
        frozen = self._frozen[key]
        if kind == "imu":
            name = _IMU_FIELD[spec.unit]
            return replace(frame, counter=frozen.counter, **{name: getattr(frozen, name)})
        return replace(frozen, t_s=frame.t_s)

    def _garbage(self, unit: str, frame: Frame) -> Frame:
        rng = self._garbage_rng
        if unit == "accel":
            return replace(frame, accel_mps2=_uniform3(rng, ACCEL_FULL_SCALE_MPS2))
        if unit == "gyro":
            return replace(frame, gyro_rps=_uniform3(rng, GYRO_FULL_SCALE_RPS))
        if unit == "gps":
            return replace(frame, pos_m=_uniform3(rng, GPS_GARBAGE_POS_M), vel_mps=_uniform3(rng, GPS_GARBAGE_VEL_MPS),
                           fix_type=int(rng.integers(0, 4)), satellites=int(rng.integers(0, GPS_MAX_SATELLITES + 1)),
                           h_acc_m=float(rng.uniform(0.0, 100.0)), v_acc_m=float(rng.uniform(0.0, 100.0)),
                           s_acc_mps=float(rng.uniform(0.0, 20.0)))
        return replace(frame, alt_m=float(rng.uniform(*BARO_GARBAGE_ALT_M)))

    def _dropped(self, kind: str, frame: Frame, active: list[tuple[int, FaultSpec]]) -> bool:
        if any(spec.type == "off" for _, spec in active):
            return True
        for i, spec in active:
            if spec.type == "intermittent" and self._burst(i, kind, frame.instance).dropping(frame.t_s):
                return True
        for i, spec in active:
            if spec.type == "slow":
                key = (i, kind, frame.instance)
                seen = self._slow_seen.get(key, 0)
                self._slow_seen[key] = seen + 1
                if seen % self._config.slow_divisor:
                    return True
        return False

    def _burst(self, i: int, kind: str, instance: int) -> _Bursts:
        key = (i, kind, instance)
        if key not in self._bursts:
            # Keyed by the spec's content, not its list position, so other specs change nothing.
            purpose = f"fault-intermittent:{self._specs[i].describe()}:{kind}{instance}"
            self._bursts[key] = _Bursts(self._specs[i].t_start_s, stream(self._seed, purpose, self.vehicle_id),
                                        self._config.burst_min_s, self._config.burst_max_s)
        return self._bursts[key]

    def _enqueue(self, kind: str, frame: Frame, delayed: bool) -> None:
        stream_key = (kind, frame.instance)
        release_s = frame.t_s + (self._config.delay_s if delayed else 0.0)
        release_s = max(release_s, self._last_release_s.get(stream_key, -math.inf))   # never reorder a stream
        self._last_release_s[stream_key] = release_s
        self._held.append((release_s, self._seq, kind, frame))
        self._seq += 1

    def _release(self, t_s: float) -> SensorFrames:
        due = [h for h in self._held if h[0] <= t_s + _RELEASE_EPS_S]
        self._held = [h for h in self._held if h[0] > t_s + _RELEASE_EPS_S]
        out: dict[str, list[Frame]] = {kind: [] for kind in _KINDS}
        for _, _, kind, frame in sorted(due, key=lambda h: h[1]):
            out[kind].append(frame)
        return SensorFrames(imu=tuple(out["imu"]), gps=tuple(out["gps"]),  # type: ignore[arg-type]
                            baro=tuple(out["baro"]), battery=tuple(out["battery"]))  # type: ignore[arg-type]


def _uniform3(rng: np.random.Generator, half_range: float) -> Vec3:
    x, y, z = rng.uniform(-half_range, half_range, 3)
    return float(x), float(y), float(z)


def _wrong(spec: FaultSpec, frame: Frame) -> Frame:
    """A drift (gps, baro: magnitude × elapsed) or a constant per-axis bias (accel, gyro)."""
    magnitude = float(spec.magnitude or 0.0)
    if spec.unit in _IMU_FIELD:
        name = _IMU_FIELD[spec.unit]
        return replace(frame, **{name: tuple(float(v) + magnitude for v in getattr(frame, name))})
    drift = magnitude * max(0.0, frame.t_s - spec.t_start_s)
    if isinstance(frame, GpsFix):
        x, y, z = frame.pos_m
        return replace(frame, pos_m=(x + drift, y, z))
    if isinstance(frame, BaroSample):
        return replace(frame, alt_m=frame.alt_m + drift)
    return frame
