"""FdirManager: the facade over the four detectors, the primary-fault latch and the recovery policy.

Feeds (all times simulated seconds):

- ``register_rate_group(group, period_s, t_s)``, ``stroke(group, t_s)``: the watchdog.
- ``register_sensor(instance, period_s, t_s)``: a sensor instance (``"gps1"``) monitored from
  registration with the start-up grace and the sensor jitter allowance, and declared to the
  health table (failover candidates). ``register_gcs(t_s)``: the GCS link, timeout
  COM_DL_LOSS_T, armed on its first heartbeat. ``register_link(source, period_s, jitter_s,
  t_s)``: any other link (``"radio:v3"``), armed on its first beat.
- ``beat(source, t_s, counter=None, t_valid_s=None)``: a frame arrived (repeated counters are not beats;
  with its time of validity, a late one raises HB_LATENCY).
- ``bus.add(t_s, count)``: frames the bus node dropped (:mod:`fsw.fdir.bus`).
- ``check(t_s, limit_values) -> FdirReport``: runs the watchdog, then the heartbeat monitor, the
  bus-error monitor, then the limit checker (``limit_values`` by the names in :mod:`fsw.fdir.limits`; None or
  absent is STALE). Call it once per tick of the rate group it was built for
  (``check_rate_hz``, which sets the limit persistences).
- ``reconfigure(params)``: changed parameters at once (see the method); ``retime_link(source,
  jitter_s)``: a link's new jitter allowance.
- ``nis(source, t_s, nis, dof) -> FdirReport``: one innovation of a measurement channel.
- ``report(fault) -> FdirReport``: a fault from a detector outside FDIR, handled the same way.

Each new fault is appended to ``history``; the first ever becomes ``primary_fault`` and is never
overwritten (it preserves the root cause). For each new fault, in order, the recovery policy
gives the actions (see :mod:`fsw.fdir.recovery`) and the manager updates its own
:class:`~fsw.fdir.recovery.SensorHealth`: the faulted instance of a failover-able kind is
marked failed, FAILOVER moves the kind's active instance, ISOLATE of a kind isolates it.

:class:`FdirReport` carries the faults, one :class:`Decision` per fault, the flattened
``actions``, and ``new_primary`` (the primary fault if it was latched by this call: the
rising edge on which to send the flight-phase machine its FAULT event).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

from fsw.fdir.bus import BusErrorConfig, BusErrorMonitor
from fsw.fdir.fault import Fault, source_instance, source_kind
from fsw.fdir.heartbeat import GCS_HEARTBEAT_PERIOD_S, HeartbeatConfig, HeartbeatMonitor
from fsw.fdir.kalman import KalmanConfig, KalmanDetector
from fsw.fdir.limits import LimitChecker, LimitConfig, WatchPoint, default_watchpoints
from fsw.fdir.recovery import (ActionKind, RecoveryAction, RecoveryConfig, RecoveryPolicy,
                               SensorHealth, default_policy, plan)
from fsw.fdir.watchdog import Watchdog, WatchdogConfig


@dataclass(frozen=True, slots=True)
class FdirConfig:
    """The settings of the four detectors and of the default recovery policy."""

    watchdog: WatchdogConfig
    heartbeat: HeartbeatConfig
    limits: LimitConfig
    kalman: KalmanConfig
    recovery: RecoveryConfig

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> FdirConfig:
        return cls(WatchdogConfig.from_params(params), HeartbeatConfig.from_params(params),
                   LimitConfig.from_params(params), KalmanConfig.from_params(params),
                   RecoveryConfig.from_params(params))


@dataclass(frozen=True, slots=True)
class Decision:
    """The actions chosen for one fault (empty if it was already handled)."""

    fault: Fault
    actions: tuple[RecoveryAction, ...]


@dataclass(frozen=True, slots=True)
class FdirReport:
    faults: tuple[Fault, ...] = ()
    decisions: tuple[Decision, ...] = ()
    new_primary: Fault | None = None

    @property
    def actions(self) -> tuple[RecoveryAction, ...]:
        return tuple(a for d in self.decisions for a in d.actions)


class FdirManager:
    """The four detectors behind one interface; see the module docstring."""

    def __init__(self, config: FdirConfig, params: Mapping[str, float], check_rate_hz: float,
                 policy: RecoveryPolicy | None = None,
                 watchpoints: Sequence[WatchPoint] | None = None) -> None:
        if check_rate_hz <= 0.0:
            raise ValueError(f"check_rate_hz must be positive, got {check_rate_hz}")
        self.config = config
        self.params = params  # limit thresholds are read from it at every check
        self.check_rate_hz = check_rate_hz
        self._default_policy = policy is None
        self._default_watchpoints = watchpoints is None
        self.policy = policy if policy is not None else default_policy(config.recovery)
        self.watchdog = Watchdog(config.watchdog)
        self.heartbeat = HeartbeatMonitor(config.heartbeat)
        self.limits = LimitChecker(watchpoints if watchpoints is not None
                                   else default_watchpoints(config.limits, check_rate_hz))
        self.kalman = KalmanDetector(config.kalman)
        self.bus = BusErrorMonitor(BusErrorConfig.from_params(params))
        self.health = SensorHealth()
        self._history: list[Fault] = []
        self._decisions: list[Decision] = []

    @classmethod
    def from_params(cls, params: Mapping[str, float], check_rate_hz: float,
                    policy: RecoveryPolicy | None = None) -> FdirManager:
        return cls(FdirConfig.from_params(params), params, check_rate_hz, policy)

    def reconfigure(self, params: Mapping[str, float]) -> None:
        """Take changed parameters at once, keeping every detector's history: the watchdog's miss
        count, the sensors' jitter allowances and the GCS link timeout, the χ² window and
        false-alarm rate, the default limit table's persistences (FD_TILT_TTRI, FD_LIM_TTRI;
        each watchpoint's current excursion is kept) and the default policy's NAV_DLL_ACT."""
        self.config = FdirConfig.from_params(params)
        self.watchdog.config = self.config.watchdog
        self.heartbeat.config = self.config.heartbeat
        self.kalman.reconfigure(self.config.kalman)
        self.bus.config = BusErrorConfig.from_params(params)
        if self._default_policy:
            self.policy = default_policy(self.config.recovery)
        for instance in self.health.instances:
            self.heartbeat.retime(instance, self.config.heartbeat.sensor_jitter_s(self.heartbeat.period_s(instance)))
        if self.heartbeat.is_registered("gcs"):
            self.heartbeat.retime("gcs", self._gcs_jitter_s())
        if self._default_watchpoints:      # FD_TILT_TTRI and FD_LIM_TTRI: the persistences
            for wp in default_watchpoints(self.config.limits, self.check_rate_hz):
                self.limits.set_persistence(wp.wp_id, wp.persistence)

    def retime_link(self, source: str, jitter_s: float) -> None:
        """A new jitter allowance (s) for a link registered with :meth:`register_link`."""
        self.heartbeat.retime(source, jitter_s)

    # -- registration -------------------------------------------------------------------
    def register_rate_group(self, group: str, period_s: float, t_s: float) -> None:
        self.watchdog.register(group, period_s, t_s)

    def register_sensor(self, instance: str, period_s: float, t_s: float) -> None:
        """Monitor sensor ``instance`` (e.g. ``"gps1"``) from ``t_s`` and make it a failover candidate."""
        jitter_s = self.config.heartbeat.sensor_jitter_s(period_s)
        self.heartbeat.register(instance, period_s, jitter_s, t_s, arm_on_first_beat=False)
        self.health.declare(instance)

    def register_gcs(self, t_s: float) -> None:
        """The GCS link: 1 Hz MAVLink heartbeats, lost after COM_DL_LOSS_T of silence."""
        self.heartbeat.register("gcs", GCS_HEARTBEAT_PERIOD_S, self._gcs_jitter_s(), t_s, arm_on_first_beat=True)

    def _gcs_jitter_s(self) -> float:
        return max(0.0, self.config.heartbeat.gcs_timeout_s - GCS_HEARTBEAT_PERIOD_S)

    def register_link(self, source: str, period_s: float, jitter_s: float, t_s: float) -> None:
        """A link such as a radio neighbour (``"radio:v3"``), monitored once first heard."""
        self.heartbeat.register(source, period_s, jitter_s, t_s, arm_on_first_beat=True)

    # -- feeds ----------------------------------------------------------------------------
    def stroke(self, group: str, t_s: float) -> None:
        self.watchdog.stroke(group, t_s)

    def beat(self, source: str, t_s: float, counter: int | None = None, t_valid_s: float | None = None) -> bool:
        return self.heartbeat.beat(source, t_s, counter, t_valid_s)

    def check(self, t_s: float, limit_values: Mapping[str, float | None]) -> FdirReport:
        """Watchdog, heartbeat and limits at ``t_s``; the new faults and their actions."""
        faults = self.watchdog.check(t_s)
        faults += self.heartbeat.check(t_s)
        faults += self.bus.check(t_s)
        faults += self.limits.evaluate(t_s, limit_values, self.params)
        return self._handle(faults)

    def nis(self, source: str, t_s: float, nis: float, dof: int) -> FdirReport:
        """One NIS value of channel ``source`` (e.g. ``"gps1:pos"``, 3 dof)."""
        fault = self.kalman.update(source, t_s, nis, dof)
        return self._handle([fault] if fault is not None else [])

    def report(self, fault: Fault) -> FdirReport:
        """Handle a fault raised outside the four detectors exactly like theirs."""
        return self._handle([fault])

    # -- state ----------------------------------------------------------------------------
    @property
    def primary_fault(self) -> Fault | None:
        """The first fault ever detected; never overwritten."""
        return self._history[0] if self._history else None

    @property
    def history(self) -> tuple[Fault, ...]:
        """Every fault, in the order detected."""
        return tuple(self._history)

    @property
    def decisions(self) -> tuple[Decision, ...]:
        """Every fault with the actions chosen for it, in order."""
        return tuple(self._decisions)

    # -- recovery -------------------------------------------------------------------------
    def _handle(self, faults: Sequence[Fault]) -> FdirReport:
        if not faults:
            return FdirReport()
        had_primary = bool(self._history)
        decisions = tuple(self._decide(f) for f in faults)
        self._history.extend(faults)
        self._decisions.extend(decisions)
        return FdirReport(tuple(faults), decisions, None if had_primary else self._history[0])

    def _decide(self, fault: Fault) -> Decision:
        rule = self.policy.rule_for(fault)
        if rule is None:
            return Decision(fault, (RecoveryAction(ActionKind.NONE),))
        instance = source_instance(fault.source)
        uses_failover = ActionKind.FAILOVER in rule.escalation
        if uses_failover:
            self.health.declare(instance)
        actions = plan(rule.escalation, fault, self.health)
        if uses_failover:
            self.health.mark_failed(instance)
        for action in actions:
            self._apply(action, fault)
        return Decision(fault, actions)

    def _apply(self, action: RecoveryAction, fault: Fault) -> None:
        if action.kind is ActionKind.FAILOVER and action.target is not None:
            self.health.set_active(source_kind(fault.source), action.target)
        elif action.kind is ActionKind.ISOLATE and action.target == source_kind(fault.source):
            self.health.isolate(action.target)
