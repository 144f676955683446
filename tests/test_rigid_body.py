"""Physics of the rigid-body quad plant (simhost.dynamics.rigid_body) and its quad X geometry."""
import dataclasses
import math

import numpy as np
import pytest

from simhost.dynamics.point_mass import PointMassPlant
from simhost.dynamics.quadx import GRAVITY_MPS2, QuadParams, allocation_matrix, mixing_matrix
from simhost.dynamics.rigid_body import RigidBodyPlant

DT_S = 0.01  # the seed's 100 Hz
TORQUE_FREE = dataclasses.replace(QuadParams(), angular_damping_nmsprad=0.0,
                                  ixx_kgm2=4e-3, iyy_kgm2=6e-3, izz_kgm2=9e-3)


def _inertia(p: QuadParams) -> np.ndarray:
    return np.array([p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2])


def _stopped(n: int = 1) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((n, 4)), np.zeros((n, 3))


def _axis_angle_quat(axis, angle_rad: float) -> list[float]:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return [math.cos(angle_rad / 2), *(math.sin(angle_rad / 2) * axis)]


def _conservation_errors(dt_s: float, duration_s: float = 60.0) -> tuple[float, float]:
    """Largest relative errors of world angular momentum R·I·ω and energy ½ωᵀIω, sampled each 0.1 s."""
    inertia = _inertia(TORQUE_FREE)
    plant = RigidBodyPlant([[0.0, 0.0, 100.0]], [[0.0, 0.0, 0.0]], TORQUE_FREE, ground=False,
                           omega0=[[6.0, 1.0, 4.0]], quat0=[[0.9, 0.1, 0.3, -0.2]])

    def momentum_energy():
        omega = plant.omega[0]
        return plant.rotation_matrices()[0] @ (inertia * omega), 0.5 * float(np.sum(inertia * omega * omega))

    l0, e0 = momentum_energy()
    err_l = err_e = 0.0
    steps, every = int(round(duration_s / dt_s)), int(round(0.1 / dt_s))
    command, wind = _stopped()
    for k in range(1, steps + 1):
        plant.step(dt_s, command, wind)
        if k % every == 0:
            l, e = momentum_energy()
            err_l = max(err_l, float(np.linalg.norm(l - l0) / np.linalg.norm(l0)))
            err_e = max(err_e, abs(e - e0) / e0)
    return err_l, err_e


def test_torque_free_body_conserves_momentum_and_energy_at_fourth_order():
    """A torque-free rigid body keeps its world-frame angular momentum R·I·ω and its energy ½ωᵀIω;
    RK4 keeps them to its accuracy over 60 s, and the error falls as Δt⁴ (halving Δt divides the
    momentum error by ~16). The energy error falls at least that fast (measured ≈ Δt^4.8: part of
    RK4's fourth-order energy error cancels on the Euler equations)."""
    errors = {dt: _conservation_errors(dt) for dt in (0.01, 0.005, 0.0025)}
    assert errors[0.01][0] < 1e-6 and errors[0.01][1] < 1e-6
    order_l = [math.log2(errors[a][0] / errors[b][0]) for a, b in ((0.01, 0.005), (0.005, 0.0025))]
    order_e = [math.log2(errors[a][1] / errors[b][1]) for a, b in ((0.01, 0.005), (0.005, 0.0025))]
    assert all(3.5 < o < 4.5 for o in order_l), order_l
    assert all(o > 3.5 for o in order_e), order_e


def test_quaternion_stays_unit_while_tumbling():
    """The attitude quaternion is renormalised after every step: over 60 s of a tumbling flight with
    varying motor commands its norm stays within 1e-9 of 1."""
    plant = RigidBodyPlant([[0.0, 0.0, 1000.0]], [[0.0, 0.0, 0.0]], ground=False, omega0=[[3.0, -2.0, 5.0]])
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(6000):
        plant.step(DT_S, rng.uniform(0.0, 1.0, (1, 4)), np.zeros((1, 3)))
        worst = max(worst, abs(float(np.linalg.norm(plant.quat[0])) - 1.0))
    assert np.abs(plant.omega).max() > 1.0  # it did tumble
    assert worst < 1e-9


