"""The JSON summary of a run, and the table printed at the end of ``fsil run``.

Fields (a contract that later issues extend, never break):
``scenario, seed, params, sim_time_s, wall_time_s, realtime_factor, passed,
checks[{name, metric, op, passed, value, limit}],
vehicles[{id, waypoints_reached, waypoints_total, collisions, min_obstacle_clearance_m, min_wall_clearance_m,
final_state, states, first_fault, faults, safe_mode_t_s, touchdown_speed_mps, airborne_at_end,
home_distance_m, max_nis_ratio, scheduler, and for a rigid-body vehicle last_touchdown_speed_mps and
crashes[{t_s, reason}]}], swarm{min_separation_m, formation_rms_error_m},
metrics{...}, faults_injected[{spec, vehicle, unit, type, instance, t_start_s, duration_s, magnitude,
detected_by, latency_s, recovery, outcome}], events[...]``; ``faults_injected``' answer fields
(``simhost.metrics.fault_responses``): the first fault the flight software raised at or after the
injection, the latency (s), the actions chosen for it and the outcome (FLIGHT_TERMINATION or the final
flight phase). ``params``: the values the flight software was launched with
in place of the table's defaults (the scenario's ``[fsw.params]`` with ``--param`` laid over them).
``serve{stopped_by, ticks, late_ticks, max_lateness_s, speed}`` is added by ``fsil serve`` only.

Wall-clock fields (:data:`WALL_CLOCK_FIELDS`; two lockstep runs of one case give the same summary without
them, :func:`without_wall_clock`): ``wall_time_s``, ``realtime_factor``, ``rate_group_max_time_s`` (each
vehicle's rate groups' longest cycle, timed on the host), ``free_running`` (null in lockstep: the
simulator's and each flight computer's lateness and slips, see simhost.freerun) and ``serve`` (the pacing
report of a run on the wall clock: how it stopped, ticks flown, late ticks, largest lateness). Every other
field is simulated time or ground truth; ``vehicles[].scheduler`` counts cycles and slips of the simulated
clock in lockstep.

Sinks: :class:`SummarySink` builds the summary once, at the end (and writes it as JSON when given a
path); :class:`TableSink` prints it as the table (and a free-running run's lateness report).
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any, TextIO

from simhost.checks import evaluate
from simhost.metrics import compute_metrics, fault_responses
from simhost.record import FlightRecord
from simhost.sinks.base import Output, RecordSink

WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor", "rate_group_max_time_s", "free_running", "serve")


def without_wall_clock(summary: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``summary`` without its wall-clock fields (those present): what two runs of one case share."""
    return {key: value for key, value in summary.items() if key not in WALL_CLOCK_FIELDS}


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
        "faults_injected": fault_responses(rec),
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
    # No real-time figure when there is none (no wall time measured); the rest of the header stays.
    header = (f"scenario {summary['scenario']}  seed {summary['seed']}  "
              f"sim {summary['sim_time_s']:.2f} s  wall {summary['wall_time_s']:.2f} s"
              + (f"  realtime x{rtf:.1f}" if rtf else ""))
    lines = [header,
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


class SummarySink(RecordSink):
    """The JSON summary, built once from the finished record (:attr:`summary`), written to ``json_path``
    if one is given. :meth:`add_section` lays a block the run reports beyond the record (``fsil serve``'s
    ``serve``) over it."""

    def __init__(self, json_path: str | Path | None = None) -> None:
        self.json_path = json_path
        self.summary: dict[str, Any] | None = None
        self.sections: dict[str, Any] = {}

    def add_section(self, name: str, value: Any) -> None:
        """A top-level block for the summary; call before :meth:`end`."""
        self.sections[name] = value

    def end(self, record: FlightRecord) -> None:
        self.summary = {**build_summary(record), **self.sections}
        if self.json_path:
            write_json(self.summary, self.json_path)

    def outputs(self) -> list[Output]:
        return [("summary", str(self.json_path))] if self.json_path and self.summary is not None else []


class TableSink(RecordSink):
    """The table of ``source``'s summary (and a free-running run's lateness report) on ``out`` (stdout
    at the time of writing by default); ``source`` must come before it in the sink list."""

    def __init__(self, source: SummarySink, out: TextIO | None = None) -> None:
        self.source = source
        self.out = out

    def end(self, record: FlightRecord) -> None:
        if self.source.summary is None:
            raise RuntimeError("TableSink: the summary sink has not ended; put it first in the sink list")
        out = self.out if self.out is not None else sys.stdout
        print(format_table(self.source.summary), file=out)
        if record.free_running is not None:
            from simhost.freerun import format_free_running      # the free-running loop's own report
            print(format_free_running(record.free_running), file=out)
