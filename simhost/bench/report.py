"""``fsil bench``: every configuration of :mod:`simhost.bench.configs` flown side by side in one run, with
its target, the floor and the peer beside it, and where the time goes.

:func:`run_bench` ``(options) -> dict`` (the JSON ``--json`` writes) and :func:`print_report`. Each flight is
its own process (:mod:`simhost.bench.flight`), ``repeat`` rounds, the configurations in turn within a round
(a machine that drifts in speed moves them all); each figure is the median of its rounds. Then one
instrumented flight of each for the breakdown (µs of wall time per 100 Hz base tick, per component), the
memory flight (peak RSS), the floor of each in-memory configuration (:mod:`simhost.bench.kernel`) and RotorPy
(:mod:`simhost.bench.peers`), and the campaign pool (:mod:`simhost.bench.campaign`).

The JSON: ``configurations`` (each ``name``, ``realtime_factor``, ``sim_s``, ``wall_s`` of every round,
``target``, ``value`` — the factor, or the share of the other configuration's factor — and ``met``),
``memory``, ``campaign``, ``comparisons`` (``rotorpy``: its factor and mission_6dof's over it; ``floors``:
each kernel's factor and the configuration's share of it) and ``breakdown`` (per configuration, µs per tick
per component, and the flight software's rate-group members). Figures vary ±15 % between runs on a shared
machine: read the ratios measured in one run, not one run's factor against another's.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from simhost.bench.configs import CAMPAIGN_TARGET, CONFIGS, MEMORY, FlightConfig

Say = Callable[[str], None]
FLOORS = ("mission_single", "mission_6dof", "debris3d", "debris3d_6dof")
PEER_AGAINST = "mission_6dof"
FLOOR_SIM_S = 60.0
PEER_SIM_S = 20.0


@dataclass(frozen=True)
class BenchOptions:
    repeat: int = 3
    only: tuple[str, ...] = ()          # configuration names (empty: all)
    campaign: bool = True
    memory: bool = True
    peers: bool = True
    campaign_runs: int = 40
    campaign_pairs: int = 3


def _flight(args: list[str]) -> dict:
    """One ``python -m simhost.bench.flight`` process's JSON line; RuntimeError with its stderr if it failed."""
    done = subprocess.run([sys.executable, "-m", "simhost.bench.flight", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"bench flight {' '.join(args)} failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _selected(options: BenchOptions) -> list[FlightConfig]:
    names = {c.name for c in CONFIGS}
    unknown = [n for n in options.only if n not in names]
    if unknown:
        raise ValueError(f"fsil bench --only: no configuration {', '.join(unknown)} (one of {', '.join(sorted(names))})")
    chosen = [c for c in CONFIGS if not options.only or c.name in options.only]
    # a share's reference is flown too, so that the share is measured in the same run
    wanted = {c.name for c in chosen} | {c.of[0] for c in chosen if c.of is not None}
    return [c for c in CONFIGS if c.name in wanted]


def _timed(configs: list[FlightConfig], repeat: int, say: Say) -> dict[str, list[dict]]:
    runs: dict[str, list[dict]] = {c.name: [] for c in configs}
    for round_ in range(repeat):
        for config in configs:
            out = _flight([config.name, "timed"])
            runs[config.name].append(out)
            say(f"round {round_ + 1}/{repeat} {config.name:<24} {out['sim_s'] / out['wall_s']:7.1f}x "
                f"({out['sim_s']:.1f} s simulated in {out['wall_s']:.2f} s)")
    return runs


def _configuration_rows(configs: list[FlightConfig], runs: dict[str, list[dict]]) -> list[dict]:
    factor = {name: statistics.median(r["sim_s"] / r["wall_s"] for r in rs) for name, rs in runs.items()}
    rows = []
    for c in configs:
        rs = runs[c.name]
        row = {"name": c.name, "note": c.note, "realtime_factor": factor[c.name], "sim_s": rs[0]["sim_s"],
               "wall_s": [r["wall_s"] for r in rs], "max_rss_mb": max(r["max_rss_mb"] for r in rs),
               "target": c.target_text, "value": None, "met": None}
        if c.realtime is not None:
            row["value"], row["met"] = factor[c.name], factor[c.name] >= c.realtime
        elif c.of is not None:
            # the share, round by round (each round flies both), then its median
            share = statistics.median((a["sim_s"] / a["wall_s"]) / (b["sim_s"] / b["wall_s"])
                                      for a, b in zip(rs, runs[c.of[0]]))
            row["value"], row["met"] = share, share >= c.of[1]
        rows.append(row)
    return rows


def _breakdowns(configs: list[FlightConfig], say: Say) -> dict[str, dict]:
    out = {}
    for config in configs:
        b = _flight([config.name, "breakdown"])["breakdown"]
        ticks = b["ticks"]
        out[config.name] = {
            "wall_us_per_tick": 1e6 * b["wall_s"] / ticks,
            "components_us_per_tick": {k: 1e6 * v / ticks for k, v in b["components"].items()},
            "rate_group_members_us_per_tick": {k: 1e6 * v / ticks for k, v in b["members"].items()},
            "fsw_beside": b["fsw_beside"]}
        say(f"breakdown {config.name:<24} {out[config.name]['wall_us_per_tick']:8.1f} us per base tick (instrumented)")
    return out


def _comparisons(rows: list[dict], repeat: int, peers: bool, say: Say) -> dict:
    factor = {r["name"]: r["realtime_factor"] for r in rows}
    floors = []
    for name in FLOORS:
        if name not in factor:
            continue
        results = [_flight([name, "kernel", str(FLOOR_SIM_S)]) for _ in range(repeat)]
        kernel = statistics.median(r["sim_s"] / r["wall_s"] for r in results)
        floors.append({"configuration": name, "name": results[0]["name"], "realtime_factor": kernel,
                       "share": factor[name] / kernel})
        say(f"floor {name:<24} {kernel:7.1f}x")
    out: dict = {"floors": floors}
    if peers:
        results = [_flight(["rotorpy", "peer", str(PEER_SIM_S)]) for _ in range(repeat)]
        if "missing" in results[0]:
            out["rotorpy"] = {"missing": results[0]["missing"]}
        else:
            peer = statistics.median(r["sim_s"] / r["wall_s"] for r in results)
            out["rotorpy"] = {"name": results[0]["name"], "realtime_factor": peer,
                              "against": PEER_AGAINST, "ratio": factor.get(PEER_AGAINST, float("nan")) / peer}
        say(f"peer rotorpy: {out['rotorpy']}")
    return out


def run_bench(options: BenchOptions, say: Say = print) -> dict:
    """See the module docstring."""
    configs = _selected(options)
    runs = _timed(configs, options.repeat, say)
    rows = _configuration_rows(configs, runs)
    result: dict = {"repeat": options.repeat, "configurations": rows}
    result["comparisons"] = _comparisons(rows, options.repeat, options.peers, say)
    result["breakdown"] = _breakdowns(configs, say)
    if options.memory:
        m = _flight([MEMORY.name, "timed"])
        result["memory"] = {"name": MEMORY.name, "note": MEMORY.note, "sim_s": m["sim_s"], "wall_s": m["wall_s"],
                            "realtime_factor": m["sim_s"] / m["wall_s"], "max_rss_mb": m["max_rss_mb"],
                            "target": MEMORY.target_text, "met": m["max_rss_mb"] <= MEMORY.max_rss_mb}
        say(f"memory {MEMORY.name}: {m['max_rss_mb']:.0f} MB peak RSS")
    if options.campaign:
        from simhost.bench.campaign import pool_throughput
        pool = pool_throughput(Path("scenarios/mission_single.toml"), options.campaign_runs, pairs=options.campaign_pairs,
                               say=say)
        result["campaign"] = {"runs": pool.runs, "walls_s": pool.walls_s, "ratios": pool.ratios,
                              "throughput": pool.throughput, "target": f">= {CAMPAIGN_TARGET:g}x",
                              "met": pool.throughput >= CAMPAIGN_TARGET}
    return result


def _yes(met: bool | None) -> str:
    return "-" if met is None else ("yes" if met else "NO")


def print_report(result: dict, say: Say = print) -> None:
    """The tables: targets, comparisons, breakdown (see the module docstring)."""
    say(f"\nfsil bench: median of {result['repeat']} rounds, lockstep, each flight its own process")
    say(f"{'configuration':<26}{'sim s':>7}{'x real time':>13}{'target':>22}{'value':>9}{'met':>5}  note")
    for r in result["configurations"]:
        value = "" if r["value"] is None else f"{r['value']:.2f}"
        say(f"{r['name']:<26}{r['sim_s']:>7.1f}{r['realtime_factor']:>13.1f}{r['target']:>22}{value:>9}"
            f"{_yes(r['met']):>5}  {r['note']}")
    if "memory" in result:
        m = result["memory"]
        say(f"{m['name']:<26}{m['sim_s']:>7.1f}{m['realtime_factor']:>13.1f}{m['target']:>22}"
            f"{m['max_rss_mb']:>9.0f}{_yes(m['met']):>5}  {m['note']}")
    if "campaign" in result:
        c = result["campaign"]
        ratios = ", ".join(f"{x:.2f}" for x in c["ratios"])
        say(f"{'campaign, 2 workers vs 1':<26}{'':>7}{'':>13}{c['target']:>22}{c['throughput']:>9.2f}"
            f"{_yes(c['met']):>5}  throughput, median pair ({c['runs']} runs; wall ratios {ratios})")
    comparisons = result["comparisons"]
    say("\ncomparisons, measured in this run")
    for f in comparisons["floors"]:
        say(f"  {f['configuration']:<24} is {f['share']:.3f} of its floor, {f['name']}: {f['realtime_factor']:.1f}x")
    peer = comparisons.get("rotorpy")
    if peer is not None and "missing" in peer:
        say(f"  RotorPy: not flown: {peer['missing']}")
    elif peer is not None:
        say(f"  {peer['against']} / {peer['name']}: {peer['ratio']:.2f} (RotorPy {peer['realtime_factor']:.1f}x)")
    _print_breakdown(result["breakdown"], say)


def _print_breakdown(breakdown: dict, say: Say) -> None:
    names = list(breakdown)
    if not names:
        return
    say("\nwhere the time goes: us of wall time per 100 Hz base tick (one instrumented flight each; summed over "
        "the vehicles)")
    components = sorted({k for b in breakdown.values() for k in b["components_us_per_tick"]},
                        key=lambda k: -max(b["components_us_per_tick"].get(k, 0.0) for b in breakdown.values()))
    width = max(len(n) for n in names) + 2
    say(f"{'component':<40}" + "".join(f"{n:>{width}}" for n in names))
    for k in components:
        say(f"{k:<40}" + "".join(f"{breakdown[n]['components_us_per_tick'].get(k, 0.0):>{width}.1f}" for n in names))
    say(f"{'total (instrumented)':<40}" + "".join(f"{breakdown[n]['wall_us_per_tick']:>{width}.1f}" for n in names))
    members = sorted({k for b in breakdown.values() for k in b["rate_group_members_us_per_tick"]},
                     key=lambda k: -max(b["rate_group_members_us_per_tick"].get(k, 0.0) for b in breakdown.values()))
    say("\nthe flight software's rate-group members (us per base tick; in the vehicles' processes for *_process)")
    for k in members:
        say(f"  {k:<38}" + "".join(f"{breakdown[n]['rate_group_members_us_per_tick'].get(k, 0.0):>{width}.1f}"
                                   for n in names))
