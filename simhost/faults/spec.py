"""Fault specifications: what fails, on which vehicle, when, for how long and by how much.

Three ways in, one checked result, a frozen :class:`FaultSpec`:

- :func:`parse_fault` — the CLI form ``[vN/]UNIT:TYPE[:INSTANCE]@T[+D]``, e.g.
  ``gps:off@30``, ``v2/gyro:wrong:1@12.5+4``, ``task:hang:50@20+0.5``.
- :func:`from_table` — one ``[[faults]]`` entry of a scenario file, keys ``vehicle``,
  ``unit``, ``type``, ``instance``, ``at_s``, ``duration_s``, ``magnitude``.
- :func:`from_px4` — PX4's ``MAV_CMD_INJECT_FAILURE`` numbering (unit id, type id,
  instance); :func:`to_px4` goes back.

Fields and units: ``vehicle`` is the vehicle id (``vN``, default 0). ``unit`` is one
of :data:`UNITS`. ``type`` follows PX4's failure types (:data:`TYPES`; ``ok`` clears
the earlier faults of that unit and instance). ``instance`` is 1-based and 0 means
every instance, as in PX4 (default 0); for ``task`` it is the rate group's rate in Hz
(one of :data:`TASK_RATES_HZ`, required). ``t_start_s`` is the start in simulated
seconds (≥ 0), ``duration_s`` the optional length in s (> 0; ``None`` = until the end
of the run or an ``ok``). ``magnitude`` is set for ``wrong`` only, in the unit's
:data:`MAGNITUDE_UNIT` (defaults :data:`DEFAULT_MAGNITUDE`): GPS position drift rate
(m/s), accelerometer bias (m/s²), gyro bias (rad/s), baro altitude drift rate (m/s),
battery capacity lost (fraction of what remains, in (0, 1]), a motor's thrust left (fraction,
in (0, 1], default 0.5). For ``motor`` the instance is the motor, 1..4 in PX4's quad X order
(0 = all); a unit the scenario's plant lacks (the point mass's motors) is refused by
:func:`check_plant` and, over MAVLink, by :func:`from_px4` given the plant.

Which (unit, type) pairs exist, and what each takes, is the registry's
(:data:`simhost.faults.catalog.CATALOG`): :data:`SUPPORTED`, :data:`UNITS`, :data:`TYPES`,
:data:`DEFAULT_MAGNITUDE` and :data:`MAGNITUDE_UNIT` are read from it, and so is every
refusal below. Anything else is refused with a :class:`FaultSpecError` naming the spec and
the reason. A scenario entry is refused with :class:`FaultTableError`, which is both a
FaultSpecError and a :class:`~simhost.scenario.errors.ScenarioError`
(``file: faults[2].type: reason``). :func:`from_px4` answers a request it cannot carry out
with :class:`Px4Unsupported`, whose reason is the same text.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from simhost.faults.catalog import CATALOG, TASK_RATES_HZ
from simhost.faults.px4 import Px4FailureType, Px4FailureUnit
from simhost.faults.registry import Registration
from simhost.scenario.errors import ScenarioError

UNITS: tuple[str, ...] = CATALOG.units
SENSOR_UNITS: tuple[str, ...] = tuple(u for u in UNITS if CATALOG.unit(u).frame_kind is not None)
TYPES: tuple[str, ...] = CATALOG.types
SUPPORTED: Mapping[str, tuple[str, ...]] = CATALOG.supported()
# The ``wrong`` faults' defaults and units, by unit (the registry holds them per unit and type).
DEFAULT_MAGNITUDE: Mapping[str, float] = MappingProxyType(
    {r.unit: r.default_magnitude for r in CATALOG.registrations() if r.type == "wrong"})
MAGNITUDE_UNIT: Mapping[str, str] = MappingProxyType(
    {r.unit: r.effect.magnitude_unit for r in CATALOG.registrations() if r.type == "wrong"})

__all__ = ["DEFAULT_MAGNITUDE", "MAGNITUDE_UNIT", "SENSOR_UNITS", "SUPPORTED", "TASK_RATES_HZ", "TYPES", "UNITS",
           "FaultSpec", "FaultSpecError", "FaultTableError", "Px4FailureType", "Px4FailureUnit", "Px4Unsupported",
           "check_plant", "check_vehicle", "from_px4", "from_table", "parse_fault", "to_px4"]


class FaultSpecError(ValueError):
    """A fault spec that cannot be accepted: ``spec`` is the text (or entry) refused, ``reason`` why."""

    def __init__(self, spec: str, reason: str) -> None:
        self.spec, self.reason = spec, reason
        super().__init__(f"{spec}: {reason}")


class FaultTableError(ScenarioError, FaultSpecError):
    """A refused ``[[faults]]`` entry: prints as ``file: faults[i].key: reason``."""

    def __init__(self, path: str, key: str, reason: str) -> None:
        self.path, self.key, self.reason, self.spec = path, key, reason, key
        ValueError.__init__(self, f"{path}: {key}: {reason}")


class _Invalid(Exception):
    """Internal: one field (named as in the scenario table) and why it is refused."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason)
        self.field, self.reason = field, reason


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One fault, checked on construction (a bad one raises :class:`FaultSpecError`).

    ``magnitude`` left ``None`` on a ``wrong`` fault takes the unit's default.
    """

    vehicle: int
    unit: str
    type: str
    instance: int
    t_start_s: float
    duration_s: float | None = None
    magnitude: float | None = None

    def __post_init__(self) -> None:
        try:
            magnitude = _validate(self.vehicle, self.unit, self.type, self.instance,
                                  self.t_start_s, self.duration_s, self.magnitude)
        except _Invalid as exc:
            raise FaultSpecError(self.describe(), exc.reason) from None
        # Times as floats whatever number type came in, so equal specs compare and serialise equal.
        object.__setattr__(self, "t_start_s", float(self.t_start_s))
        if self.duration_s is not None:
            object.__setattr__(self, "duration_s", float(self.duration_s))
        object.__setattr__(self, "magnitude", magnitude)

    @property
    def t_end_s(self) -> float | None:
        """When the fault ends by itself (s), or None if it lasts."""
        return None if self.duration_s is None else self.t_start_s + self.duration_s

    def describe(self) -> str:
        """The canonical CLI form, e.g. ``v0/gps:off:0@10+5``; :func:`parse_fault` reads it back."""
        text = f"v{self.vehicle}/{self.unit}:{self.type}:{self.instance}@{_fmt(self.t_start_s)}"
        return text if self.duration_s is None else f"{text}+{_fmt(self.duration_s)}"

    def to_dict(self) -> dict[str, Any]:
        """The fields as plain JSON values, plus ``spec`` (the canonical text)."""
        return {"spec": self.describe(), "vehicle": self.vehicle, "unit": self.unit, "type": self.type,
                "instance": self.instance, "t_start_s": self.t_start_s, "duration_s": self.duration_s,
                "magnitude": self.magnitude}


def _fmt(x: Any) -> str:
    """A number as the shortest text that reads back to the same float (``10``, ``0.25``, ``1e-05``)."""
    try:
        text = repr(float(x))
    except (TypeError, ValueError):
        return repr(x)
    return text[:-2] if text.endswith(".0") else text


# -- Checks shared by every way in --------------------------------------------------------------


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _validate(vehicle: Any, unit: Any, type_: Any, instance: Any, t_start_s: Any,
              duration_s: Any, magnitude: Any) -> float | None:
    """Check one fault's fields; return the magnitude to store (the default for ``wrong``)."""
    if not _is_int(vehicle) or vehicle < 0:
        raise _Invalid("vehicle", f"vehicle must be an integer >= 0, got {vehicle!r}")
    registration = _check_unit_type(unit, type_)
    _check_instance(unit, type_, instance)
    if not _is_number(t_start_s) or t_start_s < 0:
        raise _Invalid("at_s", f"start time must be a finite number >= 0 s, got {t_start_s!r}")
    _check_duration(registration, duration_s)
    return _magnitude(registration, magnitude)


