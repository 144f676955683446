"""The manual laws: the sticks of the :class:`~fsw.mode.manual.ManualLatch` -> the velocity set-point of the LQR
chain (ENU m/s), as PX4's flight tasks ManualPosition (POSCTL) and ManualAltitude (ALTCTL) use them
(src/modules/flight_mode_manager/tasks: StickAccelerationXY, StickYaw, ManualAltitude).

:func:`manual_velocity` ``(latch, pos_m, vel_mps, params) -> v_cmd``. Every stick goes through
:func:`~fsw.mode.manual.expo_deadzone` (MPC_HOLD_DZ, the axis's expo), so a stick inside the deadzone is
centred and full stick is 1.

- Horizontal, POSCTL: pitch forward and roll right along the latch's heading, times MPC_VEL_MANUAL (the stick
  vector's norm at most 1, the speed at most MPC_XY_VEL_MAX). Both sticks centred: the vehicle brakes (zero
  velocity) and, once slower than :data:`LOCK_SPEED_XY_MPS`, locks the position it has then and holds it
  (MPC_XY_P toward it): PX4's position lock.
- Horizontal, ALTCTL: PX4 tilts the vehicle by the sticks and holds no position, so wind moves it. The point
  mass has no attitude to tilt; its equivalent here is the same stick-to-velocity map without the position
  lock: centred sticks command zero velocity and a displaced vehicle stays displaced (it drifts as much as the
  velocity loop lets the wind push it). On the 6-DOF quad the same map feeds the LQR and its attitude chain.
- Vertical, both modes: throttle above centre climbs at up to MPC_Z_VEL_MAX_UP, below descends at up to
  MPC_Z_VEL_MAX_DN; centred: brake, then lock the altitude once slower than :data:`LOCK_SPEED_Z_MPS` and hold
  it (MPC_Z_P).
- Yaw: the latch's heading, turned by the yaw stick at up to MPC_MAN_Y_MAX
  (:meth:`~fsw.mode.manual.ManualLatch.advance_heading`, run by the commander at 100 Hz); the quad's yaw
  set-point (QuadActuate), the point mass's stick frame.
"""
from __future__ import annotations

import math

import numpy as np

from fsw.guidance import apf
from fsw.mode.manual import POSCTL, ManualLatch, expo_deadzone
from fsw.params import ParamStore

LOCK_SPEED_XY_MPS = 0.3      # below this horizontal speed a braking POSCTL vehicle locks its position
LOCK_SPEED_Z_MPS = 0.3       # below this vertical speed a braking vehicle locks its altitude


def stick_frame(heading_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(forward, right) horizontal unit vectors (ENU) of a vehicle whose nose points along ``heading_rad``."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([c, s]), np.array([s, -c])


def horizontal_stick_velocity(latch: ManualLatch, params: ParamStore) -> np.ndarray:
    """The horizontal velocity (ENU m/s) the pitch and roll sticks ask for (zero when both are centred)."""
    sticks = latch.sticks
    expo, dz = params["MPC_XY_MAN_EXPO"], params["MPC_HOLD_DZ"]
    fwd, right = stick_frame(latch.heading_rad)
    stick = np.array([expo_deadzone(sticks.pitch, expo, dz), expo_deadzone(sticks.roll, expo, dz)])
    stick = apf.clip_norm(stick, 1.0)
    v = params["MPC_VEL_MANUAL"] * (stick[0] * fwd + stick[1] * right)
    return apf.clip_norm(v, params["MPC_XY_VEL_MAX"])


def climb_stick_velocity(latch: ManualLatch, params: ParamStore) -> float:
    """The vertical velocity (ENU m/s, + up) the throttle stick asks for (zero when centred)."""
    stick = expo_deadzone(latch.sticks.throttle, params["MPC_Z_MAN_EXPO"], params["MPC_HOLD_DZ"])
    return stick * (params["MPC_Z_VEL_MAX_UP"] if stick > 0.0 else params["MPC_Z_VEL_MAX_DN"])


def manual_velocity(latch: ManualLatch, pos_m: np.ndarray, vel_mps: np.ndarray, params: ParamStore) -> np.ndarray:
    """The velocity set-point (ENU m/s) the sticks fly from the estimate ``pos_m``, ``vel_mps``; updates the
    latch's position and altitude locks."""
    v = np.zeros(3)
    if latch.sticks is None:
        return v
    hold = latch.hold_m
    v_xy = horizontal_stick_velocity(latch, params)
    if np.any(v_xy != 0.0) or latch.mode != POSCTL:
        hold[0] = hold[1] = None
        v[:2] = v_xy
    else:
        if hold[0] is None and math.hypot(vel_mps[0], vel_mps[1]) < LOCK_SPEED_XY_MPS:
            hold[0], hold[1] = float(pos_m[0]), float(pos_m[1])
        if hold[0] is not None:
            v[:2] = apf.clip_norm(params["MPC_XY_P"] * (np.array(hold[:2]) - pos_m[:2]), params["MPC_VEL_MANUAL"])
    v_z = climb_stick_velocity(latch, params)
    if v_z != 0.0:
        hold[2] = None
        v[2] = v_z
    else:
        if hold[2] is None and abs(vel_mps[2]) < LOCK_SPEED_Z_MPS:
            hold[2] = float(pos_m[2])
        if hold[2] is not None:
            v[2] = float(np.clip(params["MPC_Z_P"] * (hold[2] - pos_m[2]), -params["MPC_Z_VEL_MAX_DN"],
                                 params["MPC_Z_VEL_MAX_UP"]))
    return v
