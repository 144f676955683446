"""Load and validate a scenario TOML file. See README.md for the format."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from fsw.params import ParamError, ParamStore
from simhost.metrics import METRICS
from simhost.scenario.errors import ScenarioError
from fsw.interface import COMMAND_NAMES, DEFAULT_ORIGIN_LLA

OPERATOR_COMMANDS = tuple(c for c in COMMAND_NAMES if c not in ("set_mission", "set_current", "set_speed",
                                                                 "offboard_setpoint", "manual_control", "orbit",
                                                                 "follow_target", "set_geofence", "set_rally"))  # no arguments
from simhost.scenario.model import (CheckSpec, CorridorSpec, ObstacleSpec, OperatorCommand, RecoveryRowSpec,
                                    Scenario, WindSpec)

# The plants a scenario may fly (simhost.loop.world.build_plant): the seed's point mass, the 2-D
# corridor's ideal velocity loop, and the 6-DOF quad X (simhost.dynamics.rigid_body, QuadParams).
PLANTS = ("point_mass", "kinematic", "rigid_body")

RECOVERY_STEPS = ("failover", "isolate", "rtl", "land", "hold", "emergency", "terminate", "none")

_REQUIRED = object()
CHECK_OPS = ("<=", ">=", "<", ">", "==")


class _Table:
    """One TOML table being read: every key taken is checked; :meth:`done` rejects the rest."""

    def __init__(self, path: str, prefix: str, data: Any) -> None:
        self.path, self.prefix = path, prefix
        if not isinstance(data, dict):
            raise ScenarioError(path, prefix, f"must be a table, got {type(data).__name__}")
        self.data = data
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, reason: str) -> ScenarioError:
        return ScenarioError(self.path, self.key(name), reason)

    def _get(self, name: str, default: Any) -> Any:
        self.seen.add(name)
        if name in self.data:
            return self.data[name]
        if default is _REQUIRED:
            raise self.fail(name, "is required")
        return default

    def number(self, name: str, default: Any = _REQUIRED, lo: float = -math.inf, hi: float = math.inf,
               lo_open: bool = False) -> float:
        v = self._get(name, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(name, f"must be a finite number, got {v!r}")
        if v < lo or v > hi or (lo_open and v == lo):
            bound = f"({lo}, {hi}]" if lo_open else f"[{lo}, {hi}]"
            raise self.fail(name, f"{v} is outside {bound}")
        return float(v)

    def integer(self, name: str, default: Any = _REQUIRED, lo: int = -2**63, hi: int = 2**63 - 1) -> int:
        v = self._get(name, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(name, f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise self.fail(name, f"{v} is outside [{lo}, {hi}]")
        return v

    def string(self, name: str, default: Any = _REQUIRED, choices: tuple[str, ...] | None = None) -> str:
        v = self._get(name, default)
        if not isinstance(v, str):
            raise self.fail(name, f"must be a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.fail(name, f"{v!r} is not one of {', '.join(choices)}")
        return v

    def boolean(self, name: str, default: Any = _REQUIRED) -> bool:
        v = self._get(name, default)
        if not isinstance(v, bool):
            raise self.fail(name, f"must be true or false, got {v!r}")
        return v

    def vec3(self, name: str, default: Any = _REQUIRED) -> np.ndarray:
        return self._as_vec3(name, self._get(name, default))

    def _as_vec3(self, name: str, v: Any) -> np.ndarray:
        ok = isinstance(v, list) and len(v) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        if not ok:
            raise self.fail(name, f"must be a list of 3 finite numbers, got {v!r}")
        return np.array(v, dtype=float)

    def scalar_or_vec3(self, name: str, default: Any, positive: bool) -> np.ndarray:
        """A number or a per-axis [x, y, z] list, each ≥ 0 (> 0 when ``positive``)."""
        v = self._get(name, default)
        arr = np.full(3, float(v)) if isinstance(v, (int, float)) and not isinstance(v, bool) else self._as_vec3(name, v)
        bad = np.any(arr <= 0.0) if positive else np.any(arr < 0.0)
        if not np.all(np.isfinite(arr)) or bad:
            sign = "> 0" if positive else ">= 0"
            raise self.fail(name, f"must be {sign} (a number or 3 numbers), got {v!r}")
        return arr

    def vec3_list(self, name: str, default: Any = _REQUIRED, min_len: int = 1) -> np.ndarray:
        v = self._get(name, default)
        if not isinstance(v, list) or len(v) < min_len:
            raise self.fail(name, f"must be a list of at least {min_len} [x, y, z] points")
        return np.array([self._as_vec3(f"{name}[{i}]", p) for i, p in enumerate(v)])

    def table(self, name: str, required: bool = False) -> "_Table | None":
        v = self._get(name, _REQUIRED if required else None)
        return None if v is None else _Table(self.path, self.key(name), v)

    def array_of_tables(self, name: str) -> list["_Table"]:
        v = self._get(name, [])
        if not isinstance(v, list):
            raise self.fail(name, "must be an array of tables ([[...]])")
        return [_Table(self.path, f"{self.key(name)}[{i}]", item) for i, item in enumerate(v)]

    def raw(self, name: str, default: Any = None) -> Any:
        return self._get(name, default)

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.seen)
        if unknown:
            raise self.fail(unknown[0], "unknown key" + (f" (also {', '.join(unknown[1:])})" if unknown[1:] else ""))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate one scenario file; raise ScenarioError (file, key, reason) on anything wrong."""
    path_s = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(path_s, "", f"cannot read: {exc.strerror or exc}") from None
    return parse_scenario(text, path_s)


