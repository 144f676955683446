"""Set-points for the phases that are not the mission: takeoff, return to home, landing, safe descent.

All return a velocity set-point (ENU, m/s) from the navigation position (ENU, m):

- :meth:`PhaseGuidance.climb`: hold x, y over the takeoff point, climb at MPC_TKO_SPEED
  and settle on the target altitude (MPC_Z_P); "reached" within 0.3 m of it.
- :meth:`PhaseGuidance.return_home`: climb vertically to the return altitude if lower,
  then fly to home at the cruise speed at that altitude (the last MPC_XY_CRUISE/MPC_XY_P
  metres on a proportional approach); "reached" within NAV_ACC_RAD horizontally.
- :meth:`PhaseGuidance.descend`: hold x, y and descend at the given speed (≤ 1 m/s).
"""
from __future__ import annotations

import numpy as np

from fsw.guidance import apf
from fsw.params import ParamStore

_ALT_REACHED_M = 0.3
_CLIMB_FIRST_M = 0.5   # below the return altitude by more than this, RTL climbs before it turns home


class PhaseGuidance:
    def __init__(self, params: ParamStore) -> None:
        self.p = params

    def _cruise_mps(self) -> float:
        return min(self.p["MPC_XY_CRUISE"], self.p["MPC_XY_VEL_MAX"])

    def _hold_xy(self, pos: np.ndarray, hold_xy: np.ndarray) -> np.ndarray:
        v = self.p["MPC_XY_P"] * (hold_xy[:2] - pos[:2])
        return apf.clip_norm(v, self._cruise_mps())

    def _toward_alt(self, z: float, target_z: float, speed: float) -> float:
        return float(np.clip(self.p["MPC_Z_P"] * (target_z - z), -speed, speed))

    def climb(self, pos: np.ndarray, hold_xy: np.ndarray, target_z: float) -> tuple[np.ndarray, bool]:
        vz = self._toward_alt(pos[2], target_z, self.p["MPC_TKO_SPEED"])
        return np.array([*self._hold_xy(pos, hold_xy), vz]), pos[2] >= target_z - _ALT_REACHED_M

    def return_home(self, pos: np.ndarray, home: np.ndarray, return_z: float) -> tuple[np.ndarray, bool]:
        horizontal = np.linalg.norm(home[:2] - pos[:2])
        reached = horizontal <= self.p["NAV_ACC_RAD"]
        cruise_z = max(return_z, pos[2]) if pos[2] >= return_z - _CLIMB_FIRST_M else return_z
        vz = self._toward_alt(pos[2], cruise_z, self.p["MPC_TKO_SPEED"])
        if pos[2] < return_z - _CLIMB_FIRST_M:      # climb first, over the spot where RTL began
            return np.array([0.0, 0.0, vz]), reached
        target = np.array([home[0], home[1], pos[2]])
        v_xy = apf.quadratic_attraction(pos, target, self.p["MPC_XY_P"], self._cruise_mps())[:2]
        return np.array([*v_xy, vz]), reached

    def descend(self, pos: np.ndarray, hold_xy: np.ndarray, speed: float) -> np.ndarray:
        return np.array([*self._hold_xy(pos, hold_xy), -min(speed, 1.0)])
