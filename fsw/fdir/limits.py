"""Limit checker (event model): watchpoints comparing a named value with a parameter.

Modelled on the cFS Limit Checker. Each :class:`WatchPoint` compares one value with one
threshold parameter (``value < threshold`` or ``value > threshold``) every time
:meth:`LimitChecker.evaluate` runs, giving

- TRUE: the limit is violated; FALSE: it is not;
- STALE: the value is missing from the mapping, is ``None`` or is NaN. STALE resets nothing
  (the run of consecutive TRUE results is held, neither extended nor cleared) and never fires.

A watchpoint fires after ``persistence`` consecutive TRUE results, once per excursion: a FALSE
result ends the excursion and re-arms it. Its state decides what firing does:

- ACTIVE: a :class:`~fsw.fdir.fault.Fault` with the watchpoint's ``fault_id``;
- PASSIVE: evaluated and recorded (see :meth:`LimitChecker.status`), no fault;
- DISABLED: skipped; its status keeps no result.

Thresholds are read from ``params`` by name at every evaluation, so a parameter change takes
effect on the next call; a persistence changes through :meth:`LimitChecker.set_persistence`.

Value names of the default table (:func:`default_watchpoints`), all SI:

=====================  =====================================================================
``battery_remaining``  battery1 remaining charge, 0..1
``alt_m``              altitude above home (m, ENU z)
``flight_alt_m``       the same altitude, but only in flight (pass None on the ground, in
                       takeoff and in landing: the floor does not apply there)
``tilt_deg``           angle between body up and world up (deg); None when it does not apply
``ground_speed_mps``   horizontal speed over ground (m/s)
``home_dist_m``        horizontal distance from home (m)
``fence_violation_m``  how far the position breaks the uploaded geofence zones (m, > 0 outside;
                       :func:`fsw.fdir.geofence.fence_violation_m`; None with no fence uploaded)
=====================  =====================================================================

The three geofence watchpoints (GEOFENCE, ALT_MAX and FENCE, PX4's max-distance, max-altitude and
polygon/circle fences) raise LIMIT_GEOFENCE, LIMIT_ALT_MAX and LIMIT_FENCE, whose answer is GF_ACTION's
(:mod:`fsw.recovery_policy`).

Persistence is a number of evaluations; :func:`persistence_samples` converts a duration at the
rate the checker runs (tilt: 0.3 s, PX4's FD_FAIL_R_TTRI; the others FD_LIM_TTRI).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import Enum
from typing import Literal, Mapping, Sequence

from fsw.fdir.fault import Fault

BATTERY_REMAINING = "battery_remaining"
ALT_M = "alt_m"
FLIGHT_ALT_M = "flight_alt_m"
TILT_DEG = "tilt_deg"
GROUND_SPEED_MPS = "ground_speed_mps"
HOME_DIST_M = "home_dist_m"
FENCE_VIOLATION_M = "fence_violation_m"
VALUE_NAMES: tuple[str, ...] = (BATTERY_REMAINING, ALT_M, FLIGHT_ALT_M, TILT_DEG,
                                GROUND_SPEED_MPS, HOME_DIST_M, FENCE_VIOLATION_M)


class WpState(Enum):
    ACTIVE = "active"
    PASSIVE = "passive"
    DISABLED = "disabled"


class WpResult(Enum):
    TRUE = "true"
    FALSE = "false"
    STALE = "stale"


@dataclass(frozen=True, slots=True)
class WatchPoint:
    """``value_name op threshold_param`` is the violation; ``source`` names what is at fault."""

    wp_id: str
    value_name: str
    op: Literal["<", ">"]
    threshold_param: str
    persistence: int
    state: WpState
    fault_id: str
    description: str
    source: str = "nav"


@dataclass(frozen=True, slots=True)
class WatchStatus:
    """The latest evaluation of one watchpoint. ``result`` is None before the first evaluation
    and while DISABLED; ``fired`` means the current excursion reached its persistence (for a
    PASSIVE watchpoint: it would have raised a fault)."""

    wp_id: str
    state: WpState
    result: WpResult | None
    consecutive_true: int
    fired: bool
    value: float | None
    threshold: float | None
    t_s: float | None


@dataclass(frozen=True, slots=True)
class LimitConfig:
    """Persistence durations (s): tilt (FD_TILT_TTRI) and every other limit (FD_LIM_TTRI)."""

    tilt_persist_s: float = 0.3
    limit_persist_s: float = 1.0

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> LimitConfig:
        return cls(tilt_persist_s=float(params["FD_TILT_TTRI"]),
                   limit_persist_s=float(params["FD_LIM_TTRI"]))


def persistence_samples(duration_s: float, rate_hz: float) -> int:
    """Consecutive evaluations at ``rate_hz`` that make ``duration_s`` (at least one)."""
    return max(1, math.ceil(duration_s * rate_hz - 1e-9))


def default_watchpoints(config: LimitConfig, rate_hz: float) -> tuple[WatchPoint, ...]:
    """The default table for a checker evaluated at ``rate_hz``. Battery low precedes critical,
    so a pack found below both at once reports low first."""
    n_tilt = persistence_samples(config.tilt_persist_s, rate_hz)
    n = persistence_samples(config.limit_persist_s, rate_hz)
    active = WpState.ACTIVE
    return (
        WatchPoint("BAT_LOW", BATTERY_REMAINING, "<", "BAT_LOW_THR", n, active, "LIMIT_BAT_LOW",
                   "battery remaining below the low threshold", "battery1"),
        WatchPoint("BAT_CRIT", BATTERY_REMAINING, "<", "BAT_CRIT_THR", n, active, "LIMIT_BAT_CRIT",
                   "battery remaining below the critical threshold", "battery1"),
        WatchPoint("ALT_MAX", ALT_M, ">", "GF_MAX_VER_DIST", n, active, "LIMIT_ALT_MAX",
                   "altitude above the geofence ceiling"),
        WatchPoint("ALT_MIN", FLIGHT_ALT_M, "<", "FD_ALT_MIN", n, active, "LIMIT_ALT_MIN",
                   "altitude in flight below the minimum"),
        WatchPoint("TILT", TILT_DEG, ">", "FD_TILT_MAX", n_tilt, active, "LIMIT_TILT",
                   "tilt beyond the failure-detector limit"),
        WatchPoint("SPEED", GROUND_SPEED_MPS, ">", "FD_SPD_MAX", n, active, "LIMIT_SPEED",
                   "ground speed above the maximum"),
        WatchPoint("GEOFENCE", HOME_DIST_M, ">", "GF_MAX_HOR_DIST", n, active, "LIMIT_GEOFENCE",
                   "horizontal distance from home beyond the geofence"),
        WatchPoint("FENCE", FENCE_VIOLATION_M, ">", "GF_FENCE_MARGIN", n, active, "LIMIT_FENCE",
                   "Geofence violation", "fence"),
    )


@dataclass(slots=True)
class _Track:
    point: WatchPoint
    state: WpState
    result: WpResult | None = None
    consecutive_true: int = 0
    fired: bool = False
    value: float | None = None
    threshold: float | None = None
    t_s: float | None = None


class LimitChecker:
    """Evaluates a watchpoint table; see the module docstring for TRUE/FALSE/STALE and states."""

    def __init__(self, watchpoints: Sequence[WatchPoint]) -> None:
        self._tracks: dict[str, _Track] = {}
        for wp in watchpoints:
            if wp.wp_id in self._tracks:
                raise ValueError(f"duplicate watchpoint {wp.wp_id!r}")
            if wp.op not in ("<", ">") or wp.persistence < 1:
                raise ValueError(f"{wp.wp_id}: op must be '<' or '>' and persistence >= 1")
            self._tracks[wp.wp_id] = _Track(wp, wp.state)

    @property
    def watchpoints(self) -> tuple[WatchPoint, ...]:
        return tuple(t.point for t in self._tracks.values())

    def set_state(self, wp_id: str, state: WpState) -> None:
        """Change a watchpoint's state; its history restarts so a mode change never fires at once."""
        track = self._tracks[wp_id]
        self._tracks[wp_id] = _Track(track.point, state)

    def set_persistence(self, wp_id: str, persistence: int) -> None:
        """A new persistence (evaluations) for ``wp_id``, from its next evaluation; the current run
        of TRUE results is kept (an excursion already past the new persistence fires at once)."""
        if persistence < 1:
            raise ValueError(f"{wp_id}: persistence must be >= 1, got {persistence}")
        track = self._tracks[wp_id]
        track.point = dataclasses.replace(track.point, persistence=persistence)

    def status(self, wp_id: str) -> WatchStatus:
        t = self._tracks[wp_id]
        return WatchStatus(wp_id, t.state, t.result, t.consecutive_true, t.fired, t.value,
                           t.threshold, t.t_s)

    def evaluate(self, t_s: float, values: Mapping[str, float | None],
                 params: Mapping[str, float]) -> list[Fault]:
        """Evaluate every non-DISABLED watchpoint, in table order; returns the faults raised."""
        faults = []
        for track in self._tracks.values():
            if track.state is WpState.DISABLED:
                continue
            fault = self._evaluate_one(track, t_s, values.get(track.point.value_name), params)
            if fault is not None:
                faults.append(fault)
        return faults

    @staticmethod
    def _evaluate_one(track: _Track, t_s: float, value: float | None,
                      params: Mapping[str, float]) -> Fault | None:
        wp = track.point
        threshold = float(params[wp.threshold_param])
        track.t_s, track.threshold = t_s, threshold
        if value is None or math.isnan(value):
            track.result, track.value = WpResult.STALE, None
            return None
        track.value = float(value)
        violated = value < threshold if wp.op == "<" else value > threshold
        if not violated:
            track.result, track.consecutive_true, track.fired = WpResult.FALSE, 0, False
            return None
        track.result = WpResult.TRUE
        track.consecutive_true += 1
        if track.fired or track.consecutive_true < wp.persistence:
            return None
        track.fired = True
        if track.state is not WpState.ACTIVE:
            return None
        reason = (f"{wp.source}: {wp.description}: {wp.value_name} {value:.3f} {wp.op} "
                  f"{wp.threshold_param} {threshold:.3f} for {track.consecutive_true} "
                  f"consecutive samples")
        return Fault(wp.fault_id, "limit", wp.source, t_s, reason)
