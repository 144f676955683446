"""Home: the one place the vehicle's home position is written.

Interface: :class:`Home` ``(nav, events)``; ``position_m`` (ENU m, None before it is set).
Home is written in exactly three cases, all here:

- ``on_solution(t_s, state)``: as PX4, the first GPS-aided fix on the ground (IDLE) sets it,
  so a ground station sees a home before arming (event ``home_set`` "first fix");
- ``on_transition(record)``: arming (PRE_ARM → ARMED) sets it again where the vehicle then
  is (event ``home_set``), or clears it if the estimate is not initialised;
- ``or_here(pos_m)``: a phase that needs home while none was ever set (no GPS-aided fix before
  a takeoff) takes the current position.

Reads the :class:`~fsw.ports.NavPort`; writes ``home_set`` events to the :class:`~fsw.ports.EventLog`.
"""
from __future__ import annotations

import numpy as np

from fsw.fsm import State
from fsw.fsm.machine import TransitionRecord
from fsw.interface import FswEvent
from fsw.ports import EventLog, NavPort


class Home:
    """Where the vehicle returns to (ENU m)."""

    def __init__(self, nav: NavPort, events: EventLog) -> None:
        self.nav = nav
        self.events = events
        self.position_m: np.ndarray | None = None

    def on_solution(self, t_s: float, state: State) -> None:
        sol = self.nav.solution
        if self.position_m is None and sol.initialised and state is State.IDLE \
                and any(source.startswith("gps") for source in sol.aiding):
            self.position_m = sol.pos_m.copy()
            self.events.add(FswEvent(t_s, "home_set", "first fix", {"home_m": self.position_m.tolist()}))

    def on_transition(self, record: TransitionRecord) -> None:
        if record.src is State.PRE_ARM and record.dst is State.ARMED:   # home is where the vehicle armed
            sol = self.nav.solution
            self.position_m = sol.pos_m.copy() if sol is not None and sol.initialised else None
            if self.position_m is not None:
                self.events.add(FswEvent(record.t_s, "home_set", "", {"home_m": self.position_m.tolist()}))

    def or_here(self, pos_m: np.ndarray) -> np.ndarray:
        """Home, or (never set) the position ``pos_m`` taken as home from now on."""
        if self.position_m is None:
            self.position_m = pos_m.copy()
        return self.position_m
