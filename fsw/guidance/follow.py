"""The follow-me law: fly to the follow point beside the target and face it (PX4's AUTO.FOLLOW_TARGET).

PX4 reference: src/modules/flight_mode_manager/tasks/AutoFollowTarget/FlightTaskAutoFollowTarget.cpp
(calculate_offset_vector_filtered, calculate_drone_desired_position; the yaw toward the target beyond
MINIMUM_DISTANCE_TO_TARGET_FOR_YAW_CONTROL = 1 m).

:func:`follow_command` ``(latch, t_s, pos_m, home_up_m, params) -> (v_cmd, heading_rad)`` (ENU m/s, ENU rad or
None to keep the heading):

- the follow point: the target's estimate (:meth:`~fsw.mode.follow.FollowLatch.target_now`, dead-reckoned on
  its velocity) plus FLW_TGT_DST along its course turned clockwise by FLW_TGT_FA
  (:func:`~fsw.mode.follow.follow_offset`), at FLW_TGT_HT above home (FLW_TGT_ALT_M 0; 1 "above terrain" is the
  same over fsil's flat ground) or above the target (2);
- v_xy = the target's velocity + MPC_XY_P·(follow point − position), whose part around the target (tangential)
  is limited to FLW_TGT_MAX_VEL and the whole to MPC_XY_VEL_MAX; v_z = MPC_Z_P toward the height, within
  MPC_XY_VEL_MAX;
- the heading toward the target while it is more than 1 m away horizontally;
- before the first fix: a hold where follow-me began (PX4 waits for the target in place).
"""
from __future__ import annotations

import math

import numpy as np

from fsw.guidance import apf
from fsw.mode.follow import ALT_3D, FollowLatch, follow_offset

YAW_MIN_DISTANCE_M = 1.0


def _limit_tangential(v_xy: np.ndarray, from_target: np.ndarray, limit: float) -> np.ndarray:
    """``v_xy`` with its component across the line from the target limited to ``limit`` (m/s)."""
    norm = float(np.hypot(from_target[0], from_target[1]))
    if norm < 1e-6:
        return v_xy
    radial = from_target / norm
    along = float(v_xy @ radial) * radial
    across = v_xy - along
    return along + apf.clip_norm(across, limit)


def follow_command(latch: FollowLatch, t_s: float, pos_m: np.ndarray, home_up_m: float,
                   params) -> tuple[np.ndarray, float | None]:
    """The velocity set-point (ENU m/s) and heading (ENU rad, None: keep) that follow the latch's target."""
    limit = params["MPC_XY_VEL_MAX"]
    target = latch.target_now(t_s)
    v = np.zeros(3)
    if target is None or latch.course is None:      # no target yet: hold where follow-me began
        hold = latch.hold_m if latch.hold_m is not None else pos_m
        v[:2] = apf.clip_norm(params["MPC_XY_P"] * (hold[:2] - pos_m[:2]), limit)
        v[2] = float(np.clip(params["MPC_Z_P"] * (hold[2] - pos_m[2]), -limit, limit))
        return v, None
    t_pos, t_vel = target
    goal_xy = t_pos[:2] + follow_offset(latch.course, params)
    base_up = t_pos[2] if int(params["FLW_TGT_ALT_M"]) == ALT_3D else home_up_m
    goal_up = base_up + params["FLW_TGT_HT"]
    v_xy = t_vel[:2] + params["MPC_XY_P"] * (goal_xy - pos_m[:2])
    v_xy = _limit_tangential(v_xy - t_vel[:2], pos_m[:2] - t_pos[:2], params["FLW_TGT_MAX_VEL"]) + t_vel[:2]
    v[:2] = apf.clip_norm(v_xy, limit)
    v[2] = float(np.clip(params["MPC_Z_P"] * (goal_up - pos_m[2]), -limit, limit))
    to_target = t_pos[:2] - pos_m[:2]
    yaw = math.atan2(to_target[1], to_target[0]) if np.hypot(*to_target) > YAW_MIN_DISTANCE_M else None
    return v, yaw
