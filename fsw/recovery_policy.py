"""The default recovery policy as data, and its evaluation: published, so a harness can read it.

This is the one source of the default policy's rows and of how a row is chosen and planned;
:mod:`fsw.fdir.recovery` builds its :class:`~fsw.fdir.recovery.RecoveryPolicy` from
:func:`default_rule_specs` and plans with :func:`plan_steps`, and a test harness that predicts
what a fault must end in evaluates the same rows with the same functions (nothing restated).

Interface (plain data and pure functions, no fsw internals):

- :data:`DLL_ACTIONS`: PX4's NAV_DLL_ACT values implemented here → the step (0 none, 2 rtl, 3 land).
- :data:`GF_ACTIONS`: PX4's GF_ACTION values → the step (0 none, 1 warning: none, the fault's STATUSTEXT is
  the warning; 2 hold, 3 rtl, 4 terminate, 5 land), for :data:`GEOFENCE_FAULT_IDS` (PX4's three fences:
  the uploaded zones, GF_MAX_HOR_DIST, GF_MAX_VER_DIST; PX4 src/modules/navigator/navigator_main.cpp
  geofence_breach_check, the commander's failsafe on geofence_result).
- :func:`default_rule_specs` ``(nav_dll_act=2, gf_action=3) -> tuple[RecoveryRuleSpec, ...]``: the default
  rows in order (first match wins); :data:`DEFAULT_RULE_NOTES` says why each row is there (same order).
- :func:`source_instance`, :func:`source_kind`: a fault source's instance and kind (``"gps1:pos"`` →
  ``"gps1"``, ``"gps"``).
- :func:`first_rule` ``(rules, detector, fault_id, source) -> RecoveryRuleSpec | None``.
- :func:`plan_steps` ``(escalation, source, health) -> tuple[(step, target), ...]``: the FAILOVER /
  ISOLATE semantics below against ``health`` (a :class:`HealthView`: ``is_healthy``, ``active``,
  ``alternate``), steps as the strings of :class:`~fsw.interface.RecoveryRuleSpec`.

FAILOVER, for the fault's instance (``gps1`` for ``gps1`` or ``gps1:pos``): if the instance is already
unhealthy the fault was already handled and the plan is empty; if it is a standby (not the instance
in use) the plan is ISOLATE(that instance) and ends; if it is in use and a healthy alternate of the
same kind remains, the plan is FAILOVER(to=alternate) and ends (the lowest-numbered healthy
alternate). Otherwise the escalation goes on to its next step. ISOLATE: isolate the whole kind. The
other steps (rtl, land, emergency, terminate, none) are emitted as they are.
"""
from __future__ import annotations

from typing import Protocol, Sequence

from fsw.interface import RecoveryRuleSpec

# PX4's NAV_DLL_ACT values this flight software implements (1 Hold, 5 Terminate and 6 Lockdown have no
# counterpart in its flight phases).
DLL_ACTIONS: dict[int, str] = {0: "none", 2: "rtl", 3: "land"}

# PX4's GF_ACTION values (geofence_result GF_ACTION_*): 1 Warning is "none" here, since every fault is
# announced in a STATUSTEXT anyway; 2 Hold is a hold where the vehicle is (AUTO.LOITER).
GF_ACTIONS: dict[int, str] = {0: "none", 1: "none", 2: "hold", 3: "rtl", 4: "terminate", 5: "land"}
GEOFENCE_FAULT_IDS = ("LIMIT_FENCE", "LIMIT_GEOFENCE", "LIMIT_ALT_MAX")

_FAILOVER_CHAIN = ("failover", "isolate", "emergency")


