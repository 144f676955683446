"""The guided set-point sources beside offboard: the orbit (:mod:`fsw.mode.orbit`, :mod:`fsw.guidance.orbit`) and
follow-me (:mod:`fsw.mode.follow`, :mod:`fsw.guidance.follow`), as one object guidance, QuadActuate and
telemetry read.

Interface: :class:`GuidedSources` ``(orbit, follow)``:
- ``flies(state)``: one of them is active in a phase it flies (TAKEOFF, CRUISE, WAYPOINT_TRACK);
- ``velocity(t_s, pos_m, home_up_m, params) -> v_cmd`` (ENU m/s): the active law's set-point; its heading
  set-point is written to the latch (``heading_sp_rad``, ENU rad, None: uncontrolled) with its rate;
- ``yaw_setpoint(state) -> (heading_rad, yaw_rate_rps) | None``: what the 6-DOF quad's yaw loop flies (None:
  keep its own yaw set-point);
- ``heading_sp_rad``: the heading steered now (telemetry: the point mass's reported heading).
"""
from __future__ import annotations

import numpy as np

from fsw.fsm import State
from fsw.guidance.follow import follow_command
from fsw.guidance.orbit import orbit_command
from fsw.mode.follow import FOLLOW_PHASES, FollowLatch
from fsw.mode.orbit import ORBIT_PHASES, OrbitLatch


class GuidedSources:
    """The orbit and follow-me latches, and their laws; see the module docstring."""

    def __init__(self, orbit: OrbitLatch, follow: FollowLatch) -> None:
        self.orbit = orbit
        self.follow = follow

    def _orbiting(self, state: State) -> bool:
        return self.orbit.active and self.orbit.setting is not None and state in ORBIT_PHASES

    def _following(self, state: State) -> bool:
        return self.follow.active and state in FOLLOW_PHASES

    def flies(self, state: State) -> bool:
        return self._orbiting(state) or self._following(state)

    def velocity(self, t_s: float, state: State, pos_m: np.ndarray, home_up_m: float, params) -> np.ndarray:
        if self._orbiting(state):
            cmd = orbit_command(self.orbit.setting, pos_m, params)
            self.orbit.heading_sp_rad, self.orbit.yaw_rate_rps = cmd.heading_rad, cmd.yaw_rate_rps
            return cmd.v_cmd
        v_cmd, yaw = follow_command(self.follow, t_s, pos_m, home_up_m, params)
        if yaw is not None:
            self.follow.heading_sp_rad = yaw
        return v_cmd

    def yaw_setpoint(self, state: State) -> tuple[float, float] | None:
        if self._orbiting(state) and self.orbit.heading_sp_rad is not None:
            return self.orbit.heading_sp_rad, self.orbit.yaw_rate_rps
        if self._following(state) and self.follow.heading_sp_rad is not None:
            return self.follow.heading_sp_rad, 0.0
        return None

    @property
    def heading_sp_rad(self) -> float | None:
        if self.orbit.active:
            return self.orbit.heading_sp_rad
        return self.follow.heading_sp_rad if self.follow.active else None
