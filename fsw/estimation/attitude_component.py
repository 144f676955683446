"""Estimate attitude: the ``estimate_attitude`` member of rg_100hz (the 6-DOF quad only).

Interface: :class:`EstimateAttitude` ``(params, inputs, nav, out, fdir=None, recovery=None)``; ``PARAMS``:
ATT_ACC_COMP and ATT_ACC_TAU (launch-only, as the filter's own ATT_*).

- ``run(t_s)``: one step of the complementary filter (:class:`~fsw.estimation.attitude.AttitudeEstimator`)
  per IMU instance (its *lane*, ``lanes``; PX4's EKF2 runs one instance per IMU), each with the tick's
  fresh frame of its own IMU; the output is the lane of the primary IMU — the navigator's primary
  instance of the last tick, or the lowest instance in the tick's frames before there is one, so after
  FDIR's failover to imu2 the output is imu2's lane from the next tick, a filter that has flown on imu2
  all along (no transient from the failed gyro's attitude). Each lane takes gyro (rad/s, FLU) and
  specific force (m/s², FLU), and the tick's latest fresh magnetometer frame of an enabled
  instance when there is one (gauss, FLU; the filter uses its direction only). The estimate (attitude body FLU → ENU,
  bias-corrected body rates, innovations) goes to the :class:`~fsw.ports.AttitudePort`. A tick
  without a fresh IMU frame leaves the estimate as it was. It runs before ``navigate``, so the
  navigator rotates this tick's specific force with this tick's attitude.
- Acceleration compensation (PX4's ATT_ACC_COMP): a multicopter's accelerometer reads the thrust
  axis as up, so in a sideways acceleration the accelerometer correction would pull the estimate
  toward the thrust axis (measured: a 3.5° tilt error after a 45° manoeuvre, enough for the
  navigator's GPS velocity innovations to fail and FDIR to isolate the GPS). With ATT_ACC_COMP 1,
  while the navigation solution is GPS-aided, the kinematic acceleration handed to the filter
  (``accel_enu_mps2``) is the navigation velocity's difference over the last tick, low-passed
  with time constant ATT_ACC_TAU (it smooths the steps of the 10 Hz GPS fusion). Its IMU part is
  the estimate's own rotation of the specific force, so what corrects the tilt is the GPS
  velocity's pull on the navigation solution (a GPS-aided tilt correction). Without GPS aiding
  the acceleration is taken as zero (the accelerometer then levels the estimate, as before): the
  compensation may not close on the estimate's own prediction alone.
- The ATT_* settings are taken at launch (the parameter table declares them launch-only).

- ``enable("mag1", False)``: the recovery dispatch's isolation handle for the magnetometer (as the
  navigator's ``enable`` for IMU, GPS and baro): a disabled magnetometer's frames are not fused, so
  the filter keeps its tilt from the accelerometer and integrates the heading on the bias-corrected
  gyro alone (its heading variance grows by the gyro's random walk).
- The frozen-gyro check (:class:`~fsw.estimation.gyro_check.GyroFreezeCheck`): every fresh frame of
  every IMU instance (not only the primary, so a standby that froze is isolated before it is needed)
  is booked; a fault goes through ``fdir.report`` to the recovery dispatch (given ``fdir`` and
  ``recovery``; without them the check does not run).

- The gyro cross-check (:class:`~fsw.estimation.imu_check.GyroConsistencyCheck`): imu1's and imu2's gyros
  against each other, the culprit named by the two lanes' innovations (IMU_GYR_INCONS to FDIR as the frozen
  check's faults go) while FDIR holds both IMUs healthy; while it has tripped and not decided, the field check
  and the heading test wait (a heading error of a gyro's is not the magnetometer's).

- The magnetometer field check (:class:`~fsw.estimation.mag_check.MagFieldCheck`, PX4's EKF2_MAG_CHECK
  strength and inclination tests): every fresh frame of every enabled magnetometer is booked against
  the tick's estimated world up, after the filter's step; a fault goes to FDIR as the gyro check's does.

- The heading test (:mod:`fsw.estimation.attitude`, "Heading test"): every ``HEADING_TEST_EVERY``-th test
  of an enabled magnetometer (10 Hz) goes to FDIR's Kalman detector as channel ``mag<i>:hdg`` (1 dof;
  NIS_MAG_HDG on mag<i>, the mag rule). It catches what leaves the field's size and dip alone but turns
  its heading: a heading disturbance, and a gyro yaw bias beyond ATT_BIAS_MAX, which holds a heading
  error of (bias − ATT_BIAS_MAX)/ATT_W_MAG against the magnetometer. The filter's own accelerometer and
  heading innovations are not fed: they carry the acceleration compensation's error and are not χ² in
  flight (the module docstring of :mod:`fsw.estimation.attitude`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Protocol

from fsw.estimation.attitude import AttitudeEstimate, AttitudeEstimator, AttitudeEstimatorConfig, HeadingInnovation
from fsw.estimation.gyro_check import GyroFreezeCheck
from fsw.estimation.imu_check import GyroConsistencyCheck, ImuCheckConfig
from fsw.estimation.mag_check import MagCheckConfig, MagFieldCheck
from fsw.fdir.manager import FdirManager, FdirReport
from fsw.interface import ImuSample, MagSample
from fsw.paramdef import ParamDef
from fsw.ports import AttitudePort, InputPort, NavPort
from fsw.quaternion import world_z_in_body


# One heading test in five to FDIR: 10 Hz from the 50 Hz magnetometer. Successive tests share the
# prediction's slowly varying error (the filter's time constant is 2.5 s), so the 50 Hz series is far
# from independent; at 10 Hz the detector's 20-sample window spans 2 s, as the GPS channels' does.
HEADING_TEST_EVERY = 5
# How long (s) a lane steps on its IMU's last fresh frame when no newer one came: the navigator's IMU timeout
# (EKF_IMU_TOUT's default, 0.05 s: five 100 Hz ticks, an IMU at a fifth of its rate just kept); a silent IMU's
# lane stops then, as the navigator stops selecting it.
IMU_HOLD_S = 0.05 + 1e-9


class ReportSink(Protocol):
    def handle(self, t_s: float, report: FdirReport) -> None: ...

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("ATT_ACC_COMP", 1, "-", 0, 1,
             "Compensate the accelerometer for the GPS-aided navigation acceleration (PX4)", integer=True,
             launch_only=True),
    ParamDef("ATT_ACC_TAU", 0.05, "s", 0.0, 1.0,
             "Low-pass time constant of the compensating acceleration", launch_only=True),
)


@dataclass(frozen=True, slots=True)
class AccelCompensation:
    """``enabled``: ATT_ACC_COMP; ``tau_s``: ATT_ACC_TAU."""

    enabled: bool = True
    tau_s: float = 0.05

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> AccelCompensation:
        return cls(bool(params["ATT_ACC_COMP"]), float(params["ATT_ACC_TAU"]))


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


class EstimateAttitude:
    """The attitude estimate of one 6-DOF vehicle; see the module docstring."""

    def __init__(self, params: Mapping[str, float], inputs: InputPort, nav: NavPort, out: AttitudePort,
                 fdir: FdirManager | None = None, recovery: ReportSink | None = None,
                 dt_s: float = 0.01) -> None:
        self._config = AttitudeEstimatorConfig.from_params(params, dt_s)
        self.lanes: dict[int, AttitudeEstimator] = {}               # one attitude filter per IMU instance
        self._lane_estimates: dict[int, AttitudeEstimate] = {}      # each lane's latest estimate
        self._output: int | None = None                             # the lane of the primary IMU
        self._held: dict[int, tuple[float, ImuSample]] = {}         # per IMU: (tick time, its last fresh frame)
        self.compensation = AccelCompensation.from_params(params)
        self._last_vel: tuple[float, tuple[float, float, float]] | None = None   # (t, ENU m/s)
        self.accel_enu_mps2: tuple[float, float, float] | None = None            # the compensation
        self.inputs = inputs
        self.nav = nav
        self.out = out
        self._last_counter: dict[tuple[str, int], int] = {}
        self.fdir = fdir
        self.recovery = recovery
        self.gyro_check = GyroFreezeCheck()
        self._check_counter: dict[int, int] = {}
        self.mag_check = MagFieldCheck(MagCheckConfig.from_params(params))
        self._mag_check_counter: dict[int, int] = {}
        self._heading_tests: dict[int, int] = {}     # per magnetometer instance: heading tests so far
        self._disabled_mag: set[int] = set()
        self.gyro_pair = GyroConsistencyCheck(ImuCheckConfig.from_params(params), 1, 2)
        self._pair_names = ("imu1", "imu2")

    @property
    def estimator(self) -> AttitudeEstimator:
        """The output lane's filter (the primary IMU's; imu1's lane before the first frame)."""
        instance = 1 if self._output is None else self._output
        if instance not in self.lanes:
            self.lanes[instance] = AttitudeEstimator(self._config)
        return self.lanes[instance]

    def enable(self, source: str, enabled: bool) -> None:
        """Fuse (True) or stop fusing (False) magnetometer ``source`` (``"mag1"``)."""
        head = source.split(":", 1)[0]
        if not head.startswith("mag") or not head[3:].isdigit():
            raise ValueError(f"EstimateAttitude.enable: {source!r} is not a magnetometer instance (mag<i>)")
        (self._disabled_mag.discard if enabled else self._disabled_mag.add)(int(head[3:]))

    def is_enabled(self, source: str) -> bool:
        return int(source.split(":", 1)[0][3:]) not in self._disabled_mag

    def run(self, t_s: float) -> None:
        self._update_acceleration(t_s)
        frames = self.inputs.latest.sensors
        checking = self.fdir is not None and self.recovery is not None
        if checking:
            self._check_gyros(t_s, frames.imu)
        primary = self._primary_instance()
        mag = self._fresh_mag(frames.mag)
        field = None if mag is None else mag.field_gauss
        stepped = self._step_lanes(t_s, frames.imu, field)
        if not stepped:
            return
        self._output = primary = primary if primary in stepped else min(stepped)
        self.out.estimate = stepped[primary]
        if checking:
            self._cross_check_gyros(t_s, frames.imu)
            if self.gyro_pair.pending:
                return          # two gyros disagree: a heading or field failure is not the magnetometer's yet
            self._check_mags(t_s, frames.mag)
            if mag is not None and self.out.estimate.heading_test is not None:
                self._test_heading(t_s, mag.instance, self.out.estimate.heading_test)

    def _step_lanes(self, t_s: float, samples: tuple[ImuSample, ...], field) -> dict[int, AttitudeEstimate]:
        """Step each IMU's lane with its latest fresh, finite frame of the tick, or, for an IMU without one, its
        last such frame held for up to ``IMU_HOLD_S`` (the filter steps 10 ms a tick: a lane left unstepped
        would lose the rotation of the ticks its IMU skipped, as an IMU at a fifth of its rate does); the
        estimates stepped."""
        latest: dict[int, ImuSample] = {}
        for s in samples:
            latest[s.instance] = s
        for instance, s in latest.items():
            fresh = False
            for f in samples:       # book every frame of the instance, so a repeated one is not taken later
                if f.instance == instance:
                    fresh = self._fresh("imu", f)
            if fresh and _finite(s.accel_mps2) and _finite(s.gyro_rps):
                self._held[instance] = (t_s, s)
        stepped: dict[int, AttitudeEstimate] = {}
        for instance, (t_held, s) in self._held.items():
            if t_s - t_held > IMU_HOLD_S:
                continue
            lane = self.lanes.get(instance)
            if lane is None:
                lane = self.lanes[instance] = AttitudeEstimator(self._config)
            stepped[instance] = self._lane_estimates[instance] = lane.step(s.gyro_rps, s.accel_mps2, field,
                                                                           self.accel_enu_mps2)
        return stepped

    def _cross_check_gyros(self, t_s: float, samples: tuple[ImuSample, ...]) -> None:
        """The gyro cross-check (imu_check.GyroConsistencyCheck) while FDIR holds both IMUs healthy."""
        check = self.gyro_pair
        if check.reported:
            return
        health = self.fdir.health
        if not (health.is_healthy(self._pair_names[0]) and health.is_healthy(self._pair_names[1])):
            check.stand_down()      # an IMU already failed: nothing left to compare, the heading test resumes
            return
        fault = check.book(t_s, samples, self._lane_estimates.get(check.a), self._lane_estimates.get(check.b))
        if fault is not None:
            self.recovery.handle(t_s, self.fdir.report(fault))

    def _update_acceleration(self, t_s: float) -> None:
        """The low-passed difference of the (last tick's) navigation velocity, while GPS-aided."""
        sol = self.nav.solution
        if not self.compensation.enabled or sol is None or not sol.initialised or \
                not any(source.startswith("gps") for source in sol.aiding):
            self._last_vel, self.accel_enu_mps2 = None, None
            return
        vel = (float(sol.vel_mps[0]), float(sol.vel_mps[1]), float(sol.vel_mps[2]))
        last, self._last_vel = self._last_vel, (t_s, vel)
        if last is None or t_s <= last[0]:
            self.accel_enu_mps2 = self.accel_enu_mps2 or (0.0, 0.0, 0.0)
            return
        dt = t_s - last[0]
        alpha = dt / (self.compensation.tau_s + dt)
        prev = self.accel_enu_mps2 or (0.0, 0.0, 0.0)
        self.accel_enu_mps2 = tuple(a + alpha * ((v - w) / dt - a) for a, v, w in zip(prev, vel, last[1]))

    def _fresh(self, kind: str, sample: ImuSample | MagSample) -> bool:
        key = (kind, sample.instance)
        if self._last_counter.get(key) == sample.counter:
            return False
        self._last_counter[key] = sample.counter
        return True

    def _primary_instance(self) -> int | None:
        """The navigator's primary IMU of the last tick (None before it has one: the lowest lane stepped)."""
        sol = self.nav.solution
        return sol.primary_imu if sol is not None else None

    def _check_gyros(self, t_s: float, samples: tuple[ImuSample, ...]) -> None:
        """Book every fresh frame of every IMU with the frozen-gyro check; its faults to FDIR."""
        for s in samples:
            if self._check_counter.get(s.instance) == s.counter:
                continue
            self._check_counter[s.instance] = s.counter
            fault = self.gyro_check.book(t_s, s)
            if fault is not None:
                self.recovery.handle(t_s, self.fdir.report(fault))

    def _test_heading(self, t_s: float, instance: int, test: HeadingInnovation) -> None:
        """Every HEADING_TEST_EVERY-th heading test of the magnetometer to the Kalman detector, channel
        ``mag<i>:hdg`` (1 dof; fault NIS_MAG_HDG on mag<i>)."""
        n = self._heading_tests.get(instance, 0) + 1
        self._heading_tests[instance] = n
        if n % HEADING_TEST_EVERY == 0:
            self.recovery.handle(t_s, self.fdir.nis(f"mag{instance}:hdg", t_s, test.nis, test.dof))

    def _check_mags(self, t_s: float, samples: tuple[MagSample, ...]) -> None:
        """Book every fresh, finite frame of every enabled magnetometer with the field check, against the
        estimate's world up; its faults to FDIR."""
        if not samples:
            return
        up = world_z_in_body(self.out.estimate.q)
        for s in samples:
            if s.instance in self._disabled_mag or self._mag_check_counter.get(s.instance) == s.counter:
                continue
            self._mag_check_counter[s.instance] = s.counter
            if not _finite(s.field_gauss):
                continue
            fault = self.mag_check.book(t_s, s, up)
            if fault is not None:
                self.recovery.handle(t_s, self.fdir.report(fault))

    def _fresh_mag(self, samples: tuple[MagSample, ...]) -> MagSample | None:
        samples = tuple(s for s in samples if s.instance not in self._disabled_mag)
        if not samples:
            return None
        latest = samples[-1]
        if not self._fresh("mag", latest) or not _finite(latest.field_gauss):
            return None
        if not any(latest.field_gauss):
            return None
        return latest
