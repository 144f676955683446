"""What one campaign run must end in, checked against its JSON summary (simhost.sinks.summary).

Interface: :class:`Expectation` (the shared schema of issue 11, /work docs: final_state, detector,
fault_ids, recovery, latency_max_s [simulated s], nominal, others_complete), built by
:meth:`Expectation.from_dict` (a plain dict, as a campaign file or
``simhost.faults.expectations.expected_outcome`` gives it; a bad one raises :class:`ExpectationError`
naming the field and the reason) and checked by :meth:`Expectation.failures` ``(summary) -> list[str]``:
one sentence per unmet expectation, naming what was expected and what the run did; empty = it holds.

What is compared with what:

- the faulted vehicle is the one of the summary's first ``faults_injected`` entry; its ``outcome``
  (FLIGHT_TERMINATION, or the vehicle's final flight phase) against ``final_state``; its
  ``detected_by`` against ``detector`` and ``fault_ids``; its ``recovery`` against ``recovery`` (a prefix);
  its ``latency_s`` against ``latency_max_s``;
- ``nominal``: no fault injected, and no vehicle's flight software raised any fault; ``final_state``, if
  given, is then every vehicle's final phase;
- ``others_complete``: every vehicle but the faulted one reached all its waypoints, had no collision
  and no crash while flying its mission (until its last waypoint: the summary's events date them; after it
  each vehicle returns home on its own, which is not the mission), and never entered SAFE_MODE.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

KEYS = ("final_state", "detector", "fault_ids", "recovery", "latency_max_s", "nominal", "others_complete")


class ExpectationError(ValueError):
    """A bad expectation: ``field`` (a key of the schema) and ``reason``."""

    def __init__(self, field_name: str, reason: str) -> None:
        self.field, self.reason = field_name, reason
        super().__init__(f"{field_name}: {reason}")


@dataclass(frozen=True)
class Expectation:
    """One run's expected end (see the module docstring); ``latency_max_s`` in simulated seconds."""

    final_state: str | None = None
    detector: str | None = None
    fault_ids: tuple[str, ...] = ()
    recovery: tuple[str, ...] = ()
    latency_max_s: float | None = None
    nominal: bool = False
    others_complete: bool = False
    # The schema's "detector: None = undetected" needs telling apart from "not given": set by from_dict.
    detector_given: bool = field(default=False, compare=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Expectation":
        """The expectation from a schema dict; unknown keys and wrong types raise ExpectationError."""
        if not isinstance(data, Mapping):
            raise ExpectationError("expect", f"must be a table, got {type(data).__name__}")
        unknown = sorted(str(k) for k in data if k not in KEYS)
        if unknown:
            raise ExpectationError(unknown[0], f"unknown key: expected one of {', '.join(KEYS)}")
        nominal = _bool(data, "nominal")
        exp = cls(final_state=_opt_str(data, "final_state"), detector=_opt_str(data, "detector"),
                  fault_ids=_strs(data, "fault_ids"), recovery=_strs(data, "recovery"),
                  latency_max_s=_opt_positive(data, "latency_max_s"), nominal=nominal,
                  others_complete=_bool(data, "others_complete"), detector_given="detector" in data)
        if nominal and (exp.detector is not None or exp.fault_ids or exp.recovery or exp.latency_max_s is not None):
            raise ExpectationError("nominal", "a nominal run raises no fault: no detector, fault_ids, recovery "
                                              "or latency_max_s with it")
        if exp.detector is None and exp.detector_given and (exp.fault_ids or exp.latency_max_s is not None):
            raise ExpectationError("fault_ids" if exp.fault_ids else "latency_max_s",
                                   "an undetected fault (detector = none) has no fault id or latency")
        return exp

    def to_dict(self) -> dict[str, Any]:
        """The schema dict (JSON values); ``detector`` present only when it was given."""
        out = asdict(self)
        del out["detector_given"]
        out["fault_ids"], out["recovery"] = list(self.fault_ids), list(self.recovery)
        if not self.detector_given:
            del out["detector"]
        return out

    # -- the check ----------------------------------------------------------------------------------
    def failures(self, summary: Mapping[str, Any]) -> list[str]:
        """Each unmet expectation as a sentence ("expected X, got Y"); empty when the run meets them all."""
        if self.nominal:
            return self._nominal_failures(summary)
        injected = summary.get("faults_injected") or []
        if not injected:
            return ["expected an injected fault, but the summary lists none"]
        first = injected[0]
        out: list[str] = []
        if self.final_state is not None and first.get("outcome") != self.final_state:
            out.append(f"final state: expected {self.final_state}, got {first.get('outcome')}")
        out += self._detection_failures(first)
        if self.others_complete:
            out += _others_failures(summary, first["vehicle"])
        return out

    def _detection_failures(self, first: Mapping[str, Any]) -> list[str]:
        detected = first.get("detected_by")
        out: list[str] = []
        if self.detector_given and self.detector is None:
            if detected is not None:
                out.append(f"detector: expected the fault to go undetected, got {detected['detector']} "
                           f"{detected['fault_id']} ({detected['source']}) after {first.get('latency_s')} s")
            return out
        if detected is None:
            if self.detector is not None or self.fault_ids or self.latency_max_s is not None:
                want = self.detector or "any detector"
                out.append(f"detector: expected {want} to catch {first.get('spec')}, got no detection")
            if self.recovery:
                out.append(f"recovery: expected {list(self.recovery)}, got none (no detection)")
            return out
        if self.detector is not None and detected["detector"] != self.detector:
            out.append(f"detector: expected {self.detector}, got {detected['detector']} "
                       f"({detected['fault_id']} from {detected['source']})")
        if self.fault_ids and detected["fault_id"] not in self.fault_ids:
            out.append(f"fault id: expected one of {', '.join(self.fault_ids)}, got {detected['fault_id']}")
        got = list(first.get("recovery") or [])
        if self.recovery and got[:len(self.recovery)] != list(self.recovery):
            out.append(f"recovery: expected {list(self.recovery)} first, got {got}")
        latency = first.get("latency_s")
        if self.latency_max_s is not None and latency is not None and latency > self.latency_max_s:
            out.append(f"latency: expected at most {self.latency_max_s:g} s, got {latency:g} s")
        return out

    def _nominal_failures(self, summary: Mapping[str, Any]) -> list[str]:
        out: list[str] = []
        injected = summary.get("faults_injected") or []
        if injected:
            out.append(f"nominal: expected no injected fault, got {', '.join(f['spec'] for f in injected)}")
        for v in summary.get("vehicles", []):
            faults = v.get("faults") or []
            if faults:
                f = faults[0]
                out.append(f"nominal: expected no fault on vehicle {v['id']}, got {len(faults)} (first "
                           f"{f['detector']} {f['fault_id']} from {f['source']} at {f['t_s']:g} s)")
            if self.final_state is not None and v.get("final_state") != self.final_state:
                out.append(f"final state of vehicle {v['id']}: expected {self.final_state}, got {v.get('final_state')}")
        return out


def _others_failures(summary: Mapping[str, Any], faulted: int) -> list[str]:
    out: list[str] = []
    events = summary.get("events")
    for v in summary.get("vehicles", []):
        if v["id"] == faulted:
            continue
        if v["waypoints_reached"] != v["waypoints_total"]:
            out.append(f"others complete: expected vehicle {v['id']} to reach all {v['waypoints_total']} "
                       f"waypoints, got {v['waypoints_reached']}")
        collisions, crashes = _during_mission(v, events)
        if collisions:
            out.append(f"others complete: expected no collision of vehicle {v['id']}, got {collisions}")
        if crashes:
            out.append(f"others complete: expected no crash of vehicle {v['id']}, got {crashes}")
        if "SAFE_MODE" in (v.get("states") or []):
            out.append(f"others complete: expected vehicle {v['id']} never in SAFE_MODE, got it "
                       f"(final {v.get('final_state')})")
    return out


def _during_mission(v: Mapping[str, Any], events: list | None) -> tuple[int, int]:
    """The vehicle's collisions and crashes until it completed its mission (its last waypoint; the whole run
    if it did not): "the others complete the mission with no collision". After it, each returns home on its
    own (the scenarios' missions end in a return), which is not the mission; a summary without events counts
    the whole run."""
    if events is None:
        return int(v.get("collisions") or 0), len(v.get("crashes") or [])
    last = str(v["waypoints_total"] - 1)
    done = next((e["t_s"] for e in events if e["vehicle"] == v["id"] and e["kind"] == "waypoint_reached"
                 and e["detail"] == last), float("inf"))
    collisions = sum(1 for e in events if e["vehicle"] == v["id"] and e["kind"] == "collision" and e["t_s"] <= done)
    crashes = sum(1 for c in v.get("crashes") or [] if c.get("t_s", 0.0) <= done)
    return collisions, crashes


def _opt_str(data: Mapping[str, Any], key: str) -> str | None:
    value = data.get(key)
    if value is None or (key == "detector" and value == "none"):    # TOML has no null: "none" stands for it
        return None
    if not isinstance(value, str) or not value:
        raise ExpectationError(key, f"must be a non-empty string, got {value!r}")
    return value


def _strs(data: Mapping[str, Any], key: str) -> tuple[str, ...]:
    value = data.get(key, [])
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) and v for v in value):
        raise ExpectationError(key, f"must be a list of strings, got {value!r}")
    return tuple(value)


def _opt_positive(data: Mapping[str, Any], key: str) -> float | None:
    value = data.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ExpectationError(key, f"must be a positive number of simulated seconds, got {value!r}")
    return float(value)


def _bool(data: Mapping[str, Any], key: str) -> bool:
    value = data.get(key, False)
    if not isinstance(value, bool):
        raise ExpectationError(key, f"must be true or false, got {value!r}")
    return value