def test_hover_trim_is_weight_with_equal_speeds_and_stays_put():
    """Hover needs total thrust m·g from four equal rotor speeds ω_hover = √(m·g/(4·k_f)); the
    reaction torques of the two CCW and two CW rotors cancel, so a vehicle trimmed there stays put,
    level, without rotating."""
    p = QuadParams()
    omega_hover = math.sqrt(p.mass_kg * GRAVITY_MPS2 / (4.0 * p.k_f))
    assert p.hover_rotor_speed_rps == pytest.approx(omega_hover, rel=1e-15)
    assert 4.0 * p.k_f * omega_hover ** 2 == pytest.approx(p.mass_kg * GRAVITY_MPS2, rel=1e-12)
    wrench = allocation_matrix(p) @ np.full(4, p.k_f * omega_hover ** 2)
    assert wrench == pytest.approx([p.mass_kg * GRAVITY_MPS2, 0.0, 0.0, 0.0], abs=1e-12)
    plant = RigidBodyPlant([[1.0, 2.0, 10.0]], [[0.0, 0.0, 0.0]], p, rotor_speed0=np.full((1, 4), omega_hover))
    command = np.full((1, 4), p.hover_command)
    for _ in range(1000):  # 10 s
        plant.step(DT_S, command, np.zeros((1, 3)))
    assert plant.pos[0] == pytest.approx([1.0, 2.0, 10.0], abs=1e-9)
    assert plant.quat[0] == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-12)
    assert np.abs(plant.omega).max() < 1e-12
    assert plant.rotor_speed_rps[0] == pytest.approx(np.full(4, omega_hover), rel=1e-12)


def test_each_motor_pushes_and_twists_as_the_allocation_matrix_says():
    """The plant's thrust and torques are those of the published allocation matrix for PX4's quad X
    order (motor 1 front right CCW, 2 rear left CCW, 3 front left CW, 4 rear right CW): one motor
    alone, from rest, gives the acceleration T/m along body z and the angular acceleration τ/I."""
    p = dataclasses.replace(QuadParams(), angular_damping_nmsprad=0.0, drag_nspm=0.0)
    a = allocation_matrix(p)
    speed, dt = 2000.0, 1e-5
    for motor in range(4):
        rotors = np.zeros((1, 4))
        rotors[0, motor] = speed
        plant = RigidBodyPlant([[0.0, 0.0, 50.0]], [[0.0, 0.0, 0.0]], p, ground=False, rotor_speed0=rotors)
        plant.step(dt, rotors / p.omega_max_rps, np.zeros((1, 3)))
        wrench = a[:, motor] * p.k_f * speed ** 2
        assert (plant.vel[0, 2] / dt + GRAVITY_MPS2) * p.mass_kg == pytest.approx(wrench[0], rel=1e-9)
        assert plant.omega[0] / dt * _inertia(p) == pytest.approx(wrench[1:], rel=1e-6)
    assert a[1:, 0] == pytest.approx([-p.axis_distance_m, -p.axis_distance_m, -p.yaw_moment_arm_m])


def test_mixing_matrix_inverts_the_allocation():
    """The mixer's matrix (closed form) is the inverse of the allocation matrix."""
    p = QuadParams()
    assert mixing_matrix(p) @ allocation_matrix(p) == pytest.approx(np.eye(4), abs=1e-12)


def test_defaults_are_a_250_class_quad_with_thrust_to_weight_two():
    """The defaults: the seed's 1.2 kg, a 250 mm diagonal (0.0884 m from each axis), and a
    thrust-to-weight of 2 (PX4 SIH's, the low end of a real 250's 2-4)."""
    p = QuadParams()
    assert p.mass_kg == 1.2
    assert p.axis_distance_m == pytest.approx(0.250 / 2 / math.sqrt(2))
    assert p.thrust_to_weight == pytest.approx(2.0, abs=0.01)


def _spin(axis: int, duration_s: float = 10.0) -> np.ndarray:
    """Body rates over a torque-free spin of 10 rad/s about ``axis``, slightly perturbed."""
    omega0 = np.full(3, 0.01)
    omega0[axis] = 10.0
    plant = RigidBodyPlant([[0.0, 0.0, 100.0]], [[0.0, 0.0, 0.0]], TORQUE_FREE, ground=False,
                           omega0=[omega0])
    command, wind = _stopped()
    rates = []
    for _ in range(int(round(duration_s / DT_S))):
        plant.step(DT_S, command, wind)
        rates.append(plant.omega[0].copy())
    return np.array(rates)