def _check_unit_type(unit: Any, type_: Any) -> Registration:
    """The registration serving ``unit:type``, or why there is none."""
    if not CATALOG.has_unit(unit):
        raise _Invalid("unit", f"unknown unit {unit!r}: expected one of {', '.join(CATALOG.units)}")
    if type_ not in CATALOG.types:
        raise _Invalid("type", f"unknown type {type_!r}: expected one of {', '.join(CATALOG.types)}")
    registration = CATALOG.lookup(unit, type_)
    if registration is None:
        supported = ", ".join(CATALOG.supported()[unit])
        raise _Invalid("type", f"{unit}:{type_} is unsupported: {unit} supports {supported}")
    return registration


def _default_instance(unit: str) -> int | None:
    """The instance a spec naming none gets (None: the unit needs one, e.g. a rate group)."""
    return CATALOG.unit(unit).instances.default if CATALOG.has_unit(unit) else 0


def _check_instance(unit: str, type_: str, instance: Any) -> None:
    reason = CATALOG.unit(unit).instances.refusal(unit, type_, instance)
    if reason is not None:
        raise _Invalid("instance", reason)


def _check_duration(registration: Registration, duration_s: Any) -> None:
    if duration_s is None:
        return
    if not _is_number(duration_s) or duration_s <= 0:
        raise _Invalid("duration_s", f"duration must be a finite number > 0 s, got {duration_s!r}")
    instant = registration.effect.instant
    if instant is not None:
        raise _Invalid("duration_s", f"{registration.unit}:{registration.type} {instant} and takes no duration")


