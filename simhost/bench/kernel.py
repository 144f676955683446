"""The floor: the same plant and the same kind of control arithmetic as a scenario, with no I/O and no
flight-software structure, so that what the whole stack costs above the physics and the control laws is visible.

:func:`fly_kernel` ``(scenario, sim_s) -> KernelResult`` flies the scenario's vehicles (its plant from
:func:`simhost.loop.world.build_plant`, its Gauss-Markov wind, its physics rate) along its waypoints for
``sim_s`` simulated seconds in one plain loop, vectorised over the vehicles as the plants are:

- every 10 ms base tick, a velocity set-point toward the vehicle's next waypoint (P on the position error,
  saturated at MPC_XY_VEL_MAX-like 5 m/s; the waypoint advances within 1 m) and a velocity-tracking force
  ``m·(K_v·(v_des − v) + g·ẑ) + b·v`` (ENU N);
- the point mass flies that force as its thrust;
- the rigid body turns it into a desired attitude (body z along the force, heading east), the collective
  along the current body z, torques from a geometric attitude law on SO(3) (``e_R = ½·vee(R_dᵀR − RᵀR_d)``,
  PD with the body rates) and the quad X mixer (:func:`simhost.dynamics.quadx.mixing_matrix`), motor
  commands ``u = √(f / f_max)`` clipped to [0, 1];
- the plant steps at the scenario's physics rate with the wind drawn per plant step.

Nothing is sensed, estimated, checked, recorded or sent: that is what the floor leaves out. Units SI, ENU.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from simhost.dynamics.point_mass import GRAVITY_MPS2
from simhost.dynamics.quadx import mixing_matrix
from simhost.dynamics.rigid_body import RigidBodyPlant
from simhost.loop.world import build_plant, build_wind, plant_schedule
from simhost.scenario.model import Scenario

BASE_DT_S = 0.01
K_POS_1PS = 0.8            # position error -> velocity set-point (1/s)
V_MAX_MPS = 5.0
K_VEL_1PS = 2.0            # velocity error -> acceleration (1/s)
K_ATT = np.array([60.0, 60.0, 20.0])     # attitude error -> angular acceleration (1/s²)
K_RATE = np.array([12.0, 12.0, 6.0])     # body rate -> angular acceleration (1/s)
ACCEPT_M = 1.0


@dataclass(frozen=True)
class KernelResult:
    """The floor's flight: simulated and wall seconds, and how far the vehicles got (a sanity check
    that it flew: waypoints reached summed over the vehicles)."""

    name: str
    sim_s: float
    wall_s: float
    waypoints_reached: int

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s


def fly_kernel(scenario: Scenario, sim_s: float = 60.0) -> KernelResult:
    """See the module docstring."""
    plant = build_plant(scenario)
    n = len(scenario.vehicle_ids)
    substeps, plant_every = plant_schedule(scenario.physics_hz)
    dt_plant_s = 1.0 / scenario.physics_hz
    wind = build_wind(scenario, scenario.seed)
    offsets = plant.pos - plant.pos[0]              # each vehicle flies the leader's waypoints at its slot
    waypoints = np.asarray(scenario.waypoints_m, dtype=float)
    target = np.zeros(n, dtype=int)
    reached = 0
    quad = isinstance(plant, RigidBodyPlant)
    if quad:
        p = plant.params
        mass, drag = p.mass_kg, p.drag_nspm
        inertia = np.array([p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2])
        mixer, f_max = mixing_matrix(p), p.max_motor_thrust_n
    else:
        mass, drag = scenario.mass_kg, scenario.drag_nspm
    up = np.array([0.0, 0.0, GRAVITY_MPS2])
    command = np.zeros((n, plant.actuator_layout.size))
    ticks = int(round(sim_s / BASE_DT_S))
    started = time.perf_counter()
    for k in range(ticks):
        pos, vel = plant.pos, plant.vel
        goal = waypoints[np.minimum(target, len(waypoints) - 1)] + offsets
        error = goal - pos
        distance = np.linalg.norm(error, axis=1)
        arrived = (distance < ACCEPT_M) & (target < len(waypoints))
        reached += int(arrived.sum())
        target += arrived
        v_des = error * np.minimum(K_POS_1PS, V_MAX_MPS / np.maximum(distance, 1e-9))[:, None]
        force = mass * (K_VEL_1PS * (v_des - vel) + up) + drag * vel
        command = _motor_commands(plant, force, inertia, mixer, f_max) if quad else force
        if k % plant_every:
            continue
        for _ in range(substeps):
            plant.step(dt_plant_s, command, wind.step())
    wall_s = time.perf_counter() - started
    name = f"kernel ({scenario.plant}, {n} vehicle{'s' if n > 1 else ''})"
    return KernelResult(name, ticks * BASE_DT_S, wall_s, reached)


def _motor_commands(plant: RigidBodyPlant, force: np.ndarray, inertia: np.ndarray, mixer: np.ndarray,
                    f_max: float) -> np.ndarray:
    """The geometric attitude law and the mixer (see the module docstring): N×4 commands in [0, 1]."""
    rot = plant.rotation_matrices()                     # body FLU -> ENU
    b3 = force / np.linalg.norm(force, axis=1, keepdims=True)
    b2 = np.zeros_like(b3)                              # b3 × east, normalised: heading east
    b2[:, 1], b2[:, 2] = b3[:, 2], -b3[:, 1]
    b2 /= np.linalg.norm(b2, axis=1, keepdims=True)
    b1 = np.empty_like(b3)                              # b2 × b3
    b1[:, 0] = b2[:, 1] * b3[:, 2] - b2[:, 2] * b3[:, 1]
    b1[:, 1] = b2[:, 2] * b3[:, 0] - b2[:, 0] * b3[:, 2]
    b1[:, 2] = b2[:, 0] * b3[:, 1] - b2[:, 1] * b3[:, 0]
    desired = np.empty_like(rot)
    desired[:, :, 0], desired[:, :, 1], desired[:, :, 2] = b1, b2, b3
    rd_r = desired.transpose(0, 2, 1) @ rot
    m = rd_r - rd_r.transpose(0, 2, 1)                  # R_dᵀR − RᵀR_d
    e_rot = 0.5 * m[:, (2, 0, 1), (1, 2, 0)]
    torque = inertia * (-K_ATT * e_rot - K_RATE * plant.omega)
    collective = np.einsum("ni,ni->n", force, rot[:, :, 2])
    wrench = np.column_stack([collective, torque])
    thrusts = wrench @ mixer.T
    return np.sqrt(np.clip(thrusts / f_max, 0.0, 1.0))
