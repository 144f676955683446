"""The waypoint sequencer: which waypoint is active, how fast to fly to it, and when the mission is done.

Speeds follow MAVLink's DO_CHANGE_SPEED: a change takes effect when the mission passes it and lasts
until the next one. ``leg_speeds_mps[k]`` is the change met on the way to waypoint k (NaN: none;
0: back to the default, the caller's MPC_XY_CRUISE); a GCS command sets the speed at once
(:meth:`WaypointSequencer.set_speed`). A new mission starts at the default.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BACK_TO_DEFAULT = 0.0      # a leg speed of 0 m/s: return to the default cruise speed (MAVLink's -2)


@dataclass
class WaypointSequencer:
    """Advances through ``waypoints`` (N×3, ENU m) as the vehicle comes within ``acceptance_m``.

    Index ``len(waypoints)`` means every waypoint has been reached; the last
    waypoint then stays the hold point. ``speed_mps`` is the cruise speed now (None: the default).
    """

    waypoints: np.ndarray
    acceptance_m: float
    index: int = 0
    leg_speeds_mps: tuple[float, ...] = ()
    speed_mps: float | None = None
    end_action: str = "rtl"          # at the last waypoint: "rtl", "land" or "hold" (fsw.interface.Command)

    @property
    def complete(self) -> bool:
        return self.index >= len(self.waypoints)

    @property
    def target(self) -> np.ndarray:
        return self.waypoints[min(self.index, len(self.waypoints) - 1)]

    @property
    def on_final_leg(self) -> bool:
        return self.index >= len(self.waypoints) - 1

    def cruise_speed(self, default_mps: float, max_mps: float) -> float:
        """The speed to fly toward the active waypoint (m/s): the mission's or the default, at most
        ``max_mps`` (MPC_XY_VEL_MAX, as PX4 limits a mission's speed)."""
        return min(default_mps if self.speed_mps is None else self.speed_mps, max_mps)

    def load(self, waypoints: np.ndarray, leg_speeds_mps: tuple[float, ...] = (), end_action: str = "rtl") -> None:
        """A new mission, from its first waypoint, at the default speed until a change is met."""
        self.waypoints = waypoints
        self.leg_speeds_mps = tuple(leg_speeds_mps)
        self.end_action = end_action
        self.index = 0
        self.speed_mps = None
        self._meet_change(0)

    def jump(self, index: int) -> None:
        """Make waypoint ``index`` active, at the speed the mission sets by then (the last change
        on the way to it or before; the default if none)."""
        self.index = index
        self.speed_mps = None
        for k in range(min(index, len(self.leg_speeds_mps) - 1), -1, -1):
            if not math.isnan(self.leg_speeds_mps[k]):
                self._meet_change(k)
                break

    def set_speed(self, speed_mps: float | None) -> None:
        """Fly at ``speed_mps`` from now (None: the default) until the mission's next change."""
        self.speed_mps = speed_mps

    def update(self, pos: np.ndarray) -> bool:
        """Advance past the active waypoint if it is within acceptance; True when it advanced."""
        if self.complete:
            return False
        diff = self.target - pos
        if float(diff @ diff) <= self.acceptance_m ** 2:
            self.index += 1
            self._meet_change(self.index)
            return True
        return False

    def _meet_change(self, k: int) -> None:
        if k < len(self.leg_speeds_mps) and not math.isnan(self.leg_speeds_mps[k]):
            speed = self.leg_speeds_mps[k]
            self.speed_mps = None if speed == BACK_TO_DEFAULT else speed
