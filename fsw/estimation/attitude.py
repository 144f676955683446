"""Attitude estimation: a Mahony-style complementary filter with gyro-bias estimate (PX4's
attitude_estimator_q), in plain floats, with innovations and their covariances for FDIR.

Inputs per 100 Hz tick (body FLU): gyro ω_m (rad/s), accelerometer specific force f (m/s², +g up
at rest), optionally a magnetometer vector m (any unit) and the kinematic acceleration a (ENU,
m/s², e.g. from the navigation filter: PX4's ATT_ACC_COMP). Attitude q follows
:mod:`fsw.quaternion` (w, x, y, z; body FLU → world ENU; yaw 0 = east, counter-clockwise).

Each tick:

1. propagate q̂ ← q̂ ⊗ exp((ω_m − b̂)·dt);
2. innovations against the propagated q̂ (it has seen the gyro up to now and the other sensors
   only up to the last tick, so its error is independent of this tick's sensor noise):
   - accel: u = f/|f| against the predicted direction v = q̂*·(a + g·ẑ)/|a + g·ẑ| (world up in
     body when a = 0); the residual r_a = u × v (body, rad for small errors, perpendicular to v:
     2 dof). Fused only when | |f| − |a + g·ẑ| | ≤ ATT_ACC_GATE: a multicopter's accelerometer
     sees mostly thrust, so an unmodelled manoeuvre would pull the estimate toward level.
   - mag heading: magnetic east measured in body, m × up (up: the accelerometer's direction
     when it is fused, so that a tilt error of the estimate does not leak the field's vertical
     part into the heading), rotated into ENU with q̂, against the reference magnetic east
     (cos D, −sin D, 0), D = ATT_MAG_DECL east of north: r_m = the angle from the measured to
     the reference east about world up (rad, 1 dof). It corrects about world up only, so a
     disturbed magnetometer never tilts the estimate;
3. correction c = ATT_W_ACC·r_a + ATT_W_MAG·r_m·(world up in body); q̂ ← q̂ ⊗ exp(c·dt) and
   b̂ ← b̂ − ATT_W_GYRO_BIAS·c·dt, clipped to ±ATT_BIAS_MAX.

Gains. Per channel the error dynamics are ë + k·ė + k_b·k·e = 0 (k = ATT_W_ACC or ATT_W_MAG,
k_b = ATT_W_GYRO_BIAS), damping ζ = ½·√(k/k_b). PX4's defaults (0.2, 0.1, 0.1) give ζ = 0.71 for
tilt and 0.5 for heading, and ring for a minute after a large error; 0.4, 0.4, 0.05 give
ζ = 1.41 (poles −0.34 and −0.06 1/s): a 30° error is under 1° in 8 s, a gyro bias is learnt to 5 %
in about 55 s. The bias is not learnt while an innovation exceeds ATT_BIAS_GATE (a large error is
an attitude error, not a bias, and learning from it winds the bias estimate up). A larger
ATT_W_ACC follows the accelerometer faster, and with it any unmodelled acceleration: give the
kinematic acceleration (``accel_enu_mps2``) in flight.

Innovation covariances. The filter is not a Kalman filter, but it is linear in its errors for
small angles, so the variance of its prediction error follows exactly from its gains. Per channel
(tilt: both horizontal axes alike; heading: about world up) the error e of the estimate and β of
the bias estimate evolve, with k the fusion weight, k_b = ATT_W_GYRO_BIAS, n the sensor's
angular noise (var σ_n²) and w the gyro's white noise (per sample var σ_w²), as

    e' = (1 − k·dt)·e + dt·β + k·dt·n + dt·w,     β' = β − k_b·k·dt·e + k_b·k·dt·n

so their 2×2 covariance P propagates as P' = A·P·Aᵀ + Q (k = 0 on a tick the sensor is not
fused) and the innovation, n − e, has variance S = σ_n² + P_ee. σ_n for the accelerometer is
σ_f/|f_ref| per tangent axis (σ_f = ATT_ACC_NOISE·√(1/dt), its per-sample σ); for the heading
σ_n² = ATT_MAG_NOISE²·|m|²/|m_h|² + (σ_f/|f|)²·|m_v|²/|m_h|² (the field's noise relative to its
magnitude, over its horizontal part, and the accelerometer's tilt noise turning m × up).
NIS = |r_a|²/S_a (χ², 2 dof) and r_m²/S_m (1 dof) are what the KalmanDetector takes. Unmodelled
accelerations and magnetic disturbances are outside this model and show as a raised NIS.

FDIR should take the NIS only of innovations that were fused (``fused``): a refused accelerometer
frame is one the gate judged to be a manoeuvre, not noise.

Heading test (``AttitudeEstimate.heading_test``, what FDIR's Kalman detector takes). The innovations above
are what the filter corrects with, and they are not χ² in flight: the accelerometer's direction carries
the GPS-aided acceleration compensation's error (a difference of the navigation velocity, which steps at
each 10 Hz GPS fusion), and the heading innovation inherits it through the measured up (measured on
mission_6dof seeds 1–3: mean NIS 25–160 per degree of freedom in 5-s bins). The heading test is the same
heading comparison with the *predicted* up (the propagated q̂, which has seen the gyro up to now and the
other sensors only up to the last tick): its error is the prediction's heading error, the prediction's
tilt error times the field's vertical-to-horizontal ratio, the field's noise, and the magnetometer's
calibration residual, which no white-noise model has (a hard-iron offset fixed in the body, turning with
the heading: the simulated σ_b 0.005 gauss over the 0.2155 gauss horizontal field is 0.023 rad), so

    S_test = σ_mag²·|m|²/|m_h|² + P_heading + P_tilt·(|m|²/|m_h|² − 1) + ATT_HDG_INN_SD²

with the covariances of the prediction (before this tick's corrections). The test pauses while the
body turns faster than ``HEADING_TEST_MAX_RATE_RPS`` (1 rad/s), where that model does not hold, and for
``HEADING_TEST_HOLD_S`` (2.5 s, the tilt's time constant 1/ATT_W_ACC) after, while the tilt error such a rotation
leaves decays. Measured on mission_6dof at
10 Hz (one test in five magnetometer frames), the mean NIS before touchdown is 1.0–1.1 with a 0.015 rad
floor and 0.5–0.6 with the default 0.025 rad; over seeds 1–20 the largest windowed sum is 0.68 of the
detector's threshold (seed 16, in the take-off's first seconds), beside 0.52–0.66 on the navigation
channels. The accelerometer's tilt has no such test: its direction is only known to the compensation's error.

Initial state: given (``q0`` with its 1-σ tilt and heading errors), or, by default, from the
first accelerometer and magnetometer frames (TRIAD: up from f, east from m × up).

Interface: ``AttitudeEstimator(config, q0=None)``; ``step(gyro_rps, accel_mps2, mag=None,
accel_enu_mps2=None) -> AttitudeEstimate``; ``AttitudeEstimate.rotation_body_to_enu`` and
``specific_force_enu(f)`` for the navigation filter. ``PARAMS``: the ATT_* declarations (launch-only,
gathered into fsw.params). The per-tick outputs are slotted, not frozen,
dataclasses (read-only by convention: frozen ones cost about 2 µs more each at 100 Hz).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

from fsw import quaternion as quat
from fsw.interface import GRAVITY_MPS2
from fsw.paramdef import ParamDef
from fsw.quaternion import Quat, Vec3


# The heading test pauses while the body turns faster than this (rad/s, about 57°/s): its error model is the
# filter's linear small-error dynamics with white gyro noise, while a fast, changing rotation adds the
# strapdown integration's own error (the rate is held over each tick: ½·|ω̇|·dt² a tick; measured on a quad
# wobbling at 250°/s on a half-thrust propeller, a 6° heading prediction error with a healthy magnetometer).
HEADING_TEST_MAX_RATE_RPS = 1.0
# ... and for this long after (s): a fast rotation leaves a tilt error the linear model does not know of (the
# accelerometer's direction during it is neither gravity nor the compensated thrust), which the accelerometer
# correction removes with its time constant 1/ATT_W_ACC (2.5 s); meanwhile the field's vertical part turns it
# into heading, twice over at this inclination. Measured: mission_6dof with a half-thrust propeller
# (motor:wrong:1@30, seed 3) wobbling in yaw at up to 1 rad/s: heading residuals of 4-6 degrees in the 0.1 s after
# each pause, NIS_MAG_HDG raised 36.6 s after the damage with a healthy magnetometer.
HEADING_TEST_HOLD_S = 2.5

_PARAMS: tuple[ParamDef, ...] = (
    ParamDef("ATT_W_ACC", 0.4, "1/s", 0.0, 1.0, "Complementary filter accelerometer weight (PX4)"),
    ParamDef("ATT_W_MAG", 0.4, "1/s", 0.0, 1.0, "Complementary filter magnetometer heading weight (PX4)"),
    ParamDef("ATT_W_GYRO_BIAS", 0.05, "1/s", 0.0, 1.0, "Complementary filter gyro bias weight (PX4)"),
    ParamDef("ATT_BIAS_MAX", 0.05, "rad/s", 0.0, 2.0, "Gyro bias estimate limit per axis (PX4)"),
    ParamDef("ATT_MAG_DECL", 0.0, "deg", -180.0, 180.0, "Magnetic declination, east of true north positive (PX4)"),
    ParamDef("ATT_MAG_INCL", 63.0, "deg", -90.0, 90.0, "Magnetic inclination, down positive (63 deg: Zurich)"),
    ParamDef("ATT_ACC_NOISE", 400e-6 * GRAVITY_MPS2, "m/s^2/sqrt(Hz)", 1e-5, 1.0,
             "Accelerometer white-noise density assumed by the innovation covariance"),
    ParamDef("ATT_GYR_NOISE", math.radians(0.005), "rad/s/sqrt(Hz)", 1e-7, 0.1,
             "Gyroscope white-noise density assumed by the innovation covariance"),
    ParamDef("ATT_MAG_NOISE", 0.005, "-", 1e-5, 1.0, "Magnetometer per-axis noise over the field magnitude"),
    ParamDef("ATT_ACC_GATE", 2.0, "m/s^2", 0.1, 20.0,
             "Largest | |f| - |a + g| | at which the accelerometer is fused"),
    ParamDef("ATT_BIAS_GATE", 10.0, "deg", 0.1, 90.0,
             "Tilt or heading innovation beyond which the gyro bias is not learnt"),
    ParamDef("ATT_BIAS_SD0", 0.003, "rad/s", 0.0, 1.0, "Initial 1-sigma of the gyro bias, per axis"),
    ParamDef("ATT_HDG_INN_SD", 0.025, "rad", 0.0, 1.0,
             "Heading test: 1-sigma of the magnetometer's calibration residual (hard iron over the horizontal field)"),
)
# The estimator takes its settings when it is built (its error covariances and the gate check are
# derived from them then), as the navigator does: each is launch-only (PX4's reboot_required).
PARAMS: tuple[ParamDef, ...] = tuple(replace(p, launch_only=True) for p in _PARAMS)


@dataclass(frozen=True, slots=True)
class AttitudeEstimatorConfig:
    """The ATT_* parameters in SI (angles in rad), and the tick ``dt_s``."""

    w_acc: float = 0.4
    w_mag: float = 0.4
    w_gyro_bias: float = 0.05
    bias_max_rps: float = 0.05
    mag_decl_rad: float = 0.0
    mag_incl_rad: float = math.radians(63.0)
    acc_noise_density: float = 400e-6 * GRAVITY_MPS2
    gyro_noise_density: float = math.radians(0.005)
    mag_noise_rel: float = 0.005
    acc_gate_mps2: float = 2.0
    bias_gate_rad: float = math.radians(10.0)
    bias_sd0_rps: float = 0.003
    heading_test_floor_rad: float = 0.025
    dt_s: float = 0.01

    @classmethod
    def from_params(cls, params: Mapping[str, float], dt_s: float = 0.01) -> AttitudeEstimatorConfig:
        return cls(w_acc=float(params["ATT_W_ACC"]), w_mag=float(params["ATT_W_MAG"]),
                   w_gyro_bias=float(params["ATT_W_GYRO_BIAS"]), bias_max_rps=float(params["ATT_BIAS_MAX"]),
                   mag_decl_rad=math.radians(float(params["ATT_MAG_DECL"])),
                   mag_incl_rad=math.radians(float(params["ATT_MAG_INCL"])),
                   acc_noise_density=float(params["ATT_ACC_NOISE"]),
                   gyro_noise_density=float(params["ATT_GYR_NOISE"]),
                   mag_noise_rel=float(params["ATT_MAG_NOISE"]), acc_gate_mps2=float(params["ATT_ACC_GATE"]),
                   bias_gate_rad=math.radians(float(params["ATT_BIAS_GATE"])),
                   bias_sd0_rps=float(params["ATT_BIAS_SD0"]),
                   heading_test_floor_rad=float(params["ATT_HDG_INN_SD"]), dt_s=dt_s)

    @property
    def mag_field_enu(self) -> Vec3:
        """The reference field's unit vector in ENU (from declination and inclination)."""
        ci = math.cos(self.mag_incl_rad)
        return (ci * math.sin(self.mag_decl_rad), ci * math.cos(self.mag_decl_rad), -math.sin(self.mag_incl_rad))