def test_intermediate_axis_flips_while_the_others_stay_stable():
    """Intermediate-axis theorem (Dzhanibekov): with Ixx < Iyy < Izz a spin about y is unstable and
    the body flips (ω_y reverses), while spins about x (smallest) and z (largest) stay put."""
    about_y = _spin(1)[:, 1]
    assert about_y.min() < -9.0  # flipped over
    assert _spin(0)[:, 0].min() > 9.9
    assert _spin(2)[:, 2].min() > 9.9


def test_motor_lag_step_response_reaches_63_percent_at_tau():
    """A first-order motor: after a step in its command the rotor speed reaches 1 − 1/e ≈ 63 % of the
    step at t = τ_m, and 95 % at 3·τ_m."""
    p = QuadParams()
    plant = RigidBodyPlant([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], p)
    command = np.full((1, 4), 0.5)
    steps_per_tau = int(round(p.tau_motor_s / DT_S))
    speeds = []
    for _ in range(3 * steps_per_tau):
        plant.step(DT_S, command, np.zeros((1, 3)))
        speeds.append(plant.rotor_speed_rps[0, 0] / (0.5 * p.omega_max_rps))
    assert speeds[steps_per_tau - 1] == pytest.approx(1.0 - math.exp(-1.0), abs=1e-3)
    assert speeds[3 * steps_per_tau - 1] == pytest.approx(1.0 - math.exp(-3.0), abs=1e-3)
    assert plant.rotor_speed_rps[0] == pytest.approx(np.full(4, speeds[-1] * 0.5 * p.omega_max_rps))


def test_motor_command_saturates_at_omega_max():
    """Commands are clipped to [0, 1]: the rotor speed never exceeds ω_max nor goes negative."""
    p = QuadParams()
    plant = RigidBodyPlant([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], p, ground=False)
    for _ in range(100):
        plant.step(DT_S, np.array([[2.0, 1.5, -1.0, 1.0]]), np.zeros((1, 3)))
    assert plant.rotor_speed_rps[0] == pytest.approx([p.omega_max_rps, p.omega_max_rps, 0.0, p.omega_max_rps],
                                                     rel=1e-6, abs=1e-6)
    assert plant.rotor_speed_rps.max() <= p.omega_max_rps


def test_wind_coupling_matches_the_point_mass():
    """Wind is drag on the air-relative velocity, −b·(v − w), as in the point mass: a quad trimmed
    at hover in a steady wind drifts exactly as the point mass does under T = m·g·ẑ, towards the
    terminal velocity v = w (v(t) = w·(1 − e^(−b·t/m)))."""
    p = QuadParams()
    wind = np.array([[3.0, -2.0, 0.5]])
    quad = RigidBodyPlant([[0.0, 0.0, 50.0]], [[0.0, 0.0, 0.0]], p,
                          rotor_speed0=np.full((1, 4), p.hover_command * p.omega_max_rps))
    point = PointMassPlant(np.array([[0.0, 0.0, 50.0]]), np.zeros((1, 3)), p.mass_kg, p.drag_nspm)
    hover_thrust = np.array([[0.0, 0.0, p.mass_kg * GRAVITY_MPS2]])
    command = np.full((1, 4), p.hover_command)
    worst = 0.0
    for _ in range(6000):  # 60 s
        quad.step(DT_S, command, wind)
        point.step(DT_S, hover_thrust, wind)
        worst = max(worst, float(np.abs(quad.vel - point.vel).max()))
    assert worst < 1e-9
    closed_form = wind[0] * (1.0 - math.exp(-p.drag_nspm * 60.0 / p.mass_kg))
    assert quad.vel[0] == pytest.approx(closed_form, abs=1e-9)
    assert quad.quat[0] == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-12)


def _drop(height_m: float, quat=(1.0, 0.0, 0.0, 0.0), seconds: float = 2.0):
    """A drag-free vehicle dropped with motors stopped; the plant and its non-empty contact reports."""
    p = dataclasses.replace(QuadParams(), drag_nspm=0.0)
    plant = RigidBodyPlant([[0.0, 0.0, height_m]], [[0.0, 0.0, 0.0]], p, quat0=[quat])
    command, wind = _stopped()
    reports = []
    for k in range(int(round(seconds / DT_S))):
        report = plant.step(DT_S, command, wind)
        if report.touchdown.any():
            reports.append((k, report))
    return plant, reports


