"""Campaign files (TOML, under ``campaigns/``) and their expansion into cases.

Interface: :func:`load_campaign` ``(path) -> Campaign``, every field checked and every case built
before anything flies; a bad one raises :class:`CampaignError` (a ScenarioError: the CLI prints
``error: FILE: FIELD: reason`` and exits 2). :attr:`Campaign.cases` is the expanded matrix, a list of
:class:`CampaignCase` (the :class:`~simhost.case.Case`, its row dict, a stable id, a name, its
expectation).

The file::

    [campaign]
    name = "smoke"              # default: the file's stem
    description = "..."
    duration_s = 40.0           # optional: every case flies at most this long (simulated s)
    timeout_factor = 0.5        # wall s allowed per simulated s of the case's duration (default 0.5)
    timeout_base_s = 20.0       # plus this many wall s for start-up (default 20)
    bus = "direct"              # or "virtual": the CAN ICD on a virtual bus, with a CAN log per run
    waypoints = 3               # optional: fly only the first 3 waypoints of each scenario's mission
    end_when_decided = true     # optional: end once every vehicle's outcome is decided (simhost.case.Case)

    [matrix]                    # what every entry below flies unless it says otherwise
    scenarios = ["../scenarios/mission_single.toml"]    # relative to this file
    seeds = [1, 2, 3]           # or {first = 1, count = 200}
    wind_scale = [1.0]          # the scenario's wind sigma times this (default [1.0])

    [nominal]                   # optional: runs with no fault (scenarios/seeds/wind_scale may be overridden)
    expect = {final_state = "IDLE"}     # optional; nominal = true always

    [[faults]]
    name = "gps lost"           # optional, default the spec
    spec = "gps:off:0"          # UNIT:TYPE[:INSTANCE][+D] without the time, or unit/type/instance keys
    magnitude = 0.5             # optional (wrong, degraded motors)
    at_s = [20.0, 30.0]         # injection times (simulated s): one case each
    vehicles = [0]              # default [0]
    expect = {final_state = "SAFE_MODE", detector = "heartbeat", recovery = ["failover"]}
    # or expect = "catalog": simhost.faults.expectations.expected_outcome(spec, case)

The matrix per entry: scenarios × injection times × vehicles × seeds × wind scales (nominal: scenarios ×
seeds × wind scales), in that nesting order, nominal first. The wind varies by seed (the run seed keys
the wind's random stream) and by scale. A case's id is a hash of its row dict, so the same case keeps its
id across runs (``--resume``); two entries giving one case are refused.

Timeout (simulated-time terms): a run may take ``timeout_base_s + timeout_factor × duration_s`` wall
seconds, ``duration_s`` the case's simulated duration; past that it is TIMEOUT.

A ``catalog`` expectation that cannot be had (the module missing, or it refuses) does not stop the
campaign: that entry's cases carry :attr:`CampaignCase.expect_error` and are recorded as ERROR.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from simhost.campaign.expectation import Expectation, ExpectationError
from simhost.can.plants import bus_refusal
from simhost.case import Case, CaseError
from simhost.faults.spec import FaultSpecError, FaultTableError, from_table, parse_fault
from simhost.scenario import Scenario, ScenarioError, load_scenario

CAMPAIGN_KEYS = ("name", "description", "duration_s", "timeout_factor", "timeout_base_s", "bus", "waypoints",
                 "end_when_decided")
MATRIX_KEYS = ("scenarios", "seeds", "wind_scale")
NOMINAL_KEYS = MATRIX_KEYS + ("expect",)
FAULT_KEYS = MATRIX_KEYS + ("name", "spec", "unit", "type", "instance", "duration_s", "magnitude", "at_s",
                            "vehicles", "expect")
TOP_KEYS = ("campaign", "matrix", "nominal", "faults")
DEFAULT_TIMEOUT_FACTOR, DEFAULT_TIMEOUT_BASE_S = 0.5, 20.0


class CampaignError(ScenarioError):
    """A campaign file that cannot be run: ``path: key: reason``."""


@dataclass(frozen=True, eq=False)
class CampaignCase:
    """One run of the campaign: ``case`` flown, ``row`` its description (Case.to_dict() plus
    ``wind_scale`` and ``entry``), ``case_id`` a stable hash of ``row``, ``name`` for people and JUnit,
    ``expect`` what it must end in (None with ``expect_error``: why there is no expectation),
    ``timeout_s`` its wall-clock bound (s)."""

    case: Case
    row: dict[str, Any]
    case_id: str
    name: str
    expect: Expectation | None
    expect_error: str | None
    timeout_s: float

    @property
    def slug(self) -> str:
        """The name as a directory name (the run's artifacts)."""
        return re.sub(r"[^A-Za-z0-9_.=-]+", "_", self.name)


@dataclass(frozen=True)
class Campaign:
    path: str
    name: str
    description: str
    bus: str
    timeout_factor: float
    timeout_base_s: float
    cases: list[CampaignCase]


def load_campaign(path: str | Path) -> Campaign:
    """Read, check and expand a campaign file (see the module docstring)."""
    path = Path(path)
    where = str(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CampaignError(where, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(where, "", f"cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(where, "", f"not valid TOML: {exc}") from None
    _check_keys(where, "", doc, TOP_KEYS)
    head = _table(where, "campaign", doc.get("campaign", {}))
    _check_keys(where, "campaign", head, CAMPAIGN_KEYS)
    name = _string(where, "campaign.name", head.get("name", path.stem))
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise CampaignError(where, "campaign.name", f"{name!r}: letters, digits, _ . - only (it names directories)")
    bus = head.get("bus", "direct")
    if bus not in ("direct", "virtual"):
        raise CampaignError(where, "campaign.bus", f"{bus!r} is not one of direct, virtual")
    duration = _opt_positive(where, "campaign.duration_s", head.get("duration_s"))
    factor = _opt_positive(where, "campaign.timeout_factor", head.get("timeout_factor")) or DEFAULT_TIMEOUT_FACTOR
    base = head.get("timeout_base_s", DEFAULT_TIMEOUT_BASE_S)
    if isinstance(base, bool) or not isinstance(base, (int, float)) or base < 0:
        raise CampaignError(where, "campaign.timeout_base_s", f"must be a number of wall seconds >= 0, got {base!r}")
    matrix = _table(where, "matrix", doc.get("matrix", {}))
    _check_keys(where, "matrix", matrix, MATRIX_KEYS)
    waypoints = head.get("waypoints")
    if waypoints is not None and (not _is_int(waypoints) or waypoints < 1):
        raise CampaignError(where, "campaign.waypoints", f"must be a whole number >= 1, got {waypoints!r}")
    decided = head.get("end_when_decided", False)
    if not isinstance(decided, bool):
        raise CampaignError(where, "campaign.end_when_decided", f"must be true or false, got {decided!r}")
    expander = _Expander(path, duration, factor, float(base), bus, {"waypoints": waypoints,
                                                                    "end_when_decided": decided})
    defaults = expander.axes("matrix", matrix, None)
    if "nominal" in doc:
        expander.nominal(_table(where, "nominal", doc["nominal"]), defaults)
    faults = doc.get("faults", [])
    if not isinstance(faults, list):
        raise CampaignError(where, "faults", "must be an array of tables ([[faults]])")
    for i, entry in enumerate(faults):
        expander.fault(i, _table(where, f"faults[{i}]", entry), defaults)
    if not expander.cases:
        raise CampaignError(where, "", "no cases: give [nominal] or [[faults]] entries")
    return Campaign(where, name, _string(where, "campaign.description", head.get("description", "")), bus,
                    factor, float(base), expander.cases)


@dataclass
class _Axes:
    scenarios: list[Scenario]
    seeds: list[int] | None          # None: each scenario's own seed
    wind_scale: list[float]


class _Expander:
    """Builds the cases entry by entry, refusing duplicates; scenarios loaded once each."""

    def __init__(self, path: Path, duration_s: float | None, factor: float, base_s: float, bus: str,
                 shortening: Mapping[str, Any]) -> None:
        self.path, self.where = path, str(path)
        self.shortening = dict(shortening)          # Case's waypoints and end_when_decided
        self.duration_s, self.factor, self.base_s, self.bus = duration_s, factor, base_s, bus
        self.cases: list[CampaignCase] = []
        self.seen: dict[str, str] = {}
        self._scenarios: dict[Path, Scenario] = {}

    # -- axes ---------------------------------------------------------------------------------------
    def axes(self, key: str, table: Mapping[str, Any], defaults: _Axes | None) -> _Axes:
        scenarios = (self._scenario_list(f"{key}.scenarios", table["scenarios"]) if "scenarios" in table
                     else None if defaults is None else defaults.scenarios)
        seeds = (self._seeds(f"{key}.seeds", table["seeds"]) if "seeds" in table
                 else None if defaults is None else defaults.seeds)
        winds = (self._winds(f"{key}.wind_scale", table["wind_scale"]) if "wind_scale" in table
                 else [1.0] if defaults is None else defaults.wind_scale)
        return _Axes(scenarios or [], seeds, winds)

    def _scenario_list(self, key: str, value: Any) -> list[Scenario]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
            raise CampaignError(self.where, key, f"must be a non-empty list of scenario file paths, got {value!r}")
        return [self._scenario(f"{key}[{i}]", text) for i, text in enumerate(value)]

    def _scenario(self, key: str, text: str) -> Scenario:
        file = (self.path.parent / text) if not Path(text).is_absolute() else Path(text)
        if not file.exists() and Path(text).exists():
            file = Path(text)               # relative to the working directory, as a fallback
        file = file.resolve()
        if file not in self._scenarios:
            if not file.exists():
                raise CampaignError(self.where, key, f"{text}: no such scenario file (relative to {self.path.parent})")
            try:
                self._scenarios[file] = load_scenario(file)
            except (ScenarioError, FaultSpecError) as exc:
                raise CampaignError(self.where, key, f"{text}: {exc}") from None
        return self._scenarios[file]

    def _seeds(self, key: str, value: Any) -> list[int]:
        if isinstance(value, Mapping):
            if set(value) != {"first", "count"}:
                raise CampaignError(self.where, key, "a seed range is {first = N, count = M}")
            first, count = value["first"], value["count"]
            if not _is_int(first) or not _is_int(count) or count < 1:
                raise CampaignError(self.where, key, f"first and count must be whole numbers, count >= 1, got {dict(value)}")
            value = list(range(first, first + count))
        if not isinstance(value, list) or not value or not all(_is_int(v) for v in value):
            raise CampaignError(self.where, key, f"must be a non-empty list of whole numbers or {{first, count}}, got {value!r}")
        bad = [v for v in value if not 0 <= v < 2**32]
        if bad:
            raise CampaignError(self.where, key, f"seed {bad[0]} is outside [0, 2^32)")
        return list(value)

    def _winds(self, key: str, value: Any) -> list[float]:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value]
        if (not isinstance(value, list) or not value
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0 for v in value)):
            raise CampaignError(self.where, key, f"must be a list of wind-sigma factors >= 0, got {value!r}")
        return [float(v) for v in value]

    # -- entries ------------------------------------------------------------------------------------
    def nominal(self, table: Mapping[str, Any], defaults: _Axes) -> None:
        _check_keys(self.where, "nominal", table, NOMINAL_KEYS)
        axes = self._entry_axes("nominal", table, defaults)
        given = table.get("expect", {})
        if not isinstance(given, Mapping):
            raise CampaignError(self.where, "nominal.expect", "must be a table of the expectation schema")
        expect = self._expectation("nominal.expect", {**given, "nominal": True})
        for scenario in axes.scenarios:
            for seed in axes.seeds or [scenario.seed]:
                for wind in axes.wind_scale:
                    self._add("nominal", self._case("nominal", scenario, wind, seed, ()), wind, "nominal", expect,
                              None)

    def fault(self, i: int, table: Mapping[str, Any], defaults: _Axes) -> None:
        key = f"faults[{i}]"
        _check_keys(self.where, key, table, FAULT_KEYS)
        axes = self._entry_axes(key, table, defaults)
        fields = self._fault_fields(key, table)
        times = table.get("at_s")
        if times is None:
            raise CampaignError(self.where, f"{key}.at_s", "is required (the injection times, simulated s)")
        times = times if isinstance(times, list) else [times]
        vehicles = table.get("vehicles", [0])
        if not isinstance(vehicles, list) or not vehicles or not all(_is_int(v) for v in vehicles):
            raise CampaignError(self.where, f"{key}.vehicles", f"must be a non-empty list of vehicle ids, got {vehicles!r}")
        expect_value = table.get("expect")
        if expect_value is None:
            raise CampaignError(self.where, f"{key}.expect", 'is required: a table of the expectation schema or "catalog"')
        explicit = None
        if expect_value != "catalog":
            if not isinstance(expect_value, Mapping):
                raise CampaignError(self.where, f"{key}.expect", f'must be a table or "catalog", got {expect_value!r}')
            explicit = self._expectation(f"{key}.expect", expect_value)
        for scenario in axes.scenarios:
            for t in times:
                for vehicle in vehicles:
                    spec = self._spec(key, {**fields, "at_s": t, "vehicle": vehicle})
                    label = table.get("name") or spec.describe()
                    for seed in axes.seeds or [scenario.seed]:
                        for wind in axes.wind_scale:
                            case = self._case(key, scenario, wind, seed, (spec,))
                            expect, error = (explicit, None) if explicit is not None else _catalog(key, spec, case)
                            self._add(key, case, wind, f"{label}", expect, error, spec.describe())

    def _case(self, key: str, scenario: Scenario, wind: float, seed: int, faults: tuple) -> Case:
        try:
            return Case(_windy(scenario, wind), seed, extra_faults=faults, duration_s=self.duration_s,
                        **self.shortening)
        except (FaultSpecError, CaseError) as exc:
            raise CampaignError(self.where, key, f"{scenario.path}: {exc}") from None

    def _entry_axes(self, key: str, table: Mapping[str, Any], defaults: _Axes) -> _Axes:
        axes = self.axes(key, table, defaults)
        if not axes.scenarios:
            raise CampaignError(self.where, f"{key}.scenarios", "no scenarios: give them here or in [matrix]")
        return axes

    def _fault_fields(self, key: str, table: Mapping[str, Any]) -> dict[str, Any]:
        """unit, type, instance, duration_s, magnitude from ``spec`` or the keys (the scenario's form)."""
        fields = {k: table[k] for k in ("unit", "type", "instance", "duration_s", "magnitude") if k in table}
        if "spec" in table:
            text = table["spec"]
            if not isinstance(text, str) or "@" in text or "/" in text:
                raise CampaignError(self.where, f"{key}.spec",
                                    f"{text!r}: UNIT:TYPE[:INSTANCE][+D] without vN/ or @T (those are vehicles and at_s)")
            if {"unit", "type", "instance"} & set(fields):
                raise CampaignError(self.where, f"{key}.spec", "give spec or unit/type/instance, not both")
            head, plus, dur = text.partition("+")
            try:
                parsed = parse_fault(f"{head}@0" + (f"+{dur}" if plus else ""))
            except FaultSpecError as exc:
                raise CampaignError(self.where, f"{key}.spec", exc.reason) from None
            fields.update(unit=parsed.unit, type=parsed.type, instance=parsed.instance)
            if plus:
                fields["duration_s"] = parsed.duration_s
        return fields

    def _spec(self, key: str, table: dict[str, Any]):
        try:
            return from_table(self.where, 0, table)
        except FaultTableError as exc:
            field = exc.key.removeprefix("faults[0].").replace("vehicle", "vehicles")
            raise CampaignError(self.where, f"{key}.{field}", exc.reason) from None

    def _expectation(self, key: str, data: Mapping[str, Any]) -> Expectation:
        try:
            return Expectation.from_dict(data)
        except ExpectationError as exc:
            raise CampaignError(self.where, f"{key}.{exc.field}", exc.reason) from None

    def _add(self, key: str, case: Case, wind: float, label: str, expect: Expectation | None,
             error: str | None, spec: str | None = None) -> None:
        row = {**case.to_dict(), "wind_scale": wind, "entry": key}
        ident = hashlib.sha256(json.dumps({k: v for k, v in row.items() if k != "entry"}, sort_keys=True)
                               .encode()).hexdigest()[:16]
        if ident in self.seen:
            raise CampaignError(self.where, key, f"its case {row['scenario']} {spec or 'nominal'} seed {case.seed} "
                                                 f"wind x{wind:g} is already in {self.seen[ident]}")
        self.seen[ident] = key
        refusal = bus_refusal(case.scenario.plant) if self.bus != "direct" else None
        if refusal is not None:
            raise CampaignError(self.where, "campaign.bus", f"{self.bus}: {case.scenario.path} flies the "
                                                            f"{case.scenario.plant} plant, {refusal}")
        name = f"{row['scenario']}/{label}" + (f"@{_num(spec)}" if spec and label != spec else "")
        name += f"/seed{case.seed}/wind{wind:g}"
        timeout = self.base_s + self.factor * case.scenario.duration_s
        self.cases.append(CampaignCase(case, row, ident, name, expect, error, timeout))


def _num(spec: str) -> str:
    return spec.partition("@")[2]


def _catalog(key: str, spec, case: Case) -> tuple[Expectation | None, str | None]:
    """The catalogue's expectation, or why there is none (the case is then recorded as ERROR)."""
    try:
        from simhost.faults.expectations import expected_outcome     # written alongside: import when asked
    except ImportError as exc:
        return None, f"{key}.expect = \"catalog\": the catalogue's expectations cannot be imported ({exc})"
    try:
        return Expectation.from_dict(expected_outcome(spec, case)), None
    except ExpectationError as exc:
        return None, f"{key}.expect = \"catalog\": the catalogue gave a bad expectation for {spec.describe()}: {exc}"
    except Exception as exc:    # the catalogue refusing one combination must not stop the other entries
        return None, f"{key}.expect = \"catalog\": no expectation for {spec.describe()}: {type(exc).__name__}: {exc}"


def _windy(scenario: Scenario, scale: float) -> Scenario:
    """The scenario with its wind's sigma (m/s, per axis) times ``scale`` (1: the scenario itself)."""
    if scale == 1.0:
        return scenario
    return dataclasses.replace(scenario, wind=dataclasses.replace(scenario.wind, sigma_mps=scenario.wind.sigma_mps * scale))


def _check_keys(where: str, key: str, table: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    unknown = sorted(str(k) for k in table if k not in allowed)
    if unknown:
        at = f"{key}.{unknown[0]}" if key else unknown[0]
        raise CampaignError(where, at, f"unknown key: expected one of {', '.join(allowed)}")


def _table(where: str, key: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise CampaignError(where, key, f"must be a table, got {type(value).__name__}")
    return value


def _string(where: str, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise CampaignError(where, key, f"must be a string, got {value!r}")
    return value


def _opt_positive(where: str, key: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise CampaignError(where, key, f"must be a positive number, got {value!r}")
    return float(value)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)
