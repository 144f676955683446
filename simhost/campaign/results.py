"""Campaign results: the SQLite table (one row per run, committed as it finishes) and the JUnit XML file.

Interface:

- :class:`ResultsDB` ``(path)``: SQLite (stdlib sqlite3) in WAL mode, table ``runs`` keyed by
  ``(campaign, case_id)``. :meth:`ResultsDB.add` inserts one row and commits it at once, so a campaign
  killed at any point (SIGKILL included) keeps every row it had finished and none half-written;
  :meth:`finished` gives the case ids already there (``--resume`` skips them); :meth:`rows` the rows of a
  campaign as dicts; :meth:`clear` drops a campaign's rows (a run without ``--resume`` starts afresh).
  The key makes a duplicate impossible: a second row for a case replaces nothing and is refused.
- :func:`row_of` builds a row from the case, the worker's result and the expectation's verdict.
- :func:`write_junit` ``(rows, path, suite)``: one ``testcase`` per row (name: the case's name,
  classname ``fsil.CAMPAIGN.SCENARIO``), ``failure`` elements holding the failure sentences for FAIL,
  ``error`` for ERROR and TIMEOUT.

Columns: ``campaign, case_id, seq`` (the case's place in the expanded matrix), ``name``, ``case_json``
(Case.to_dict() plus wind_scale and entry), ``expect_json``, ``outcome`` (PASS, FAIL, ERROR, TIMEOUT),
``detector``, ``fault_id``, ``latency_s`` (simulated s), ``final_state``, ``failures_json`` (list of
sentences), ``summary_json`` (the JSON summary without its wall-clock fields: identical wherever the run
flew), ``message`` (ERROR/TIMEOUT: why), ``artifacts_json``, ``wall_s`` (the run's wall time, s).
"""
from __future__ import annotations

import json
import sqlite3
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Iterable

from simhost.sinks.summary import _json_safe, without_wall_clock

OUTCOMES = ("PASS", "FAIL", "ERROR", "TIMEOUT")
TIMING_COLUMNS = ("wall_s",)
_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    campaign TEXT NOT NULL, case_id TEXT NOT NULL, seq INTEGER NOT NULL, name TEXT NOT NULL,
    case_json TEXT NOT NULL, expect_json TEXT, outcome TEXT NOT NULL, detector TEXT, fault_id TEXT,
    latency_s REAL, final_state TEXT, failures_json TEXT NOT NULL, summary_json TEXT, message TEXT,
    artifacts_json TEXT NOT NULL, wall_s REAL,
    PRIMARY KEY (campaign, case_id))
"""
_COLUMNS = ("campaign", "case_id", "seq", "name", "case_json", "expect_json", "outcome", "detector", "fault_id",
            "latency_s", "final_state", "failures_json", "summary_json", "message", "artifacts_json", "wall_s")


class ResultsDB:
    """The results file (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.conn = sqlite3.connect(self.path, timeout=30.0)
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA synchronous=NORMAL")     # WAL + NORMAL: a committed row survives a process kill
        self.conn.execute(_SCHEMA)
        self.conn.commit()

    def finished(self, campaign: str) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT case_id FROM runs WHERE campaign = ?", (campaign,))}

    def clear(self, campaign: str) -> None:
        with self.conn:
            self.conn.execute("DELETE FROM runs WHERE campaign = ?", (campaign,))

    def add(self, row: dict[str, Any]) -> None:
        """Insert one run's row and commit it (IntegrityError if the case has a row already)."""
        with self.conn:
            self.conn.execute(f"INSERT INTO runs ({', '.join(_COLUMNS)}) VALUES ({', '.join('?' * len(_COLUMNS))})",
                              [row[c] for c in _COLUMNS])

    def rows(self, campaign: str) -> list[dict[str, Any]]:
        """The campaign's rows in matrix order, JSON columns decoded (``case``, ``expect``, ``failures``,
        ``summary``, ``artifacts``)."""
        cur = self.conn.execute(f"SELECT {', '.join(_COLUMNS)} FROM runs WHERE campaign = ? ORDER BY seq",
                                (campaign,))
        out = []
        for values in cur:
            row = dict(zip(_COLUMNS, values))
            for col in ("case", "expect", "failures", "summary", "artifacts"):
                text = row.pop(f"{col}_json")
                row[col] = None if text is None else json.loads(text)
            out.append(row)
        return out

    def close(self) -> None:
        self.conn.close()


def row_of(campaign: str, seq: int, ccase, result: dict[str, Any], failures: list[str]) -> dict[str, Any]:
    """The row of one run: ``ccase`` a CampaignCase, ``result`` the worker's dict, ``failures`` the
    expectation's sentences (or the reason for ERROR/TIMEOUT)."""
    summary = result.get("summary")
    status = result["status"]
    outcome = ("FAIL" if failures else "PASS") if status == "DONE" else status
    detector = fault_id = latency = final = None
    if summary is not None:
        injected = summary.get("faults_injected") or []
        if injected:
            first = injected[0]
            detected = first.get("detected_by") or {}
            detector, fault_id, latency = detected.get("detector"), detected.get("fault_id"), first.get("latency_s")
            final = first.get("outcome")
        else:        # a nominal run: its first false alarm on any vehicle, if any, and vehicle 0's phase
            alarms = [f for v in summary["vehicles"] for f in v.get("faults") or []]
            if alarms:
                first_alarm = min(alarms, key=lambda f: f["t_s"])
                detector, fault_id = first_alarm["detector"], first_alarm["fault_id"]
            final = summary["vehicles"][0]["final_state"] if summary["vehicles"] else None
    expect = None if ccase.expect is None else ccase.expect.to_dict()
    return {"campaign": campaign, "case_id": ccase.case_id, "seq": seq, "name": ccase.name,
            "case_json": json.dumps(ccase.row, sort_keys=True),
            "expect_json": None if expect is None else json.dumps(expect, sort_keys=True),
            "outcome": outcome, "detector": detector, "fault_id": fault_id, "latency_s": latency,
            "final_state": final, "failures_json": json.dumps(failures),
            "summary_json": None if summary is None else json.dumps(_json_safe(without_wall_clock(summary)),
                                                                    sort_keys=True),
            "message": result.get("message"), "artifacts_json": json.dumps(result.get("artifacts", [])),
            "wall_s": result.get("wall_s")}


def write_junit(rows: Iterable[dict[str, Any]], path: str | Path, suite: str) -> Path:
    """The JUnit XML of a campaign's rows (see the module docstring)."""
    rows = list(rows)
    root = ET.Element("testsuites")
    counts = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
    ts = ET.SubElement(root, "testsuite", name=f"fsil.{suite}", tests=str(len(rows)), failures=str(counts["FAIL"]),
                       errors=str(counts["ERROR"] + counts["TIMEOUT"]), skipped="0",
                       time=f"{sum(r['wall_s'] or 0.0 for r in rows):.3f}")
    for r in rows:
        tc = ET.SubElement(ts, "testcase", name=r["name"], classname=f"fsil.{suite}.{r['case']['scenario']}",
                           time=f"{r['wall_s'] or 0.0:.3f}")
        if r["outcome"] == "FAIL":
            el = ET.SubElement(tc, "failure", message=r["failures"][0], type="ExpectationFailed")
            el.text = "\n".join(r["failures"])
        elif r["outcome"] in ("ERROR", "TIMEOUT"):
            el = ET.SubElement(tc, "error", message=r["message"] or r["outcome"], type=r["outcome"])
            el.text = r["message"] or ""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path
