"""The follow-me latch: the vehicle follows a target the ground station reports (PX4's AUTO.FOLLOW_TARGET, 4.8).

PX4 reference: src/modules/flight_mode_manager/tasks/AutoFollowTarget/FlightTaskAutoFollowTarget.cpp,
follow_target_estimator/TargetEstimator.hpp (GNSS_MESSAGE_STALE_TIMEOUT_MS = 3000: the target is lost after
3 s without a FOLLOW_TARGET) and follow_target_params.yaml (the FLW_TGT_* parameters, which MAVSDK's
follow_me plugin reads when it connects and ``set_config`` writes: FLW_TGT_HT, FLW_TGT_DST, FLW_TGT_FA,
FLW_TGT_RS, FLW_TGT_ALT_M, FLW_TGT_MAX_VEL; mavlink/MAVSDK src/mavsdk/plugins/follow_me/follow_me_impl.cpp).

A set-point source inside the flight-phase machine like the orbit (:data:`FOLLOW_PHASES`; any transition out
of them ends it; hold, mission_start, offboard, orbit and a manual mode end it). Entered by DO_SET_MODE 4/8 without a
target (MAVSDK sends FOLLOW_TARGET only once the heartbeat shows the mode); until a fix arrives the vehicle
holds where it was. Loss: no FOLLOW_TARGET for :data:`TARGET_TIMEOUT_S` since the later of the switch-in and
the latest fix -> the latch is released and the vehicle holds (AUTO.LOITER), with a STATUSTEXT.

Interface: :class:`FollowLatch`:
- ``receive(t_s, fix, params)``: one fix (:class:`~fsw.interface.FollowTargetFix`, ENU) blended into the
  target estimate with the gain 1 − FLW_TGT_RS (PX4's responsiveness: lower follows the fixes more closely;
  at most 0.99), its velocity kept; the target's course (the direction "front" is measured from) is its
  velocity's once faster than MOVING_SPEED_MPS, else the direction of a jump of more than JUMP_M between two
  fixes, else the last (first: from the vehicle toward the target, so "behind" is on the vehicle's side).
- ``engage(t_s, pos_m)`` / ``release()``; ``active``; ``lost(t_s)``; ``silence_s(t_s)``;
  ``target_now(t_s)`` (the estimate dead-reckoned to ``t_s``: position, velocity) or None before a fix;
  ``hold_m`` (where it waits for a first fix); ``heading_sp_rad`` (written by the guidance law).
- ``on_transition(record)``.

Units: SI, ENU metres about home, simulated seconds, headings ENU rad.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fsw.fsm import State
from fsw.fsm.machine import TransitionRecord
from fsw.interface import FollowTargetFix
from fsw.paramdef import ParamDef

FOLLOW_PHASES = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})
TARGET_TIMEOUT_S = 3.0          # PX4's GNSS_MESSAGE_STALE_TIMEOUT_MS
MOVING_SPEED_MPS = 0.1          # PX4's MINIMUM_SPEED_FOR_TARGET_MOVING
JUMP_M = 0.5                    # a fix this far from the last one sets the course (MAVSDK's examples jump)
ALT_2D, ALT_TERRAIN, ALT_3D = 0, 1, 2

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("FLW_TGT_HT", 8.0, "m", 8.0, 1000.0, "Follow-me height above home (FLW_TGT_ALT_M 0, 1) or the target (2)"),
    ParamDef("FLW_TGT_DST", 8.0, "m", 1.0, 1000.0, "Follow-me horizontal distance from the target"),
    ParamDef("FLW_TGT_FA", 180.0, "deg", -180.0, 180.0,
             "Follow-me angle from the target's course, clockwise seen from above: 0 in front, 90 right, 180 behind"),
    ParamDef("FLW_TGT_RS", 0.1, "-", 0.0, 1.0,
             "Follow-me responsiveness: each fix moves the target estimate by 1 - FLW_TGT_RS of its error "
             "(lower: closer)"),
    ParamDef("FLW_TGT_ALT_M", ALT_2D, "-", ALT_2D, ALT_3D,
             "Follow-me altitude mode: 0 constant above home, 1 above terrain (flat: as 0), "
             "2 track the target's altitude",
             integer=True),
    ParamDef("FLW_TGT_MAX_VEL", 5.0, "m/s", 0.0, 20.0,
             "Follow-me: fastest speed around the target (the tangential part of the command)"),
)


@dataclass
class FollowLatch:
    """The followed target and whether the vehicle follows it; see the module docstring."""

    active: bool = False
    engaged_s: float | None = None
    last_rx_s: float | None = None
    target_pos_m: np.ndarray | None = None
    target_vel_mps: np.ndarray | None = None
    course: np.ndarray | None = None        # unit ENU (east, north)
    hold_m: np.ndarray | None = None
    heading_sp_rad: float | None = None
    received: int = 0
    _vehicle_xy: np.ndarray | None = None

    def receive(self, t_s: float, fix: FollowTargetFix, params) -> None:
        pos = np.asarray(fix.pos_m, float)
        vel = np.zeros(3) if fix.vel_mps is None else np.asarray(fix.vel_mps, float)
        before = self.target_now(t_s)
        if before is None:
            self.target_pos_m = pos
        else:
            gain = 1.0 - min(params["FLW_TGT_RS"], 0.99)
            self.target_pos_m = before[0] + gain * (pos - before[0])
            self._course_from(pos[:2] - before[0][:2], JUMP_M)
        self.target_vel_mps = vel
        self._course_from(vel[:2], MOVING_SPEED_MPS)
        if self.course is None and self._vehicle_xy is not None:
            self._course_from(pos[:2] - self._vehicle_xy, 1e-6)
        self.last_rx_s = t_s
        self.received += 1

    def _course_from(self, vec_xy: np.ndarray, threshold: float) -> None:
        norm = float(np.hypot(vec_xy[0], vec_xy[1]))
        if norm > threshold:
            self.course = np.asarray(vec_xy, float) / norm

    def target_now(self, t_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        if self.target_pos_m is None or self.last_rx_s is None:
            return None
        vel = self.target_vel_mps if self.target_vel_mps is not None else np.zeros(3)
        return self.target_pos_m + vel * (t_s - self.last_rx_s), vel

    def engage(self, t_s: float, pos_m: np.ndarray) -> None:
        self.active = True
        self.engaged_s = t_s
        self.heading_sp_rad = None
        self.hold_m = np.asarray(pos_m, float).copy()
        self._vehicle_xy = self.hold_m[:2].copy()
        if self.course is None and self.target_pos_m is not None:
            self._course_from(self.target_pos_m[:2] - self._vehicle_xy, 1e-6)

    def release(self) -> None:
        self.active = False

    def silence_s(self, t_s: float) -> float:
        since = max(s for s in (self.engaged_s, self.last_rx_s) if s is not None) if self.engaged_s is not None else 0.0
        return t_s - since

    def lost(self, t_s: float) -> bool:
        return self.active and self.silence_s(t_s) > TARGET_TIMEOUT_S

    def on_transition(self, record: TransitionRecord) -> None:
        if record.dst not in FOLLOW_PHASES:
            self.active = False


def follow_offset(course: np.ndarray, params) -> np.ndarray:
    """Where the vehicle flies relative to the target (ENU (east, north) m): FLW_TGT_DST along the course turned
    clockwise by FLW_TGT_FA (0 in front, 180 behind)."""
    angle = -math.radians(params["FLW_TGT_FA"])      # clockwise seen from above is negative about ENU up
    c, s = math.cos(angle), math.sin(angle)
    return params["FLW_TGT_DST"] * np.array([c * course[0] - s * course[1], s * course[0] + c * course[1]])