@dataclass(slots=True)
class AccelInnovation:
    """``residual_rad``: u × v in body FLU (2 dof, perpendicular to the predicted direction);
    ``variance_rad2``: its variance per tangent axis; ``fused``: False when the gate refused it
    (then it is still reported, for the record, but not used)."""

    residual_rad: Vec3
    variance_rad2: float
    fused: bool
    dof: int = 2

    @property
    def residual_norm_rad(self) -> float:
        """sin of the angle between the measured and predicted directions."""
        r = self.residual_rad
        return math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])

    @property
    def nis(self) -> float:
        r = self.residual_rad
        return (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / self.variance_rad2


@dataclass(slots=True)
class HeadingInnovation:
    """``residual_rad``: reference minus measured magnetic heading (rad, about world up);
    ``variance_rad2``: its variance."""

    residual_rad: float
    variance_rad2: float
    fused: bool = True
    dof: int = 1

    @property
    def nis(self) -> float:
        return self.residual_rad * self.residual_rad / self.variance_rad2


@dataclass(slots=True)
class AttitudeEstimate:
    """``q``: attitude (FLU → ENU); ``rate_rps``: bias-corrected body rates (FLU); ``gyro_bias_rps``;
    ``tilt_sd_rad``/``heading_sd_rad``: 1-σ of the estimate's tilt (per axis) and heading errors;
    ``accel``/``mag``: this tick's innovations (None when the sensor gave no frame); ``heading_test``:
    the magnetometer's heading against the prediction, tilt-compensated with the *predicted* up, for
    FDIR (module docstring, "Heading test"; None without a usable magnetometer frame)."""

    q: Quat
    rate_rps: Vec3
    gyro_bias_rps: Vec3
    tilt_sd_rad: float
    heading_sd_rad: float
    accel: AccelInnovation | None
    mag: HeadingInnovation | None
    heading_test: HeadingInnovation | None = None

    @property
    def rotation_body_to_enu(self) -> tuple[Vec3, Vec3, Vec3]:
        """R (rows): v_enu = R·v_flu."""
        return quat.to_dcm(self.q)

    def specific_force_enu(self, accel_flu: Vec3) -> Vec3:
        """A body specific force (FLU, m/s²) in ENU; add (0, 0, −g) for the kinematic acceleration."""
        return quat.rotate(self.q, accel_flu)

    @property
    def euler_enu(self) -> Vec3:
        """(roll, pitch, yaw) rad, see :func:`fsw.quaternion.to_euler_enu`."""
        return quat.to_euler_enu(self.q)


class _ErrorCovariance:
    """The 2×2 covariance of (attitude error e, bias error β) of one channel (module docstring)."""

    __slots__ = ("ee", "eb", "bb", "k_b", "dt", "gyro_var")

    def __init__(self, var_e: float, var_b: float, k_b: float, dt: float, gyro_var: float) -> None:
        self.ee, self.eb, self.bb = var_e, 0.0, var_b
        self.k_b, self.dt, self.gyro_var = k_b, dt, gyro_var

    def propagate(self, k: float, noise_var: float) -> None:
        dt = self.dt
        a, b = 1.0 - k * dt, dt                    # A = [[a, b], [c, 1]]
        c = -self.k_b * k * dt
        ee, eb, bb = self.ee, self.eb, self.bb
        ne, nb = k * dt, self.k_b * k * dt         # the sensor noise's gains into (e, β)
        self.ee = a * a * ee + 2.0 * a * b * eb + b * b * bb + ne * ne * noise_var + dt * dt * self.gyro_var
        self.eb = a * c * ee + (a + b * c) * eb + b * bb + ne * nb * noise_var
        self.bb = c * c * ee + 2.0 * c * eb + bb + nb * nb * noise_var


class AttitudeEstimator:
    """Complementary filter with gyro-bias estimate; one instance per vehicle (module docstring)."""

    def __init__(self, config: AttitudeEstimatorConfig, q0: Quat | None = None,
                 tilt_sd0_rad: float = 0.0, heading_sd0_rad: float = 0.0) -> None:
        """``q0``: initial attitude, or None to take it from the first accel and mag frames;
        ``tilt_sd0_rad``/``heading_sd0_rad``: its 1-σ errors (used only with ``q0``)."""
        c = config
        if c.w_acc > 0.0 and c.bias_max_rps / c.w_acc >= math.sin(c.bias_gate_rad):
            # A bias of ATT_BIAS_MAX holds the tilt error at bias/ATT_W_ACC: beyond the gate it
            # could never be learnt.
            raise ValueError(f"ATT_BIAS_GATE ({math.degrees(c.bias_gate_rad):.1f} deg) must exceed the error "
                             f"ATT_BIAS_MAX/ATT_W_ACC leaves ({math.degrees(c.bias_max_rps / c.w_acc):.1f} deg)")
        self.config = c
        self._q = q0
        self._bias = [0.0, 0.0, 0.0]
        self._spun_s = HEADING_TEST_HOLD_S       # time since the body last turned faster than the test allows
        dt = c.dt_s
        self._acc_var = c.acc_noise_density * c.acc_noise_density / dt     # per-sample σ_f²
        gyro_var = c.gyro_noise_density * c.gyro_noise_density / dt
        bias_var = c.bias_sd0_rps * c.bias_sd0_rps
        self._tilt = _ErrorCovariance(tilt_sd0_rad ** 2, bias_var, c.w_gyro_bias, dt, gyro_var)
        self._heading = _ErrorCovariance(heading_sd0_rad ** 2, bias_var, c.w_gyro_bias, dt, gyro_var)
        self._mag_ref = c.mag_field_enu
        # Magnetic east (field × up), horizontal unit vector in ENU: (cos D, −sin D).
        self._mag_east = (math.cos(c.mag_decl_rad), -math.sin(c.mag_decl_rad))

    @property
    def initialised(self) -> bool:
        return self._q is not None

    def step(self, gyro_rps: Vec3, accel_mps2: Vec3, mag: Vec3 | None = None,
             accel_enu_mps2: Vec3 | None = None) -> AttitudeEstimate:
        c = self.config
        dt = c.dt_s
        b = self._bias
        rate = (gyro_rps[0] - b[0], gyro_rps[1] - b[1], gyro_rps[2] - b[2])
        if self._q is None:
            self._initialise(accel_mps2, mag)
            q = self._q
        else:
            q = quat.mul(self._q, quat.from_rotation_vector(rate[0] * dt, rate[1] * dt, rate[2] * dt))
        if rate[0] * rate[0] + rate[1] * rate[1] + rate[2] * rate[2] > HEADING_TEST_MAX_RATE_RPS ** 2:
            self._spun_s = 0.0
        else:
            self._spun_s += dt
        settled = self._spun_s >= HEADING_TEST_HOLD_S
        test = self._heading_test(q, mag) if mag is not None and settled else None   # before the covariances move on
        acc = self._accel_innovation(q, accel_mps2, accel_enu_mps2)
        hdg = None
        if mag is None:
            self._heading.propagate(0.0, 0.0)      # no heading information this tick
        else:
            hdg = self._heading_innovation(q, mag, self._measured_up(q, acc, accel_mps2, accel_enu_mps2))
        cx = cy = cz = 0.0
        if acc is not None and acc.fused:
            r = acc.residual_rad
            cx, cy, cz = c.w_acc * r[0], c.w_acc * r[1], c.w_acc * r[2]
        if hdg is not None and hdg.fused:
            up = quat.world_z_in_body(q)
            k = c.w_mag * hdg.residual_rad
            cx, cy, cz = cx + k * up[0], cy + k * up[1], cz + k * up[2]
        # The correction is small (|c|·dt ≲ 1e-3 rad): first order, then one normalisation.
        h = 0.5 * dt
        q = quat.normalize(quat.mul(q, (1.0, cx * h, cy * h, cz * h)))
        self._q = q
        # A large error is an attitude error (start-up, a disturbance), not a bias: learning the
        # bias from it would wind the bias estimate up and ring for tens of seconds.
        if (acc is None or acc.residual_norm_rad <= c.bias_gate_rad) and \
                (hdg is None or abs(hdg.residual_rad) <= c.bias_gate_rad):
            self._update_bias(cx, cy, cz)
        return AttitudeEstimate(q, rate, tuple(self._bias), math.sqrt(self._tilt.ee),
                                math.sqrt(self._heading.ee), acc, hdg, test)

    # ------------------------------------------------------------------ innovations

    def _accel_innovation(self, q: Quat, f: Vec3, accel_enu: Vec3 | None) -> AccelInnovation | None:
        c = self.config
        ref = (0.0, 0.0, GRAVITY_MPS2) if accel_enu is None else \
            (accel_enu[0], accel_enu[1], accel_enu[2] + GRAVITY_MPS2)
        ref_norm = math.sqrt(ref[0] * ref[0] + ref[1] * ref[1] + ref[2] * ref[2])
        f_norm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        if f_norm < 1e-6 or ref_norm < 1e-6:      # free fall: no direction to compare
            self._tilt.propagate(0.0, 0.0)
            return None
        fused = abs(f_norm - ref_norm) <= c.acc_gate_mps2
        noise_var = self._acc_var / (ref_norm * ref_norm)
        variance = noise_var + self._tilt.ee
        self._tilt.propagate(c.w_acc if fused else 0.0, noise_var)
        vx, vy, vz = quat.rotate_inverse(q, (ref[0] / ref_norm, ref[1] / ref_norm, ref[2] / ref_norm))
        ux, uy, uz = f[0] / f_norm, f[1] / f_norm, f[2] / f_norm
        residual = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)
        return AccelInnovation(residual, variance, fused)

    def _measured_up(self, q: Quat, acc: AccelInnovation | None, f: Vec3,
                     accel_enu: Vec3 | None) -> tuple[Vec3, float]:
        """World up in body as the accelerometer sees it, f − q̂*·a (the gravity part of the
        specific force), with its angular noise variance; the estimate's own up (variance 0 here:
        its error is in the prediction term) when the accelerometer is not fused."""
        if acc is None or not acc.fused:
            return quat.world_z_in_body(q), 0.0
        if accel_enu is not None:
            ab = quat.rotate_inverse(q, accel_enu)
            f = (f[0] - ab[0], f[1] - ab[1], f[2] - ab[2])
        n = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        return (f[0] / n, f[1] / n, f[2] / n), self._acc_var / (n * n)

    def _heading_innovation(self, q: Quat, mag: Vec3, measured_up: tuple[Vec3, float]) -> HeadingInnovation | None:
        """Tilt-compensated with the *measured* up (the accelerometer's, when it is fused), so
        that a tilt error of the estimate does not leak the field's large vertical part into
        the heading: east_b = m × up_b, rotated into ENU with q̂, against the reference east."""
        up, acc_var = measured_up
        heading = self._heading_residual(q, mag, up)
        if heading is None:
            self._heading.propagate(0.0, 0.0)
            return None
        residual, ratio2 = heading
        # Noise: the field's own, over its horizontal part, and the accelerometer's tilt noise
        # times the vertical-to-horizontal ratio of the field (it turns m × up).
        rel = self.config.mag_noise_rel
        noise_var = rel * rel * ratio2 + acc_var * (ratio2 - 1.0)
        variance = noise_var + self._heading.ee
        self._heading.propagate(self.config.w_mag, noise_var)
        return HeadingInnovation(residual, variance)

    def _heading_residual(self, q: Quat, mag: Vec3, up: Vec3) -> tuple[float, float] | None:
        """(reference minus measured magnetic heading, rad; |m|²/|m_h|²): the magnetic east m × up (body),
        rotated into ENU with q̂, against the reference east. None for a zero or (nearly) vertical field,
        which holds no heading."""
        mx, my, mz = mag
        ex, ey, ez = my * up[2] - mz * up[1], mz * up[0] - mx * up[2], mx * up[1] - my * up[0]
        total = math.sqrt(mx * mx + my * my + mz * mz)
        horizontal = math.sqrt(ex * ex + ey * ey + ez * ez)     # |m × up| = |m|·sin(angle to up)
        if total == 0.0 or horizontal < 0.05 * total:
            return None
        wx, wy, _ = quat.rotate(q, (ex, ey, ez))
        rx, ry = self._mag_east
        return math.atan2(wx * ry - wy * rx, wx * rx + wy * ry), (total * total) / (horizontal * horizontal)

    def _heading_test(self, q: Quat, mag: Vec3) -> HeadingInnovation | None:
        """The heading test for FDIR (module docstring): the magnetic east m × up with the *predicted* up,
        rotated into ENU with q̂, against the reference east; its variance the field's noise, the predicted
        heading's and tilt's (the tilt error turns the field's vertical part into heading) and the
        calibration floor. None for a zero or (nearly) vertical field."""
        heading = self._heading_residual(q, mag, quat.world_z_in_body(q))
        if heading is None:
            return None
        residual, ratio2 = heading
        c = self.config
        variance = (c.mag_noise_rel * c.mag_noise_rel * ratio2 + self._heading.ee + self._tilt.ee * (ratio2 - 1.0)
                    + c.heading_test_floor_rad * c.heading_test_floor_rad)
        return HeadingInnovation(residual, variance)

    def _update_bias(self, cx: float, cy: float, cz: float) -> None:
        c = self.config
        k = c.w_gyro_bias * c.dt_s
        lim = c.bias_max_rps
        b = self._bias
        self._bias = [min(max(b[0] - k * cx, -lim), lim), min(max(b[1] - k * cy, -lim), lim),
                      min(max(b[2] - k * cz, -lim), lim)]

    # --------------------------------------------------------------- initialisation

    def _initialise(self, f: Vec3, mag: Vec3 | None) -> None:
        """TRIAD from the first frames: body up from f, body east from m × up (level, heading 0
        without a magnetometer). The errors start at the sensors' own 1-σ."""
        f_norm = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        if f_norm < 1e-6:
            self._q = quat.IDENTITY
            return
        self._tilt.ee = self._acc_var / (f_norm * f_norm)
        if mag is None:
            self._q = quat.from_two_vectors((f[0] / f_norm, f[1] / f_norm, f[2] / f_norm), (0.0, 0.0, 1.0))
            self._heading.ee = math.pi ** 2 / 3.0     # uniform heading
            return
        body = _triad(f, mag)
        world = _triad((0.0, 0.0, 1.0), self._mag_ref)
        # R = W·Bᵀ with the triads as columns: world = R·body for each of the three vectors.
        r = tuple(tuple(sum(world[k][i] * body[k][j] for k in range(3)) for j in range(3)) for i in range(3))
        self._q = quat.from_dcm(r)
        rel = self.config.mag_noise_rel
        self._heading.ee = rel * rel / max(math.cos(self.config.mag_incl_rad) ** 2, 1e-3)


def _triad(up: Vec3, field: Vec3) -> tuple[Vec3, Vec3, Vec3]:
    """Orthonormal (t1, t2, t3): t1 along ``up``, t2 along field × up (east), t3 = t1 × t2 (north)."""
    n = math.sqrt(up[0] ** 2 + up[1] ** 2 + up[2] ** 2)
    t1 = (up[0] / n, up[1] / n, up[2] / n)
    e = (field[1] * t1[2] - field[2] * t1[1], field[2] * t1[0] - field[0] * t1[2], field[0] * t1[1] - field[1] * t1[0])
    ne = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
    t2 = (e[0] / ne, e[1] / ne, e[2] / ne)
    t3 = (t1[1] * t2[2] - t1[2] * t2[1], t1[2] * t2[0] - t1[0] * t2[2], t1[0] * t2[1] - t1[1] * t2[0])
    return (t1, t2, t3)
