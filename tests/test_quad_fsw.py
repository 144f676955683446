"""The 6-DOF quad's flight software against the simulated rigid-body plant.

The flight software's vehicle model (its parameters) is the plant's; its components
(:class:`~fsw.estimation.attitude_component.EstimateAttitude`, :class:`~fsw.control.quad_actuate.QuadActuate`)
fly ``simhost.dynamics.rigid_body.RigidBodyPlant`` directly, and ``fsw.launch.launch`` with
``airframe="quad_x"`` flies it with every member, fed noiseless sensor frames made from the plant's
true state (the IMU: the plant's specific force and body rates; GPS and baro: its position and
velocity; the magnetometer: the reference field of ATT_MAG_INCL/ATT_MAG_DECL rotated into the body).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from fsw import quaternion as quat
from fsw.control.component import lqr_from_params
from fsw.control.mixer import MixerInput, QuadGeometry, QuadMixer
from fsw.control.quad_actuate import QuadActuate, RateLoopDesign
from fsw.estimation.attitude import AttitudeEstimate, AttitudeEstimatorConfig
from fsw.estimation.attitude_component import EstimateAttitude
from fsw.interface import (BaroSample, BatterySample, Command, EscSample, FswInputs, GpsFix, ImuSample, MagSample,
                           SensorFrames, VehicleConfig)
from fsw.launch import launch
from fsw.params import ParamStore
from fsw.ports import ActuatorPort, AttitudePort, InputPort, NavPort
from simhost.dynamics.quadx import GRAVITY_MPS2, QuadParams
from simhost.dynamics.rigid_body import RigidBodyPlant

DT_S = 0.01
PLANT = QuadParams()
FIELD_GAUSS = 0.5


# ------------------------------------------------------------------------- the vehicle model

def test_the_flight_software_vehicle_model_is_the_plant():
    """Every number of the flight software's quad model (its parameter defaults) equals the simulated
    plant's: mass, drag, inertia, arm (as the distance from each axis), k_f and k_m (as the rotor's
    full thrust CT = k_f·ω_max² and KM = k_m/k_f), ω_max, the motor time constant and the angular
    damping (to the parameters' printed digits, 1e-4)."""
    p = ParamStore()
    g = QuadGeometry.from_params(p)
    pairs = [(p["VEH_MASS"], PLANT.mass_kg), (p["VEH_DRAG"], PLANT.drag_nspm),
             (p["VEH_IXX"], PLANT.ixx_kgm2), (p["VEH_IYY"], PLANT.iyy_kgm2), (p["VEH_IZZ"], PLANT.izz_kgm2),
             (g.arm_x_m, PLANT.axis_distance_m), (g.arm_y_m, PLANT.axis_distance_m),
             (g.thrust_max_n, PLANT.max_motor_thrust_n), (g.km_m, PLANT.yaw_moment_arm_m),
             (g.k_f, PLANT.k_f), (g.k_m, PLANT.k_m), (g.omega_max_rps, PLANT.omega_max_rps),
             (p["VEH_TAU_MOT"], PLANT.tau_motor_s), (p["VEH_ANG_DAMP"], PLANT.angular_damping_nmsprad)]
    for fsw_value, plant_value in pairs:
        assert fsw_value == pytest.approx(plant_value, rel=1e-4)
    assert p["THR_MDL_FAC"] == 1.0     # the plant's command is the rotor-speed fraction: thrust ∝ u²


def test_rate_gains_are_the_design_for_the_plant():
    """The rate gains are rate_p_for_bandwidth's for the plant's b = τ_max/I: roll and pitch P put the
    sampled loop's pole at 25 rad/s (yaw 6.6 rad/s), D = P·τ_m cancels the motor pole, and with the
    rotors' damping the loop's pole is at 26.4 rad/s (yaw 7.6)."""
    from fsw.control.attitude import rate_p_for_bandwidth
    p = ParamStore()
    torque = QuadGeometry.from_params(p).torque_max_nm
    b = [t / i for t, i in zip(torque, (PLANT.ixx_kgm2, PLANT.iyy_kgm2, PLANT.izz_kgm2))]
    assert p["MC_ROLLRATE_P"] == pytest.approx(rate_p_for_bandwidth(25.0, b[0]), rel=0.01)
    assert p["MC_PITCHRATE_P"] == pytest.approx(rate_p_for_bandwidth(25.0, b[1]), rel=0.01)
    assert p["MC_YAWRATE_P"] == pytest.approx(rate_p_for_bandwidth(6.6, b[2]), rel=0.01)
    assert p["MC_ROLLRATE_D"] == pytest.approx(p["MC_ROLLRATE_P"] * PLANT.tau_motor_s, rel=1e-9)
    design = RateLoopDesign.from_params(p)
    assert design.bandwidth_rps == pytest.approx((26.4, 26.4, 7.6), abs=0.1)
    assert design.d_motor_cancel[:2] == pytest.approx((p["MC_ROLLRATE_D"], p["MC_PITCHRATE_D"]))


# ------------------------------------------------------------------ sensor frames from truth

def _mag_body(q) -> tuple[float, float, float]:
    ref = AttitudeEstimatorConfig.from_params(ParamStore()).mag_field_enu
    return quat.rotate_inverse(tuple(q), tuple(FIELD_GAUSS * c for c in ref))


class _Sensors:
    """Noiseless frames from the plant's truth: both IMUs every tick, baro at 50 Hz, both GPS, the
    battery at 10 Hz (no latency), the magnetometer every tick, the four ESCs' rpm at 50 Hz (the flight
    software's motor check watches them: without them their heartbeats time out)."""

    def __init__(self, plant: RigidBodyPlant) -> None:
        self.plant = plant
        self.k = 0

    def frames(self, t_s: float) -> SensorFrames:
        k, pl = self.k, self.plant
        self.k += 1
        f = tuple(float(x) for x in pl.specific_force_body()[0])
        w = tuple(float(x) for x in pl.body_rates()[0])
        pos = tuple(float(x) for x in pl.pos[0])
        vel = tuple(float(x) for x in pl.vel[0])
        imu = tuple(ImuSample(i, t_s, k, f, w) for i in (1, 2))
        mag = (MagSample(1, t_s, k, _mag_body(pl.quat[0])),)
        baro = (BaroSample(1, t_s, k // 2, pos[2]),) if k % 2 == 0 else ()
        gps = battery = ()
        if k % 10 == 0:
            gps = tuple(GpsFix(i, t_s, k // 10, pos, vel, 3, 12, 0.5, 0.8, 0.1) for i in (1, 2))
            battery = (BatterySample(1, t_s, k // 10, 16.0, 8.0, 0.9),)
        esc = tuple(EscSample(i + 1, t_s, k // 2, float(w_rotor) * 60.0 / (2.0 * math.pi), 4.5)
                    for i, w_rotor in enumerate(pl.rotor_speed_rps[0])) if k % 2 == 0 else ()
        return SensorFrames(imu=imu, gps=gps, baro=baro, battery=battery, mag=mag, esc=esc)


def _tilt_deg(q) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, quat.z_axis(tuple(q))[2]))))


class _ComponentRig:
    """The attitude estimation and quad actuation components flying the plant, with the LQR on a
    position-hold velocity set-point v = −MPC_XY_P·Δxy, −MPC_Z_P·Δz from the true state (what the
    navigator and guidance would give in still air)."""

    def __init__(self, pos0, quat0=(1.0, 0.0, 0.0, 0.0), omega0=(0.0, 0.0, 0.0)) -> None:
        self.params = p = ParamStore()
        hover = [PLANT.hover_rotor_speed_rps] * 4
        self.plant = RigidBodyPlant(np.array([pos0]), np.zeros((1, 3)), PLANT, quat0=np.array([quat0]),
                                    omega0=np.array([omega0]), rotor_speed0=np.array([hover]), ground=False)
        self.sensors = _Sensors(self.plant)
        self.inputs, self.attitude, self.force_sp, self.motors = InputPort(), AttitudePort(), ActuatorPort(), ActuatorPort()
        self.estimate = EstimateAttitude(p, self.inputs, NavPort(), self.attitude)
        self.actuate = QuadActuate(p, self.force_sp, self.attitude, self.motors)
        self.lqr = lqr_from_params(p)
        self.t_s = 0.0

    def step(self, force_enu_n=None, setpoint_m=None, true_attitude=False) -> None:
        p, pl = self.params, self.plant
        self.inputs.latest = FswInputs(self.t_s, sensors=self.sensors.frames(self.t_s))
        self.estimate.run(self.t_s)
        if true_attitude:       # what a perfect estimator would put on the port
            self.attitude.estimate = AttitudeEstimate(tuple(float(x) for x in pl.quat[0]),
                                                      tuple(float(x) for x in pl.omega[0]),
                                                      (0.0, 0.0, 0.0), 0.0, 0.0, None, None)
        if force_enu_n is None:
            err = pl.pos[0] - np.asarray(setpoint_m)
            v_cmd = np.array([-p["MPC_XY_P"] * err[0], -p["MPC_XY_P"] * err[1], -p["MPC_Z_P"] * err[2]])
            force_enu_n = self.lqr.total_thrust(pl.vel[0].copy(), v_cmd)
        self.force_sp.cmd = type(self.force_sp.cmd)("thrust", np.asarray(force_enu_n, float), self.force_sp.cmd.seq + 1)
        self.force_sp.flying = True
        self.actuate.run(self.t_s)
        pl.step(DT_S, self.motors.cmd.value[None, :], np.zeros((1, 3)))
        self.t_s += DT_S


def test_hover_hold_returns_to_and_holds_the_setpoint_level():
    """From 0.4 m east, 0.3 m south and 0.2 m low of the set-point, tilted 5° and rolling at
    0.2 rad/s, in still air: within 6 s the quad is within 3 cm of the set-point, and from then on
    to 8 s it stays within 3 cm, level within 0.5°, on the heading it started with within 0.5°."""
    setpoint = np.array([0.0, 0.0, 2.0])
    q0 = quat.from_euler_enu(math.radians(5.0), 0.0, math.radians(30.0))
    rig = _ComponentRig((0.4, -0.3, 1.8), q0, (0.2, 0.0, 0.0))
    late = []
    for k in range(800):
        rig.step(setpoint_m=setpoint)
        if k >= 600:
            late.append((np.linalg.norm(rig.plant.pos[0] - setpoint), _tilt_deg(rig.plant.quat[0]),
                         quat.to_euler_enu(tuple(rig.plant.quat[0]))[2]))
    assert max(d for d, _, _ in late) < 0.03
    assert max(t for _, t, _ in late) < 0.5
    assert max(abs(math.degrees(y) - 30.0) for _, _, y in late) < 0.5
    assert rig.motors.cmd.mode == "motors" and all(0.0 < u < 1.0 for u in rig.motors.cmd.value)


def _roll_step(true_attitude: bool):
    """Hover 0.2 s, then a force set-point tilted 10° about body x; the true roll for 1 s."""
    rig = _ComponentRig((0.0, 0.0, 10.0))
    weight = PLANT.mass_kg * GRAVITY_MPS2
    for _ in range(20):
        rig.step(force_enu_n=(0.0, 0.0, weight), true_attitude=true_attitude)
    target = math.radians(10.0)
    times, rolls = [], []
    for k in range(100):
        rig.step(force_enu_n=(0.0, -weight * math.tan(target), weight), true_attitude=true_attitude)
        times.append((k + 1) * DT_S)
        rolls.append(quat.to_euler_enu(tuple(rig.plant.quat[0]))[0])
    return target, times, rolls


def test_ten_degree_roll_step_on_the_plant_meets_rise_time_and_overshoot():
    """A force set-point tilted 10° about body x (roll) from hover, the chain flying the plant with
    its true attitude and rates on the attitude port: the roll's 10–90 % rise is 0.12–0.25 s, its
    overshoot at most 10 %, and from 0.6 s on it is within 3 % of 10°. Why: the attitude loop
    (MC_ROLL_P 6) around the 25 rad/s rate loop is a second-order loop of ω_n = √(6·25) = 12.2 rad/s,
    ζ = 25/(2·12.2) ≈ 1 (a critically damped 10–90 % rise of 3.4/ω_n ≈ 0.27 s), made faster and a
    little oscillatory by the sampled loop, the rate integrator and the rotors' lag
    (tests/test_attitude_control.py measures 0.18 s and 5 % on an ideal model)."""
    target, times, rolls = _roll_step(true_attitude=True)
    t10 = next(t for t, r in zip(times, rolls) if r >= 0.1 * target)
    t90 = next(t for t, r in zip(times, rolls) if r >= 0.9 * target)
    assert 0.12 <= t90 - t10 <= 0.25
    assert max(rolls) / target - 1.0 <= 0.10
    assert all(abs(r / target - 1.0) <= 0.03 for t, r in zip(times, rolls) if t >= 0.6)


def test_roll_step_with_the_estimator_rises_alike_and_then_drifts_with_the_acceleration():
    """The same step with the complementary filter's estimate on the port and no navigation solution
    (so no acceleration compensation, ATT_ACC_COMP's GPS-aided acceleration) rises as fast
    (0.12–0.25 s), but while the vehicle accelerates sideways the accelerometer reads the thrust axis
    as up, so the estimate lags the true tilt and the true roll creeps past the set-point: after 1 s
    it is 10–30 % over. This is what the compensation is for (the mission test flies with it)."""
    target, times, rolls = _roll_step(true_attitude=False)
    t10 = next(t for t, r in zip(times, rolls) if r >= 0.1 * target)
    t90 = next(t for t, r in zip(times, rolls) if r >= 0.9 * target)
    assert 0.12 <= t90 - t10 <= 0.25
    assert 0.10 <= rolls[-1] / target - 1.0 <= 0.30


def test_mixer_under_saturation_keeps_roll_pitch_and_gives_up_yaw():
    """Hover collective with a full roll demand and a full yaw demand: the commands stay in [0, 1],
    the roll torque is allocated in full and the yaw torque is what is cut (PX4's priorities)."""
    mixer = QuadMixer(QuadGeometry.from_params(ParamStore()))
    out = mixer.mix(MixerInput(PLANT.mass_kg * GRAVITY_MPS2, (0.8, 0.0, 1.0)))
    assert all(0.0 <= u <= 1.0 for u in out.commands)
    assert out.torque_norm[0] == pytest.approx(0.8, rel=1e-12) and not out.roll_pitch_limited
    assert out.yaw_limited and out.torque_norm[2] < 0.5


def test_motors_are_off_until_the_force_setpoint_flies():
    """Before the force set-point is a flight command (on the ground, disarmed), quad actuate writes
    four zero motor commands with the force set-point's sequence."""
    p = ParamStore()
    attitude, force_sp, motors = AttitudePort(), ActuatorPort(), ActuatorPort()
    actuate = QuadActuate(p, force_sp, attitude, motors)
    force_sp.cmd = type(force_sp.cmd)("thrust", np.zeros(3), 7)
    actuate.run(0.0)
    assert motors.cmd.mode == "motors" and list(motors.cmd.value) == [0.0] * 4 and motors.cmd.seq == 7
    assert not motors.flying


# --------------------------------------------------------------------- the whole flight software

def _fly(sw, plant, sensors, t_end_s, commands=None, until=None):
    """Tick the flight software and the plant (ground on) at 100 Hz; returns the trace
    (t, state, true pos, tilt, motors) and stops early when ``until(out)`` holds."""
    trace = []
    k0 = round(sensors.k)
    for k in range(k0, round(t_end_s / DT_S)):
        t = k * DT_S
        cmds = tuple((commands or {}).get(k, ()))
        out = sw.tick(FswInputs(t, sensors=sensors.frames(t), commands=cmds))
        plant.step(DT_S, np.asarray(out.actuator.value)[None, :], np.zeros((1, 3)))
        trace.append((t, out.telemetry.state, plant.pos[0].copy(), _tilt_deg(plant.quat[0]), out))
        if until is not None and until(out):
            break
    return trace


def test_launched_quad_takes_off_to_three_metres_and_lands():
    """The launched flight software (airframe quad_x) on the plant: armed and told to take off to
    MIS_TAKEOFF_ALT = 3 m, it climbs to 3 m ± 0.3 m within 8 s, tilted under 5°, drifting under
    0.2 m sideways; told to land, it comes down and the land detector ends the flight (a touchdown
    under 1 m/s, no crash), motors off after. Telemetry carries the attitude, the rates and the
    four motor outputs."""
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((0.0, 0.0, 3.0),), airframe="quad_x"),
                {"MIS_TAKEOFF_ALT": 3.0})
    plant = RigidBodyPlant(np.zeros((1, 3)), np.zeros((1, 3)), PLANT, ground=True)
    sensors = _Sensors(plant)
    trace = _fly(sw, plant, sensors, 2.0)                          # the estimators settle on the ground
    trace += _fly(sw, plant, sensors, 2.5, {sensors.k: [Command("arm", 1)], sensors.k + 5: [Command("takeoff", 2)]})
    climb = _fly(sw, plant, sensors, 10.5)
    alt = [pos[2] for _, _, pos, _, _ in climb]
    assert max(alt) == pytest.approx(3.0, abs=0.3)
    assert max(t for _, _, _, t, _ in climb) < 5.0
    assert max(math.hypot(pos[0], pos[1]) for _, _, pos, _, _ in climb) < 0.2
    out = climb[-1][4]
    assert out.actuator.mode == "motors" and len(out.telemetry.motor_outputs) == 4
    assert _tilt_deg(out.telemetry.attitude_q) < 2.0 and len(out.telemetry.body_rates_rps) == 3
    descent = _fly(sw, plant, sensors, 30.0, {sensors.k: [Command("land", 3)]},
                   until=lambda o: any(e.kind == "touchdown" for e in o.events))
    touchdown = [e for e in descent[-1][4].events if e.kind == "touchdown"]
    assert touchdown, "no touchdown within 20 s of LAND"
    assert not plant.wrecked[0]
    vz = [abs(b[2][2] - a[2][2]) / DT_S for a, b in zip(descent, descent[1:]) if b[2][2] < 0.2]
    assert max(vz, default=0.0) < 1.0
    after = _fly(sw, plant, sensors, sensors.k * DT_S + 0.5)
    assert list(after[-1][4].actuator.value) == [0.0] * 4


def test_navigator_rotates_the_specific_force_with_the_attitude_estimate():
    """A quad at rest tilted 20° (roll) reads (0, g·sin 20°, g·cos 20°) in its body frame. The
    launched quad's navigator rotates it into ENU with the attitude estimate, so its velocity stays
    at rest (under 1 cm/s after 2 s of IMU and baro alone); taken as ENU (the point mass's rule) the
    same samples would integrate g·sin 20° = 3.4 m/s² sideways, 6.7 m/s in 2 s."""
    tilt = math.radians(20.0)
    q = quat.from_euler_enu(tilt, 0.0, 0.0)
    f_body = quat.rotate_inverse(q, (0.0, 0.0, GRAVITY_MPS2))
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((0.0, 0.0, 3.0),), airframe="quad_x"))
    fix = GpsFix(1, 0.0, 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 3, 12, 0.5, 0.8, 0.1)
    for k in range(201):
        t = k * DT_S
        frames = SensorFrames(imu=(ImuSample(1, t, k, f_body, (0.0, 0.0, 0.0)),),
                              gps=(fix,) if k == 0 else (), baro=(BaroSample(1, t, k, 0.0),),
                              mag=(MagSample(1, t, k, _mag_body(q)),))
        out = sw.tick(FswInputs(t, sensors=frames))
    assert quat.angle_between(out.telemetry.attitude_q, q) < math.radians(0.1)
    assert np.linalg.norm(out.telemetry.nav_vel_mps) < 0.01
    assert GRAVITY_MPS2 * math.sin(tilt) * 2.0 > 6.5      # what the unrotated samples would give


