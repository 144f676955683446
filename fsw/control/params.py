"""The 6-DOF control chain's parameters (declared here, gathered into :mod:`fsw.params` at integration).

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

MPC_TILTMAX_AIR, used by the thrust and attitude mapping, is already declared in fsw.params;
MPC_THR_MIN (PX4's name and default) is the least collective the mapping commands in flight.

Why the gains differ from PX4's defaults. PX4 runs its rate loop at 400 Hz–1 kHz; here it runs at
the 100 Hz base tick, and the vehicle's motors lag with τ_m ≈ 0.03 s. The rate loop is designed
as a first-order loop. Per axis, b = τ_max/I is the angular acceleration per unit normalised
torque (τ_max,roll = 2·CA_ROTOR_PY·CA_ROTOR_CT = 1.30 N·m and I_xx = 4.7e-3 kg·m² for the default
quad: b = 277 rad/s²). With D = P·τ_m, D acting on the measured rate, the motor pole is cancelled
in the feedback path and the closed loop has one pole at −1/τ_m and one at −ω_c. Under the
zero-order hold of a loop sampled every dt, that pole is at z = 1 − P·b·dt, so the design is
P = (1 − e^(−ω_c·dt)) / (b·dt): ω_c = 25 rad/s (ω_c·dt = 0.25, well inside the sampled loop's
reach, and slower than the motors' 33 rad/s) gives P = 0.080, D = 0.0024. (The continuous
formula P = ω_c/b would make the sampled loop 17 % faster than designed;
tests/test_attitude_control.py measures the pole.) I = 0.2 (PX4's default) puts the PI zero at
I/P = 2.5 rad/s, a decade below ω_c. The angle gain 6.0 rad/s per rad (PX4's current yaml: 4.0;
older releases: 6.5) then gives a 10° roll step a 10–90 % rise of 0.18 s and a 5 % overshoot on
the test's 250-class model. Yaw keeps PX4's rate gains: b_yaw = 2·CA_ROTOR_KM·CA_ROTOR_CT/I_zz =
32 rad/s² gives a 6.6 rad/s yaw rate loop, and the net small-error yaw angle gain is
MC_YAW_P = 2.8 (ζ ≈ 0.8).

The inertia these gains assume, I = diag(4.7e-3, 4.7e-3, 9.1e-3) kg·m², is the AscTec
Hummingbird's (RotorPy hummingbird_params: 3.65e-3, 3.68e-3, 7.03e-3 at 0.5 kg, 0.17 m arms)
scaled by m·L² to 1.2 kg and 0.125 m; it is not a parameter (the controller needs only b, through
its gains): a plant with another inertia changes ω_c in proportion to 1/I.

The vehicle numbers (the flight software's belief about the quad, to be matched with the
simulator's plant at integration): a 1.2 kg 250-class quad (250 mm motor-to-motor diagonal, so
each motor 0.125 m from the centre, 0.0884 m from each axis), thrust-to-weight 2.5 (real
250-class figures are 2–4, PX4 SIH uses 2): 4 × 7.36 N = 29.4 N against 11.8 N of weight.
CA_ROTOR_KM 0.02 m is the reaction torque per newton of thrust, k_m/k_f, of RotorPy's PX4-SIH
vehicle (1e-7 / 5e-6); PX4's own default 0.05 is for larger, slower props. MOT_W_MAX 2800 rad/s
(26 700 rpm: a 2300 KV motor on a loaded 4S pack) gives k_f = CT/ω_max² = 9.4e-7 N/(rad/s)².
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
    ParamDef("MC_ROLLRATE_P", 0.08, "1/(rad/s)", 0.0, 0.5, "Roll rate P gain (normalised torque per rad/s)"),
    ParamDef("MC_ROLLRATE_I", 0.2, "1/rad", 0.0, 10.0, "Roll rate I gain (normalised torque per rad)"),
    ParamDef("MC_ROLLRATE_D", 0.0024, "s/rad", 0.0, 0.01, "Roll rate D gain on the measured rate (per rad/s²)"),
    ParamDef("MC_RR_INT_LIM", 0.3, "-", 0.0, 1.0, "Roll rate integrator limit (normalised torque)"),
    ParamDef("MC_PITCHRATE_P", 0.08, "1/(rad/s)", 0.0, 0.6, "Pitch rate P gain (normalised torque per rad/s)"),
    ParamDef("MC_PITCHRATE_I", 0.2, "1/rad", 0.0, 10.0, "Pitch rate I gain (normalised torque per rad)"),
    ParamDef("MC_PITCHRATE_D", 0.0024, "s/rad", 0.0, 0.01, "Pitch rate D gain on the measured rate (per rad/s²)"),
    ParamDef("MC_PR_INT_LIM", 0.3, "-", 0.0, 1.0, "Pitch rate integrator limit (normalised torque)"),
    ParamDef("MC_YAWRATE_P", 0.2, "1/(rad/s)", 0.0, 0.6, "Yaw rate P gain (normalised torque per rad/s)"),
    ParamDef("MC_YAWRATE_I", 0.1, "1/rad", 0.0, 10.0, "Yaw rate I gain (normalised torque per rad)"),
    ParamDef("MC_YAWRATE_D", 0.0, "s/rad", 0.0, 0.01, "Yaw rate D gain on the measured rate (per rad/s²)"),
    ParamDef("MC_YR_INT_LIM", 0.3, "-", 0.0, 1.0, "Yaw rate integrator limit (normalised torque)"),
    # Control allocation (PX4 control_allocator), X quad.
    ParamDef("MC_AIRMODE", 0, "-", 0, 1,
             "0: collective may only drop to keep roll/pitch; 1: it may also rise (roll/pitch airmode)",
             integer=True),
    ParamDef("THR_MDL_FAC", 1.0, "-", 0.0, 1.0,
             "Thrust model: thrust fraction = (1-f)*u + f*u^2 of motor command u (1: u is rotor speed)"),
    ParamDef("CA_ROTOR_PX", 0.0884, "m", 0.01, 2.0, "Each rotor's distance from the body y axis (|x|)"),
    ParamDef("CA_ROTOR_PY", 0.0884, "m", 0.01, 2.0, "Each rotor's distance from the body x axis (|y|)"),
    ParamDef("CA_ROTOR_CT", 7.36, "N", 0.1, 100.0, "Each rotor's thrust at full command"),
    ParamDef("CA_ROTOR_KM", 0.02, "m", 0.0, 1.0, "Rotor reaction torque per newton of thrust (k_m/k_f)"),
    ParamDef("MOT_W_MAX", 2800.0, "rad/s", 10.0, 10000.0, "Rotor speed at full command (k_f = CT/w_max^2)"),
)
