"""The point-mass plant of seed §2, vectorised over N vehicles.

Per vehicle, state x = [p; v] (ENU, m and m/s):

    ṗ = v
    v̇ = (T − b·(v − w)) / m − g·ẑ

T is the total thrust vector (N, ENU), w the wind (m/s), g = 9.80665 m/s². The
seed linearises about hover trim; here the trim is explicit: a controller that
commands T = m·g·ẑ + u flies exactly the seed's ṗ = v, m·v̇ = u − b·(v − w), and a
disarmed vehicle (T = 0) falls. Wind enters as drag on the air-relative
velocity, so the disturbance is the acceleration b·w/m, not the seed's
dimensionally loose w/m. m = 1.2 kg, b = 0.15 N·s/m by default; RK4.

A :class:`~simhost.dynamics.plant.Plant`: state ``PV_STATE`` (N×6), actuator the thrust vector
(N×3, N, ENU). It has no attitude: its IMU's body frame is ENU, its body rates are zero, and its
specific force is the mean acceleration over the tick just ended minus gravity.
"""
from __future__ import annotations

import numpy as np

from simhost.dynamics.integrators import rk4_step
from simhost.dynamics.plant import (GRAVITY_MPS2, PV_STATE, ActuatorLayout, ImuTruth, MeanAcceleration,
                                    translational_imu_truth)

__all__ = ["GRAVITY_MPS2", "PointMassPlant"]


class PointMassPlant:
    state_layout = PV_STATE
    actuator_layout = ActuatorLayout("thrust", ("e", "n", "u"), "N")

    def __init__(self, pos0: np.ndarray, vel0: np.ndarray, mass_kg: float, drag_nspm: float) -> None:
        self.state = np.hstack([np.asarray(pos0, float), np.asarray(vel0, float)])  # N×6
        self.mass_kg = mass_kg
        self.drag_nspm = drag_nspm
        self._mean_accel = MeanAcceleration(self.vel)

    @property
    def pos(self) -> np.ndarray:
        return self.state[:, :3]

    @property
    def vel(self) -> np.ndarray:
        return self.state[:, 3:]

    def derivatives(self, x: np.ndarray, thrust_n: np.ndarray, wind_mps: np.ndarray) -> np.ndarray:
        v = x[:, 3:]
        accel = (thrust_n - self.drag_nspm * (v - wind_mps)) / self.mass_kg
        accel[:, 2] -= GRAVITY_MPS2
        return np.hstack([v, accel])

    def step(self, dt_s: float, thrust_n: np.ndarray, wind_mps: np.ndarray) -> None:
        self.state = rk4_step(lambda x: self.derivatives(x, thrust_n, wind_mps), self.state, dt_s)

    def imu_truth(self, dt_s: float) -> ImuTruth:
        return translational_imu_truth(self._mean_accel, self.vel, dt_s)

    def rotor_thrust_n(self, thrust_n: np.ndarray) -> np.ndarray:
        """The magnitude of the commanded thrust vector (N)."""
        return np.linalg.norm(thrust_n, axis=1)
