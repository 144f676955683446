"""World geometry and its hard constraints."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CorridorWalls:
    """Walls at x = ±x_half_m and y = ±y_half_m; positions are clamped ``clamp_m`` inside them."""

    x_half_m: float
    y_half_m: float
    clamp_m: float = 0.1


@dataclass(frozen=True)
class Geometry:
    """The run's fixed world: obstacles, the corridor's walls, the ground, and the vehicles' size."""

    centers_m: np.ndarray          # K×3 obstacle centres, ENU
    radii_m: np.ndarray            # K
    corridor: CorridorWalls | None
    ground: bool                   # a ground plane at z = 0
    vehicle_radius_m: float

    def enforce(self, pos_m: np.ndarray, vel_mps: np.ndarray) -> np.ndarray:
        """Apply the hard constraints in place to the N×3 positions and velocities (ENU; the
        plant's views of its state, :class:`simhost.dynamics.plant.Plant`).

        Returns each vehicle's impact speed on the ground this step (m/s, the downward
        speed it hit the ground with; 0 where it did not). A vehicle on the ground does
        not sink or slide: its vertical speed is clipped at 0 and, resting there, its
        horizontal speed is zeroed (friction).
        """
        if self.corridor is not None:
            c = self.corridor
            for axis, half in ((0, c.x_half_m), (1, c.y_half_m)):
                limit = half - c.clamp_m
                outside = np.abs(pos_m[:, axis]) > limit
                if outside.any():
                    pos_m[outside, axis] = np.clip(pos_m[outside, axis], -limit, limit)
                    vel_mps[outside, axis] = 0.0
        impact = np.zeros(len(pos_m))
        if self.ground:
            below = pos_m[:, 2] < 0.0
            if below.any():
                impact[below] = np.maximum(-vel_mps[below, 2], 0.0)
                pos_m[below, 2] = 0.0
                vel_mps[below, 2] = np.maximum(vel_mps[below, 2], 0.0)
            resting = (pos_m[:, 2] <= 0.0) & (vel_mps[:, 2] <= 0.0)
            vel_mps[resting, :2] = 0.0
        return impact
