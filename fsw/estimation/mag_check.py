"""The magnetometer field check: PX4's field-strength and inclination tests (EKF2_MAG_CHECK).

Interface: :class:`MagFieldCheck` ``(config)``; ``book(t_s, sample, up_body) -> Fault | None`` for each
fresh magnetometer frame (its counter moved), with ``up_body`` the estimated world up in the body frame
(FLU unit vector, from the attitude estimate); :class:`MagCheckConfig` ``.from_params``; ``PARAMS``.

The Earth's field at a place has a known size and dip (the WMM: 0.484 gauss and 63.5° down at PX4's
default home, Zurich). A magnetometer whose frames disagree with either is broken or disturbed,
whatever the attitude:

- strength: | |m| − ATT_MAG_STR | > EKF2_MAG_CHK_STR (gauss; PX4's default 0.2);
- inclination: the angle of m below the horizontal, asin(−m·up / |m|), differs from ATT_MAG_INCL by
  more than EKF2_MAG_CHK_INC (deg; PX4's default 20).

A frame fails when either test fails; ``MAG_CHECK_SAMPLES`` consecutive failing frames of an instance
raise one fault on it (``MAG_STRENGTH`` or ``MAG_INCLINATION``, by the test that failed on the last
frame, the strength first), under the ``kalman`` detector (a consistency check of the estimator's input,
as the frozen-gyro check is), so the default mag rule answers it: FAILOVER to another magnetometer,
else ISOLATE (the heading on the gyro).

Why these tests and not the heading innovation's NIS: the complementary filter's innovations are not
χ²-distributed in flight. Measured on mission_6dof seeds 1–3, the accelerometer and heading NIS average
25–160 per degree of freedom in 5-s bins, from the GPS-aided acceleration compensation (a difference of
the navigation velocity, which steps at each 10 Hz GPS fusion) and the take-off transient; even with a
4.6° (0.08 rad) noise floor added and the channels tested at 10 Hz, a nominal flight exceeds the
1e-7 window threshold. The field tests need no model of the flight: nominally the strength is off by
the residual hard iron and the noise (σ_b 0.005, σ 0.004 gauss per axis: about 0.015 gauss at most,
against a 0.2 gauss tolerance) and the inclination by the estimate's tilt error and the hard iron
(a few degrees, against 20°).

Why ``MAG_CHECK_SAMPLES`` = 5 (0.1 s at 50 Hz): a single frame off by the tolerance is already far
outside the noise, but a transient (a motor current spike next to the sensor) is not a failed sensor;
five frames in a row is a disturbance that lasts, caught long before the heading drifts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from fsw.fdir.fault import Fault
from fsw.interface import MagSample
from fsw.paramdef import ParamDef
from fsw.quaternion import Vec3

MAG_CHECK_SAMPLES = 5
MAG_STRENGTH_FAULT_ID = "MAG_STRENGTH"
MAG_INCLINATION_FAULT_ID = "MAG_INCLINATION"

# Taken when the attitude component is built, as the filter's own ATT_* are: launch-only.
PARAMS: tuple[ParamDef, ...] = (
    ParamDef("ATT_MAG_STR", 0.484, "gauss", 0.1, 1.0,
             "Magnetic field strength at home (WMM2025 at PX4's default home, Zurich: 0.484 gauss)", launch_only=True),
    ParamDef("EKF2_MAG_CHK_STR", 0.2, "gauss", 0.0, 1.0,
             "Magnetometer field-strength check tolerance (PX4)", launch_only=True),
    ParamDef("EKF2_MAG_CHK_INC", 20.0, "deg", 0.0, 90.0,
             "Magnetometer inclination check tolerance (PX4)", launch_only=True),
)


@dataclass(frozen=True, slots=True)
class MagCheckConfig:
    """``strength_gauss``: ATT_MAG_STR; ``strength_tol_gauss``: EKF2_MAG_CHK_STR; ``inclination_rad``:
    ATT_MAG_INCL; ``inclination_tol_rad``: EKF2_MAG_CHK_INC; ``samples``: consecutive failing frames."""

    strength_gauss: float = 0.484
    strength_tol_gauss: float = 0.2
    inclination_rad: float = math.radians(63.0)
    inclination_tol_rad: float = math.radians(20.0)
    samples: int = MAG_CHECK_SAMPLES

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> MagCheckConfig:
        return cls(float(params["ATT_MAG_STR"]), float(params["EKF2_MAG_CHK_STR"]),
                   math.radians(float(params["ATT_MAG_INCL"])), math.radians(float(params["EKF2_MAG_CHK_INC"])))


class MagFieldCheck:
    """Counts consecutive frames failing the strength or inclination test per magnetometer instance."""

    def __init__(self, config: MagCheckConfig) -> None:
        if config.samples < 1:
            raise ValueError(f"MagFieldCheck: samples must be at least 1, got {config.samples}")
        self.config = config
        self._failing: dict[int, int] = {}
        self._reported: set[int] = set()

    def book(self, t_s: float, sample: MagSample, up_body: Vec3) -> Fault | None:
        """Book one fresh frame of ``sample.instance`` against the estimated world up ``up_body``."""
        instance = sample.instance
        reason = self.failure(sample.field_gauss, up_body)
        if reason is None:
            self._failing[instance] = 0
            return None
        self._failing[instance] = n = self._failing.get(instance, 0) + 1
        if n < self.config.samples or instance in self._reported:
            return None
        self._reported.add(instance)
        fault_id, detail = reason
        return Fault(fault_id, "kalman", f"mag{instance}", t_s,
                     f"mag{instance} {detail} for {n} consecutive frames")

    def failure(self, field_gauss: Vec3, up_body: Vec3) -> tuple[str, str] | None:
        """``(fault_id, reason)`` of the first test the field fails, or None when it passes both."""
        c = self.config
        mx, my, mz = field_gauss
        strength = math.sqrt(mx * mx + my * my + mz * mz)
        if abs(strength - c.strength_gauss) > c.strength_tol_gauss:
            return MAG_STRENGTH_FAULT_ID, (f"field strength {strength:.3f} gauss, expected {c.strength_gauss:.3f} "
                                           f"± {c.strength_tol_gauss:.3f}")
        sin_incl = -(mx * up_body[0] + my * up_body[1] + mz * up_body[2]) / strength
        inclination = math.asin(max(-1.0, min(1.0, sin_incl)))
        if abs(inclination - c.inclination_rad) > c.inclination_tol_rad:
            return MAG_INCLINATION_FAULT_ID, (
                f"inclination {math.degrees(inclination):.1f} deg, expected {math.degrees(c.inclination_rad):.1f} "
                f"± {math.degrees(c.inclination_tol_rad):.1f}")
        return None
