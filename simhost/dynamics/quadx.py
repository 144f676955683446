"""The X-configuration quadcopter: its parameters, motor geometry and allocation matrix.

Frames: body FLU (x forward, y left, z up), world ENU. Motor numbering is PX4's
quad X (PX4-Autopilot ``src/lib/mixer/MultirotorMixer/geometries/quad_x.toml``,
whose positions are in FRD; here they are converted to FLU), d = arm_m / √2
being each motor's distance from the x and y axes:

    motor  place        body FLU position (x, y)   spin (seen from above)  yaw reaction on the body
      1    front right  (+d, −d)                   CCW                     −k_m·ω²  (about +z up)
      2    rear left    (−d, +d)                   CCW                     −k_m·ω²
      3    front left   (+d, +d)                   CW                      +k_m·ω²
      4    rear right   (−d, −d)                   CW                      +k_m·ω²

(A rotor spinning CCW seen from above is driven by a +z torque, so the body
feels −z; PX4's CA_ROTOR*_KM is positive for CCW for the same reason in FRD.)

Motor i's thrust is f_i = k_f·ω_i² along body +z. The allocation matrix maps the
four thrusts (N) to the collective thrust and the body torques (FLU):

    [T  ]   [ 1    1    1    1 ] [f1]
    [τ_x] = [−d   +d   +d   −d ] [f2]        d = 0.125/√2 = 0.08839 m
    [τ_y]   [−d   +d   −d   +d ] [f3]        c = k_m / k_f = 0.011 m
    [τ_z]   [−c   −c   +c   +c ] [f4]

Its rows are orthogonal, so the mixer's inverse is Aᵀ·diag(1/4, 1/(4d²), 1/(4d²), 1/(4c²)):

    f1 = T/4 − τ_x/(4d) − τ_y/(4d) − τ_z/(4c)
    f2 = T/4 + τ_x/(4d) + τ_y/(4d) − τ_z/(4c)
    f3 = T/4 + τ_x/(4d) − τ_y/(4d) + τ_z/(4c)
    f4 = T/4 − τ_x/(4d) + τ_y/(4d) + τ_z/(4c)

The motor command u_i ∈ [0, 1] is the normalised rotor-speed set-point (an ESC
in closed-loop rpm mode): ω_set = u·ω_max, so thrust is k_f·(u·ω_max)² and a
mixer turns a wanted thrust f into u = √(f / f_max), f_max = k_f·ω_max². The rotor
follows its set-point with a first-order lag, ω̇ = (ω_set − ω)/τ_m; commands are
clipped to [0, 1], which is the saturation at ω_max.

fsw must not import simhost: its mixer declares its own copy of these plain
numbers (d, c, k_f, ω_max and the order above).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY_MPS2 = 9.80665  # the same standard gravity as simhost.dynamics.point_mass

# Motor layout in PX4's quad X order: (x sign, y sign) in body FLU, and the sign of the
# yaw reaction torque about body +z (−1 for a CCW rotor, +1 for a CW rotor).
MOTOR_XY_SIGNS: tuple[tuple[float, float], ...] = ((1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (-1.0, -1.0))
MOTOR_YAW_SIGNS: tuple[float, ...] = (-1.0, -1.0, 1.0, 1.0)
MOTOR_NAMES: tuple[str, ...] = ("front_right_ccw", "rear_left_ccw", "front_left_cw", "rear_right_cw")


@dataclass(frozen=True, slots=True)
class QuadParams:
    """A 250-class quad X of the seed's 1.2 kg. SI units throughout; each number's source beside it."""

    # The seed's vehicle mass (§2, §9.3), the same as the point mass.
    mass_kg: float = 1.2
    # Diagonal inertia: PX4 SIH's (Ixx = Iyy = 0.025, Izz = 0.030 kg·m² for 1.0 kg with motors
    # 0.2 m from each axis) scaled by m·d²: (1.2 / 1.0)·(0.08839 / 0.2)² = 0.2344. The AscTec
    # Hummingbird scaled the same way gives Ixx ≈ 2.4e-3, so a real 250 lies within about 2×;
    # SIH's scaling is the slower (more conservative) end.
    ixx_kgm2: float = 5.86e-3
    iyy_kgm2: float = 5.86e-3
    izz_kgm2: float = 7.03e-3
    # Motor-to-centre distance: a 250 mm motor-to-motor diagonal (the class's name) / 2.
    arm_m: float = 0.125
    # Thrust coefficient k_f = C_T·ρ·D⁴/(4π²) (N/(rad/s)²) for a 5-inch (D = 0.127 m) prop with a
    # static C_T ≈ 0.11 (small two-blade props measure 0.10-0.13) at ρ = 1.225 kg/m³: 8.88e-7.
    k_f: float = 8.9e-7
    # Reaction-torque coefficient k_m = (C_Q/C_T)·D·k_f (N·m/(rad/s)²): C_P ≈ 0.06, C_Q = C_P/(2π)
    # ≈ 0.0095 gives k_m/k_f ≈ 0.011 m (PX4 SIH's 0.1 N·m / 5 N = 0.02 m is for its larger props).
    k_m: float = 9.8e-9
    # Maximum rotor speed (rad/s): chosen for a thrust-to-weight of 2 (4·k_f·ω_max² / (m·g) =
    # 1.998), as PX4 SIH uses and the low end of a real 250's 2-4 (a heavy 1.2 kg on a 250 frame).
    # 2570 rad/s = 24,500 rpm, a loaded 2300 KV motor on 4S.
    omega_max_rps: float = 2570.0
    # Motor time constant: J·R/K_t² for a 5-inch prop and bell (J ≈ 7.4e-6 kg·m²) on a 2205
    # 2300 KV motor (K_t = 60/(2π·2300) = 4.15e-3 N·m/A, R ≈ 0.08 Ω): 0.034 s. PX4 SIH uses 0.05 s,
    # RotorPy's Hummingbird 0.005 s.
    tau_motor_s: float = 0.03
    # Linear drag on the air-relative velocity (N·s/m): the seed's b, the same as the point mass.
    drag_nspm: float = 0.15
    # Angular damping (N·m/(rad/s)) from the rotors' flapping: PX4 SIH's SIH_KDW = 0.025 on its
    # inertia 0.025 (a 1 s decay), scaled with the inertia (0.2344) to keep that 1 s.
    angular_damping_nmsprad: float = 5.9e-3
    # Ground contact. A crash: touchdown faster than this (m/s; a drop from ≈ 1.3 m, an
    # assumption: a carbon 250 frame survives a 1 m drop) ...
    crash_speed_mps: float = 5.0
    # ... or tilted beyond this (deg): tip-over about a landing pad with the centre of mass
    # ≈ 0.05 m above the pads and the pads at d = 0.088 m: atan(0.088 / 0.05) ≈ 60°
    # (which is also PX4's failure-detector FD_FAIL_R / FD_FAIL_P).
    crash_tilt_deg: float = 60.0

    @property
    def axis_distance_m(self) -> float:
        """d: each motor's distance from the body x and y axes (m)."""
        return self.arm_m / math.sqrt(2.0)

    @property
    def yaw_moment_arm_m(self) -> float:
        """c = k_m / k_f: yaw torque per newton of thrust (m)."""
        return self.k_m / self.k_f

    @property
    def max_motor_thrust_n(self) -> float:
        """One motor's thrust at ω_max (N)."""
        return self.k_f * self.omega_max_rps * self.omega_max_rps

    @property
    def thrust_to_weight(self) -> float:
        """All four motors at ω_max over the weight."""
        return 4.0 * self.max_motor_thrust_n / (self.mass_kg * GRAVITY_MPS2)

    @property
    def hover_rotor_speed_rps(self) -> float:
        """ω_hover = √(m·g / (4·k_f)): equal rotor speeds whose thrusts sum to the weight (rad/s)."""
        return math.sqrt(self.mass_kg * GRAVITY_MPS2 / (4.0 * self.k_f))

    @property
    def hover_command(self) -> float:
        """The motor command (all four equal) that hovers: ω_hover / ω_max."""
        return self.hover_rotor_speed_rps / self.omega_max_rps


def allocation_matrix(params: QuadParams) -> np.ndarray:
    """A (4×4): [T, τ_x, τ_y, τ_z] (N, N·m, body FLU) = A · [f1, f2, f3, f4] (N), PX4 quad X order."""
    d, c = params.axis_distance_m, params.yaw_moment_arm_m
    return np.array([[1.0, 1.0, 1.0, 1.0],
                     [d * ys for _, ys in MOTOR_XY_SIGNS],
                     [-d * xs for xs, _ in MOTOR_XY_SIGNS],
                     [c * s for s in MOTOR_YAW_SIGNS]])


def mixing_matrix(params: QuadParams) -> np.ndarray:
    """A⁻¹ (4×4): motor thrusts (N) = A⁻¹ · [T, τ_x, τ_y, τ_z]; closed form (A's rows are orthogonal)."""
    d, c = params.axis_distance_m, params.yaw_moment_arm_m
    return allocation_matrix(params).T * np.array([1.0 / 4.0, 1.0 / (4.0 * d * d), 1.0 / (4.0 * d * d),
                                                   1.0 / (4.0 * c * c)])