def test_launched_quad_flies_a_mission_leg_home_and_lands():
    """Mission start to (8, 4, 3) m: takeoff to 3 m, the leg (tilting up to the 45° MPC_TILTMAX_AIR
    on the return), RTL at RTL_RETURN_ALT 4 m and a landing at home. The waypoint is reached within
    NAV_ACC_RAD; throughout, the navigation solution is within 0.1 m of the truth and the estimated
    tilt within 3° of it (measured 1.3° at the 45° manoeuvres, with ATT_ACC_COMP; without it 3.7°, and
    the GPS velocity innovations then fail in the return: NIS_GPS_VEL, SAFE_MODE); no fault; the
    vehicle touches down within 0.5 m of home, under 1 m/s."""
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((8.0, 4.0, 3.0),), airframe="quad_x"),
                {"MIS_TAKEOFF_ALT": 3.0, "RTL_RETURN_ALT": 4.0})
    plant = RigidBodyPlant(np.zeros((1, 3)), np.zeros((1, 3)), PLANT, ground=True)
    sensors = _Sensors(plant)
    _fly(sw, plant, sensors, 2.0)
    trace = _fly(sw, plant, sensors, 40.0, {sensors.k: [Command("arm", 1)], sensors.k + 5: [Command("mission_start", 2)]},
                 until=lambda o: any(e.kind == "touchdown" for e in o.events))
    assert any(e.kind == "touchdown" for e in trace[-1][4].events), "no touchdown within 38 s"
    waypoint = np.array([8.0, 4.0, 3.0])
    assert min(np.linalg.norm(pos - waypoint) for _, _, pos, _, _ in trace) < sw.params["NAV_ACC_RAD"]
    assert max(np.linalg.norm(o.telemetry.nav_pos_m - pos) for _, _, pos, _, o in trace) < 0.1
    assert max(abs(_tilt_deg(o.telemetry.attitude_q) - tilt) for _, _, _, tilt, o in trace) < 3.0
    assert all(o.telemetry.primary_fault is None for *_, o in trace)
    assert {"CRUISE", "RETURN_TO_HOME", "LAND"} <= {state for _, state, *_ in trace}
    assert math.hypot(*plant.pos[0][:2]) < 0.5 and not plant.wrecked[0]
    landing = trace[next(i for i, (_, state, *_) in enumerate(trace) if state == "LAND"):]
    vz = [abs(b[2][2] - a[2][2]) / DT_S for a, b in zip(landing, landing[1:]) if b[2][2] < 0.2]
    assert max(vz, default=0.0) < 1.0


