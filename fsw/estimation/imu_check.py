"""The IMU cross-check: two IMUs of one vehicle that disagree, and which of the two is wrong.

Interface: :class:`ImuCheckConfig` ``.from_params``; ``PARAMS`` (FD_IMU_*, launch-only);
:class:`ImuPairMonitor` ``(threshold, tau_s)`` — the disagreement of one vector of two IMUs;
:class:`AccelConsistencyCheck` ``(config, a=1, b=2)`` with ``book_imu(samples, rotate) -> Fault | None``
once per tick with the tick's IMU frames (body FLU m/s², only fresh frames of both instances valid at the
same time are paired) and ``book_gps(fix, t_s) -> Fault | None`` for each GPS fix (ENU m/s, at its time of
validity; ``t_s`` the tick time, the fault's). Units: SI, body FLU and world ENU, simulated seconds.

Why a pair and not each IMU alone. A constant bias on one accelerometer (``accel:wrong``, 0.5 m/s² on each
axis) is inside every range and rate check; it shows in the navigator only as GPS velocity innovations, in
every lane at once (all lanes predict with the primary IMU), and the Kalman detector blamed the GPS for it
(both receivers failed NIS_GPS_VEL, the GPS was isolated and the vehicle dead-reckoned on the biased IMU
into SAFE_MODE). Two IMUs see the same specific force (the same body, the same place): their difference is
their two biases and their noise. PX4's sensor voting compares the instances the same way (its preflight
check COM_ARM_IMU_ACC, 0.7 m/s²); with two it can tell *that* they disagree, not which is wrong.

The disagreement (:class:`ImuPairMonitor`): the difference of the paired samples, low-passed with time
constant FD_IMU_TAU (0.2 s), trips when its norm exceeds FD_IMU_ACC_DIF (0.4 m/s²) and resets below half of
it. Nominally it is the difference of the two turn-on biases, σ 0.05 m/s² per axis each (simhost's IMU
model), so σ 0.071 per axis: the norm exceeds 0.4 m/s² with probability P(χ²₃ > 32) ≈ 5·10⁻⁷ a flight, and
the white noise left after the low pass (0.009 m/s²) is negligible. ``accel:wrong``'s 0.87 m/s² trips it
0.12 s after its onset.

Which one (:class:`AccelConsistencyCheck`): from the trip on, each IMU's specific force, rotated into ENU
with the vehicle's attitude (the same rotation for both) and less gravity, is integrated alone into a
velocity increment u_a, u_b. The GPS says what the velocity really did: each receiver's velocity change since
its first fix after the trip, ΔV. Under "a is right" ΔV ≈ Δu_a, under "b is right" ΔV ≈ Δu_b; the
log-likelihood ratio of the two for Gaussian GPS noise is proportional to (ΔV − (Δu_a + Δu_b)/2)·D,
D = Δu_a − Δu_b, summed over the fixes (both receivers). The decision is taken once |D| reaches FD_IMU_ATT_DV
(0.5 m/s, seven times the GPS velocity noise σ 0.07 m/s): the IMU the GPS does not follow is reported, once
(``IMU_ACC_INCONS`` on it, detector ``kalman``: a consistency check of the estimator's inputs, as the range
check is), and the imu rule fails over from it (or isolates it as a standby). Errors common to both IMUs
(the attitude estimate's tilt, which rotates both) cancel in D and shift the statistic by their component
along D only; they would have to exceed |D|/2 to turn the decision. Measured (``accel:wrong:1@30``,
mission_single and mission_6dof, seeds 1-3): see tests/test_imu_check.py and docs/architecture.md.

Cost: the pairing and the low pass are a few float operations a tick; the integration runs only while
tripped, and its history (to meet each GPS fix, which arrives EKF latency after its time of validity) is a
fixed ring of ``RING`` samples, allocated once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping

from fsw.fdir.fault import Fault
from fsw.interface import GRAVITY_MPS2, GpsFix, ImuSample
from fsw.paramdef import ParamDef
from fsw.quaternion import Vec3, angle_between

ACC_INCONS_FAULT_ID = "IMU_ACC_INCONS"
GYR_INCONS_FAULT_ID = "IMU_GYR_INCONS"
RING = 64                  # IMU samples of history (0.64 s at 100 Hz; the GPS latency is 0.15 s)
# A gyro pair tripped this long (s) decides on the evidence it has even if its lanes have not parted by
# FD_IMU_ATT_DA (a bias just above FD_IMU_GYR_DIF holds them ≈ bias/ATT_W_ACC apart, near that angle), so the
# heading test never waits longer: 3 s is the attitude filter's time constant (1/ATT_W_ACC = 2.5 s) and a margin.
GYRO_DECIDE_BY_S = 3.0
_TIME_TOL_S = 1e-6
_GPS_3D_FIX = 3

PARAMS: tuple[ParamDef, ...] = tuple(replace(p, launch_only=True) for p in (
    ParamDef("FD_IMU_TAU", 0.2, "s", 0.01, 5.0, "IMU cross-check: low-pass time constant of the two IMUs' difference"),
    ParamDef("FD_IMU_ACC_DIF", 0.4, "m/s^2", 0.05, 10.0,
             "IMU cross-check: accelerometer difference that trips it (PX4's preflight COM_ARM_IMU_ACC is 0.7)"),
    ParamDef("FD_IMU_GYR_DIF", 0.02, "rad/s", 0.002, 1.0,
             "IMU cross-check: gyro difference that trips it (PX4's preflight COM_ARM_IMU_GYR is 0.25)"),
    ParamDef("FD_IMU_ATT_DV", 0.5, "m/s", 0.05, 10.0,
             "IMU cross-check: velocity the two accelerometers' integrals must part by before GPS decides which is wrong"),
    ParamDef("FD_IMU_ATT_DA", 0.05, "rad", 0.005, 1.0,
             "IMU cross-check: angle the two gyros' attitude lanes must part by before the references decide"),
))


@dataclass(frozen=True, slots=True)
class ImuCheckConfig:
    """``tau_s``: FD_IMU_TAU; ``acc_dif_mps2``: FD_IMU_ACC_DIF; ``gyr_dif_rps``: FD_IMU_GYR_DIF;
    ``attribution_dv_mps``: FD_IMU_ATT_DV; ``attribution_angle_rad``: FD_IMU_ATT_DA."""

    tau_s: float = 0.2
    acc_dif_mps2: float = 0.4
    gyr_dif_rps: float = 0.02
    attribution_dv_mps: float = 0.5
    attribution_angle_rad: float = 0.05

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> ImuCheckConfig:
        return cls(float(params["FD_IMU_TAU"]), float(params["FD_IMU_ACC_DIF"]), float(params["FD_IMU_GYR_DIF"]),
                   float(params["FD_IMU_ATT_DV"]), float(params["FD_IMU_ATT_DA"]))


class ImuPairMonitor:
    """The low-passed difference of one 3-vector of two IMUs (module docstring): ``update(t_s, va, vb) ->
    bool`` (tripped), ``tripped_s`` (the time it tripped, None while the pair agrees), ``norm``, ``max_norm``
    (the largest seen)."""

    __slots__ = ("threshold", "tau_s", "dx", "dy", "dz", "t_last", "tripped_s", "_max2")

    def __init__(self, threshold: float, tau_s: float) -> None:
        self.threshold, self.tau_s = threshold, tau_s
        self.dx = self.dy = self.dz = 0.0
        self.t_last: float | None = None
        self.tripped_s: float | None = None
        self._max2 = 0.0

    @property
    def norm(self) -> float:
        return math.sqrt(self.dx * self.dx + self.dy * self.dy + self.dz * self.dz)

    @property
    def max_norm(self) -> float:
        return math.sqrt(self._max2)

    def update(self, t_s: float, va: Vec3, vb: Vec3) -> bool:
        ex, ey, ez = va[0] - vb[0], va[1] - vb[1], va[2] - vb[2]
        if self.t_last is None:
            self.dx, self.dy, self.dz = ex, ey, ez
        else:
            alpha = min(1.0, (t_s - self.t_last) / self.tau_s)
            self.dx += alpha * (ex - self.dx)
            self.dy += alpha * (ey - self.dy)
            self.dz += alpha * (ez - self.dz)
        self.t_last = t_s
        n2 = self.dx * self.dx + self.dy * self.dy + self.dz * self.dz
        if n2 > self._max2:
            self._max2 = n2
        if self.tripped_s is None:
            if n2 > self.threshold * self.threshold:
                self.tripped_s = t_s
        elif n2 < 0.25 * self.threshold * self.threshold:
            self.tripped_s = None
        return self.tripped_s is not None


def paired(samples: tuple[ImuSample, ...], a: int, b: int, last: dict[int, int]) -> tuple[ImuSample, ImuSample] | None:
    """The tick's latest frames of instances ``a`` and ``b`` when both are fresh (their counters moved since
    ``last``, which is updated) and valid at the same time."""
    sa = sb = None
    for s in samples:
        if s.instance == a:
            sa = s
        elif s.instance == b:
            sb = s
    if sa is None or sb is None:
        return None
    fresh = last.get(a) != sa.counter and last.get(b) != sb.counter
    last[a], last[b] = sa.counter, sb.counter
    if not fresh or abs(sa.t_s - sb.t_s) > _TIME_TOL_S:
        return None
    return sa, sb


def _finite(v: Vec3) -> bool:
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])


class AccelConsistencyCheck:
    """The accelerometer cross-check of IMUs ``a`` and ``b``, attributed by the GPS velocity (module docstring)."""

    def __init__(self, config: ImuCheckConfig, a: int = 1, b: int = 2, accel_max_mps2: float = math.inf) -> None:
        self.config = config
        self.a, self.b = a, b
        self.accel_max_mps2 = accel_max_mps2
        self.pair = ImuPairMonitor(config.acc_dif_mps2, config.tau_s)
        self._counters: dict[int, int] = {}
        self._ua = [0.0, 0.0, 0.0]
        self._ub = [0.0, 0.0, 0.0]
        self._ring_t = [math.nan] * RING
        self._ring_u = [0.0] * (6 * RING)          # per slot: u_a (3), u_b (3)
        self._head = 0
        self._since_s: float | None = None          # the trip the integrals started at
        self._base: dict[int, tuple[float, float, float, float, float, float, float, float, float]] = {}
        self._num = self._den = 0.0
        self.reported = False

    # -- the IMU side --------------------------------------------------------------------------
    def book_imu(self, samples: tuple[ImuSample, ...],
                 rotate: Callable[[Vec3], Vec3] | None = None) -> Fault | None:
        """Pair the tick's frames and integrate them while the pair disagrees; never reports by itself."""
        if self.reported:
            return None
        pair = paired(samples, self.a, self.b, self._counters)
        if pair is None:
            return None
        sa, sb = pair
        fa, fb = sa.accel_mps2, sb.accel_mps2
        if not (_finite(fa) and _finite(fb)) or _norm(fa) > self.accel_max_mps2 or _norm(fb) > self.accel_max_mps2:
            return None          # the range check's business (the navigator's imu<i>:acc)
        t_last = self.pair.t_last
        if not self.pair.update(sa.t_s, fa, fb):
            self._since_s = None
            return None
        if self._since_s != self.pair.tripped_s:
            self._start(sa.t_s)
        elif t_last is not None:
            self._integrate(sa.t_s - t_last, fa, fb, rotate)
        self._push(sa.t_s)
        return None

    def _start(self, t_s: float) -> None:
        self._since_s = t_s
        self._ua[:] = (0.0, 0.0, 0.0)
        self._ub[:] = (0.0, 0.0, 0.0)
        self._ring_t[:] = [math.nan] * RING
        self._base.clear()
        self._num = self._den = 0.0

    def _integrate(self, dt: float, fa: Vec3, fb: Vec3, rotate: Callable[[Vec3], Vec3] | None) -> None:
        if rotate is not None:
            fa, fb = rotate(fa), rotate(fb)
        ua, ub = self._ua, self._ub
        ua[0] += fa[0] * dt
        ua[1] += fa[1] * dt
        ua[2] += (fa[2] - GRAVITY_MPS2) * dt
        ub[0] += fb[0] * dt
        ub[1] += fb[1] * dt
        ub[2] += (fb[2] - GRAVITY_MPS2) * dt

    def _push(self, t_s: float) -> None:
        k = self._head
        self._ring_t[k] = t_s
        self._ring_u[6 * k:6 * k + 6] = (*self._ua, *self._ub)
        self._head = (k + 1) % RING

    def _at(self, t_s: float) -> int | None:
        """The ring slot of the sample valid at ``t_s`` (None when it is not in the history)."""
        for k in range(RING):
            if abs(self._ring_t[k] - t_s) <= _TIME_TOL_S:
                return k
        return None

    # -- the GPS side ---------------------------------------------------------------------------
    def book_gps(self, fix: GpsFix, t_s: float) -> Fault | None:
        """One GPS fix: evidence for one IMU or the other while the pair disagrees; the fault once decided."""
        if self.reported or self._since_s is None or fix.fix_type < _GPS_3D_FIX or not _finite(fix.vel_mps):
            return None
        k = self._at(fix.t_s)
        if k is None:
            return None
        ring = self._ring_u
        ua = ring[6 * k:6 * k + 3]
        ub = ring[6 * k + 3:6 * k + 6]
        v = fix.vel_mps
        base = self._base.get(fix.instance)
        if base is None:
            self._base[fix.instance] = (v[0], v[1], v[2], ua[0], ua[1], ua[2], ub[0], ub[1], ub[2])
            return None
        num = den = d2 = 0.0
        for i in range(3):
            dua, dub = ua[i] - base[3 + i], ub[i] - base[6 + i]
            d = dua - dub
            num += (v[i] - base[i] - 0.5 * (dua + dub)) * d
            den += d * d
        self._num += num
        self._den += den
        if den < self.config.attribution_dv_mps ** 2:
            return None
        return self._decide(t_s, math.sqrt(den))

    def _decide(self, t_s: float, dv_mps: float) -> Fault:
        self.reported = True
        agreement = self._num / self._den      # +0.5: the GPS follows a; -0.5: it follows b
        good, bad = (self.a, self.b) if agreement > 0.0 else (self.b, self.a)
        return Fault(ACC_INCONS_FAULT_ID, "kalman", f"imu{bad}", t_s,
                     f"imu{self.a} and imu{self.b} accelerometers differ by {self.pair.norm:.2f} m/s^2 "
                     f"(> FD_IMU_ACC_DIF {self.config.acc_dif_mps2:.2f}) since t = {self._since_s:.2f} s; "
                     f"their velocities parted by {dv_mps:.2f} m/s and the GPS follows imu{good}'s "
                     f"(agreement {agreement:+.2f} of +-0.5)")