def test_drop_from_one_metre_lands_at_free_fall_speed_and_rests():
    """Dropped from 1 m without drag, the vehicle touches down once at √(2·g·h) = 4.43 m/s (the speed
    at z = 0, not at the end of the step), below the crash speed, and then rests on the ground,
    level and still, its accelerometer reading +g up."""
    plant, reports = _drop(1.0)
    assert len(reports) == 1
    _, report = reports[0]
    assert report.impact_speed_mps[0] == pytest.approx(math.sqrt(2.0 * GRAVITY_MPS2 * 1.0), abs=1e-6)
    assert not report.crashed[0] and not plant.wrecked[0]
    assert plant.pos[0] == pytest.approx([0.0, 0.0, 0.0]) and not plant.vel.any() and not plant.omega.any()
    assert plant.specific_force_body()[0] == pytest.approx([0.0, 0.0, GRAVITY_MPS2], abs=1e-12)


def test_the_gyro_sees_the_settle_of_a_tilted_touchdown_once():
    """Dropped from 0.1 m rolled 5° and yawed 40°, the vehicle is levelled at touchdown (the legs settle) with
    its ω zeroed; the IMU's body rate on that tick, times the tick, is the rotation from the attitude the step
    began with to the level one (5° about body x, back to level: −5°·x̂ in body, here exactly since the roll
    was about body x), so a strapdown integration of the gyro ends level; on the next tick it reads zero."""
    tilted = np.array(_axis_angle_quat([0.0, 0.0, 1.0], 0.7))
    roll = np.array(_axis_angle_quat([1.0, 0.0, 0.0], math.radians(5.0)))
    w0, v0, w1, v1 = tilted[0], tilted[1:], roll[0], roll[1:]
    q0 = [w0 * w1 - v0 @ v1, *(w0 * v1 + w1 * v0 + np.cross(v0, v1))]      # yaw, then roll about body x
    p = dataclasses.replace(QuadParams(), drag_nspm=0.0)
    plant = RigidBodyPlant([[0.0, 0.0, 0.1]], [[0.0, 0.0, 0.0]], p, quat0=[q0])
    command, wind = _stopped()
    for _ in range(200):
        before = plant.quat[0].copy()
        report = plant.step(DT_S, command, wind)
        rates = plant.imu_truth(DT_S).body_rate_rps[0]
        if report.touchdown.any():
            break
    assert not report.crashed[0] and plant.quat[0] == pytest.approx(tilted, abs=1e-12)
    assert before == pytest.approx(q0, abs=1e-9)          # no torque in the fall: the attitude held
    assert rates * DT_S == pytest.approx([-math.radians(5.0), 0.0, 0.0], abs=1e-9)
    plant.step(DT_S, command, wind)
    assert not plant.imu_truth(DT_S).body_rate_rps.any()


def test_touchdown_too_fast_or_too_tilted_is_a_crash():
    """A touchdown faster than crash_speed_mps (here from 2 m: 6.3 m/s) or tilted beyond
    crash_tilt_deg (here 70° from 0.3 m) is reported as a crash; the wreck stays where it lies."""
    _, fast = _drop(2.0)
    assert fast[0][1].crashed[0] and fast[0][1].impact_speed_mps[0] > QuadParams().crash_speed_mps
    tilted_quat = _axis_angle_quat([1.0, 0.0, 0.0], math.radians(70.0))
    plant, tilted = _drop(0.3, tuple(tilted_quat))
    assert len(tilted) == 1
    report = tilted[0][1]
    assert report.crashed[0] and report.tilt_deg[0] == pytest.approx(70.0, abs=1e-6)
    assert report.impact_speed_mps[0] < QuadParams().crash_speed_mps
    assert plant.wrecked[0] and plant.quat[0] == pytest.approx(tilted_quat, abs=1e-12)
    assert plant.pos[0, 2] == 0.0


