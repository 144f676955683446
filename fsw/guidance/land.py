"""The land detector: on the ground, from the navigation velocity, the commanded thrust and, on the
6-DOF vehicle, the estimated body rates.

Landed when, for LNDMC_TRIG_TIME seconds, the vertical speed is below LNDMC_Z_VEL_MAX,
the horizontal speed below LNDMC_XY_VEL_MAX, the controller is pushing down (a
commanded vertical thrust below LNDMC_THR_FRAC of hover: the vehicle is resting on
the ground, not hovering), and, given the attitude estimate's bias-corrected body rates
(``rate_rps``, rad/s, FLU), the vehicle is not rotating (|ω| below LNDMC_ROT_MAX, deg/s: a quad
tipping over or bouncing on one leg is not landed), as PX4's land detector decides. It starts
landed; it is airborne once a climb has lifted the vehicle (pushing up, and a vertical speed
above LNDMC_Z_VEL_MAX).
"""
from __future__ import annotations

import math

import numpy as np

from fsw.params import ParamStore


class LandDetector:
    def __init__(self, params: ParamStore) -> None:
        self.p = params
        self.landed = True
        self._since_s: float | None = None

    def update(self, t_s: float, vel: np.ndarray, pushing_up: bool, pushing_down: bool,
               horizontal_aided: bool = True, rate_rps: tuple[float, float, float] | None = None) -> bool:
        """Advance; returns True on the tick the vehicle becomes landed (touchdown). ``rate_rps``: the
        estimated body rates (rad/s), None where the vehicle has no attitude estimate (the point mass)."""
        p = self.p
        if self.landed:
            if pushing_up and vel[2] > p["LNDMC_Z_VEL_MAX"]:
                self.landed = False
                self._since_s = None
            return False
        slow_xy = not horizontal_aided or np.hypot(vel[0], vel[1]) < p["LNDMC_XY_VEL_MAX"]
        still = abs(vel[2]) < p["LNDMC_Z_VEL_MAX"] and slow_xy and pushing_down
        if still and rate_rps is not None:
            wx, wy, wz = rate_rps
            still = math.sqrt(wx * wx + wy * wy + wz * wz) < math.radians(p["LNDMC_ROT_MAX"])
        if not still:
            self._since_s = None
            return False
        if self._since_s is None:
            self._since_s = t_s
        if t_s - self._since_s >= p["LNDMC_TRIG_TIME"]:
            self.landed = True
            return True
        return False
