"""One campaign run, as a worker process flies it (the local pool's and Dask's alike).

Interface: :class:`Task` (the case, its wall-clock bound, where its artifacts go, whether to record
rerun) and :func:`run_task` ``(task) -> dict``: ``status`` DONE (with ``summary``, the JSON summary of
simhost.sinks.summary), ERROR (``message``: the traceback's last line, ``traceback``) or TIMEOUT
(``message``); ``wall_s`` (the run's wall time, s) and ``artifacts`` (the files written, relative to
the artifacts root). Judging the summary against the expectation is the caller's.

The run is flown in lockstep (simhost.runner's LockstepRunner), so the same task gives the same
summary bit for bit, whichever process flies it. The timeout is checked every 5 simulated seconds
(the loop's progress call): a run slower than its bound stops there and is TIMEOUT. A run hung inside
one tick never gets there; the local pool kills its process (simhost.campaign.executors).

Artifacts in ``artifacts_root/slug/``: ``summary.json`` always, ``run.rrd`` with ``rerun``, ``can.log``
(candump) when the campaign flies the virtual CAN bus. Campaign runs open no MAVLink endpoint, so no tlog.
"""
from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simhost.case import Case


class RunTimeout(Exception):
    """The run took longer than its wall-clock bound."""


@dataclass(frozen=True, eq=False)
class Task:
    case: Case
    timeout_s: float                 # wall s
    artifacts_root: str | None       # None: no files
    slug: str
    rerun: bool = False
    bus: str = "direct"


def run_task(task: Task) -> dict[str, Any]:
    """Fly ``task.case`` and return its result dict (see the module docstring); never raises."""
    t0 = time.perf_counter()
    try:
        summary, artifacts = _fly(task, t0)
        return {"status": "DONE", "summary": summary, "wall_s": time.perf_counter() - t0, "artifacts": artifacts}
    except RunTimeout as exc:
        return {"status": "TIMEOUT", "message": str(exc), "wall_s": time.perf_counter() - t0, "artifacts": []}
    except Exception as exc:          # a run that raises is recorded, and the campaign goes on
        lines = traceback.format_exception_only(type(exc), exc)
        return {"status": "ERROR", "message": lines[-1].strip(), "traceback": traceback.format_exc(),
                "wall_s": time.perf_counter() - t0, "artifacts": []}


def _fly(task: Task, t0: float) -> tuple[dict[str, Any], list[str]]:
    from simhost.runner import LockstepRunner
    from simhost.sinks.base import SinkSet
    from simhost.sinks.summary import SummarySink

    out_dir = None if task.artifacts_root is None else Path(task.artifacts_root) / task.slug
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    summary = SummarySink(None if out_dir is None else out_dir / "summary.json")
    sinks: list[Any] = [summary]
    files = ["summary.json"]
    if task.rerun and out_dir is not None:
        from simhost.sinks.rerun_sink import RerunSink, RerunTarget     # rerun only when asked for
        sinks.append(RerunSink(RerunTarget("file", path=str(out_dir / "run.rrd")), recording_id=task.slug))
        files.append("run.rrd")
    if task.bus == "virtual" and out_dir is not None:
        from simhost.sinks.candump import CandumpSink
        sinks.append(CandumpSink(out_dir / "can.log"))
        files.append("can.log")

    def check_time(t_s: float, total_s: float) -> None:
        wall = time.perf_counter() - t0
        if wall > task.timeout_s:
            raise RunTimeout(f"{wall:.1f} s wall at {t_s:.1f} of {total_s:.1f} simulated s: over the "
                             f"{task.timeout_s:.1f} s bound")

    case = task.case
    runner = LockstepRunner(case.scenario, seed=case.seed, extra_faults=case.extra_faults, bus=task.bus,
                            capture_buses=task.bus != "direct")
    sink_set = SinkSet(sinks)
    record = runner.run(check_time, sink_set)
    sink_set.end(record)
    prefix = "" if out_dir is None else f"{task.slug}/"
    return summary.summary, [prefix + f for f in files] if out_dir is not None else []
