"""FDIR: fault detection, isolation and recovery (seed §9.2).

Four detectors, each a small class that returns :class:`~fsw.fdir.fault.Fault` records
(``fault_id``, ``detector``, ``source``, ``t_s``, ``reason``), behind one facade:

==============================================  ===========  =================================
detector                                        model        covers
==============================================  ===========  =================================
:class:`~fsw.fdir.watchdog.Watchdog`            push         missed rate-group deadlines
:class:`~fsw.fdir.heartbeat.HeartbeatMonitor`   pull         period + jitter silence, repeats
:class:`~fsw.fdir.limits.LimitChecker`          event        value vs parameter watchpoints
:class:`~fsw.fdir.kalman.KalmanDetector`        statistical  windowed NIS χ² test
==============================================  ===========  =================================

- :mod:`fsw.fdir.manager`: :class:`FdirManager` owns the four, latches the first fault as
  ``primary_fault``, keeps ``history`` and answers each new fault from the recovery policy.
- :mod:`fsw.fdir.recovery`: the policy as data (ordered rules → escalation of
  FAILOVER / ISOLATE / RTL / LAND / EMERGENCY / TERMINATE / NONE) and the instance health table.
- :mod:`fsw.fdir.motor`: the 6-DOF quad's motor-failure check (ESC rpm against the lag-filtered
  motor command, ``MOTOR_FAILURE``), its rate-group member and its ``PARAMS`` (FD_ESC_*); it reports
  through ``FdirManager.report``.
- :mod:`fsw.fdir.params`: ``PARAMS``, the parameters the package reads.

Units: SI; times are simulated seconds handed in as ``t_s``; FDIR never reads a clock.
"""
from __future__ import annotations

from fsw.fdir.fault import Fault, instance_number, source_instance, source_kind
from fsw.fdir.heartbeat import HeartbeatConfig, HeartbeatMonitor
from fsw.fdir.kalman import KalmanConfig, KalmanDetector
from fsw.fdir.limits import (LimitChecker, LimitConfig, WatchPoint, WatchStatus, WpResult, WpState,
                             default_watchpoints)
from fsw.fdir.manager import Decision, FdirConfig, FdirManager, FdirReport
from fsw.fdir.recovery import (ActionKind, RecoveryAction, RecoveryConfig, RecoveryPolicy,
                               RecoveryRule, SensorHealth, default_policy)
from fsw.fdir.watchdog import Watchdog, WatchdogConfig

__all__ = [
    "ActionKind", "Decision", "Fault", "FdirConfig", "FdirManager", "FdirReport",
    "HeartbeatConfig", "HeartbeatMonitor", "KalmanConfig", "KalmanDetector", "LimitChecker",
    "LimitConfig", "RecoveryAction", "RecoveryConfig", "RecoveryPolicy", "RecoveryRule",
    "SensorHealth", "WatchPoint", "WatchStatus", "Watchdog", "WatchdogConfig", "WpResult",
    "WpState", "default_policy", "default_watchpoints", "instance_number", "source_instance",
    "source_kind",
]