def test_motor_commands_carry_actuate_freshness_and_stop_advancing_when_the_100hz_group_hangs():
    """The launched quad's motor command has actuate's sequence: one more every tick, and the same
    one while rg_100hz is hung (so the ESC failsafe sees a hung flight software as for the point mass)."""
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((0.0, 0.0, 3.0),), airframe="quad_x"))
    plant = RigidBodyPlant(np.zeros((1, 3)), np.zeros((1, 3)), PLANT, ground=True)
    sensors = _Sensors(plant)
    seqs = [sw.tick(FswInputs(k * DT_S, sensors=sensors.frames(k * DT_S))).actuator.seq for k in range(5)]
    assert seqs == [1, 2, 3, 4, 5]
    sw.hang_rate_group(100, True)
    hung = [sw.tick(FswInputs(k * DT_S, sensors=sensors.frames(k * DT_S))).actuator for k in range(5, 8)]
    assert [cmd.seq for cmd in hung] == [5, 5, 5] and all(cmd.mode == "motors" for cmd in hung)


def test_tilt_limit_watches_the_estimated_attitude_on_the_quad():
    """On the quad, FDIR's tilt_deg is the estimated body z axis's angle from world up (30° for a 30°
    roll estimate), not the commanded thrust's (the quad's command is four motor speeds)."""
    from fsw.fsm import State
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((0.0, 0.0, 3.0),), airframe="quad_x"))
    plant = RigidBodyPlant(np.array([[0.0, 0.0, 5.0]]), np.zeros((1, 3)), PLANT, ground=False)
    sensors = _Sensors(plant)
    sw.tick(FswInputs(0.0, sensors=sensors.frames(0.0)))
    sw.phase.state, sw.land.landed = State.CRUISE, False
    sw.attitude.estimate = AttitudeEstimate(quat.from_euler_enu(math.radians(30.0), 0.0, 1.0), (0.0, 0.0, 0.0),
                                            (0.0, 0.0, 0.0), 0.0, 0.0, None, None)
    assert sw.limit_values.values()["tilt_deg"] == pytest.approx(30.0, abs=1e-9)
