"""The 6-DOF control chain's parameters (declared here, gathered into :mod:`fsw.params`).

PX4's names where PX4 has the concept:

- attitude loop (mc_att_control): MC_ROLL_P, MC_PITCH_P, MC_YAW_P, MC_YAW_WEIGHT and the rate
  limits MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX (deg/s, as in PX4);
- rate loop (mc_rate_control): MC_*RATE_P/I/D and the integrator limits MC_RR_INT_LIM,
  MC_PR_INT_LIM, MC_YR_INT_LIM. PX4's meaning is kept: the output is a *normalised* torque, 1
  being the axis's full authority (:class:`fsw.control.mixer.QuadGeometry`), per rad/s of rate
  error. PX4's _K (global gain) and _FF (feed-forward) terms are not implemented (K = 1, FF = 0);
- control allocation: MC_AIRMODE (0 disabled, 1 roll/pitch), THR_MDL_FAC, and CA_ROTOR_PX,
  CA_ROTOR_PY, CA_ROTOR_CT, CA_ROTOR_KM: PX4 declares the last four per rotor
  (CA_ROTOR0_PX …); here the X quad is symmetric, so one value serves all four rotors and the
  positions are magnitudes (the signs come from the motor order, see the mixer).

MPC_TILTMAX_AIR, used by the thrust and attitude mapping, is declared in fsw.params (it limits the LQR's
force too);
MPC_THR_MIN (PX4's name and default) is the least collective the mapping commands in flight.

Why the gains differ from PX4's defaults. PX4 runs its rate loop at 400 Hz–1 kHz; here it runs at
the 100 Hz base tick, and the vehicle's motors lag with τ_m = VEH_TAU_MOT = 0.03 s. The rate loop is
designed as a first-order loop. Per axis, b = τ_max/I is the angular acceleration per unit
normalised torque: τ_max,roll = 2·CA_ROTOR_PY·CA_ROTOR_CT = 2·0.08839·5.8784 = 1.039 N·m and
I_xx = VEH_IXX = 5.86e-3 kg·m² give b = 177.3 rad/s². With D = P·τ_m, D acting on the measured
rate, the motor pole is cancelled in the feedback path and the closed loop has one pole at −1/τ_m
(−33 rad/s) and one at −ω_c. Under the zero-order hold of a loop sampled every dt, that pole is at
z = 1 − P·b·dt, so the design is P = (1 − e^(−ω_c·dt)) / (b·dt)
(:func:`fsw.control.attitude.rate_p_for_bandwidth`): ω_c = 25 rad/s (ω_c·dt = 0.25, well inside the
sampled loop's reach, and slower than the motors' 33 rad/s) gives P = 0.1247 → MC_ROLLRATE_P 0.125,
D = 0.00375 (the sampled pole then sits at z = 0.778, −25.1 rad/s). (The continuous formula
P = ω_c/b would make the sampled loop 17 % faster than designed; tests/test_attitude_control.py
measures the pole.) I = 0.31 puts the PI zero at I/P = 2.5 rad/s, a decade below ω_c (PX4's
ratio). The angle gain 6.0 rad/s per rad (PX4's current yaml: 4.0; older releases: 6.5) then makes
the attitude loop a second-order one of ω_n = √(6·25) = 12.2 rad/s and ζ ≈ 1, which gives a 10°
roll step a 10–90 % rise near 0.18 s and a few percent of overshoot (the rate integrator's). The
rotors' angular damping VEH_ANG_DAMP (k_ω/I = 1.0 1/s) is 4 % of ω_c and is left to the
integrator. Yaw: b_yaw = 2·CA_ROTOR_KM·CA_ROTOR_CT/I_zz = 2·0.011011·5.8784/7.03e-3 = 18.4 rad/s²;
MC_YAWRATE_P = rate_p_for_bandwidth(6.6 rad/s, 18.4) = 0.347 → 0.35 keeps the 6.6 rad/s yaw rate
loop of PX4's default gains on a stiffer-yaw quad (z = 0.936), MC_YAWRATE_I 0.17 its PI zero at
0.5 rad/s, and the net small-error yaw angle gain MC_YAW_P = 2.8 gives ζ ≈ 0.8.

The vehicle model (the flight software's belief about the quad; tests/test_quad_fsw.py checks that
every default equals the simulator's plant, simhost.dynamics.quadx.QuadParams, which fsw never
imports): VEH_MASS 1.2 kg and VEH_DRAG 0.15 N·s/m (fsw.params, shared with the point mass), a 250
mm motor-to-motor diagonal (each motor 0.125 m from the centre, CA_ROTOR_PX = CA_ROTOR_PY = 0.08839
m from each axis), k_f = 8.9e-7 N/(rad/s)² at MOT_W_MAX = 2570 rad/s, so CA_ROTOR_CT = k_f·ω_max²
= 5.8784 N per rotor (thrust-to-weight 4·5.8784/11.77 = 2.0, PX4 SIH's), CA_ROTOR_KM = k_m/k_f =
9.8e-9/8.9e-7 = 0.011011 m, inertia VEH_IXX = VEH_IYY = 5.86e-3 and VEH_IZZ = 7.03e-3 kg·m², motor
time constant VEH_TAU_MOT 0.03 s and angular damping VEH_ANG_DAMP 5.9e-3 N·m·s/rad. The last five
enter no control law directly (the gains above are designed from them); the quad's actuation
component reports, from them and the current gains, the rate loops' sampled bandwidth
(``fsw.control.quad_actuate.QuadActuate.rate_bandwidth_rps``), so that an operator who changes
a gain or the model sees what loop it gives.
"""
from __future__ import annotations

from fsw.paramdef import ParamDef