def parse_scenario(text: str, path: str = "<string>") -> Scenario:
    """Validate scenario TOML text; ``path`` names it in errors."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, "", f"not valid TOML: {exc}") from None
    root = _Table(path, "", doc)
    scenario = _build(path, root)
    root.done()
    return scenario


def _build(path: str, root: _Table) -> Scenario:
    s = root.table("scenario", required=True)
    name = s.string("name")
    description = s.string("description", "")
    seed = s.integer("seed", 0, lo=0, hi=2**32 - 1)
    duration_s = s.number("duration_s", lo=0.0, hi=36_000.0, lo_open=True)
    physics_hz = s.number("physics_hz", 50.0, lo=50.0, hi=5000.0)
    if physics_hz not in (50.0, 100.0) and abs(physics_hz / 100.0 - round(physics_hz / 100.0)) > 1e-9:
        raise s.fail("physics_hz", "must be 50 or a multiple of the 100 Hz base tick")
    end_when_complete = s.boolean("end_when_complete", True)
    settle_s = s.number("settle_s", 3.0, lo=0.0, hi=600.0)
    end_when_landed = s.boolean("end_when_landed", False)
    end_when_decided = s.boolean("end_when_decided", False)
    origin = s.vec3("origin_lla", list(DEFAULT_ORIGIN_LLA))
    if not (-90.0 <= origin[0] <= 90.0 and -180.0 <= origin[1] <= 180.0 and -500.0 <= origin[2] <= 9000.0):
        raise s.fail("origin_lla", "must be [latitude deg in -90..90, longitude deg in -180..180, altitude m "
                                   "in -500..9000]")
    s.done()
    sv = root.table("serve") or _Table(path, "serve", {})
    serve_autostart = sv.boolean("autostart", False)
    sv.done()

    v = root.table("vehicle") or _Table(path, "vehicle", {})
    plant = v.string("plant", "point_mass", choices=PLANTS)
    mass_kg = v.number("mass_kg", 1.2, lo=0.0, hi=1000.0, lo_open=True)
    drag_nspm = v.number("drag_nspm", 0.15, lo=0.0, hi=100.0)
    radius_m = v.number("radius_m", 0.25, lo=0.0, hi=10.0, lo_open=True)
    if plant == "rigid_body":
        _quad_defaults_only(v, mass_kg=mass_kg, drag_nspm=drag_nspm)
    v.done()

    f = root.table("fsw") or _Table(path, "fsw", {})
    guidance = f.string("guidance", "apf3d", choices=("apf3d", "apf2d"))
    control = f.string("control", "lqr", choices=("lqr", "velocity"))
    params = _params(f.table("params"))
    f.done()
    if (plant == "kinematic") != (control == "velocity"):
        raise ScenarioError(path, "fsw.control", f"{control!r} does not drive a {plant!r} plant "
                            "(lqr drives point_mass and rigid_body, velocity drives kinematic)")

    sw = root.table("swarm", required=True)
    start_m = sw.vec3("start_m")
    offsets = sw.vec3_list("offsets_m", [[0.0, 0.0, 0.0]])
    leader = sw.integer("leader", 0, lo=0, hi=len(offsets) - 1)
    sw.done()
    if guidance == "apf2d" and len(offsets) != 1:
        raise ScenarioError(path, "swarm.offsets_m", "apf2d guidance flies one vehicle")

    m = root.table("mission", required=True)
    waypoints = m.vec3_list("waypoints_m")
    reach_margin_m = m.number("reach_margin_m", 1.0, lo=0.0, hi=100.0)
    m.done()

    wind = _wind(root.table("wind") or _Table(path, "wind", {}))
    r = root.table("radio") or _Table(path, "radio", {})
    radio_range_m = r.number("range_m", 8.0, lo=0.0, hi=1e5, lo_open=True)
    r.done()

    w = root.table("world") or _Table(path, "world", {})
    ground = w.boolean("ground", True)
    obstacles = tuple(_obstacle(t) for t in w.array_of_tables("obstacles"))
    corridor = _corridor(w.table("corridor"))
    w.done()
    if guidance == "apf2d" and corridor is None:
        raise ScenarioError(path, "world.corridor", "apf2d guidance needs a corridor")

    checks = tuple(_check(t) for t in root.array_of_tables("checks"))
    faults = _faults(path, root.raw("faults", []), len(offsets), plant)
    operator = tuple(_operator(t, len(offsets)) for t in root.array_of_tables("operator"))
    sensor_params = _sensor_params(root.table("sensors"))
    recovery_rows = root.array_of_tables("recovery")
    recovery = tuple(_recovery(t) for t in recovery_rows) if recovery_rows else None
    return Scenario(path=path, name=name, description=description, seed=seed, duration_s=duration_s,
                    physics_hz=physics_hz, end_when_complete=end_when_complete, settle_s=settle_s,
                    end_when_decided=end_when_decided,
                    end_when_landed=end_when_landed,
                    plant=plant, mass_kg=mass_kg, drag_nspm=drag_nspm, vehicle_radius_m=radius_m,
                    guidance=guidance, control=control, params=params, leader_id=leader,
                    start_m=start_m, offsets_m=offsets, waypoints_m=waypoints, reach_margin_m=reach_margin_m, wind=wind,
                    radio_range_m=radio_range_m, ground=ground, obstacles=obstacles,
                    corridor=corridor, checks=checks, faults=faults, operator=operator,
                    sensor_params=sensor_params, recovery=recovery,
                    origin_lla=(float(origin[0]), float(origin[1]), float(origin[2])),
                    serve_autostart=serve_autostart)


def _quad_defaults_only(v: _Table, **given: float) -> None:
    """The rigid body flies QuadParams (simhost.dynamics.quadx), whose mass and drag are the
    point mass's defaults; a scenario cannot set its own yet (its inertia and rotors would not
    follow), so any other value is refused rather than ignored."""
    from simhost.dynamics.quadx import QuadParams
    quad = QuadParams()
    for name, value in given.items():
        if value != getattr(quad, name):
            raise v.fail(name, f"the rigid_body plant flies QuadParams' {getattr(quad, name)} "
                               f"(scenario quad parameters are not supported yet), got {value}")


def _params(t: _Table | None) -> dict[str, float]:
    if t is None:
        return {}
    out: dict[str, float] = {}
    for name in sorted(t.data):
        value = t.raw(name)
        try:
            ParamStore({name: value})
        except ParamError as exc:
            raise t.fail(name, str(exc)) from None
        out[name] = float(value)
    return out


def _wind(t: _Table) -> WindSpec:
    model = t.string("model", "none", choices=("none", "gauss_markov"))
    sigma = t.scalar_or_vec3("sigma_mps", 2.0, positive=False)
    tau = t.scalar_or_vec3("tau_s", 5.0, positive=True)
    t.done()
    return WindSpec(model=model, sigma_mps=sigma, tau_s=tau)


def _obstacle(t: _Table) -> ObstacleSpec:
    center = t.vec3("center_m")
    radius = t.number("radius_m", lo=0.0, hi=1e4, lo_open=True)
    t.done()
    return ObstacleSpec(tuple(center.tolist()), radius)


def _corridor(t: _Table | None) -> CorridorSpec | None:
    if t is None:
        return None
    c = CorridorSpec(t.number("x_half_m", lo=0.0, hi=1e4, lo_open=True),
                     t.number("y_half_m", lo=0.0, hi=1e4, lo_open=True),
                     t.number("clamp_m", 0.1, lo=0.0, hi=10.0))
    t.done()
    return c


def _check(t: _Table) -> CheckSpec:
    metric = t.string("metric", choices=tuple(METRICS))
    op = t.string("op", choices=CHECK_OPS)
    limit = t.number("limit")
    name = t.string("name", metric)
    t.done()
    return CheckSpec(name=name, metric=metric, op=op, limit=limit)


def _faults(path: str, entries: Any, n_vehicles: int, plant: str) -> tuple:
    # Imported here: simhost.faults.spec reports table errors as ScenarioErrors, whose package imports this module.
    from simhost.faults.spec import FaultSpecError, check_plant, check_vehicle, from_table
    if not isinstance(entries, list):
        raise ScenarioError(path, "faults", "must be an array of tables ([[faults]])")
    specs = []
    for i, entry in enumerate(entries):
        spec = from_table(path, i, entry)
        try:
            check_vehicle(spec, n_vehicles)
        except FaultSpecError as exc:
            raise ScenarioError(path, f"faults[{i}].vehicle", exc.reason) from None
        try:
            check_plant(spec, plant)        # a motor fault on a plant without motors
        except FaultSpecError as exc:
            raise ScenarioError(path, f"faults[{i}].unit", exc.reason) from None
        specs.append(spec)
    return tuple(specs)


def _operator(t: _Table, n_vehicles: int) -> OperatorCommand:
    at_s = t.number("at_s", lo=0.0)
    command = t.string("command", choices=OPERATOR_COMMANDS)
    vehicle = t.integer("vehicle", -1, lo=-1, hi=n_vehicles - 1)
    t.done()
    return OperatorCommand(at_s, command, None if vehicle < 0 else vehicle)


def _sensor_params(t: _Table | None) -> dict[str, float]:
    if t is None:
        return {}
    from simhost.sensors.suite import PARAMS
    known = {p.name: p for p in PARAMS}
    out = {}
    for name in sorted(t.data):
        spec = known.get(name)
        if spec is None:
            raise t.fail(name, f"unknown sensor parameter (known: {', '.join(sorted(known))})")
        value = t.number(name, lo=spec.min, hi=spec.max)
        out[name] = value
    t.done()
    return out


def _recovery(t: _Table) -> RecoveryRowSpec:
    def optional(name: str) -> str | None:
        value = t.string(name, "*")
        return None if value == "*" else value
    detector, fault_id, kind = optional("detector"), optional("fault_id"), optional("source_kind")
    steps = t.raw("escalation", None)
    if not isinstance(steps, list) or not steps or any(s not in RECOVERY_STEPS for s in steps):
        raise t.fail("escalation", f"must be a non-empty list of {', '.join(RECOVERY_STEPS)}; got {steps!r}")
    t.done()
    return RecoveryRowSpec(detector, fault_id, kind, tuple(steps))
