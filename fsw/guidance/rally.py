"""Rally points (PX4's safe points) and the return's destination chosen by RTL_TYPE.

PX4 reference: src/modules/navigator/rtl.cpp (``RTL::setRtlTypeAndDestination``, ``findRtlDestination``,
``findClosestSafePoint``) and rtl_params.c (RTL_TYPE). PX4's return flies to a destination chosen when the
return begins:

- RTL_TYPE 0 (PX4's default): "return to closest safe point (home or rally point) via direct path": home,
  unless a rally point is closer (horizontally, from the vehicle, by more than PX4's MIN_DIST_THRESHOLD,
  2 m);
- RTL_TYPE 1: "return to closest safe point other than home": the closest rally point; home only when
  there is none;
- RTL_TYPE 3: the closest of home, a mission landing pattern and the safe points; fsil's missions have no
  landing pattern (DO_LAND_START), so 3 flies as 0.
PX4's 2, 4 (the mission path, reversed), 5 and 6 (newer route and safe-point types) are not built; the
parameter table refuses them. As in PX4, a rally point within MAX_DIST_FROM_HOME_FOR_LAND_APPROACHES (10 m)
of home is not a destination (PX4 keeps those for VTOL landing approaches at home).

The return climbs to home + RTL_RETURN_ALT, flies to the destination at that height and lands there
(:mod:`fsw.guidance.component`); rally altitudes are kept but not flown (the return altitude rules).

Interface: :class:`RallyStore` ``(params, nav, home, events)``: ``points_m`` (ENU m, as uploaded),
``load(points) -> (accepted, reason)`` (the commander's ``set_rally``; a point that is not finite refuses
them all), ``on_transition(record)`` (a transition observer: on entering RETURN_TO_HOME it chooses the
destination from the solution's position, with an event ``return_destination``), ``destination(home)``
(the chosen rally point at home's height, or ``home`` itself, the same array, when the return goes home).
:func:`choose_destination` ``(pos, home, points, rtl_type) -> index | None`` is the choice, pure.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fsw.fsm import State
from fsw.fsm.machine import TransitionRecord
from fsw.interface import FswEvent
from fsw.mode.home import Home
from fsw.params import ParamStore
from fsw.ports import EventLog, NavPort

MIN_DIST_THRESHOLD_M = 2.0        # PX4 rtl.cpp: a safe point must be this much closer than the best so far
MAX_DIST_FROM_HOME_M = 10.0       # PX4 rtl.cpp MAX_DIST_FROM_HOME_FOR_LAND_APPROACHES
RTL_TYPES = (0, 1, 3)             # the RTL_TYPE values built (see the module docstring)
MAX_RALLY_POINTS = 100


def choose_destination(pos_m: Sequence[float], home_m: Sequence[float], points_m: Sequence[Sequence[float]],
                       rtl_type: int) -> int | None:
    """The index of the rally point the return flies to, or None for home (RTL_TYPE 0, 1, 3; ENU m)."""
    def dist(p: Sequence[float]) -> float:
        return math.hypot(p[0] - pos_m[0], p[1] - pos_m[1])

    best, best_m = None, math.inf if rtl_type == 1 else dist(home_m)
    for i, point in enumerate(points_m):
        if math.hypot(point[0] - home_m[0], point[1] - home_m[1]) <= MAX_DIST_FROM_HOME_M:
            continue
        d = dist(point)
        if d + MIN_DIST_THRESHOLD_M < best_m:
            best, best_m = i, d
    return best


class RallyStore:
    """The rally points and the current return's destination; see the module docstring."""

    def __init__(self, params: ParamStore, nav: NavPort, home: Home, events: EventLog) -> None:
        self.params = params
        self.nav = nav
        self.home = home
        self.events = events
        self.points_m: tuple[tuple[float, float, float], ...] = ()
        self.chosen: int | None = None       # the rally point of the current return, None: home

    def load(self, points: Sequence[Sequence[float]]) -> tuple[bool, str]:
        pts = np.asarray(points, dtype=float).reshape(-1, 3) if len(points) else np.zeros((0, 3))
        if not np.all(np.isfinite(pts)):
            return False, "rejected: a rally point is not finite"
        if pts.shape[0] > MAX_RALLY_POINTS:
            return False, f"rejected: {pts.shape[0]} rally points (at most {MAX_RALLY_POINTS})"
        self.points_m = tuple((float(x), float(y), float(z)) for x, y, z in pts)
        return True, f"{len(self.points_m)} rally points loaded" if self.points_m else "rally points cleared"

    def on_transition(self, rec: TransitionRecord) -> None:
        if rec.dst is not State.RETURN_TO_HOME or rec.src is State.RETURN_TO_HOME:
            return
        self.chosen = None
        sol = self.nav.solution
        if not self.points_m or sol is None or not sol.initialised:
            return
        home = self.home.or_here(sol.pos_m)
        self.chosen = choose_destination(sol.pos_m, home, self.points_m, int(self.params["RTL_TYPE"]))
        point = self.points_m[self.chosen] if self.chosen is not None else tuple(float(v) for v in home)
        what = f"rally point {self.chosen}" if self.chosen is not None else "home"
        self.events.add(FswEvent(rec.t_s, "return_destination", what, {
            "destination": what, "rally_index": self.chosen, "point_m": list(point),
            "distance_m": float(math.hypot(point[0] - sol.pos_m[0], point[1] - sol.pos_m[1]))}))

    def destination(self, home_m: np.ndarray) -> np.ndarray:
        """Where the return flies and lands: the chosen rally point (at home's height) or ``home_m`` itself."""
        if self.chosen is None or self.chosen >= len(self.points_m):
            return home_m
        x, y, _ = self.points_m[self.chosen]
        return np.array([x, y, float(home_m[2])])
