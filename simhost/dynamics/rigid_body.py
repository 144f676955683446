"""The rigid-body quadcopter plant of seed §9.3, vectorised over N vehicles.

Per vehicle, the 13 states of the seed (``state``, N×13) and the four rotor speeds:

    p   position, world ENU (m)                        state[:, 0:3]   ``pos``
    v   velocity, world ENU (m/s)                      state[:, 3:6]   ``vel``
    q   unit quaternion body FLU → world ENU,          state[:, 6:10]  ``quat``
        scalar first (w, x, y, z): v_world = R(q)·v_body
    ω   body rates, body FLU (rad/s)                   state[:, 10:13] ``omega``
    Ω   rotor speeds, PX4 quad X order (rad/s)         ``rotor_speed_rps`` (N×4)

Dynamics (``QuadParams`` holds every constant; ``simhost.dynamics.quadx`` the motor geometry):

    ṗ = v
    m·v̇ = R(q)·(0, 0, T) − b·(v − w) − m·g·ẑ          T = Σ k_f·Ω_i²; w the wind (ENU, m/s)
    q̇ = ½ q ⊗ (0, ω)
    I·ω̇ = τ − ω × I·ω − k_ω·ω                          I diagonal; τ from the allocation matrix
    Ω̇_i = (u_i·Ω_max − Ω_i) / τ_m                      u_i ∈ [0, 1], clipped (saturation at Ω_max)

Wind enters as drag on the air-relative velocity, exactly as in the point mass (drag is
isotropic and acts at the centre of mass: no torque). k_ω·ω is the rotors' angular damping
(set it to 0 for a torque-free body). Not modelled: the rotors' own angular momentum
(gyroscopic precession of the props), blade flapping, ground effect.

Motor faults (:meth:`RigidBodyPlant.set_motor_health`, the hook of ``simhost.faults``' ``motor``
unit): a motor that is not running has Ω_set = 0 whatever its command (its rotor spins down with
τ_m); a rotor's thrust fraction f ∈ [0, 1] makes its thrust f·k_f·Ω² and its reaction torque
f·k_m·Ω² (a damaged prop; its speed is still the ESC's). A vehicle with every motor running at
f = 1 is stepped by exactly the healthy code, so a fault-free run does not move by one bit.

Integration: classical RK4 on the 17 numbers (the rotor speeds inside the step, so thrust
varies smoothly across it), the command and the wind held over the step, the quaternion
renormalised after each (sub)step. ``substeps`` splits a ``step`` into equal RK4 steps.

Speed: numpy's per-call overhead (~1 µs) dwarfs the arithmetic of one vehicle, so below
``vectorise_from`` vehicles the kernel runs on plain Python floats, one vehicle at a time;
from there on the *same* kernel code runs on numpy columns (one array of N per state).
Both do the same IEEE-754 operations in the same order, so the result is bit for bit the same
either way, and the same whether a vehicle flies alone or with others. Measured (CPU time, one
100 Hz step, 2 shared cores under load): 38 µs for N = 1 (61 µs with the IMU outputs read),
33 µs per vehicle for N = 7; numpy columns cost ≈ 0.95 ms flat and win from about 32 vehicles.

Ground contact (``ground=True``, a plane at z = 0), applied after each ``step`` to every vehicle
that ends it at or below z = 0 (v and ω are zeroed, z set to 0):
- a vehicle that began the step on the ground is *resting*: static friction holds the pose it
  began with (no sinking, sliding or turning, whatever its rotors did within the step), level at
  its heading. It rests for as long as its thrust is below its weight, and lifts off level when
  it is not;
- a vehicle that began the step above the ground has *touched down*: its impact speed is the
  downward speed at z = 0, interpolated with the step's mean acceleration
  (√(v_end² − 2·a·z_end); exact for a free fall), and it is levelled to its heading (the twist
  of q about z: the legs settle);
- a touchdown faster than ``crash_speed_mps`` or tilted more than ``crash_tilt_deg`` is a
  crash: the vehicle is wrecked where it lies (attitude kept, rotors stopped) and is no
  longer integrated. ``step`` returns a :class:`ContactReport` for the world to record.

IMU outputs, consistent with the last ``step`` (see :meth:`RigidBodyPlant.specific_force_body`):
the specific force is the step's mean acceleration Δv/Δt (the point mass's delta-velocity)
minus gravity, rotated into the body with the end-of-step attitude; the body rates are the
end-of-step ω, and, in ``imu_truth``, once after a step in which the ground stopped a vehicle, plus
that step's rotation (from the attitude it began with to the levelled one) over the tick, so a
strapdown integration of the gyro follows the legs' settle at a touchdown instead of keeping the
tilt the vehicle came down with.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np

from simhost.dynamics.plant import (ActuatorLayout, ContactReport, ImuTruth, MeanAcceleration, StateField,
                                    StateLayout)
from simhost.dynamics.quadx import GRAVITY_MPS2, MOTOR_NAMES, QuadParams

__all__ = ["ContactReport", "RIGID_BODY_STATE", "ROTOR_LAYOUT", "RigidBodyPlant", "VECTORISE_FROM"]

# The Plant layouts (simhost.dynamics.plant): the 13 states, the four motor commands, and the rotor
# speeds, which are outputs the record keeps but not part of the 13-state vector.
RIGID_BODY_STATE = StateLayout((StateField("pos_m", 0, 3, "m", "ENU"), StateField("vel_mps", 3, 6, "m/s", "ENU"),
                                StateField("attitude_q", 6, 10, "1", "w, x, y, z: body FLU -> world ENU"),
                                StateField("body_rate_rps", 10, 13, "rad/s", "body FLU")))
ROTOR_LAYOUT = StateLayout((StateField("rotor_speed_rps", 0, 4, "rad/s", "per rotor, PX4 quad-X order"),))
MOTOR_ACTUATOR = ActuatorLayout("motors", MOTOR_NAMES, "1 (fraction of full rotor speed)")

# From this many vehicles on, numpy columns beat plain floats (measured crossover: 30-50).
VECTORISE_FROM = 32
_N_STATE = 13
_N_FULL = _N_STATE + 4  # the 13 states and the four rotor speeds



class _Kernel(NamedTuple):
    """QuadParams folded into the constants the derivative uses (plain floats; unpacked as a tuple)."""

    inv_mass: float
    drag_over_mass: float
    k_f_over_mass: float
    k_f_d: float           # k_f · d: roll/pitch torque per (rad/s)² of rotor speed
    k_m: float
    inv_ixx: float
    inv_iyy: float
    inv_izz: float
    izz_minus_iyy: float
    ixx_minus_izz: float
    iyy_minus_ixx: float
    angular_damping: float
    inv_tau_motor: float

    @classmethod
    def of(cls, p: QuadParams) -> _Kernel:
        return cls(1.0 / p.mass_kg, p.drag_nspm / p.mass_kg, p.k_f / p.mass_kg, p.k_f * p.axis_distance_m,
                   p.k_m, 1.0 / p.ixx_kgm2, 1.0 / p.iyy_kgm2, 1.0 / p.izz_kgm2, p.izz_kgm2 - p.iyy_kgm2,
                   p.ixx_kgm2 - p.izz_kgm2, p.iyy_kgm2 - p.ixx_kgm2, p.angular_damping_nmsprad,
                   1.0 / p.tau_motor_s)


def _derivative(x: Sequence, slope: Sequence, c: float, rotor_set: Sequence, wind: Sequence,
                k: _Kernel, fraction: Sequence | None = None) -> list:
    """ẋ of the 17 numbers at the RK4 stage x + c·slope (x[0:3], the position, is not needed).

    Each entry is a float (one vehicle) or an array of N (numpy columns): the same operations
    in the same order either way. The torques expand the allocation matrix of
    ``simhost.dynamics.quadx`` for PX4's quad X order (motor 1 front right CCW, 2 rear left CCW,
    3 front left CW, 4 rear right CW). ``fraction``: a degraded rotor's share of its healthy
    k_f and k_m, per rotor (None, the healthy vehicle: not even multiplied by 1).
    """
    _, _, _, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, r1, r2, r3, r4 = x
    _, _, _, dvx, dvy, dvz, dqw, dqx, dqy, dqz, dwx, dwy, dwz, dr1, dr2, dr3, dr4 = slope
    vx, vy, vz = vx + c * dvx, vy + c * dvy, vz + c * dvz
    qw, qx, qy, qz = qw + c * dqw, qx + c * dqx, qy + c * dqy, qz + c * dqz
    wx, wy, wz = wx + c * dwx, wy + c * dwy, wz + c * dwz
    r1, r2, r3, r4 = r1 + c * dr1, r2 + c * dr2, r3 + c * dr3, r4 + c * dr4
    (_, drag_m, k_f_m, k_f_d, k_m, inv_ixx, inv_iyy, inv_izz, izz_iyy, ixx_izz, iyy_ixx, damping,
     inv_tau) = k
    s1, s2, s3, s4 = r1 * r1, r2 * r2, r3 * r3, r4 * r4
    if fraction is not None:    # a motor fault: this rotor's thrust and drag torque at its speed, scaled
        s1, s2, s3, s4 = s1 * fraction[0], s2 * fraction[1], s3 * fraction[2], s4 * fraction[3]
    thrust_per_mass = k_f_m * (s1 + s2 + s3 + s4)
    # R(q)·(0, 0, T)/m: the third column of the rotation matrix, times T/m.
    ax = thrust_per_mass * (2.0 * (qx * qz + qw * qy)) - drag_m * (vx - wind[0])
    ay = thrust_per_mass * (2.0 * (qy * qz - qw * qx)) - drag_m * (vy - wind[1])
    az = thrust_per_mass * (1.0 - 2.0 * (qx * qx + qy * qy)) - drag_m * (vz - wind[2]) - GRAVITY_MPS2
    tau_x = k_f_d * (s2 + s3 - s1 - s4)
    tau_y = k_f_d * (s2 + s4 - s1 - s3)
    tau_z = k_m * (s3 + s4 - s1 - s2)
    return [vx, vy, vz, ax, ay, az,
            -0.5 * (qx * wx + qy * wy + qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy + qz * wx - qx * wz),
            0.5 * (qw * wz + qx * wy - qy * wx),
            (tau_x - damping * wx - izz_iyy * wy * wz) * inv_ixx,
            (tau_y - damping * wy - ixx_izz * wz * wx) * inv_iyy,
            (tau_z - damping * wz - iyy_ixx * wx * wy) * inv_izz,
            (rotor_set[0] - r1) * inv_tau, (rotor_set[1] - r2) * inv_tau,
            (rotor_set[2] - r3) * inv_tau, (rotor_set[3] - r4) * inv_tau]


def _rk4_renormalised(x: list, dt_s: float, rotor_set: Sequence, wind: Sequence, k: _Kernel,
                      sqrt: Callable, fraction: Sequence | None = None) -> list:
    """One RK4 step (the formula of ``simhost.dynamics.integrators.rk4_step``), then |q| = 1.

    The first stage's slope is x itself with c = 0 (x + 0·x is x, bit for bit, for finite x).
    """
    half, sixth = 0.5 * dt_s, dt_s / 6.0
    k1 = _derivative(x, x, 0.0, rotor_set, wind, k, fraction)
    k2 = _derivative(x, k1, half, rotor_set, wind, k, fraction)
    k3 = _derivative(x, k2, half, rotor_set, wind, k, fraction)
    k4 = _derivative(x, k3, dt_s, rotor_set, wind, k, fraction)
    out = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
    qw, qx, qy, qz = out[6:10]
    inv_norm = 1.0 / sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    out[6:10] = [qw * inv_norm, qx * inv_norm, qy * inv_norm, qz * inv_norm]
    return out


def _rows(values, default: Sequence[float], n: int) -> np.ndarray:
    """``values`` (or ``default`` for every vehicle) as an n×len(default) float array."""
    source = default if values is None else values
    return np.broadcast_to(np.asarray(source, dtype=float), (n, len(default)))


class RigidBodyPlant:
    """N quad X vehicles: ``step(dt_s, motor_command, wind_mps) -> ContactReport``.

    ``pos0``/``vel0`` N×3 (ENU, m and m/s); ``quat0`` N×4 (scalar first, body FLU → world
    ENU; default level, facing east), ``omega0`` N×3 (body FLU, rad/s; default 0),
    ``rotor_speed0`` N×4 (rad/s; default 0: motors stopped).

    A :class:`~simhost.dynamics.plant.Plant`: ``state_layout`` :data:`RIGID_BODY_STATE` (N×13),
    ``actuator_layout`` the four motor commands (``ActuatorCmd`` mode ``"motors"``), ``extra`` the
    rotor speeds (:data:`ROTOR_LAYOUT`), :meth:`imu_truth` and :meth:`rotor_thrust_n`. Motor
    faults: :meth:`set_motor_health`, read back as ``motor_running`` and ``motor_thrust_fraction``.
    """

    state_layout = RIGID_BODY_STATE
    actuator_layout = MOTOR_ACTUATOR
    extra_layout = ROTOR_LAYOUT

    def __init__(self, pos0: np.ndarray, vel0: np.ndarray, params: QuadParams = QuadParams(), *,
                 quat0: np.ndarray | None = None, omega0: np.ndarray | None = None,
                 rotor_speed0: np.ndarray | None = None, ground: bool = True, substeps: int = 1,
                 vectorise_from: int = VECTORISE_FROM) -> None:
        pos = np.atleast_2d(np.asarray(pos0, dtype=float))
        n = len(pos)
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        self.params = params
        self.ground = ground
        self.substeps = substeps
        self.vectorise_from = vectorise_from
        self._kernel = _Kernel.of(params)
        self._x = np.zeros((n, _N_FULL))
        self._x[:, 0:3] = pos
        self._x[:, 3:6] = _rows(vel0, (0.0, 0.0, 0.0), n)
        self._x[:, 6:10] = _rows(quat0, (1.0, 0.0, 0.0, 0.0), n)
        self._x[:, 6:10] /= np.linalg.norm(self._x[:, 6:10], axis=1, keepdims=True)
        self._x[:, 10:13] = _rows(omega0, (0.0, 0.0, 0.0), n)
        self._x[:, 13:17] = _rows(rotor_speed0, (0.0, 0.0, 0.0, 0.0), n)
        self._wrecked = np.zeros(n, dtype=bool)
        self._n_wrecked = 0
        self._lowest_z_m = float(pos[:, 2].min())
        self._no_contact = _no_contact_report(n, params)
        self._before = self._x[:, 0:10].copy()  # the pose and velocity the last step began with
        self._last_dt_s = 0.0
        # The rotation the ground gave the vehicles it stopped (body FLU rotation vector, rad), not yet
        # read by an IMU: the legs' settle at a touchdown turns the body, and a gyro sees that turn.
        self._contact_rotation = np.zeros((n, 3))
        self._contact_rotation_pending = False
        self._cos_crash_tilt = math.cos(math.radians(params.crash_tilt_deg))
        self._mean_accel = MeanAcceleration(self.vel)   # over each base tick, for imu_truth
        # Motor faults (set_motor_health): per rotor, running and the fraction of its thrust; the
        # faulted vehicles' rows (index -> (running, fraction) as lists) so a healthy step skips them.
        self._running = np.ones((n, 4), dtype=bool)
        self._thrust_fraction = np.ones((n, 4))
        self._faulted: dict[int, tuple[list[bool], list[float]]] = {}

    # -- the state ------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """N×13 [p, v, q, ω] (a view: writing it writes the plant)."""
        return self._x[:, :_N_STATE]

    @property
    def pos(self) -> np.ndarray:
        return self._x[:, 0:3]

    @property
    def vel(self) -> np.ndarray:
        return self._x[:, 3:6]

    @property
    def quat(self) -> np.ndarray:
        return self._x[:, 6:10]

    @property
    def omega(self) -> np.ndarray:
        return self._x[:, 10:13]

    @property
    def rotor_speed_rps(self) -> np.ndarray:
        """N×4 rotor speeds (rad/s), PX4 quad X order."""
        return self._x[:, 13:17]

    @property
    def extra(self) -> np.ndarray:
        """N×4 the plant's outputs beyond its state (``extra_layout``): the rotor speeds (rad/s)."""
        return self.rotor_speed_rps

    @property
    def wrecked(self) -> np.ndarray:
        """N bool: crashed on some earlier step; frozen where it lies since."""
        return self._wrecked.copy()

    def rotation_matrices(self) -> np.ndarray:
        """N×3×3 R(q): body FLU → world ENU."""
        return _rotation_matrices(self.quat)

    # -- motor faults (simhost.faults: motor:off, motor:wrong) ----------------------------
    def set_motor_health(self, index: int, running: Sequence[bool], thrust_fraction: Sequence[float]) -> None:
        """Vehicle ``index``'s four motors from the next step on, PX4 quad X order: ``running``
        False is a dead ESC or motor (no drive: the rotor spins down from its speed with the motor
        lag τ_m, making thrust k_f·Ω² as it slows, whatever it is commanded); ``thrust_fraction`` in
        [0, 1] scales the rotor's thrust and drag-torque coefficients (k_f, k_m) at the speed it
        turns — a chipped or damaged prop, which loses lift and drag alike while its closed-loop
        rpm ESC holds the commanded speed (so the rotor speed, as ESC telemetry reads it, shows
        nothing). All running at 1 is the healthy vehicle, stepped exactly as with no fault."""
        running = [bool(r) for r in running]
        fraction = [float(f) for f in thrust_fraction]
        if len(running) != 4 or len(fraction) != 4:
            raise ValueError(f"vehicle {index}: four motors, got {len(running)} running flags and "
                             f"{len(fraction)} thrust fractions")
        if not all(0.0 <= f <= 1.0 for f in fraction):
            raise ValueError(f"vehicle {index}: thrust fractions must be in [0, 1], got {fraction}")
        self._running[index] = running
        self._thrust_fraction[index] = fraction
        if all(running) and all(f == 1.0 for f in fraction):
            self._faulted.pop(index, None)
        else:
            self._faulted[index] = (running, fraction)

    @property
    def motor_running(self) -> np.ndarray:
        """N×4 bool: whether each motor is driven (False: off by a fault)."""
        return self._running.copy()

    @property
    def motor_thrust_fraction(self) -> np.ndarray:
        """N×4: each rotor's fraction of its healthy thrust at its speed (1 = healthy)."""
        return self._thrust_fraction.copy()

    # -- stepping -------------------------------------------------------------------------
    def step(self, dt_s: float, motor_command: np.ndarray, wind_mps: np.ndarray) -> ContactReport:
        """Advance ``dt_s`` with the motor commands (N×4 in [0, 1], clipped) and the wind (N×3,
        ENU, m/s) held; the ground acts at the end. Returns what the ground did."""
        self._before = self._x[:, 0:10].copy()
        self._last_dt_s = dt_s
        if len(self._x) - self._n_wrecked >= self.vectorise_from:
            self._integrate_columns(dt_s, np.asarray(motor_command, dtype=float),
                                    np.asarray(wind_mps, dtype=float))
        else:
            self._integrate_rows(dt_s, np.asarray(motor_command, dtype=float).tolist(),
                                 np.asarray(wind_mps, dtype=float).tolist())
        if not self.ground or self._lowest_z_m > 0.0:
            return self._no_contact
        return self._contact(dt_s)

    def _integrate_rows(self, dt_s: float, motor_command: list, wind: list) -> None:
        """Plain floats, one vehicle at a time (fast for a few vehicles)."""
        h, k, sqrt, omega_max = dt_s / self.substeps, self._kernel, math.sqrt, self.params.omega_max_rps
        rows = self._x.tolist()
        for i, row in enumerate(rows):
            if self._n_wrecked and self._wrecked[i]:
                continue
            rotor_set = [min(max(u, 0.0), 1.0) * omega_max for u in motor_command[i]]
            fraction = None
            if self._faulted and i in self._faulted:
                running, fraction = self._faulted[i]
                rotor_set = [s if on else 0.0 for s, on in zip(rotor_set, running)]   # a dead motor: no drive
            for _ in range(self.substeps):
                row = _rk4_renormalised(row, h, rotor_set, wind[i], k, sqrt, fraction)
            rows[i] = row
        self._x[:] = rows
        self._lowest_z_m = min(row[2] for row in rows)

    def _integrate_columns(self, dt_s: float, motor_command: np.ndarray, wind: np.ndarray) -> None:
        """numpy columns, all active vehicles at once (fast for many); the same kernel."""
        h, k = dt_s / self.substeps, self._kernel
        active = np.flatnonzero(~self._wrecked)
        rotor_set = np.clip(motor_command[active], 0.0, 1.0) * self.params.omega_max_rps
        fraction = None
        if self._faulted:   # healthy vehicles' fraction 1.0 multiplies exactly: their figures do not move
            rotor_set = np.where(self._running[active], rotor_set, 0.0)
            fraction = list(self._thrust_fraction[active].T.copy())
        cols = list(self._x[active].T.copy())
        rotor_cols, wind_cols = list(rotor_set.T.copy()), list(wind[active].T.copy())
        for _ in range(self.substeps):
            cols = _rk4_renormalised(cols, h, rotor_cols, wind_cols, k, np.sqrt, fraction)
        self._x[active] = np.column_stack(cols)
        self._lowest_z_m = float(self._x[:, 2].min())

    def _contact(self, dt_s: float) -> ContactReport:
        """The ground at z = 0 acts on every vehicle that ended the step at or below it."""
        x, before = self._x, self._before
        n = len(x)
        report = ContactReport(np.zeros(n, dtype=bool), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool),
                               self.params.crash_speed_mps, self.params.crash_tilt_deg)
        down = np.flatnonzero((x[:, 2] <= 0.0) & ~self._wrecked)
        was_down = before[down, 2] <= 0.0
        held, touch = down[was_down], down[~was_down]
        if len(touch):
            self._touch_down(touch, dt_s, report)
        # Resting: static friction holds the pose it began the step with (no sinking, sliding or
        # turning), whatever the rotors did within the step.
        x[held, 0:2] = before[held, 0:2]
        x[held, 6:10] = before[held, 6:10]
        x[down, 2] = 0.0
        x[down, 3:6] = 0.0
        x[down, 10:13] = 0.0
        upright = down[~report.crashed[down]]
        x[upright, 6:10] = _level(x[upright, 6:10])
        self._book_contact_rotation(down)
        return report

    def _book_contact_rotation(self, down: np.ndarray) -> None:
        """The body rotation over the step of each vehicle the ground stopped (its ω is zeroed), from the
        attitude the step began with to the one it ends with, for the next IMU reading: levelling at a
        touchdown is a turn of a few degrees in one step, which a real gyro measures."""
        rotation = _rotation_vectors(self._before[down, 6:10], self._x[down, 6:10])
        if not rotation.any():
            return
        self._contact_rotation[down] += rotation
        self._contact_rotation_pending = True

    def _touch_down(self, touch: np.ndarray, dt_s: float, report: ContactReport) -> None:
        """Impact speed and tilt of the vehicles that came down this step; the crashed are wrecked."""
        x = self._x
        vz, z = x[touch, 5], x[touch, 2]
        accel_z = (vz - self._before[touch, 5]) / dt_s
        # The downward speed at z = 0 under the step's mean acceleration: v0² = v_end² − 2·a·z_end.
        report.impact_speed_mps[touch] = np.sqrt(np.maximum(vz * vz - 2.0 * accel_z * z, 0.0))
        cos_tilt = 1.0 - 2.0 * (x[touch, 7] ** 2 + x[touch, 8] ** 2)
        report.tilt_deg[touch] = np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))
        report.touchdown[touch] = True
        report.crashed[touch] = ((report.impact_speed_mps[touch] > self.params.crash_speed_mps)
                                 | (cos_tilt < self._cos_crash_tilt))
        crashed = np.flatnonzero(report.crashed)
        x[crashed, 13:17] = 0.0  # props broken: the rotors stop
        self._wrecked[crashed] = True
        self._n_wrecked = int(self._wrecked.sum())

    # -- what an IMU would sense ------------------------------------------------------------
    def specific_force_body(self) -> np.ndarray:
        """N×3 specific force in body FLU (m/s²): Rᵀ·(Δv/Δt − g) over the last step.

        Δv/Δt is the mean acceleration over the last ``step`` (ground contact included: a
        vehicle at rest reads (0, 0, +9.80665) when level), as a real IMU's delta-velocity;
        R is the end-of-step attitude, so R·f + g reproduces the plant's Δv/Δt exactly for a
        strapdown integration with the true attitude. Before the first step Δv/Δt = 0.
        """
        if self._last_dt_s > 0.0:
            accel = (self._x[:, 3:6] - self._before[:, 3:6]) / self._last_dt_s
        else:
            accel = np.zeros((len(self._x), 3))
        accel[:, 2] += GRAVITY_MPS2
        if len(self._x) >= self.vectorise_from:
            return np.column_stack(_to_body(list(self.quat.T), list(accel.T)))
        return np.array([_to_body(q, a) for q, a in zip(self.quat.tolist(), accel.tolist())])

    def body_rates(self) -> np.ndarray:
        """N×3 body rates (body FLU, rad/s) at the end of the last step."""
        return self.omega.copy()

    # -- the Plant interface (simhost.dynamics.plant) ---------------------------------------
    def imu_truth(self, dt_s: float) -> ImuTruth:
        """What an ideal IMU reads over the base tick just ended (called once per base tick): the
        mean acceleration over the tick (Δv/Δt from the velocities at its two ends, as the point
        mass's) minus gravity, rotated into body FLU with the attitude at the tick's end; the body
        rates at the tick's end. With one plant step per tick this equals
        :meth:`specific_force_body`; with sub-steps (or a plant step every other tick) it spans the
        whole tick, as a real IMU's delta-velocity does."""
        accel = self._mean_accel.over(self.vel, dt_s)
        accel[:, 2] += GRAVITY_MPS2
        specific_force = np.einsum("nji,nj->ni", self.rotation_matrices(), accel)   # Rᵀ·a per vehicle
        rates = self.omega.copy()
        if self._contact_rotation_pending:      # the ground's turn, read once, as a rate over this tick
            rates += self._contact_rotation / dt_s
            self._contact_rotation[:] = 0.0
            self._contact_rotation_pending = False
        return ImuTruth(specific_force, rates)

    def rotor_thrust_n(self, motor_command: np.ndarray) -> np.ndarray:
        """The total thrust of the four rotors at their present speeds (N): Σ k_f·Ω_i². The rotors
        lag the command, so the battery carries what they actually turn, not what was asked (and a
        degraded prop, ``set_motor_health``, the thrust it still makes)."""
        omega = self.rotor_speed_rps
        if self._faulted:
            return self.params.k_f * np.sum(omega * omega * self._thrust_fraction, axis=1)
        return self.params.k_f * np.sum(omega * omega, axis=1)


