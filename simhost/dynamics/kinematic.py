"""An ideal velocity loop: the vehicle flies exactly the commanded velocity (the seed's 2-D corridor).

Wind has no effect: the idealised inner loop rejects it completely. A
:class:`~simhost.dynamics.plant.Plant`: state ``PV_STATE`` (N×6), actuator the velocity (N×3, m/s,
ENU); its IMU reads as the point mass's (body = ENU, no rotation), and its rotors carry the weight
``mass_kg · g`` while airborne (above 1 cm), nothing on the ground.
"""
from __future__ import annotations

import numpy as np

from simhost.dynamics.plant import (GRAVITY_MPS2, PV_STATE, ActuatorLayout, ImuTruth, MeanAcceleration,
                                    translational_imu_truth)


class KinematicPlant:
    state_layout = PV_STATE
    actuator_layout = ActuatorLayout("velocity", ("e", "n", "u"), "m/s")

    def __init__(self, pos0: np.ndarray, vel0: np.ndarray, mass_kg: float = 1.2) -> None:
        self.state = np.hstack([np.asarray(pos0, float), np.asarray(vel0, float)])
        self.mass_kg = mass_kg
        self._mean_accel = MeanAcceleration(self.vel)

    @property
    def pos(self) -> np.ndarray:
        return self.state[:, :3]

    @property
    def vel(self) -> np.ndarray:
        return self.state[:, 3:]

    def step(self, dt_s: float, velocity_mps: np.ndarray, wind_mps: np.ndarray) -> None:
        self.state = np.hstack([self.pos + dt_s * velocity_mps, velocity_mps])

    def imu_truth(self, dt_s: float) -> ImuTruth:
        return translational_imu_truth(self._mean_accel, self.vel, dt_s)

    def rotor_thrust_n(self, velocity_mps: np.ndarray) -> np.ndarray:
        """The hover thrust while airborne (N), whatever the velocity command."""
        airborne = self.pos[:, 2] > 0.01
        return np.where(airborne, self.mass_kg * GRAVITY_MPS2, 0.0)
