"""The golden summaries: what the shipped scenarios fly, figure for figure, stored under tests/golden/.

Each case is one ``fsil run`` command line; its JSON summary, less the wall-clock fields
(``simhost.sinks.summary.WALL_CLOCK_FIELDS``), is stored as ``tests/golden/<case>.json``. A change that
moves a figure regenerates the files in the same commit, so its diff shows which figures moved; a
refactor moves none. Regenerate every file, or the named cases only, with

    make golden                                   # = .venv/bin/python tests/golden/golden.py
    .venv/bin/python tests/golden/golden.py mission_single_seed1_memory

Two transports: ``memory`` (the default ``--bus direct``) and ``bus`` (``--bus virtual``: every frame through
the CAN ICD, so its figures differ from memory's by the ICD's quantisation, by design). ``--fsw-process``
carries the same bytes in the same order as ``--bus virtual``, so it is checked against the ``bus`` files.
corridor2d flies the kinematic plant, which the bus refuses, so it has memory cases only; mission_6dof (the
rigid-body quad) has seeds 1 and 7 in memory and seed 1 over the bus.
"""
from __future__ import annotations

import json
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GOLDEN_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Case:
    name: str
    scenario: str
    seed: int
    faults: tuple[str, ...] = ()
    transport: str = "memory"          # memory | bus

    def argv(self, fsw_process: bool = False) -> list[str]:
        args = ["run", str(ROOT / "scenarios" / f"{self.scenario}.toml"), "--seed", str(self.seed), "--quiet"]
        for fault in self.faults:
            args += ["--fault", fault]
        if fsw_process:
            args.append("--fsw-process")
        elif self.transport == "bus":
            args += ["--bus", "virtual"]
        return args

    @property
    def path(self) -> Path:
        return GOLDEN_DIR / f"{self.name}.json"


def _cases() -> list[Case]:
    cases = []
    for transport in ("memory", "bus"):
        scenarios = ("debris3d", "corridor2d", "mission_single", "mission_6dof") if transport == "memory" else (
            "debris3d", "mission_single")
        for scenario in scenarios:
            for seed in (1, 7):
                cases.append(Case(f"{scenario}_seed{seed}_{transport}", scenario, seed, transport=transport))
        for slug, fault in (("gps_off", "gps:off:0@26.5"), ("task_hang", "task:hang:50@30")):
            cases.append(Case(f"mission_single_seed1_{slug}_{transport}", "mission_single", 1, (fault,), transport))
    cases.append(Case("mission_6dof_seed1_bus", "mission_6dof", 1, transport="bus"))
    return cases


CASES = {case.name: case for case in _cases()}


def fly(case: Case, fsw_process: bool = False) -> dict:
    """The case's summary as ``fsil run`` writes it, less the wall-clock fields, as JSON would read it back."""
    from simhost.cli import main
    from simhost.sinks.summary import without_wall_clock
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "summary.json"
        code = main(case.argv(fsw_process) + ["--json", str(out)])
        if code not in (0, 1):
            raise RuntimeError(f"{case.name}: fsil run exited {code}")
        return without_wall_clock(json.loads(out.read_text()))


def stored(case: Case) -> dict:
    return json.loads(case.path.read_text())


def write(case: Case, summary: dict) -> None:
    case.path.write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def main(names: list[str]) -> int:
    unknown = [n for n in names if n not in CASES]
    if unknown:
        print(f"unknown case(s): {', '.join(unknown)}; known: {', '.join(CASES)}", file=sys.stderr)
        return 2
    for name in names or list(CASES):
        case = CASES[name]
        summary = fly(case)
        changed = not case.path.exists() or stored(case) != summary
        write(case, summary)
        print(f"{'changed' if changed else 'same   '}  {case.path.relative_to(ROOT)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
