"""The recovery policy: which actions answer which fault, as data a scenario can replace.

A :class:`RecoveryPolicy` is an ordered tuple of :class:`RecoveryRule`; the first rule whose
``detector``, ``fault_id`` and ``source_kind`` match the fault (None matches anything) gives
the escalation, an ordered tuple of :class:`ActionKind` steps that :func:`plan` turns into
:class:`RecoveryAction` values against the current :class:`SensorHealth`:

- FAILOVER, for the fault's instance (``gps1`` for ``gps1`` or ``gps1:pos``):
  if the instance is already unhealthy (it failed before, or its kind is isolated) the fault
  was already handled and the plan is empty; if it is a standby, not the instance in use, the
  plan is ISOLATE(that instance) and ends; if it is in use and a healthy alternate of the same
  kind remains, the plan is FAILOVER(to=alternate) and ends (the lowest-numbered healthy
  alternate is chosen). Otherwise the escalation goes on to its next step.
- ISOLATE: ISOLATE(kind): stop fusing every instance of that kind and dead-reckon without it.
- RTL, LAND, HOLD, EMERGENCY, TERMINATE, NONE: emitted as they are (NONE records that no action was
  chosen). HOLD (GF_ACTION 2) holds where the vehicle is (PX4's AUTO.LOITER), ending offboard; it does
  nothing in a phase a hold cannot pause (a return or a landing already under way).
  TERMINATE is flight termination (PX4's): the motors are cut at once and stay at zero for the rest
  of the flight, and the machine goes EMERGENCY → SAFE_MODE (its terminal state in flight) with them
  cut; the vehicle falls (with a parachute, it is PX4's answer to a failure it cannot fly through).

The hierarchy is the seed's: sensor failover → subsystem isolation → EMERGENCY → SAFE_MODE;
the flight-phase machine itself goes from EMERGENCY to SAFE_MODE, so no rule names SAFE_MODE.

The default policy (:func:`default_policy`; its rows are published as data in
:mod:`fsw.recovery_policy`, with the evaluation :func:`plan` uses), its triggers and steps, first match wins:

=========  ================  =======  ==========================  ==================================
detector   fault_id          kind     trigger                      escalation
=========  ================  =======  ==========================  ==================================
limit      LIMIT_BAT_CRIT    any      remaining < BAT_CRIT_THR     LAND (PX4, ArduPilot critical)
limit      LIMIT_BAT_LOW     any      remaining < BAT_LOW_THR      RTL (PX4, ArduPilot low)
motor      MOTOR_FAILURE     any      rpm < FD_ESC_RPM_FRAC of     TERMINATE (PX4: a quad X that
                                      the filtered command,        loses a motor cannot hold its
                                      FD_ESC_TTRI                  attitude; FD_ACT_EN terminates)
heartbeat  any               esc      ESC telemetry silent         EMERGENCY (the motor may still
                                                                   run: SAFE_MODE's descent)
limit      LIMIT_TILT        any      tilt > FD_TILT_MAX           EMERGENCY (PX4 failure detector)
limit      LIMIT_FENCE       any      outside the uploaded zones   GF_ACTION: 0/1 NONE, 2 HOLD, 3 RTL
limit      LIMIT_GEOFENCE    any      beyond GF_MAX_HOR_DIST       (default), 4 TERMINATE, 5 LAND
limit      LIMIT_ALT_MAX     any      above GF_MAX_VER_DIST        (PX4's three fences, one action)
limit      any               any      floor, speed                 RTL (the return climbs to RTL alt)
watchdog   any               any      FD_WDG_MISSES missed         EMERGENCY (software hang)
heartbeat  any               gcs      GCS silent COM_DL_LOSS_T     NAV_DLL_ACT: 0 NONE, 2 RTL, 3 LAND
heartbeat  any               radio    neighbour silent             NONE (formation drops it itself)
any        any               gps      heartbeat or NIS             FAILOVER, ISOLATE, EMERGENCY
any        any               imu      heartbeat, NIS or range      FAILOVER, ISOLATE, EMERGENCY
any        any               baro     heartbeat or NIS             FAILOVER, ISOLATE (GPS altitude)
any        any               mag      heartbeat (silent or stuck), FAILOVER, ISOLATE (gyro heading)
                                      field check (garbage, wrong)
any        any               battery  battery monitor silent       FAILOVER, RTL (charge unknown)
any        any               any      anything else                EMERGENCY
=========  ================  =======  ==========================  ==================================

A scenario that prefers a controlled attempt to a fall names it in its ``[[recovery]]`` rows, e.g.
``detector = "motor"``, ``escalation = ["emergency"]`` (SAFE_MODE, motors running; the rows replace
the whole default policy, so a scenario lists every row it wants).

So losing gps1 fails over to gps2, losing gps2 as well isolates GPS and declares EMERGENCY
(the vehicle reaches SAFE_MODE); losing every IMU isolates the IMUs (the navigator then
predicts on zero acceleration with its process noise inflated, EKF_CST_ACC_NSD, fused with GPS
and baro, so the SAFE_MODE descent flies on the best remaining estimate) and declares EMERGENCY.

Losing the magnetometer (the 6-DOF quad's one) isolates it and flies on: the attitude filter keeps
its tilt from the accelerometer and integrates the heading on the bias-corrected gyro (a residual
bias of 1e-3 rad/s drifts the heading by 3.4° a minute), which holds a short mission's heading
well enough; position comes from GPS, not from the heading. PX4 does alike: the
EKF falls back to no yaw aiding and the vehicle keeps flying (COM_ARM_MAG only refuses arming). An
RTL would shorten the flight but gain nothing the gyro does not already give over its few minutes.

Interface: :class:`ActionKind`, :class:`RecoveryAction` ``(kind, target)``,
:class:`RecoveryRule`, :class:`RecoveryPolicy` (``rule_for(fault)``), :class:`RecoveryConfig`
(``from_params``), :func:`default_policy`, :func:`policy_from_specs` (a scenario's rules),
:class:`SensorHealth`, :func:`plan`.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Mapping, Sequence

from fsw.fdir.fault import Fault, instance_number, source_kind
from fsw.interface import RecoveryRuleSpec
from fsw.recovery_policy import (DEFAULT_RULE_NOTES, DLL_ACTIONS, GF_ACTIONS, default_rule_specs, plan_steps,
                                 rule_matches)


class ActionKind(Enum):
    FAILOVER = "failover"
    ISOLATE = "isolate"
    RTL = "rtl"
    LAND = "land"
    HOLD = "hold"
    EMERGENCY = "emergency"
    TERMINATE = "terminate"
    NONE = "none"


@dataclass(frozen=True, slots=True)
class RecoveryAction:
    """``target``: the instance switched to (FAILOVER) or the kind/instance isolated (ISOLATE)."""

    kind: ActionKind
    target: str | None = None


@dataclass(frozen=True, slots=True)
class RecoveryRule:
    """Matches faults by detector, fault_id and source kind (None: any)."""

    detector: str | None
    fault_id: str | None
    source_kind: str | None
    escalation: tuple[ActionKind, ...]
    note: str = ""

    def matches(self, fault: Fault) -> bool:
        return rule_matches(RecoveryRuleSpec(self.detector, self.fault_id, self.source_kind, ()),
                            fault.detector, fault.fault_id, fault.source)


@dataclass(frozen=True, slots=True)
class RecoveryPolicy:
    rules: tuple[RecoveryRule, ...]

    def rule_for(self, fault: Fault) -> RecoveryRule | None:
        """The first matching rule, or None (the manager then takes no action)."""
        return next((r for r in self.rules if r.matches(fault)), None)


# PX4's NAV_DLL_ACT values this flight software implements (1 Hold, 5 Terminate and
# 6 Lockdown have no counterpart in its flight phases).
_DLL_ACTIONS = {code: ActionKind(step) for code, step in DLL_ACTIONS.items()}


@dataclass(frozen=True, slots=True)
class RecoveryConfig:
    """``dll_action``: the answer to GCS link loss (NAV_DLL_ACT 0 none, 2 RTL, 3 land); ``gf_action``: PX4's
    GF_ACTION code answering a geofence breach (0-5, :data:`fsw.recovery_policy.GF_ACTIONS`)."""

    dll_action: ActionKind = ActionKind.RTL
    gf_action: int = 3

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> RecoveryConfig:
        code = int(params["NAV_DLL_ACT"])
        if code not in _DLL_ACTIONS:
            raise ValueError(f"NAV_DLL_ACT {code} is not supported (use 0 none, 2 RTL, 3 land)")
        gf_action = int(params["GF_ACTION"])
        if gf_action not in GF_ACTIONS:
            raise ValueError(f"GF_ACTION {gf_action} is not one of PX4's 0-5")
        return cls(dll_action=_DLL_ACTIONS[code], gf_action=gf_action)


def default_policy(config: RecoveryConfig) -> RecoveryPolicy:
    """The default rules (the published rows of :func:`fsw.recovery_policy.default_rule_specs`, the one
    source); the module docstring tabulates them."""
    code = next((c for c, kind in _DLL_ACTIONS.items() if kind is config.dll_action), None)
    if code is None:
        raise ValueError(f"dll_action {config.dll_action} is not one of NAV_DLL_ACT's {sorted(DLL_ACTIONS)}")
    return RecoveryPolicy(tuple(RecoveryRule(r.detector, r.fault_id, r.source_kind,
                                             tuple(ActionKind(step) for step in r.escalation), note)
                                for r, note in zip(default_rule_specs(code, config.gf_action), DEFAULT_RULE_NOTES,
                                                   strict=True)))


def policy_from_specs(specs: Sequence[RecoveryRuleSpec] | None) -> RecoveryPolicy | None:
    """A scenario's recovery rules (``VehicleConfig.recovery``) as a policy, or None (the default policy)."""
    if specs is None:
        return None
    return RecoveryPolicy(tuple(RecoveryRule(r.detector, r.fault_id, r.source_kind,
                                             tuple(ActionKind(step) for step in r.escalation), "scenario")
                                for r in specs))


