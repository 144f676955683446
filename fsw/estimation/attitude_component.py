"""Estimate attitude: the ``estimate_attitude`` member of rg_100hz (the 6-DOF quad only).

Interface: :class:`EstimateAttitude` ``(params, inputs, nav, out)``.

- ``run(t_s)``: one step of the complementary filter (:class:`~fsw.estimation.attitude.AttitudeEstimator`)
  with the tick's fresh frame of the primary IMU — the navigator's primary instance of the last
  tick, or the lowest instance in the tick's frames before there is one — gyro (rad/s, FLU) and
  specific force (m/s², FLU), and the tick's latest fresh magnetometer frame when there is one
  (gauss, FLU; the filter uses its direction only). The estimate (attitude body FLU → ENU,
  bias-corrected body rates, innovations) goes to the :class:`~fsw.ports.AttitudePort`. A tick
  without a fresh IMU frame leaves the estimate as it was. It runs before ``navigate``, so the
  navigator rotates this tick's specific force with this tick's attitude.
- The ATT_* settings are taken at launch (the parameter table declares them launch-only).

Not done here: the kinematic-acceleration compensation (PX4's ATT_ACC_COMP) — the filter's
accelerometer gate (ATT_ACC_GATE) refuses a manoeuvre's frames instead — and feeding the
innovations' NIS to FDIR.
"""
from __future__ import annotations

import math

from fsw.estimation.attitude import AttitudeEstimator, AttitudeEstimatorConfig
from fsw.interface import ImuSample, MagSample
from fsw.params import ParamStore
from fsw.ports import AttitudePort, InputPort, NavPort


def _finite(values) -> bool:
    return all(math.isfinite(v) for v in values)


class EstimateAttitude:
    """The attitude estimate of one 6-DOF vehicle; see the module docstring."""

    def __init__(self, params: ParamStore, inputs: InputPort, nav: NavPort, out: AttitudePort,
                 dt_s: float = 0.01) -> None:
        self.estimator = AttitudeEstimator(AttitudeEstimatorConfig.from_params(params, dt_s))
        self.inputs = inputs
        self.nav = nav
        self.out = out
        self._last_counter: dict[tuple[str, int], int] = {}

    def run(self, t_s: float) -> None:
        frames = self.inputs.latest.sensors
        imu = self._primary_imu(frames.imu)
        if imu is None:
            return
        mag = self._fresh_mag(frames.mag)
        self.out.estimate = self.estimator.step(imu.gyro_rps, imu.accel_mps2,
                                                None if mag is None else mag.field_gauss)

    def _fresh(self, kind: str, sample: ImuSample | MagSample) -> bool:
        key = (kind, sample.instance)
        if self._last_counter.get(key) == sample.counter:
            return False
        self._last_counter[key] = sample.counter
        return True

    def _primary_imu(self, samples: tuple[ImuSample, ...]) -> ImuSample | None:
        if not samples:
            return None
        sol = self.nav.solution
        primary = sol.primary_imu if sol is not None and sol.primary_imu is not None else None
        instance = primary if any(s.instance == primary for s in samples) else min(s.instance for s in samples)
        chosen = [s for s in samples if s.instance == instance]
        latest = chosen[-1]
        for s in chosen:    # book every frame of the instance, so a repeated one is not taken later
            fresh = self._fresh("imu", s)
        if not fresh or not (_finite(latest.accel_mps2) and _finite(latest.gyro_rps)):
            return None
        return latest

    def _fresh_mag(self, samples: tuple[MagSample, ...]) -> MagSample | None:
        if not samples:
            return None
        latest = samples[-1]
        if not self._fresh("mag", latest) or not _finite(latest.field_gauss):
            return None
        if not any(latest.field_gauss):
            return None
        return latest
