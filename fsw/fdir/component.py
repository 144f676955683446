"""FDIR's members of the rate groups, and the recovery dispatch every FDIR report goes through.

Interface:

- :class:`FdirCheck` ``(fdir, limits, recovery)``: the ``fdir`` member of rg_100hz. ``run(t_s)``:
  ``FdirManager.check`` (watchdog, heartbeats, limits on :class:`~fsw.fdir.limit_values.LimitValues`)
  and its report to the recovery dispatch.
- :class:`WatchdogCheck` ``(fdir, recovery)``: the ``watchdog`` member of rg_10hz, a second
  watchdog check so that a hung rg_100hz group (which runs ``fdir``) is caught too.
- :class:`RecoveryDispatch` ``(events, navigator, commander, sensor_instances, attitude=None)``:
  ``handle(t_s, report)`` logs each fault (event ``fault``) and each action chosen for it (event
  ``recovery``), then applies the action. FAILOVER and ISOLATE switch the sources of the estimator
  that fuses them — the navigator's for IMU, GPS and baro, the attitude filter's (``attitude``, the
  6-DOF quad's ``EstimateAttitude``) for the magnetometer (FAILOVER: the faulted instance off, the
  alternate on; ISOLATE of a kind: every instance of it off); RTL, LAND, HOLD (GF_ACTION 2), EMERGENCY and TERMINATE (flight termination) go to the flight-phase machine through one path,
  :meth:`fsw.mode.commander.Commander.recover` (see there when each is applied); NONE does nothing.
"""
from __future__ import annotations

from typing import Protocol, Sequence

from fsw.estimation.navigator import Navigator
from fsw.fdir.fault import source_kind
from fsw.fdir.limit_values import LimitValues
from fsw.fdir.manager import FdirManager, FdirReport
from fsw.fdir.recovery import ActionKind, RecoveryAction
from fsw.interface import FswEvent
from fsw.ports import EventLog

_FUSED_KINDS = ("imu", "gps", "baro")     # fused by the navigator
_ATTITUDE_KINDS = ("mag",)                # fused by the attitude filter (the 6-DOF quad)
_PHASE_ACTIONS = (ActionKind.RTL, ActionKind.LAND, ActionKind.HOLD, ActionKind.EMERGENCY, ActionKind.TERMINATE)


class SourceSwitch(Protocol):
    """An estimator's handle on the sources it fuses (``enable("mag1", False)``)."""

    def enable(self, source: str, enabled: bool) -> None: ...


class PhaseRecovery(Protocol):
    """The flight-phase machine's recovery entry (the commander)."""

    def recover(self, t_s: float, kind: ActionKind, cause: str) -> None: ...


def _kind(instance: str) -> str:
    return instance.rstrip("0123456789")


class RecoveryDispatch:
    """Every FDIR report's faults and actions, logged and applied; see the module docstring."""

    def __init__(self, events: EventLog, navigator: Navigator, phase: PhaseRecovery,
                 sensor_instances: Sequence[str], attitude: SourceSwitch | None = None) -> None:
        self.events = events
        self.navigator = navigator
        self.attitude = attitude
        self.phase = phase
        self.sensor_instances = tuple(sensor_instances)

    def handle(self, t_s: float, report: FdirReport) -> None:
        for decision in report.decisions:
            f = decision.fault
            self.events.add(FswEvent(t_s, "fault", f.fault_id, {
                "fault_id": f.fault_id, "detector": f.detector, "source": f.source,
                "t_s": f.t_s, "reason": f.reason}))
            for action in decision.actions:
                self._apply(t_s, action, f.fault_id, f.source, f.reason)

    def _apply(self, t_s: float, action: RecoveryAction, fault_id: str, source: str, reason: str) -> None:
        self.events.add(FswEvent(t_s, "recovery", action.kind.value,
                                 {"action": action.kind.value, "target": action.target, "fault_id": fault_id}))
        kind = action.kind
        if kind is ActionKind.FAILOVER:
            self._switch(source.split(":")[0], False)
            self._switch(action.target, True)
        elif kind is ActionKind.ISOLATE:
            target = action.target or source_kind(source)
            instances = [s for s in self.sensor_instances if _kind(s) == target] or [target]
            for instance in instances:
                if _kind(instance) in _FUSED_KINDS or _kind(instance) in _ATTITUDE_KINDS:
                    self._switch(instance, False)
        elif kind in _PHASE_ACTIONS:
            self.phase.recover(t_s, kind, f"{fault_id}: {reason}")

    def _switch(self, instance: str, enabled: bool) -> None:
        """The estimator fusing ``instance`` takes it (on) or drops it (off)."""
        if _kind(instance) in _ATTITUDE_KINDS:
            if self.attitude is not None:
                self.attitude.enable(instance, enabled)
        else:
            self.navigator.enable(instance, enabled)


class FdirCheck:
    """The ``fdir`` member: watchdog, heartbeats and limits once per 100 Hz cycle."""

    def __init__(self, fdir: FdirManager, limits: LimitValues, recovery: RecoveryDispatch) -> None:
        self.fdir = fdir
        self.limits = limits
        self.recovery = recovery

    def run(self, t_s: float) -> None:
        self.recovery.handle(t_s, self.fdir.check(t_s, self.limits.values()))


class WatchdogCheck:
    """The ``watchdog`` member of rg_10hz: the watchdog alone, so a hung rg_100hz is caught."""

    def __init__(self, fdir: FdirManager, recovery: RecoveryDispatch) -> None:
        self.fdir = fdir
        self.recovery = recovery

    def run(self, t_s: float) -> None:
        for fault in self.fdir.watchdog.check(t_s):
            self.recovery.handle(t_s, self.fdir.report(fault))