class SensorHealth:
    """Which instances of each kind exist, which are healthy, which one is in use and which
    kinds are isolated. Until a failover names another, the lowest-numbered instance of a kind
    is the one in use. A failed instance stays failed for the rest of the flight (nothing,
    not even an operator, trusts it again in flight)."""

    def __init__(self) -> None:
        self._instances: dict[str, list[str]] = {}
        self._failed: set[str] = set()
        self._active: dict[str, str] = {}
        self._isolated: set[str] = set()

    @property
    def instances(self) -> tuple[str, ...]:
        """Every declared instance, kind by kind."""
        return tuple(i for members in self._instances.values() for i in members)

    def declare(self, instance: str) -> None:
        members = self._instances.setdefault(source_kind(instance), [])
        if instance not in members:
            members.append(instance)
            members.sort(key=instance_number)

    def is_declared(self, instance: str) -> bool:
        return instance in self._instances.get(source_kind(instance), [])

    def is_healthy(self, instance: str) -> bool:
        return (self.is_declared(instance) and instance not in self._failed
                and source_kind(instance) not in self._isolated)

    def healthy_instances(self, kind: str) -> tuple[str, ...]:
        return tuple(i for i in self._instances.get(kind, []) if self.is_healthy(i))

    def active(self, kind: str) -> str | None:
        """The instance in use for ``kind``; None if none was declared or the kind is isolated."""
        if kind in self._isolated:
            return None
        members = self._instances.get(kind, [])
        return self._active.get(kind, members[0] if members else None)

    def alternate(self, kind: str, excluding: str) -> str | None:
        """The lowest-numbered healthy instance of ``kind`` other than ``excluding``."""
        return next((i for i in self.healthy_instances(kind) if i != excluding), None)

    def is_isolated(self, kind: str) -> bool:
        return kind in self._isolated

    def mark_failed(self, instance: str) -> None:
        self._failed.add(instance)

    def set_active(self, kind: str, instance: str) -> None:
        self._active[kind] = instance

    def isolate(self, kind: str) -> None:
        self._isolated.add(kind)


def plan(escalation: tuple[ActionKind, ...], fault: Fault,
         health: SensorHealth) -> tuple[RecoveryAction, ...]:
    """The actions ``escalation`` gives for ``fault`` in the current ``health`` (not changed); the
    semantics are :func:`fsw.recovery_policy.plan_steps`'s, the one evaluation."""
    steps = plan_steps(tuple(step.value for step in escalation), fault.source, health)
    return tuple(RecoveryAction(ActionKind(step), target) for step, target in steps)