def _norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


class GyroConsistencyCheck:
    """The gyro cross-check of IMUs ``a`` and ``b``, attributed by their attitude lanes (6-DOF vehicle).

    ``book(t_s, samples, lane_a, lane_b) -> Fault | None`` once per tick after both lanes (one attitude
    filter per IMU, :class:`~fsw.estimation.attitude.AttitudeEstimator`) have stepped, with their
    :class:`~fsw.estimation.attitude.AttitudeEstimate` (None when a lane has none yet); ``pending``: the
    gyros disagree and the check has not decided yet (what the heading test and the field check wait for).

    The disagreement: the paired gyro samples' difference low-passed (FD_IMU_TAU) beyond FD_IMU_GYR_DIF
    (0.02 rad/s). Nominally it is the two turn-on biases' difference, σ 0.0028 rad/s per axis (simhost's
    σ 0.002 each): 0.02 is seven of it. ``gyro:wrong``'s 0.05 rad/s per axis (0.087 norm) trips it 0.06 s
    after its onset, ``gyro:garbage`` at its first sample.

    Which one. Each lane integrates its own gyro and is corrected by the same references (the accelerometer's
    tilt, the magnetometer's heading); the lane on the wrong gyro is the one the references keep correcting:
    from the trip on, each lane's squared innovations (the fused accelerometer residual, rad, and the heading
    test's, rad) are summed, J_a and J_b. Errors of the references themselves (the acceleration
    compensation's, the magnetometer's hard iron) are common to both lanes and add the same to both sums but
    for their cross term with the lanes' difference, so once the lanes part by FD_IMU_ATT_DA (0.05 rad, twice
    the references' typical error) the lane with the larger sum is the wrong gyro's, reported once as
    ``IMU_GYR_INCONS`` (detector ``kalman``); the imu rule fails over from it and the attitude output
    switches to the other lane, which has flown on the good gyro all along (no transient).

    Why the heading test waits: with one magnetometer it cannot tell a heading error of the gyro's from
    the magnetometer's, and blamed the magnetometer for ``gyro:wrong`` (isolated 0.94 s after the onset;
    the heading then drifted on the biased gyro until the quad crashed). While two gyros disagree, the
    disagreement explains a heading innovation first. It waits at most ``GYRO_DECIDE_BY_S``: then the sums
    decide as they stand. ``stand_down()``: an IMU failed by another detector leaves nothing to compare; the
    check stops (and ``pending`` is False).
    """

    def __init__(self, config: ImuCheckConfig, a: int = 1, b: int = 2) -> None:
        self.config = config
        self.a, self.b = a, b
        self.pair = ImuPairMonitor(config.gyr_dif_rps, config.tau_s)
        self._counters: dict[int, int] = {}
        self._since_s: float | None = None
        self._ja = self._jb = 0.0
        self.reported = False

    @property
    def pending(self) -> bool:
        return self.pair.tripped_s is not None and not self.reported

    def stand_down(self) -> None:
        self.reported = True

    def book(self, t_s: float, samples: tuple[ImuSample, ...], lane_a, lane_b) -> Fault | None:
        if self.reported:
            return None
        pair = paired(samples, self.a, self.b, self._counters)
        if pair is None:
            return None
        ga, gb = pair[0].gyro_rps, pair[1].gyro_rps
        if not (_finite(ga) and _finite(gb)) or not self.pair.update(pair[0].t_s, ga, gb):
            self._since_s = None
            return None
        if self._since_s != self.pair.tripped_s:
            self._since_s, self._ja, self._jb = self.pair.tripped_s, 0.0, 0.0
        if lane_a is None or lane_b is None:
            return None
        self._ja += _squared_innovations(lane_a)
        self._jb += _squared_innovations(lane_b)
        angle = angle_between(lane_a.q, lane_b.q)
        if angle < self.config.attribution_angle_rad and t_s - self._since_s < GYRO_DECIDE_BY_S:
            return None
        self.reported = True
        good, bad = (self.a, self.b) if self._ja < self._jb else (self.b, self.a)
        return Fault(GYR_INCONS_FAULT_ID, "kalman", f"imu{bad}", t_s,
                     f"imu{self.a} and imu{self.b} gyros differ by {self.pair.norm:.3f} rad/s "
                     f"(> FD_IMU_GYR_DIF {self.config.gyr_dif_rps:.3f}) since t = {self._since_s:.2f} s; their "
                     f"attitudes parted by {math.degrees(angle):.1f} deg and the references follow imu{good}'s "
                     f"(squared innovations {self._ja:.3g} vs {self._jb:.3g} rad^2)")


def _squared_innovations(estimate) -> float:
    """The tick's fused accelerometer residual and heading-test residual of one lane, squared (rad²)."""
    total = 0.0
    acc = estimate.accel
    if acc is not None and acc.fused:
        r = acc.residual_rad
        total += r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    test = estimate.heading_test
    if test is not None:
        total += test.residual_rad * test.residual_rad
    return total