def default_rule_specs(nav_dll_act: int = 2, gf_action: int = 3) -> tuple[RecoveryRuleSpec, ...]:
    """The default rows, first match wins (``nav_dll_act``: the GCS-loss answer, NAV_DLL_ACT; ``gf_action``:
    the geofence breach's, GF_ACTION)."""
    if nav_dll_act not in DLL_ACTIONS:
        raise ValueError(f"NAV_DLL_ACT {nav_dll_act} is not supported (use 0 none, 2 RTL, 3 land)")
    if gf_action not in GF_ACTIONS:
        raise ValueError(f"GF_ACTION {gf_action} is not one of PX4's 0-5")
    R = RecoveryRuleSpec
    return (
        R("limit", "LIMIT_BAT_CRIT", None, ("land",)),
        R("limit", "LIMIT_BAT_LOW", None, ("rtl",)),
        R("motor", "MOTOR_FAILURE", None, ("terminate",)),
        R("motor", "THRUST_LOSS", None, ("terminate",)),
        R("heartbeat", "HB_LATENCY", None, ("none",)),
        R("heartbeat", "HB_ALL_SILENT", None, ("emergency",)),
        R("heartbeat", None, "esc", ("emergency",)),
        R("limit", "LIMIT_TILT", None, ("emergency",)),
        *(R("limit", fault_id, None, (GF_ACTIONS[gf_action],)) for fault_id in GEOFENCE_FAULT_IDS),
        R("limit", None, None, ("rtl",)),
        R("watchdog", None, None, ("emergency",)),
        R("heartbeat", None, "gcs", (DLL_ACTIONS[nav_dll_act],)),
        R("heartbeat", None, "formation", ("rtl",)),
        R("heartbeat", None, "radio", ("none",)),
        R(None, None, "gps", _FAILOVER_CHAIN),
        R(None, None, "imu", _FAILOVER_CHAIN),
        R(None, None, "baro", ("failover", "isolate")),
        R(None, None, "mag", ("failover", "isolate")),
        R(None, None, "battery", ("failover", "rtl")),
        R("bus", None, None, ("none",)),
        R(None, None, None, ("emergency",)),
    )


DEFAULT_RULE_NOTES: tuple[str, ...] = (
    "battery critical: land", "battery low: return", "motor lost: flight termination",
    "thrust lost (point mass): flight termination", "a late sample: fused at its time of validity, fly on",
    "every sensor silent at once: their bus is lost", "ESC telemetry lost: the motor may still run",
    "loss of attitude control",
    "geofence zone breach: GF_ACTION", "GF_MAX_HOR_DIST breach: GF_ACTION", "GF_MAX_VER_DIST breach: GF_ACTION",
    "envelope breach (floor, speed): return", "software hang", "GCS link lost: NAV_DLL_ACT",
    "a follower's leader silent for FORM_LDR_TOUT: formation lost, return home",
    "neighbour silent: formation drops it", "GPS lost", "IMU lost: coast on GPS and baro",
    "baro lost: GPS altitude", "mag lost: heading on the gyro, fly on", "battery monitor lost",
    "frames dropped on the bus: logged, the lost samples are the sensors' heartbeats' to judge", "unforeseen fault",
)


def source_instance(source: str) -> str:
    """The instance a source belongs to: ``"gps1:pos"`` → ``"gps1"``; a head with no instance number is its
    own instance (``"radio:v3"``, ``"gcs"``)."""
    head = source.split(":", 1)[0]
    return head if head[-1:].isdigit() else source


def source_kind(source: str) -> str:
    """The kind of a source: ``"gps1:pos"`` → ``"gps"``, ``"radio:v3"`` → ``"radio"``, ``"rg_50hz"`` stays."""
    head = source.split(":", 1)[0]
    return head.rstrip("0123456789") or head


def rule_matches(rule: RecoveryRuleSpec, detector: str, fault_id: str, source: str) -> bool:
    """Whether ``rule`` matches a fault (None in the rule matches anything)."""
    return ((rule.detector is None or rule.detector == detector)
            and (rule.fault_id is None or rule.fault_id == fault_id)
            and (rule.source_kind is None or rule.source_kind == source_kind(source)))


def first_rule(rules: Sequence[RecoveryRuleSpec], detector: str, fault_id: str,
               source: str) -> RecoveryRuleSpec | None:
    """The first row matching the fault, or None (no action is then taken)."""
    return next((r for r in rules if rule_matches(r, detector, fault_id, source)), None)


class HealthView(Protocol):
    """What planning reads of the sensor health: instance names as ``gps1``, kinds as ``gps``."""

    def is_healthy(self, instance: str) -> bool: ...

    def active(self, kind: str) -> str | None: ...

    def alternate(self, kind: str, excluding: str) -> str | None: ...


def plan_steps(escalation: Sequence[str], source: str, health: HealthView) -> tuple[tuple[str, str | None], ...]:
    """The (step, target) actions ``escalation`` gives for a fault of ``source`` in ``health``; see the
    module docstring for FAILOVER and ISOLATE. ``target``: the alternate (failover), the instance or kind
    isolated (isolate), None for the others."""
    instance, kind = source_instance(source), source_kind(source)
    actions: list[tuple[str, str | None]] = []
    for step in escalation:
        if step == "failover":
            if not health.is_healthy(instance):
                return ()
            if health.active(kind) != instance:
                return (("isolate", instance),)
            alternate = health.alternate(kind, excluding=instance)
            if alternate is not None:
                return (("failover", alternate),)
        elif step == "isolate":
            actions.append(("isolate", kind))
        else:
            actions.append((step, None))
    return tuple(actions)