def _magnitude(registration: Registration, magnitude: Any) -> float | None:
    effect, name = registration.effect, f"{registration.unit}:{registration.type}"
    if effect.magnitude_unit is None:
        if magnitude is not None:
            kinds = "/".join(CATALOG.magnitude_types())
            raise _Invalid("magnitude", f"magnitude applies only to {kinds} faults, not {name}")
        return None
    if magnitude is None:
        return registration.default_magnitude
    if not _is_number(magnitude):
        raise _Invalid("magnitude", f"magnitude must be a finite number, got {magnitude!r}")
    if not effect.magnitude_range.contains(magnitude):
        raise _Invalid("magnitude", f"{name} magnitude is {effect.magnitude_meaning}, "
                                    f"in {effect.magnitude_range.text}, got {magnitude!r}")
    return float(magnitude)


# -- CLI form -------------------------------------------------------------------------------------

_NUMBER = re.compile(r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_VEHICLE = re.compile(r"v(\d+)")
_INSTANCE = re.compile(r"\d+")


def parse_fault(text: str) -> FaultSpec:
    """Parse ``[vN/]UNIT:TYPE[:INSTANCE]@T[+D]``; raise :class:`FaultSpecError` on anything wrong."""
    spec_text = text.strip() if isinstance(text, str) else repr(text)
    try:
        return _parse(spec_text)
    except _Invalid as exc:
        raise FaultSpecError(spec_text or repr(text), exc.reason) from None


def _parse(text: str) -> FaultSpec:
    if not text:
        raise _Invalid("", "empty fault spec: expected [vN/]UNIT:TYPE[:INSTANCE]@T[+D]")
    if "@" not in text:
        raise _Invalid("at_s", "missing '@T' (the start time in simulated seconds)")
    if text.count("@") > 1:
        raise _Invalid("at_s", "more than one '@'")
    head, when = text.split("@")
    vehicle, head = _vehicle_prefix(head)
    fields = head.split(":")
    if len(fields) < 2:
        raise _Invalid("type", f"expected UNIT:TYPE[:INSTANCE] before '@', got {head!r}")
    if len(fields) > 3:
        raise _Invalid("instance", f"too many ':' fields in {head!r}: expected UNIT:TYPE[:INSTANCE]")
    unit, type_ = fields[0], fields[1]
    _check_unit_type(unit, type_)
    instance = _instance_field(fields[2]) if len(fields) == 3 else _default_instance(unit)
    t_start_s, duration_s = _when(when)
    magnitude = _validate(vehicle, unit, type_, instance, t_start_s, duration_s, None)
    return FaultSpec(vehicle, unit, type_, instance, t_start_s, duration_s, magnitude)  # type: ignore[arg-type]


def _vehicle_prefix(head: str) -> tuple[int, str]:
    if "/" not in head:
        return 0, head
    prefix, rest = head.split("/", 1)
    if "/" in rest:
        raise _Invalid("vehicle", "more than one '/': expected one vN/ prefix")
    match = _VEHICLE.fullmatch(prefix)
    if match is None:
        raise _Invalid("vehicle", f"vehicle {prefix!r} is not vN with N a vehicle number (e.g. v0)")
    return int(match.group(1)), rest


def _instance_field(text: str) -> int:
    if _INSTANCE.fullmatch(text) is None:
        raise _Invalid("instance", f"instance {text!r} is not an integer >= 0 (0 = all instances)")
    return int(text)


def _when(text: str) -> tuple[float, float | None]:
    """Read ``T[+D]`` (seconds); the number form has no sign, so a '-' is a negative time."""
    if text.startswith("-"):
        raise _Invalid("at_s", f"start time must be >= 0 s, got {text!r}")
    match = _NUMBER.match(text)
    if match is None:
        raise _Invalid("at_s", f"start time {text!r} is not a number of seconds")
    t_start_s, rest = float(match.group()), text[match.end():]
    if not rest:
        return t_start_s, None
    if not rest.startswith("+"):
        raise _Invalid("at_s", f"junk {rest!r} after the start time: expected T or T+D")
    d_text = rest[1:]
    if d_text.startswith("-"):
        raise _Invalid("duration_s", f"duration must be > 0 s, got {d_text!r}")
    d_match = _NUMBER.match(d_text)
    if d_match is None:
        raise _Invalid("duration_s", f"duration {d_text!r} after '+' is not a number of seconds")
    if d_match.end() != len(d_text):
        raise _Invalid("duration_s", f"junk {d_text[d_match.end():]!r} after the duration")
    return t_start_s, float(d_match.group())


# -- Scenario table form --------------------------------------------------------------------------

TABLE_KEYS: tuple[str, ...] = ("vehicle", "unit", "type", "instance", "at_s", "duration_s", "magnitude")


def from_table(path: str, index: int, table: Any) -> FaultSpec:
    """One ``[[faults]]`` entry (the i-th, 0-based) of scenario file ``path``.

    Raises :class:`FaultTableError` with key ``faults[index].<key>`` for a missing,
    unknown or refused key.
    """
    prefix = f"faults[{index}]"
    if not isinstance(table, Mapping):
        raise FaultTableError(path, prefix, f"must be a table, got {type(table).__name__}")
    unknown = sorted(str(k) for k in table if k not in TABLE_KEYS)
    if unknown:
        also = f" (also {', '.join(unknown[1:])})" if unknown[1:] else ""
        raise FaultTableError(path, f"{prefix}.{unknown[0]}",
                              f"unknown key{also}: expected {', '.join(TABLE_KEYS)}")
    try:
        for key in ("unit", "type", "at_s"):
            if key not in table:
                raise _Invalid(key, "is required")
        unit, type_ = table["unit"], table["type"]
        if not isinstance(unit, str) or not isinstance(type_, str):
            raise _Invalid("unit" if not isinstance(unit, str) else "type", "must be a string")
        vehicle = table.get("vehicle", 0)
        instance = table.get("instance", _default_instance(unit))
        t_start_s, duration_s = table["at_s"], table.get("duration_s")
        magnitude = _validate(vehicle, unit, type_, instance, t_start_s, duration_s, table.get("magnitude"))
    except _Invalid as exc:
        raise FaultTableError(path, f"{prefix}.{exc.field}", exc.reason) from None
    return FaultSpec(vehicle, unit, type_, instance, float(t_start_s),
                     None if duration_s is None else float(duration_s), magnitude)


def check_plant(spec: FaultSpec, plant: str, path: str = "") -> None:
    """Refuse a spec whose unit the scenario's ``plant`` does not have (a motor fault on the point
    mass: "the point_mass plant has no motors"), naming the scenario file ``path`` if given."""
    reason = CATALOG.unit(spec.unit).plant_refusal(plant)
    if reason is not None:
        raise FaultSpecError(spec.describe(), f"{path}: {reason}" if path else reason)


def check_vehicle(spec: FaultSpec, n_vehicles: int) -> None:
    """Refuse a spec aimed at a vehicle the run does not have (ids 0 .. n_vehicles-1)."""
    if not 0 <= spec.vehicle < n_vehicles:
        raise FaultSpecError(spec.describe(), f"vehicle v{spec.vehicle} does not exist: "
                                              f"this run has v0..v{n_vehicles - 1}")


# -- PX4 MAV_CMD_INJECT_FAILURE numbering ------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Px4Unsupported:
    """An INJECT_FAILURE request simhost cannot carry out (answer MAV_RESULT_UNSUPPORTED)."""

    unit_id: int
    type_id: int
    instance: int
    reason: str


def from_px4(unit_id: int, type_id: int, instance: int, t_s: float, vehicle: int = 0,
             plant: str | None = None) -> FaultSpec | Px4Unsupported:
    """Map MAV_CMD_INJECT_FAILURE (param1 unit, param2 type, param3 instance) at time ``t_s``
    to a lasting :class:`FaultSpec`, or say why it is unsupported (``plant``: the scenario's plant,
    which may lack the unit, e.g. the point mass's motors; None: not checked)."""
    def unsupported(reason: str) -> Px4Unsupported:
        return Px4Unsupported(unit_id, type_id, instance, reason)

    if unit_id not in {member.value for member in Px4FailureUnit}:
        return unsupported(f"unknown PX4 failure unit {unit_id}")
    simulated = CATALOG.px4_unit(unit_id)
    if simulated is None:
        return unsupported(f"PX4 unit {Px4FailureUnit(unit_id).name} ({unit_id}) is not simulated by simhost")
    if type_id not in {member.value for member in Px4FailureType}:
        return unsupported(f"unknown PX4 failure type {type_id}")
    unit, type_ = simulated.name, Px4FailureType(type_id).name.lower()
    lacking = None if plant is None else simulated.plant_refusal(plant)
    if lacking is not None:
        return unsupported(lacking)
    try:
        magnitude = _validate(vehicle, unit, type_, instance, t_s, None, None)
    except _Invalid as exc:
        return unsupported(exc.reason)
    return FaultSpec(vehicle, unit, type_, instance, float(t_s), None, magnitude)


def to_px4(spec: FaultSpec) -> tuple[int, int, int] | None:
    """(unit id, type id, instance) of PX4's numbering, or None for a fault PX4 has no id for (task)."""
    unit_id, type_id = CATALOG.unit(spec.unit).px4_unit, CATALOG.px4_type_id(spec.type)
    if unit_id is None or type_id is None:
        return None
    return int(unit_id), type_id, spec.instance
