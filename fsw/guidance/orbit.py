"""The orbit law: circle tracking at a tangential speed with a radial correction, and the heading per yaw behaviour.

PX4 reference: src/modules/flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp (_generate_circle_setpoints,
_generate_circle_approach_setpoints, _generate_circle_yaw_setpoints, _is_position_on_circle).

:func:`orbit_command` ``(setting, pos_m, params) -> OrbitCommand`` (ENU m/s, rad, rad/s), from the estimate:

- on the circle (the horizontal distance to the centre within APPROACH_M = 2 m of the radius, PX4's
  _horizontal_acceptance_radius): v_xy = v·t̂ + K_R·(r − d)·r̂ − τ·(v²/r)·r̂, with r̂ the unit vector from the
  centre to the vehicle, t̂ the tangent of the orbit's direction (clockwise seen from above for v > 0), d the
  distance, K_R = 1 /s (PX4's radial correction) and the centripetal acceleration v²/r turned into a velocity
  lead over τ = LEAD_S (the LQR velocity loop's time constant, m/(K_v + b) = 0.21 s at the defaults), so the
  loop's lag does not widen the circle; v²/r itself is within ACCEL_MAX_MPS2 (2 m/s²) by the orbit's plan;
- farther off: the approach, straight to the closest point of the circle at up to MPC_XY_CRUISE (MPC_XY_P pull),
  facing the centre, as PX4's circle approach;
- vertically: MPC_Z_P toward the centre's altitude; the horizontal command limited to MPC_XY_VEL_MAX, the
  vertical too (as the offboard law).

Heading (ENU rad, 0 east, counter-clockwise; None: uncontrolled) and its rate feed-forward, per
ORBIT_YAW_BEHAVIOUR: 0 the front toward the centre (rate −v/r), 1 the heading when the orbit was commanded,
2 uncontrolled (None: the quad keeps its last yaw set-point, the point mass its velocity heading), 3 the front
along the tangent of travel (rate −v/r), 4 RC-controlled: fsil has no sticks, so the heading is held as in 1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fsw.guidance import apf
from fsw.mode.orbit import (YAW_FRONT_TANGENT, YAW_FRONT_TO_CENTRE, YAW_HOLD_INITIAL, YAW_RC, OrbitSetting)

APPROACH_M = 2.0        # PX4's _horizontal_acceptance_radius
RADIAL_GAIN = 1.0       # 1/s, PX4's radial correction
LEAD_S = 0.2            # s, the velocity loop's lag the centripetal acceleration is led by


@dataclass(frozen=True)
class OrbitCommand:
    """One step of the law: ``v_cmd`` (ENU m/s), ``heading_rad`` (ENU; None uncontrolled), ``yaw_rate_rps``
    (ENU feed-forward), ``on_circle`` (circling, not approaching)."""

    v_cmd: np.ndarray
    heading_rad: float | None
    yaw_rate_rps: float
    on_circle: bool


def _radial(setting: OrbitSetting, pos_m: np.ndarray) -> tuple[np.ndarray, float]:
    """(r̂, d): the unit vector from the centre to the vehicle (east when on the centre) and the distance (m)."""
    c2p = np.asarray(pos_m[:2], float) - setting.centre_m[:2]
    d = float(np.hypot(c2p[0], c2p[1]))
    return (c2p / d if d > 1e-6 else np.array([1.0, 0.0])), d


def tangent(setting: OrbitSetting, radial: np.ndarray) -> np.ndarray:
    """The unit direction of travel at ``radial``: clockwise seen from above for a positive velocity."""
    cw = np.array([radial[1], -radial[0]])
    return cw if setting.clockwise else -cw


def heading(setting: OrbitSetting, radial: np.ndarray) -> tuple[float | None, float]:
    """The heading set-point (ENU rad, None uncontrolled) and its rate (ENU rad/s) per the yaw behaviour."""
    rate = -setting.velocity_mps / setting.radius_m       # clockwise is a negative rate about ENU up
    if setting.yaw_behaviour == YAW_FRONT_TO_CENTRE:
        return math.atan2(-radial[1], -radial[0]), rate
    if setting.yaw_behaviour == YAW_FRONT_TANGENT:
        t = tangent(setting, radial)
        return math.atan2(t[1], t[0]), rate
    if setting.yaw_behaviour in (YAW_HOLD_INITIAL, YAW_RC):
        return setting.initial_heading_rad, 0.0
    return None, 0.0


def orbit_command(setting: OrbitSetting, pos_m: np.ndarray, params) -> OrbitCommand:
    """The velocity set-point and heading that fly ``setting`` from the estimated position ``pos_m`` (ENU m)."""
    radial, d = _radial(setting, pos_m)
    r, v = setting.radius_m, setting.velocity_mps
    v_cmd = np.zeros(3)
    on_circle = abs(d - r) < APPROACH_M
    if on_circle:
        v_cmd[:2] = abs(v) * tangent(setting, radial) + (RADIAL_GAIN * (r - d) - LEAD_S * v * v / r) * radial
        yaw, rate = heading(setting, radial)
    else:       # PX4's circle approach: to the closest point of the circle, facing the centre
        closest = setting.centre_m[:2] + r * radial
        v_cmd[:2] = apf.clip_norm(params["MPC_XY_P"] * (closest - pos_m[:2]), params["MPC_XY_CRUISE"])
        yaw, rate = math.atan2(-radial[1], -radial[0]), 0.0
    limit = params["MPC_XY_VEL_MAX"]
    v_cmd[:2] = apf.clip_norm(v_cmd[:2], limit)
    v_cmd[2] = float(np.clip(params["MPC_Z_P"] * (setting.centre_m[2] - pos_m[2]), -limit, limit))
    return OrbitCommand(v_cmd, yaw, rate, on_circle)