PARAMS: tuple[ParamDef, ...] = (
    # Thrust and attitude mapping (with MPC_TILTMAX_AIR from fsw.params).
    ParamDef("MPC_THR_MIN", 0.12, "-", 0.05, 0.5,
             "Least collective thrust in flight, as a fraction of 4*CA_ROTOR_CT (keeps attitude authority)"),
    # Attitude loop (PX4 mc_att_control).
    ParamDef("MC_ROLL_P", 6.0, "1/s", 0.0, 12.0, "Roll angle gain: rate set-point (rad/s) per rad of error"),
    ParamDef("MC_PITCH_P", 6.0, "1/s", 0.0, 12.0, "Pitch angle gain: rate set-point (rad/s) per rad of error"),
    ParamDef("MC_YAW_P", 2.8, "1/s", 0.0, 5.0, "Yaw angle gain: rate set-point (rad/s) per rad of error"),
    ParamDef("MC_YAW_WEIGHT", 0.4, "-", 0.0, 1.0,
             "Fraction of the yaw error kept in the reduced attitude error (roll/pitch first)"),
    ParamDef("MC_ROLLRATE_MAX", 220.0, "deg/s", 0.0, 1800.0, "Largest roll rate set-point"),
    ParamDef("MC_PITCHRATE_MAX", 220.0, "deg/s", 0.0, 1800.0, "Largest pitch rate set-point"),
    ParamDef("MC_YAWRATE_MAX", 200.0, "deg/s", 0.0, 1800.0, "Largest yaw rate set-point"),
    # Rate loop (PX4 mc_rate_control); outputs are normalised torques.
    ParamDef("MC_ROLLRATE_P", 0.125, "1/(rad/s)", 0.0, 0.5, "Roll rate P gain (normalised torque per rad/s)"),
    ParamDef("MC_ROLLRATE_I", 0.31, "1/rad", 0.0, 10.0, "Roll rate I gain (normalised torque per rad)"),
    ParamDef("MC_ROLLRATE_D", 0.00375, "s/rad", 0.0, 0.01, "Roll rate D gain on the measured rate (per rad/s²)"),
    ParamDef("MC_RR_INT_LIM", 0.3, "-", 0.0, 1.0, "Roll rate integrator limit (normalised torque)"),
    ParamDef("MC_PITCHRATE_P", 0.125, "1/(rad/s)", 0.0, 0.6, "Pitch rate P gain (normalised torque per rad/s)"),
    ParamDef("MC_PITCHRATE_I", 0.31, "1/rad", 0.0, 10.0, "Pitch rate I gain (normalised torque per rad)"),
    ParamDef("MC_PITCHRATE_D", 0.00375, "s/rad", 0.0, 0.01, "Pitch rate D gain on the measured rate (per rad/s²)"),
    ParamDef("MC_PR_INT_LIM", 0.3, "-", 0.0, 1.0, "Pitch rate integrator limit (normalised torque)"),
    ParamDef("MC_YAWRATE_P", 0.35, "1/(rad/s)", 0.0, 0.6, "Yaw rate P gain (normalised torque per rad/s)"),
    ParamDef("MC_YAWRATE_I", 0.17, "1/rad", 0.0, 10.0, "Yaw rate I gain (normalised torque per rad)"),
    ParamDef("MC_YAWRATE_D", 0.0, "s/rad", 0.0, 0.01, "Yaw rate D gain on the measured rate (per rad/s²)"),
    ParamDef("MC_YR_INT_LIM", 0.3, "-", 0.0, 1.0, "Yaw rate integrator limit (normalised torque)"),
    # Control allocation (PX4 control_allocator), X quad.
    ParamDef("MC_AIRMODE", 0, "-", 0, 1,
             "0: collective may only drop to keep roll/pitch; 1: it may also rise (roll/pitch airmode)",
             integer=True),
    ParamDef("THR_MDL_FAC", 1.0, "-", 0.0, 1.0,
             "Thrust model: thrust fraction = (1-f)*u + f*u^2 of motor command u (1: u is rotor speed)"),
    ParamDef("CA_ROTOR_PX", 0.08839, "m", 0.01, 2.0, "Each rotor's distance from the body y axis (|x|)"),
    ParamDef("CA_ROTOR_PY", 0.08839, "m", 0.01, 2.0, "Each rotor's distance from the body x axis (|y|)"),
    ParamDef("CA_ROTOR_CT", 5.8784, "N", 0.1, 100.0, "Each rotor's thrust at full command"),
    ParamDef("CA_ROTOR_KM", 0.011011, "m", 0.0, 1.0, "Rotor reaction torque per newton of thrust (k_m/k_f)"),
    ParamDef("MOT_W_MAX", 2570.0, "rad/s", 10.0, 10000.0, "Rotor speed at full command (k_f = CT/w_max^2)"),
    # The rest of the vehicle model the gains are designed from (see the module docstring).
    ParamDef("VEH_IXX", 5.86e-3, "kg m^2", 1e-5, 10.0, "Roll moment of inertia (rate-loop design model)"),
    ParamDef("VEH_IYY", 5.86e-3, "kg m^2", 1e-5, 10.0, "Pitch moment of inertia (rate-loop design model)"),
    ParamDef("VEH_IZZ", 7.03e-3, "kg m^2", 1e-5, 10.0, "Yaw moment of inertia (rate-loop design model)"),
    ParamDef("VEH_TAU_MOT", 0.03, "s", 0.001, 1.0, "Motor (rotor speed) time constant (rate-loop design model)"),
    ParamDef("VEH_ANG_DAMP", 5.9e-3, "N m s/rad", 0.0, 1.0, "Rotor angular damping per axis (design model)"),
)