def test_resting_vehicle_stays_level_below_weight_and_lifts_off_above():
    """On the ground, with thrust below its weight (and a roll torque), the vehicle stays at z = 0,
    level at its heading and still; with thrust above its weight it lifts off."""
    p = QuadParams()
    yawed = _axis_angle_quat([0.0, 0.0, 1.0], 0.7)
    plant = RigidBodyPlant([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], p, quat0=[yawed])
    below = np.array([[0.5, 0.7, 0.7, 0.5]]) * p.hover_command  # more on the left: a roll torque
    for _ in range(200):
        report = plant.step(DT_S, below, np.zeros((1, 3)))
        assert not report.touchdown.any()
    assert plant.pos[0] == pytest.approx([0.0, 0.0, 0.0]) and plant.quat[0] == pytest.approx(yawed, abs=1e-12)
    assert plant.specific_force_body()[0] == pytest.approx([0.0, 0.0, GRAVITY_MPS2], abs=1e-12)
    for _ in range(100):
        plant.step(DT_S, np.full((1, 4), 1.2 * p.hover_command), np.zeros((1, 3)))
    assert plant.pos[0, 2] > 0.1


def test_imu_outputs_follow_the_state():
    """The accelerometer's specific force is Rᵀ·(Δv/Δt − g) over the last step: zero in free fall at
    any attitude, +g along body z in level hover; rotated back with R it gives the plant's Δv/Δt − g.
    The gyro reads the end-of-step body rates."""
    p = dataclasses.replace(QuadParams(), drag_nspm=0.0)
    quat = _axis_angle_quat([1.0, 2.0, 0.5], 0.8)
    falling = RigidBodyPlant([[0.0, 0.0, 100.0]], [[0.0, 0.0, 0.0]], p, quat0=[quat], omega0=[[0.3, -0.2, 0.1]])
    falling.step(DT_S, *_stopped())
    assert falling.specific_force_body()[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert np.array_equal(falling.body_rates(), falling.omega)
    thrusting = RigidBodyPlant([[0.0, 0.0, 100.0]], [[0.0, 0.0, 0.0]], p, quat0=[quat],
                               rotor_speed0=np.full((1, 4), 2000.0))
    vel_before = thrusting.vel.copy()
    thrusting.step(DT_S, np.full((1, 4), 2000.0 / p.omega_max_rps), np.zeros((1, 3)))
    world = thrusting.rotation_matrices()[0] @ thrusting.specific_force_body()[0]
    expected = (thrusting.vel[0] - vel_before[0]) / DT_S + [0.0, 0.0, GRAVITY_MPS2]
    assert world == pytest.approx(expected, abs=1e-12)
    assert thrusting.specific_force_body()[0] == pytest.approx([0.0, 0.0, 4 * p.k_f * 2000.0 ** 2 / p.mass_kg],
                                                               rel=1e-3)


def _fleet_inputs(n: int, steps: int):
    rng = np.random.default_rng(11)
    pos0 = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(0.0, 3.0, n)])
    pos0[0, 2] = 0.0  # one starts on the ground
    quat0 = rng.normal(size=(n, 4)) * [1.0, 0.15, 0.15, 1.0]
    omega0 = rng.normal(scale=0.5, size=(n, 3))
    commands = rng.uniform(0.0, 1.0, (steps, n, 4))
    winds = rng.normal(scale=2.0, size=(steps, n, 3))
    return pos0, quat0, omega0, commands, winds


def _fly(pos0, quat0, omega0, commands, winds, **kwargs) -> np.ndarray:
    plant = RigidBodyPlant(pos0, np.zeros_like(pos0), quat0=quat0, omega0=omega0, **kwargs)
    history = []
    for command, wind in zip(commands, winds):
        report = plant.step(DT_S, command, wind)
        history.append(np.hstack([plant.state, plant.rotor_speed_rps, plant.specific_force_body(),
                                  report.impact_speed_mps[:, None], report.crashed[:, None]]))
    return np.array(history)


@pytest.mark.parametrize("vectorise_from", [1, 1000], ids=["numpy-columns", "plain-floats"])
def test_vehicles_stepped_together_equal_each_stepped_alone(vectorise_from):
    """Vectorisation changes nothing: seven vehicles stepped together (on numpy columns or on plain
    floats, one by one) fly bit for bit as each flies alone, ground contacts and crashes included."""
    n, steps = 7, 300
    pos0, quat0, omega0, commands, winds = _fleet_inputs(n, steps)
    together = _fly(pos0, quat0, omega0, commands, winds, vectorise_from=vectorise_from, substeps=2)
    for i in range(n):
        alone = _fly(pos0[i:i + 1], quat0[i:i + 1], omega0[i:i + 1], commands[:, i:i + 1], winds[:, i:i + 1],
                     substeps=2)
        assert np.array_equal(together[:, i], alone[:, 0]), f"vehicle {i}"
    assert together[:, :, -2].max() > 0.0  # some touched down
