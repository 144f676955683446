"""The thrust-loss check of the point mass (its actuators' failure detector), and its rate-group member.

Interface:

- :class:`ThrustCheckConfig` ``(frac, persistence_s, accel_min_mps2, mass_kg)``, ``from_params``:
  FD_THR_FRAC, FD_THR_TTRI, FD_THR_MIN (this module's ``PARAMS``) and VEH_MASS.
- :class:`ThrustLossCheck` ``(config)``: ``update(t_s, thrust_n, flying, imu)`` once per 100 Hz tick with the
  thrust vector the vehicle was last commanded (ENU N, hover trim included), whether it is a flight command,
  and the IMU samples that arrived; returns the new :class:`~fsw.fdir.fault.Fault` records (one
  ``THRUST_LOSS``, detector ``"motor"``, source ``"thrust"``, latched for the flight).
- :class:`ThrustCheck` ``(check, inputs, actuator, fdir, recovery)``: the ``thrust_check`` member of rg_100hz on
  the point mass (not the 6-DOF quad, whose ESC telemetry the motor check reads), after ``navigate``;
  ``reconfigure(params)``.

Why: the point mass has no ESC telemetry, so when its thrust stops reaching the air (its ACT_CMD lost on the
bus, ``can:off:2``: the ESCs hold the last command, then cut after their signal-loss timeout) nothing in the
flight software saw it; the vehicle fell from its cruise height and the first fault was a GPS velocity
innovation 2.05 s later, after the impact, blaming the GPS. PX4's failure detector watches the attitude and
the ESCs; the point mass's equivalent is its accelerometer: the specific force it measures is the thrust
over the mass less the drag, so with the motors cut it reads nearly zero (free fall) while the command asks
for about 1 g.

The test: the measured specific force along the commanded thrust's direction (the IMU's, body = ENU on the
point mass) below FD_THR_FRAC of |thrust| / VEH_MASS while that command asks for at least FD_THR_MIN
(m/s²) and is a flight command, in every IMU sample of a tick, for FD_THR_TTRI (the samples' own times). Only
too little is a fault: on the ground the ground's reaction adds specific force, and a gust's drag is a few
tenths of a m/s² (0.15 N·s/m · 5 m/s over 1.2 kg) against the 9.8 of hover. Units SI, seconds simulated.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from fsw.fdir.component import RecoveryDispatch
from fsw.fdir.fault import Fault
from fsw.fdir.manager import FdirManager
from fsw.interface import ImuSample
from fsw.paramdef import ParamDef
from fsw.ports import ActuatorPort, InputPort

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("FD_THR_FRAC", 0.3, "-", 0.0, 0.95,
             "Thrust loss (point mass): measured specific force below this fraction of the commanded"),
    ParamDef("FD_THR_TTRI", 0.1, "s", 0.0, 5.0, "Time the thrust must stay below FD_THR_FRAC to raise a thrust loss"),
    ParamDef("FD_THR_MIN", 4.9, "m/s^2", 0.0, 100.0,
             "Commanded specific force (thrust over VEH_MASS) below which no thrust loss is declared"),
)


@dataclass(frozen=True, slots=True)
class ThrustCheckConfig:
    """``frac`` (-), ``persistence_s`` (s), ``accel_min_mps2`` (m/s²), ``mass_kg`` (kg)."""

    frac: float
    persistence_s: float
    accel_min_mps2: float
    mass_kg: float

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> ThrustCheckConfig:
        return cls(p["FD_THR_FRAC"], p["FD_THR_TTRI"], p["FD_THR_MIN"], p["VEH_MASS"])


class ThrustLossCheck:
    """Measured specific force against the commanded thrust; see the module docstring."""

    fault_id = "THRUST_LOSS"

    def __init__(self, config: ThrustCheckConfig) -> None:
        self.config = config
        self._low_since: float | None = None
        self._raised = False

    def update(self, t_s: float, thrust_n, flying: bool, imu: Sequence[ImuSample]) -> list[Fault]:
        if self._raised or not imu:
            return []
        c = self.config
        u = np.asarray(thrust_n, dtype=float).reshape(-1)
        asked = float(np.linalg.norm(u)) / c.mass_kg if u.size == 3 else 0.0
        if not flying or asked < c.accel_min_mps2:
            self._low_since = None
            return []
        axis = u / (asked * c.mass_kg)
        measured = max(float(np.dot(s.accel_mps2, axis)) for s in imu)
        if measured >= c.frac * asked:
            self._low_since = None
            return []
        t_sample = max(s.t_s for s in imu)
        if self._low_since is None:
            self._low_since = t_sample
        held_s = t_sample - self._low_since
        if held_s < c.persistence_s - 1e-9:
            return []
        self._raised = True
        return [Fault(self.fault_id, "motor", "thrust", t_s,
                      f"thrust lost: {measured:.2f} m/s^2 measured along the command, < FD_THR_FRAC {c.frac:.2f} x "
                      f"{asked:.2f} m/s^2 commanded, for {held_s:.2f} s")]


class ThrustCheck:
    """The ``thrust_check`` member of rg_100hz (point mass only); see the module docstring."""

    def __init__(self, check: ThrustLossCheck, inputs: InputPort, actuator: ActuatorPort, fdir: FdirManager,
                 recovery: RecoveryDispatch) -> None:
        self.check = check
        self.inputs = inputs
        self.actuator = actuator
        self.fdir = fdir
        self.recovery = recovery

    def reconfigure(self, p: Mapping[str, float]) -> None:
        self.check.config = ThrustCheckConfig.from_params(p)

    def run(self, t_s: float) -> None:
        cmd = self.actuator.cmd         # the command the plant flew since the last tick (actuate runs later)
        if cmd.mode != "thrust":
            return
        for fault in self.check.update(t_s, cmd.value, self.actuator.flying, self.inputs.latest.sensors.imu):
            self.recovery.handle(t_s, self.fdir.report(fault))
