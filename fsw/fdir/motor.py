"""The motor-failure check (PX4's failure detector for an ESC or motor that stops delivering), and its rate-group member.

Interface:

- :class:`MotorCheckConfig` ``(rpm_frac, persistence_s, cmd_min, omega_max_rps, tau_motor_s)``, ``from_params``:
  FD_ESC_RPM_FRAC, FD_ESC_TTRI, FD_ESC_CMD_MIN (this module's ``PARAMS``), MOT_W_MAX and VEH_TAU_MOT.
- :class:`MotorFailureCheck` ``(config, n_motors=4, dt_s=0.01)``: ``update(t_s, commands, flying, samples)``
  once per 100 Hz tick with the motor commands the rotors were last given (the mixer's u in [0, 1], the
  fraction of MOT_W_MAX), whether they are a flight command (armed and flying) and the ESC samples that
  arrived; returns the new :class:`~fsw.fdir.fault.Fault` records (``MOTOR_FAILURE``, detector
  ``"motor"``, source ``"motor<i>"``, 1-based as the ESC instances). ``expected_rpm``: the lag-filtered
  commanded rotor speed of each motor (rpm).
- :class:`MotorCheck` ``(check, inputs, actuator, fdir, recovery)``: the ``motor_check`` member of
  rg_100hz on the 6-DOF quad (airframe quad_x only). ``run(t_s)``: the ESC frames and the actuator
  port's motor command go to the check (the frames' heartbeats, ``esc<i>``, registered as sensors so
  that a silent ESC raises HB_TIMEOUT like any sensor, are Ingest's, as every sensor's), and its faults through ``FdirManager.report`` to the
  recovery dispatch. ``reconfigure(params)``: the check's settings follow at once (its filter and
  persistence state are kept).

The test, per motor: the rotor follows its command with the motor lag τ_m (VEH_TAU_MOT), so the speed a
healthy motor should have is the command low-passed with that lag, ω̂ = LPF_τ(u·MOT_W_MAX) (exact
discretisation per tick, the same first-order lag the motor has); a fast command change therefore moves
the expectation only as fast as the rotor can follow, and is no fault. A motor is failing while its
measured rpm < FD_ESC_RPM_FRAC · ω̂·60/(2π) and ω̂ ≥ FD_ESC_CMD_MIN · MOT_W_MAX (a command near zero
says nothing); the fault is raised once the condition has held for FD_ESC_TTRI (PX4's FD_FAIL_R_TTRI
style persistence, measured on the ESC samples' own times) while the command is a flight command.
Any healthy sample, a command below the floor or a non-flight command ends the excursion. Each motor's
fault is raised once (latched for the flight, like every FDIR fault).

What it does not see: a damaged propeller (motor:wrong) keeps its rotor speed while losing thrust, so
rpm against command looks healthy; that shows only in the attitude (the tilt limit). Units: rpm for
the ESC speeds, rad/s for MOT_W_MAX, seconds (simulated) for times.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from fsw.fdir.component import RecoveryDispatch
from fsw.fdir.fault import Fault
from fsw.fdir.manager import FdirManager
from fsw.interface import EscSample
from fsw.paramdef import ParamDef
from fsw.ports import ActuatorPort, InputPort

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
ESC_PERIOD_S = 0.02          # the ESC telemetry's 50 Hz (simhost.sensors.esc; PX4 gives 10-50 Hz per ESC)

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("FD_ESC_RPM_FRAC", 0.5, "-", 0.05, 0.95,
             "Motor failure: measured rpm below this fraction of the lag-filtered commanded rpm"),
    ParamDef("FD_ESC_TTRI", 0.1, "s", 0.0, 5.0,
             "Time the rpm must stay below FD_ESC_RPM_FRAC of the command to raise a motor failure"),
    ParamDef("FD_ESC_CMD_MIN", 0.2, "-", 0.0, 1.0,
             "Filtered motor command (fraction of MOT_W_MAX) below which no motor failure is declared"),
)


@dataclass(frozen=True, slots=True)
class MotorCheckConfig:
    """``rpm_frac`` (-), ``persistence_s`` (s), ``cmd_min`` (fraction of ``omega_max_rps``),
    ``omega_max_rps`` (rad/s at u = 1), ``tau_motor_s`` (s, the motor lag)."""

    rpm_frac: float
    persistence_s: float
    cmd_min: float
    omega_max_rps: float
    tau_motor_s: float

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> MotorCheckConfig:
        return cls(p["FD_ESC_RPM_FRAC"], p["FD_ESC_TTRI"], p["FD_ESC_CMD_MIN"], p["MOT_W_MAX"], p["VEH_TAU_MOT"])


class MotorFailureCheck:
    """Measured rotor speed against the lag-filtered command, per motor; see the module docstring."""

    fault_id = "MOTOR_FAILURE"

    def __init__(self, config: MotorCheckConfig, n_motors: int = 4, dt_s: float = 0.01) -> None:
        self.config = config
        self.dt_s = dt_s
        self._omega_hat = [0.0] * n_motors           # rad/s: the speed a healthy rotor has now
        self._low_since: list[float | None] = [None] * n_motors
        self._raised = [False] * n_motors

    @property
    def expected_rpm(self) -> tuple[float, ...]:
        return tuple(w * RPM_PER_RAD_S for w in self._omega_hat)

    def update(self, t_s: float, commands: Sequence[float], flying: bool,
               samples: Sequence[EscSample]) -> list[Fault]:
        c = self.config
        # The motor lag, discretised exactly over one tick: the rotors were driven by these commands
        # since the previous tick.
        alpha = 1.0 - math.exp(-self.dt_s / c.tau_motor_s)
        for i, u in enumerate(commands[:len(self._omega_hat)]):
            target = (float(u) if flying else 0.0) * c.omega_max_rps
            self._omega_hat[i] += alpha * (target - self._omega_hat[i])
        faults = []
        for s in samples:
            i = s.instance - 1
            if not 0 <= i < len(self._omega_hat) or self._raised[i]:
                continue
            omega_hat = self._omega_hat[i]
            expected_rpm = omega_hat * RPM_PER_RAD_S
            low = flying and omega_hat >= c.cmd_min * c.omega_max_rps and s.rpm < c.rpm_frac * expected_rpm
            if not low:
                self._low_since[i] = None
                continue
            if self._low_since[i] is None:
                self._low_since[i] = s.t_s
            held_s = s.t_s - self._low_since[i]
            if held_s >= c.persistence_s - 1e-9:
                self._raised[i] = True
                faults.append(Fault(self.fault_id, "motor", f"motor{s.instance}", t_s,
                                    f"motor{s.instance}: {s.rpm:.0f} rpm < FD_ESC_RPM_FRAC {c.rpm_frac:.2f} x "
                                    f"{expected_rpm:.0f} rpm commanded (lag-filtered) for {held_s:.2f} s"))
        return faults


class MotorCheck:
    """The ``motor_check`` member of rg_100hz (6-DOF quad only); see the module docstring."""

    def __init__(self, check: MotorFailureCheck, inputs: InputPort, actuator: ActuatorPort, fdir: FdirManager,
                 recovery: RecoveryDispatch) -> None:
        self.check = check
        self.inputs = inputs
        self.actuator = actuator
        self.fdir = fdir
        self.recovery = recovery

    def reconfigure(self, p: Mapping[str, float]) -> None:
        self.check.config = MotorCheckConfig.from_params(p)

    def run(self, t_s: float) -> None:
        samples = self.inputs.latest.sensors.esc      # their heartbeats: Ingest, as every sensor's
        cmd = self.actuator.cmd
        commands = tuple(float(u) for u in cmd.value) if cmd.mode == "motors" else ()
        for fault in self.check.update(t_s, commands, self.actuator.flying, samples):
            self.recovery.handle(t_s, self.fdir.report(fault))
