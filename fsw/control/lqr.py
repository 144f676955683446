"""LQR design from the CARE and the saturated velocity-tracking law (seed §5).

Design model per vehicle: x = [p; v] (6), ẋ = A·x + B·u with
A = [[0, I], [0, −(b/m)·I]], B = [[0], [I/m]], cost ∫ xᵀQx + uᵀRu dt.
With Q = diag(10,10,10,1,1,1), R = 0.1·I, m = 1.2 kg, b = 0.15 N·s/m the gain is
K = [K_p·I, K_v·I] with K_p = 10.000 N/m and K_v = 5.683 N·s/m.

Tracking law (about hover trim; the commanded total thrust adds m·g·ẑ): the state error uses zero position error (the guidance layer
commands velocity only, as the seed says), so u = sat(−K·[0; v − v_cmd]) =
sat(K_v·(v_cmd − v)), per axis at ±T_max.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are

from fsw.interface import GRAVITY_MPS2


@dataclass(frozen=True)
class LqrDesign:
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray

    @property
    def closed_loop_poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A - self.B @ self.K)

    @property
    def k_pos(self) -> float:
        """Position gain (N/m), read off the first axis."""
        return float(self.K[0, 0])

    @property
    def k_vel(self) -> float:
        """Velocity gain (N·s/m), read off the first axis."""
        return float(self.K[0, 3])


def design_lqr(mass_kg: float, drag_nspm: float, q_pos: float, q_vel: float, r: float) -> LqrDesign:
    """Solve the CARE for the 3-axis point mass with linear drag; K = R⁻¹BᵀP."""
    eye, zero = np.eye(3), np.zeros((3, 3))
    A = np.block([[zero, eye], [zero, -(drag_nspm / mass_kg) * eye]])
    B = np.vstack([zero, eye / mass_kg])
    Q = np.diag([q_pos] * 3 + [q_vel] * 3)
    R = r * eye
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    return LqrDesign(A=A, B=B, K=K)




class LqrVelocityController:
    """u = sat(−K·[0; v − v_cmd]) at ±t_max per axis (N), about hover trim.

    :meth:`thrust` is the deviation u; :meth:`total_thrust` adds the hover trim
    m·g·ẑ (with the design mass), which is what the plant is commanded with, and then
    limits its tilt from vertical to ``tilt_max_deg`` by scaling the horizontal part, as
    PX4's position controller does (MPC_TILTMAX_AIR): the seed's 15 N per axis would
    otherwise ask a real quad to lean 61° with both axes saturated.
    """

    def __init__(self, design: LqrDesign, t_max_n: float, mass_kg: float, tilt_max_deg: float = 90.0) -> None:
        self.design = design
        self.t_max_n = t_max_n
        self.tilt_max_deg = tilt_max_deg
        self._K_vel = design.K[:, 3:]
        self._hover = np.array([0.0, 0.0, mass_kg * GRAVITY_MPS2])
        self._tan_tilt_max = np.tan(np.radians(min(tilt_max_deg, 89.999)))

    def thrust(self, vel: np.ndarray, v_cmd: np.ndarray) -> np.ndarray:
        u = self._K_vel @ (v_cmd - vel)
        return np.clip(u, -self.t_max_n, self.t_max_n)

    def total_thrust(self, vel: np.ndarray, v_cmd: np.ndarray) -> np.ndarray:
        total = self._hover + self.thrust(vel, v_cmd)
        horizontal = float(np.hypot(total[0], total[1]))
        limit = max(total[2], 0.0) * self._tan_tilt_max
        if horizontal > limit:
            total[:2] *= limit / horizontal
        return total
