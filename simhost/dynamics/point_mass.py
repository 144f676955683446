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

Below :data:`VECTORISE_FROM` vehicles a step runs row by row in plain float arithmetic (numpy's call
overhead on six numbers costs more than the arithmetic): the same operations in the same order as the
array form, element by element, so the two give the same bits (tests/test_rk4.py checks it).
"""
from __future__ import annotations

import numpy as np

from simhost.dynamics.integrators import rk4_step
from simhost.dynamics.plant import (GRAVITY_MPS2, PV_STATE, ActuatorLayout, ImuTruth, MeanAcceleration,
                                    translational_imu_truth)

__all__ = ["GRAVITY_MPS2", "PointMassPlant", "VECTORISE_FROM"]

VECTORISE_FROM = 16    # vehicles: the row form measured 5 µs a step for 1 vehicle, 29 µs for 7 (the array form 27, 74)


class PointMassPlant:
    state_layout = PV_STATE
    actuator_layout = ActuatorLayout("thrust", ("e", "n", "u"), "N")

    def __init__(self, pos0: np.ndarray, vel0: np.ndarray, mass_kg: float, drag_nspm: float,
                 vectorise_from: int = VECTORISE_FROM) -> None:
        self.state = np.hstack([np.asarray(pos0, float), np.asarray(vel0, float)])  # N×6
        self.mass_kg = mass_kg
        self.drag_nspm = drag_nspm
        self.vectorise_from = vectorise_from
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
        if len(self.state) >= self.vectorise_from:
            self.state = rk4_step(lambda x: self.derivatives(x, thrust_n, wind_mps), self.state, dt_s)
            return
        b, m = self.drag_nspm, self.mass_kg
        rows = [_rk4_row(x, t, w, dt_s, b, m) for x, t, w in zip(self.state.tolist(), np.asarray(thrust_n).tolist(),
                                                                  np.asarray(wind_mps).tolist())]
        self.state = np.array(rows)

    def imu_truth(self, dt_s: float) -> ImuTruth:
        return translational_imu_truth(self._mean_accel, self.vel, dt_s)

    def rotor_thrust_n(self, thrust_n: np.ndarray) -> np.ndarray:
        """The magnitude of the commanded thrust vector (N)."""
        return np.linalg.norm(thrust_n, axis=1)


def _rk4_row(x: list, thrust: list, wind: list, dt: float, b: float, m: float) -> list:
    """One vehicle's RK4 step, the array form's operations element by element (see the module docstring)."""
    t0, t1, t2 = thrust
    w0, w1, w2 = wind
    g = GRAVITY_MPS2

    def f(v0: float, v1: float, v2: float) -> tuple[float, float, float]:
        return (t0 - b * (v0 - w0)) / m, (t1 - b * (v1 - w1)) / m, (t2 - b * (v2 - w2)) / m - g

    h = 0.5 * dt
    p0, p1, p2, v0, v1, v2 = x
    a10, a11, a12 = f(v0, v1, v2)                                   # k1 = (v, a1)
    u0, u1, u2 = v0 + h * a10, v1 + h * a11, v2 + h * a12           # x + h·k1 (its velocity part)
    a20, a21, a22 = f(u0, u1, u2)                                   # k2 = (u, a2)
    r0, r1, r2 = v0 + h * a20, v1 + h * a21, v2 + h * a22
    a30, a31, a32 = f(r0, r1, r2)                                   # k3 = (r, a3)
    s0, s1, s2 = v0 + dt * a30, v1 + dt * a31, v2 + dt * a32
    a40, a41, a42 = f(s0, s1, s2)                                   # k4 = (s, a4)
    c = dt / 6.0
    return [p0 + c * (v0 + 2.0 * u0 + 2.0 * r0 + s0), p1 + c * (v1 + 2.0 * u1 + 2.0 * r1 + s1),
            p2 + c * (v2 + 2.0 * u2 + 2.0 * r2 + s2), v0 + c * (a10 + 2.0 * a20 + 2.0 * a30 + a40),
            v1 + c * (a11 + 2.0 * a21 + 2.0 * a31 + a41), v2 + c * (a12 + 2.0 * a22 + 2.0 * a32 + a42)]
