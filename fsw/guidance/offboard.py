"""The offboard law: one offboard set-point (local ENU) -> the velocity set-point of the LQR chain.

:func:`offboard_velocity` ``(setpoint, pos_m, vel_mps, params) -> v_cmd`` (ENU m/s), per axis, as PX4's
position controller combines what a SET_POSITION_TARGET_* message commands (the axes its type_mask
leaves in):

- a position: a proportional pull toward it, MPC_XY_P horizontally and MPC_Z_P vertically;
- a velocity: added as the feed-forward (alone, it is the velocity set-point);
- an acceleration: a velocity lead a / K_p (the acceleration the proportional velocity loop then asks
  for); on an axis with neither position nor velocity it leads the current velocity, so an
  acceleration-only set-point accelerates the vehicle at about that rate (an approximation: the LQR
  closes velocity, not acceleration);
- none of the three: zero velocity on that axis (the vehicle stops there).

The horizontal part is limited to MPC_XY_VEL_MAX and the vertical to MPC_XY_VEL_MAX as well (fsil has no
separate climb limit; FDIR's FD_SPD_MAX stays above it). An attitude set-point (the quad's) leaves
v_cmd at zero: QuadActuate flies it.
"""
from __future__ import annotations

import numpy as np

from fsw.guidance import apf
from fsw.interface import OffboardSetpoint
from fsw.params import ParamStore


def _axis(value: tuple | None, i: int) -> float | None:
    return None if value is None else value[i]


def offboard_velocity(sp: OffboardSetpoint, pos_m: np.ndarray, vel_mps: np.ndarray,
                      params: ParamStore) -> np.ndarray:
    """The velocity set-point (ENU m/s) that flies ``sp`` from the estimate ``pos_m``, ``vel_mps``."""
    if sp.attitude_q is not None:
        return np.zeros(3)
    gains = (params["MPC_XY_P"], params["MPC_XY_P"], params["MPC_Z_P"])
    v = np.zeros(3)
    for i in range(3):
        p, vel, acc = _axis(sp.pos_m, i), _axis(sp.vel_mps, i), _axis(sp.acc_mps2, i)
        if p is not None:
            v[i] += gains[i] * (p - pos_m[i])
        if vel is not None:
            v[i] += vel
        if acc is not None:
            v[i] += acc / gains[i] + (vel_mps[i] if p is None and vel is None else 0.0)
    limit = params["MPC_XY_VEL_MAX"]
    v[:2] = apf.clip_norm(v[:2], limit)
    v[2] = float(np.clip(v[2], -limit, limit))
    return v
