"""``fsil inspect PATH.rrd [--json]``: what a recording holds, without a viewer.

Interface: :func:`read_recording` ``(path) -> dict`` and :func:`format_report` ``(report) -> str``.
The report: ``path``, ``recording_id``, ``timelines`` (``{name: {"first", "last", "rows"}}``; ``sim_time``
and ``wall_time`` in seconds — wall time since the Unix epoch —, ``tick`` as the sequence number),
``entities`` (every entity path, sorted, with its row count and whether it is static) and ``events``:
every entry of the event logs (``/events/**``: flight-phase transitions, FDIR faults and recoveries,
the world's events, the injected faults; and ``/rig/mavlink/**``: the acks of the commands received),
each ``{"t_s", "entity", "level", "text"}``, in time order (ties in the order they were recorded).

Reads with rerun's own reader (:class:`rerun.chunk.RrdReader`, chunk by chunk: it also reads a
recording still being written, which has no footer yet). Bad input — a missing file, or one that is
not a recording — raises :class:`InspectError` naming the file and the reason.
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

EVENT_ROOTS = ("/events", "/rig/mavlink")
_NS = 1e-9


class InspectError(Exception):
    pass


def read_recording(path: str | Path) -> dict[str, Any]:
    """The timelines, entities and event log of the recording at ``path`` (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InspectError(f"{path}: no such file")
    chunks = _chunks(path)
    timelines: dict[str, dict[str, float]] = {}
    entities: dict[str, dict[str, Any]] = {}
    events: list[tuple[float, int, dict[str, Any]]] = []
    for chunk in chunks:
        entity = chunk.entity_path
        if entity.startswith("/__"):            # the recording's own properties
            continue
        batch = chunk.to_record_batch()
        row = entities.setdefault(entity, {"rows": 0, "static": True})
        row["rows"] += batch.num_rows
        row["static"] = row["static"] and chunk.is_static
        for name in chunk.timeline_names:
            values = _seconds(batch.column(name))
            if values:
                span = timelines.setdefault(name, {"first": values[0], "last": values[0], "rows": 0})
                span["first"], span["last"] = min(span["first"], *values), max(span["last"], *values)
                span["rows"] += len(values)
        if entity.startswith(EVENT_ROOTS) and "TextLog:text" in batch.schema.names:
            events += _events(entity, batch, len(events))
    events.sort(key=lambda e: (e[0], e[1]))
    return {"path": str(path), "timelines": dict(sorted(timelines.items())),
            "entities": dict(sorted(entities.items())), "events": [e for _, _, e in events]}


def _chunks(path: Path) -> list:
    try:
        from rerun.chunk import RrdReader
    except ImportError as exc:         # the catalog extra brings the reader
        raise InspectError(f"{path}: reading a recording needs rerun-sdk[catalog] ({exc})") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")      # a recording still being written has no footer yet
            return list(RrdReader(str(path)).stream().to_chunks())
    except Exception as exc:        # rerun raises its own types (and ValueError, OSError) for a bad file
        raise InspectError(f"{path}: not a rerun recording ({exc})") from None


def _seconds(column) -> list[float]:
    """A time column as floats: durations and timestamps in seconds, sequences as they are."""
    import pyarrow as pa
    kind = column.type
    if pa.types.is_duration(kind) or pa.types.is_timestamp(kind):
        return [v * _NS for v in column.cast(pa.int64()).to_pylist() if v is not None]
    return [float(v) for v in column.to_pylist() if v is not None]


def _events(entity: str, batch, start: int) -> list[tuple[float, int, dict[str, Any]]]:
    names = batch.schema.names
    times = _seconds(batch.column("sim_time")) if "sim_time" in names else [float("nan")] * batch.num_rows
    texts = batch.column("TextLog:text").to_pylist()
    levels = batch.column("TextLog:level").to_pylist() if "TextLog:level" in names else [None] * batch.num_rows
    out = []
    for k, (t, text, level) in enumerate(zip(times, texts, levels)):
        for j, line in enumerate(text or []):
            lv = level[j] if level and j < len(level) else (level[0] if level else "INFO")
            out.append((t, start + len(out), {"t_s": round(t, 9), "entity": entity, "level": lv, "text": line}))
    return out


def format_report(report: dict[str, Any]) -> str:
    """The report as text: timelines, entities, then the event log, one line per entry."""
    lines = [f"recording {report['path']}", "", "timelines:"]
    for name, span in report["timelines"].items():
        unit = "" if name == "tick" else " s"
        lines.append(f"  {name:<10} {span['first']:.2f} .. {span['last']:.2f}{unit}  ({span['rows']} rows)")
    lines += ["", f"entities ({len(report['entities'])}):"]
    for entity, row in report["entities"].items():
        lines.append(f"  {entity}  (static)" if row["static"] else f"  {entity}  ({row['rows']} rows)")
    lines += ["", f"events ({len(report['events'])}, in time order):"]
    for e in report["events"]:
        lines.append(f"  {e['t_s']:9.2f} s  {e['level']:<8} {e['text']}")
    return "\n".join(lines)
