"""The flight-termination latch: once set, the motors are cut for the rest of the flight; and how a terminated
vehicle is known to lie on the ground.

Interface: :class:`TerminationLatch` ``terminated`` (bool), ``t_s`` (simulated s of the termination,
or None) and ``cause`` (the fault that caused it). ``terminate(t_s, cause)`` sets it once (a second
call keeps the first time and cause); nothing clears it: PX4's flight termination lasts until the
vehicle is rebooted, and here until the flight software is launched again.

Written by the commander (the recovery action TERMINATE, :mod:`fsw.fdir.recovery`); read by actuate,
which writes the motors-off command (zero, not a flight command) on every tick once it is set, in
every flight phase, so the machine's SAFE_MODE (where it goes at the same time) flies no descent.

:class:`RestDetector` ``(trigger_s)``: ``update(t_s, imu_samples) -> bool``, True once every IMU sample for
``trigger_s`` (LNDMC_TRIG_TIME) read a specific force within ``REST_ACCEL_TOL`` of g and body rates under
``REST_RATE_RPS``: the vehicle lies still. A falling vehicle reads a specific force near zero, a tumbling
one its rates; neither passes. It reads the IMU alone, not the navigation solution: after a fall and a
crash the attitude estimate, the navigation velocity and with them the usual land detector's speeds
cannot be trusted (the GPS is often isolated on its innovations by then), a wreck at rest can.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from fsw.interface import GRAVITY_MPS2, ImuSample

REST_ACCEL_TOL = 0.1 * GRAVITY_MPS2     # m/s²: |specific force| − g at rest (vibration-free wreck)
REST_RATE_RPS = 0.1                     # rad/s: body rates at rest


@dataclass
class TerminationLatch:
    """Flight termination: ``terminated``, when (``t_s``, simulated s) and why (``cause``)."""

    terminated: bool = False
    t_s: float | None = None
    cause: str = ""

    def terminate(self, t_s: float, cause: str) -> None:
        if not self.terminated:
            self.terminated, self.t_s, self.cause = True, t_s, cause


class RestDetector:
    """The terminated vehicle lies still (see the module docstring); ``at_rest`` once it does, for good."""

    def __init__(self, trigger_s: float) -> None:
        self.trigger_s = trigger_s
        self.at_rest = False
        self._still_since: float | None = None

    def update(self, t_s: float, imu: Sequence[ImuSample]) -> bool:
        for s in imu:
            still = (abs(math.hypot(*s.accel_mps2) - GRAVITY_MPS2) < REST_ACCEL_TOL
                     and math.hypot(*s.gyro_rps) < REST_RATE_RPS)
            if not still:
                self._still_since = None
            elif self._still_since is None:
                self._still_since = s.t_s
        if self._still_since is not None and t_s - self._still_since >= self.trigger_s:
            self.at_rest = True
        return self.at_rest
