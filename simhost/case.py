"""One case: what a run flies, put together in one place for ``fsil run``, ``fsil serve``, the hil
harness and campaign workers.

Interface: :class:`Case`, a frozen dataclass of plain data (picklable, so a campaign can send it to a
worker process), built by

- :meth:`Case.of` ``(scenario, *, seed=None, faults=(), params=None, operator=True, duration_s=None)``:
  from a scenario (or its file path) and keyword arguments, as the hil harness takes them (a fault is a
  spec text or a :class:`~simhost.faults.spec.FaultSpec`; the parameters are laid over unchecked, the
  flight software checks them at launch);
- :meth:`Case.from_cli` ``(command, scenario, *, seed, fault_texts, param_texts)``: from the command
  line's texts, each checked before anything flies (``--param`` against the parameter table,
  ``--fault`` specs parsed, ``--seed`` in range), the first bad one refused with the message the CLI
  prints: :class:`CaseError` for a parameter or the seed, :class:`~simhost.faults.spec.FaultSpecError`
  for a fault.

What a runner needs: ``LockstepRunner(case.scenario, seed=case.seed, extra_faults=case.extra_faults, ...)``.
:attr:`Case.scenario` is the scenario as flown: its file's, with the parameter overrides laid over its
``[fsw.params]``, the operator script dropped unless :attr:`Case.operator`, and the duration override
applied; its ``faults`` stay the file's ``[[faults]]`` and the runner adds :attr:`Case.extra_faults`
after them (:attr:`Case.faults` is both, in that order). The recovery policy is the scenario's
``[[recovery]]`` table (:attr:`Case.recovery`; None: the flight software's default). A case may shorten
the mission: :attr:`Case.waypoints` flies only the first N of its waypoints, and
:attr:`Case.end_when_decided` ends the run once every vehicle's outcome is decided
(:attr:`Scenario.end_when_decided`: past its last waypoint, in SAFE_MODE or EMERGENCY, or landed after
flying) instead of waiting for a broken one that cannot complete.
:meth:`Case.for_serve` is the case ``fsil serve`` flies; :meth:`Case.to_dict` one campaign row's
description of the case (JSON values).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from fsw.params import ParamError, ParamStore
from simhost.faults.spec import FaultSpec, check_plant, check_vehicle, parse_fault
from simhost.scenario import Scenario, load_scenario
from simhost.scenario.model import RecoveryRowSpec

SEED_LIMIT = 2**32          # seeds are in [0, 2^32): every random stream is seeded from 32 bits


class CaseError(ValueError):
    """A case that cannot be flown; the message is what the CLI prints after ``error:``."""


# eq=False: a Scenario holds numpy arrays, which do not compare to one bool; compare cases by to_dict().
@dataclass(frozen=True, eq=False)
class Case:
    """A scenario with its seed, extra faults, parameter overrides, operator choice and duration.

    ``base``: the scenario as its file says. ``seed``: the seed flown (the scenario's unless overridden).
    ``params``: parameter overrides laid over the scenario's ``[fsw.params]``. ``extra_faults``: faults
    beyond the scenario's ``[[faults]]``. ``operator``: whether the scenario's ``[[operator]]`` script
    runs. ``duration_s``: the simulated duration (s) in place of the scenario's, or None. ``waypoints``:
    fly only the first N waypoints (None: all). ``end_when_decided``: see the module docstring.
    """

    base: Scenario
    seed: int
    params: Mapping[str, float] = field(default_factory=dict)
    extra_faults: tuple[FaultSpec, ...] = ()
    operator: bool = True
    duration_s: float | None = None
    waypoints: int | None = None
    end_when_decided: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < SEED_LIMIT:
            raise CaseError(f"seed {self.seed!r} is outside [0, 2^32)")
        if self.duration_s is not None and not self.duration_s > 0:
            raise CaseError(f"duration {self.duration_s!r} s is not positive")
        n_wp = len(self.base.waypoints_m)
        if self.waypoints is not None and (isinstance(self.waypoints, bool) or not isinstance(self.waypoints, int)
                                           or not 1 <= self.waypoints <= n_wp):
            raise CaseError(f"waypoints {self.waypoints!r}: {self.base.path} has {n_wp}; fly 1 to {n_wp} of them")
        for spec in self.extra_faults:
            check_vehicle(spec, self.base.n_vehicles)
            check_plant(spec, self.base.plant, str(self.base.path))    # e.g. motors on the point mass
        object.__setattr__(self, "params", dict(self.params))      # a copy: the caller's dict may change
        object.__setattr__(self, "extra_faults", tuple(self.extra_faults))

    # -- constructors -------------------------------------------------------------------------------
    @classmethod
    def of(cls, scenario: Scenario | str | Path, *, seed: int | None = None,
           faults: Iterable[str | FaultSpec] = (), params: Mapping[str, float] | None = None,
           operator: bool = True, duration_s: float | None = None) -> "Case":
        """The case from keyword arguments (the hil harness's): a scenario or its path, fault specs as
        texts or :class:`FaultSpec`, parameter overrides as given."""
        base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        specs = tuple(parse_fault(f) if isinstance(f, str) else f for f in faults)
        return cls(base, base.seed if seed is None else seed, dict(params or {}), specs, operator, duration_s)

    @classmethod
    def from_cli(cls, command: str, scenario: Scenario | str | Path, *, seed: int | None = None,
                 fault_texts: Sequence[str] = (), param_texts: Sequence[str] = ()) -> "Case":
        """The case from ``fsil COMMAND``'s texts, checked in this order: every ``--param NAME=VALUE``
        against the parameter table (name, number, whole number for INT32, range), ``--seed`` in
        [0, 2^32), every ``--fault`` spec parsed, then each against the scenario's vehicles and plant."""
        base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        params = parse_param_texts(command, param_texts)
        if seed is not None and not 0 <= seed < SEED_LIMIT:
            raise CaseError(f"fsil {command}: --seed {seed} is outside [0, 2^32)")
        faults = tuple(parse_fault(text) for text in fault_texts)
        return cls(base, base.seed if seed is None else seed, params, faults)

    # -- what is flown --------------------------------------------------------------------------------
    @property
    def scenario(self) -> Scenario:
        """The scenario as flown: overrides laid over, operator script and duration as the case says."""
        scenario = self.base
        if self.params:
            scenario = dataclasses.replace(scenario, params={**scenario.params, **self.params})
        if not self.operator:
            scenario = dataclasses.replace(scenario, operator=())
        if self.duration_s is not None:
            scenario = dataclasses.replace(scenario, duration_s=self.duration_s)
        if self.waypoints is not None:
            scenario = dataclasses.replace(scenario, waypoints_m=scenario.waypoints_m[:self.waypoints])
        if self.end_when_decided:
            scenario = dataclasses.replace(scenario, end_when_decided=True)
        return scenario

    @property
    def faults(self) -> tuple[FaultSpec, ...]:
        """Every fault of the run: the scenario's ``[[faults]]``, then the extra ones (the runner's order)."""
        return tuple(self.base.faults) + self.extra_faults

    @property
    def recovery(self) -> tuple[RecoveryRowSpec, ...] | None:
        """The recovery policy: the scenario's ``[[recovery]]`` rows, or None for the default."""
        return self.base.recovery

    def for_serve(self, duration_s: float) -> "Case":
        """The case ``fsil serve`` flies: ``duration_s`` simulated seconds at most, and the operator script
        only if the scenario says ``[serve] autostart = true`` (otherwise the vehicles wait for MAVLink)."""
        return dataclasses.replace(self, duration_s=duration_s,
                                   operator=self.operator and self.base.serve_autostart)

    def to_dict(self) -> dict[str, Any]:
        """The case as JSON values, for a campaign row: scenario name and file, seed, the parameters laid
        over the table's defaults, every fault (canonical spec and fields), the recovery policy (null:
        the default), whether the operator script runs and the simulated duration (s)."""
        scenario = self.scenario
        recovery = None if self.recovery is None else [
            {"detector": r.detector, "fault_id": r.fault_id, "source_kind": r.source_kind,
             "escalation": list(r.escalation)} for r in self.recovery]
        out = {"scenario": scenario.name, "path": scenario.path, "seed": self.seed,
               "params": dict(sorted(scenario.params.items())),
               "faults": [spec.to_dict() for spec in self.faults],
               "recovery": recovery, "operator": self.operator, "duration_s": scenario.duration_s}
        # only when given, so the rows (and campaign ids) of cases without them stay as they were
        if self.waypoints is not None:
            out["waypoints"] = self.waypoints
        if self.end_when_decided:
            out["end_when_decided"] = True
        return out


def parse_param_texts(command: str, texts: Sequence[str]) -> dict[str, float]:
    """``--param NAME=VALUE`` texts as overrides, each checked against the parameter table; the first
    bad one raises :class:`CaseError` ``fsil COMMAND: --param TEXT: reason``."""
    overrides: dict[str, float] = {}
    for text in texts:
        name, sep, value = text.partition("=")
        try:
            if not sep or not name.strip():
                raise ParamError("expected NAME=VALUE")
            ParamStore({name.strip(): value.strip()})
        except ParamError as exc:
            raise CaseError(f"fsil {command}: --param {text}: {exc}") from None
        overrides[name.strip()] = float(value)
    return overrides