def _to_body(q: Sequence, a: Sequence) -> list:
    """Rᵀ(q)·a: a world vector in the body frame; floats or numpy columns, like the kernel."""
    w, x, y, z = q
    ax, ay, az = a
    return [(1.0 - 2.0 * (y * y + z * z)) * ax + 2.0 * (x * y + w * z) * ay + 2.0 * (x * z - w * y) * az,
            2.0 * (x * y - w * z) * ax + (1.0 - 2.0 * (x * x + z * z)) * ay + 2.0 * (y * z + w * x) * az,
            2.0 * (x * z + w * y) * ax + 2.0 * (y * z - w * x) * ay + (1.0 - 2.0 * (x * x + y * y)) * az]


def _rotation_vectors(q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """M×3 body-frame rotation vectors (rad) taking attitudes q0 to q1 (M×4, w x y z): of q0* ⊗ q1."""
    w0, v0 = q0[:, 0], q0[:, 1:4]
    w1, v1 = q1[:, 0], q1[:, 1:4]
    w = w0 * w1 + np.einsum("ij,ij->i", v0, v1)
    v = w0[:, None] * v1 - w1[:, None] * v0 - np.cross(v0, v1)
    sign = np.where(w < 0.0, -1.0, 1.0)          # the short way round
    w, v = w * sign, v * sign[:, None]
    norm = np.linalg.norm(v, axis=1)
    angle = 2.0 * np.arctan2(norm, w)
    scale = np.where(norm > 1e-12, angle / np.where(norm > 1e-12, norm, 1.0), 2.0)
    return v * scale[:, None]


def _level(quat: np.ndarray) -> np.ndarray:
    """M×4 level attitudes with the same heading: the twist (w, 0, 0, z)/|(w, z)| of each quaternion."""
    twist = quat[:, [0, 3]]
    norm = np.linalg.norm(twist, axis=1, keepdims=True)
    # Upside down (placed so; landing so is a crash) has no heading: face east.
    twist = np.where(norm > 0.0, twist / np.where(norm > 0.0, norm, 1.0), [1.0, 0.0])
    zeros = np.zeros(len(quat))
    return np.column_stack([twist[:, 0], zeros, zeros, twist[:, 1]])


def _no_contact_report(n: int, params: QuadParams) -> ContactReport:
    """The report of a step in which no vehicle met the ground; read-only, so it can be shared."""
    arrays = [np.zeros(n, dtype=bool), np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)]
    for arr in arrays:
        arr.flags.writeable = False
    return ContactReport(*arrays, params.crash_speed_mps, params.crash_tilt_deg)


def _rotation_matrices(q: np.ndarray) -> np.ndarray:
    """N×3×3 rotation matrices of N unit quaternions (scalar first)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)
