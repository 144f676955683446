"""The JSON summary of a run, and the table printed at the end of ``fsil run``.

Fields (a contract that later issues extend, never break):
``scenario, seed, params, sim_time_s, wall_time_s, realtime_factor, passed,
checks[{name, metric, op, passed, value, limit}],
vehicles[{id, waypoints_reached, waypoints_total, collisions, min_obstacle_clearance_m, min_wall_clearance_m,
final_state, states, first_fault, faults, safe_mode_t_s, touchdown_speed_mps, airborne_at_end,
home_distance_m, max_nis_ratio, scheduler}], swarm{min_separation_m, formation_rms_error_m},
metrics{...}, faults_injected[...], events[...]``. ``params``: the values the flight software was launched with
in place of the table's defaults (the scenario's ``[fsw.params]`` with ``--param`` laid over them).
``wall_time_s``, ``realtime_factor``, ``rate_group_max_time_s`` and ``free_running`` (null in lockstep:
the simulator's and each flight computer's lateness and slips, see simhost.freerun) are the only
wall-clock fields.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from simhost.checks import evaluate
from simhost.metrics import compute_metrics
from simhost.record import FlightRecord

WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor", "rate_group_max_time_s", "free_running")


def build_summary(rec: FlightRecord) -> dict[str, Any]:
    m = compute_metrics(rec)
    checks = evaluate(rec.scenario.checks, m["scalars"])
    wall = rec.wall_time_s
    return {
        "scenario": rec.scenario.name,
        "seed": rec.seed,
        "params": dict(sorted(rec.scenario.params.items())),
        "sim_time_s": round(rec.sim_time_s, 9),
        "wall_time_s": wall,
        "realtime_factor": rec.sim_time_s / wall if wall > 0 else None,
        "rate_group_max_time_s": {str(vid): f.get("rate_group_max_time_s") for vid, f in rec.final.items()},
        "free_running": rec.free_running,   # None in lockstep; the lateness figures of a --clock wall run
        "passed": all(c["passed"] for c in checks),
        "checks": checks,
        "vehicles": m["vehicles"],
        "swarm": m["swarm"],
        "metrics": m["scalars"],
        "faults_injected": rec.faults_injected,
        "events": [{"t_s": round(e.t_s, 9), "vehicle": e.vehicle_id, "source": e.source,
                    "kind": e.kind, "detail": e.detail, **({"data": e.data} if e.data else {})}
                   for e in rec.events if e.kind != "ack" or not e.data.get("accepted", True)
                   or e.source != "fsw"],
    }


def _json_safe(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    return x


def write_json(summary: dict[str, Any], path: str | Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_safe(summary), indent=2) + "\n", encoding="utf-8")


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)


def format_table(summary: dict[str, Any]) -> str:
    """The human summary: run facts, one line per check, one line per vehicle."""
    rtf = summary["realtime_factor"]
    lines = [f"scenario {summary['scenario']}  seed {summary['seed']}  "
             f"sim {summary['sim_time_s']:.2f} s  wall {summary['wall_time_s']:.2f} s  "
             f"realtime x{rtf:.1f}" if rtf else "",
             "",
             f"{'check':<40}{'value':>10}  {'':2}{'limit':>10}  result"]
    for c in summary["checks"]:
        lines.append(f"{c['name']:<40}{_fmt(c['value']):>10}  {c['op']:2}{_fmt(c['limit']):>10}  "
                     f"{'PASS' if c['passed'] else 'FAIL'}")
    lines += ["", f"{'vehicle':<9}{'waypoints':>10}{'collisions':>12}{'min clearance m':>17}"
                  f"{'final state':>16}{'touchdown m/s':>15}  first fault"]
    for v in summary["vehicles"]:
        wp = f"{v['waypoints_reached']}/{v['waypoints_total']}"
        fault = v["first_fault"]
        first = f"{fault['detector']} {fault['source']} at {fault['t_s']:.2f} s: {fault['reason']}" if fault else "-"
        lines.append(f"{v['id']:<9}{wp:>10}{v['collisions']:>12}{_fmt(v['min_obstacle_clearance_m']):>17}"
                     f"{v['final_state'] or '-':>16}{_fmt(v['touchdown_speed_mps']):>15}  {first}")
    s = summary["swarm"]
    lines += ["", f"swarm: min separation {_fmt(s['min_separation_m'])} m, "
                  f"formation RMS error {_fmt(s['formation_rms_error_m'])} m",
              f"result: {'PASS' if summary['passed'] else 'FAIL'}"]
    return "\n".join(lines)
