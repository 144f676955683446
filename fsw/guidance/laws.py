"""Guidance laws: the desired velocity v_des (ENU, m/s) for each role (seed §3).

- :class:`LeaderApf3d`: unit-vector command at the cruise speed (MPC_XY_CRUISE, or the mission's
  speed: :meth:`WaypointSequencer.cruise_speed`) toward the active
  waypoint (the last one approached with the quadratic attraction so the leader
  stops on it), plus 3-D obstacle repulsion (eta).
- :class:`FollowerApf3d`: the leader's velocity plus k_follow times the error to
  the follower's slot (leader position + R·offset), plus 3-D obstacle repulsion.
- :class:`SoloApf2d`: the 2-D corridor: quadratic attraction saturated at the
  cruise speed, obstacle repulsion (k_avoid) and wall repulsion (k_wall).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fsw.guidance import apf
from fsw.guidance.mission import WaypointSequencer
from fsw.params import ParamStore


@dataclass(frozen=True, slots=True)
class ObstacleMap:
    """Spherical obstacles as arrays: centres K×3 (ENU, m), radii K (m)."""

    centers: np.ndarray
    radii: np.ndarray


@dataclass(frozen=True, slots=True)
class LeaderView:
    """The leader as this vehicle sees it now: predicted position (m), velocity (m/s), progress."""

    pos_m: np.ndarray
    vel_mps: np.ndarray
    wp_index: int


class LeaderApf3d:
    def __init__(self, params: ParamStore, mission: WaypointSequencer, obstacles: ObstacleMap) -> None:
        self.p = params
        self.mission = mission
        self.obstacles = obstacles

    def desired_velocity(self, pos: np.ndarray) -> np.ndarray:
        p = self.p
        target = self.mission.target
        cruise_mps = self.mission.cruise_speed(p["MPC_XY_CRUISE"], p["MPC_XY_VEL_MAX"])
        if self.mission.on_final_leg:
            v_att = apf.quadratic_attraction(pos, target, p["APF_K_ATT"], cruise_mps)
        else:
            v_att = apf.cone_attraction(pos, target, cruise_mps)
        v_rep = apf.sphere_repulsion(pos, self.obstacles.centers, self.obstacles.radii,
                                     p["APF_ETA"], p["APF_RHO0"], p["APF_CLIP"])
        return v_att + v_rep


class FollowerApf3d:
    def __init__(self, params: ParamStore, offset_f: np.ndarray, obstacles: ObstacleMap) -> None:
        self.p = params
        self.offset_f = offset_f
        self.obstacles = obstacles

    def slot(self, leader: LeaderView, R: np.ndarray) -> np.ndarray:
        return leader.pos_m + R @ self.offset_f

    def desired_velocity(self, pos: np.ndarray, leader: LeaderView | None, R: np.ndarray) -> np.ndarray:
        p = self.p
        v_rep = apf.sphere_repulsion(pos, self.obstacles.centers, self.obstacles.radii,
                                     p["APF_ETA"], p["APF_RHO0"], p["APF_CLIP"])
        if leader is None:
            return v_rep  # no leader heard: hold, and let consensus keep the group together
        return leader.vel_mps + p["FORM_K_FOLLOW"] * (self.slot(leader, R) - pos) + v_rep


class SoloApf2d:
    def __init__(self, params: ParamStore, mission: WaypointSequencer, obstacles: ObstacleMap,
                 x_half_m: float, y_half_m: float) -> None:
        self.p = params
        self.mission = mission
        self.obstacles = obstacles
        self.x_half_m = x_half_m
        self.y_half_m = y_half_m

    def desired_velocity(self, pos: np.ndarray) -> np.ndarray:
        p = self.p
        goal = self.mission.target
        cruise_mps = self.mission.cruise_speed(p["MPC_XY_CRUISE"], p["MPC_XY_VEL_MAX"])
        v = apf.quadratic_attraction(pos, goal, p["APF_K_ATT"], cruise_mps)
        v = v + apf.sphere_repulsion(pos, self.obstacles.centers, self.obstacles.radii,
                                     p["APF_K_AVOID_2D"], p["APF_RHO0"], p["APF_CLIP"])
        v = v + apf.wall_repulsion(pos, self.x_half_m, self.y_half_m,
                                   p["APF_K_WALL"], p["APF_WALL_MRG"], p["APF_CLIP"])
        v[2] = p["APF_K_ATT"] * (goal[2] - pos[2])  # stay in the corridor's plane
        return v
