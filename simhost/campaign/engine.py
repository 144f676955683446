"""The campaign engine: the expanded matrix flown on an executor, each run judged and committed as it ends.

Interface: :func:`run_campaign` ``(campaign, executor, options) -> CampaignResult`` and
:class:`Options` (``db`` path, ``artifacts`` dir, ``resume``, ``rerun``, ``junit`` path, ``report`` dir,
``progress`` stream or None). Flow:

1. the results file (simhost.campaign.results) is opened; without ``resume`` the campaign's old rows are
   dropped, with it the cases already there are skipped;
2. cases without an expectation (a ``catalog`` expectation that could not be had) are recorded ERROR
   without flying;
3. the rest go to the executor as :class:`~simhost.campaign.worker.Task` s; each result is judged
   (:meth:`Expectation.failures` on its summary: PASS, FAIL; or the worker's ERROR, TIMEOUT) and its row
   committed before the next result is looked at; a progress line on ``progress`` counts them;
4. at the end, the JUnit file and the report (simhost.campaign.report) are written from the file's
   rows, so a resumed campaign's outputs list every case once.

:attr:`CampaignResult.exit_code`: 0 when every run is PASS, 1 otherwise.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from simhost.campaign.loader import Campaign, CampaignCase
from simhost.campaign.results import OUTCOMES, ResultsDB, row_of, write_junit
from simhost.campaign.worker import Task


@dataclass
class Options:
    db: str | Path
    artifacts: str | Path | None = None
    resume: bool = False
    rerun: bool = False
    junit: str | Path | None = None
    report: str | Path | None = None
    progress: TextIO | None = None


@dataclass
class CampaignResult:
    rows: list[dict[str, Any]]
    counts: dict[str, int]
    skipped: int
    flown: int
    wall_s: float
    outputs: list[tuple[str, str]] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 0 if self.rows and all(r["outcome"] == "PASS" for r in self.rows) else 1


def run_campaign(campaign: Campaign, executor, options: Options) -> CampaignResult:
    """Fly what is left of ``campaign`` on ``executor`` and write its outputs (see the module docstring)."""
    t0 = time.perf_counter()
    db = ResultsDB(options.db)
    try:
        if options.resume:
            done = db.finished(campaign.name)
        else:
            db.clear(campaign.name)
            done = set()
        todo = [(seq, c) for seq, c in enumerate(campaign.cases) if c.case_id not in done]
        bar = _Progress(options.progress, len(campaign.cases), len(campaign.cases) - len(todo))
        flyable = []
        for seq, ccase in todo:
            if ccase.expect is None:
                _commit(db, campaign, seq, ccase, {"status": "ERROR", "message": ccase.expect_error,
                                                   "wall_s": 0.0, "artifacts": []}, bar)
            else:
                flyable.append((seq, ccase))
        tasks = [Task(c.case, c.timeout_s, None if options.artifacts is None else str(options.artifacts),
                      c.slug, options.rerun, campaign.bus) for _, c in flyable]
        for index, result in executor.run(tasks):
            seq, ccase = flyable[index]
            _commit(db, campaign, seq, ccase, result, bar)
        bar.close()
        rows = db.rows(campaign.name)
    finally:
        db.close()
    counts = {o: sum(r["outcome"] == o for r in rows) for o in OUTCOMES}
    res = CampaignResult(rows, counts, len(campaign.cases) - len(todo), len(flyable), time.perf_counter() - t0)
    res.outputs.append(("results", str(options.db)))
    if options.junit:
        res.outputs.append(("junit", str(write_junit(rows, options.junit, campaign.name))))
    if options.report:
        from simhost.campaign.report import write_report      # matplotlib only when a report is asked for
        paths = write_report(campaign, rows, options.report, options.artifacts)
        res.outputs += [("report", str(p)) for p in paths]
    return res


def _commit(db: ResultsDB, campaign: Campaign, seq: int, ccase: CampaignCase, result: dict[str, Any],
            bar: "_Progress") -> None:
    if result["status"] == "DONE":
        failures = ccase.expect.failures(result["summary"])
    else:
        failures = [f"{result['status']}: {result.get('message')}"]
    row = row_of(campaign.name, seq, ccase, result, failures)
    db.add(row)
    bar.count(row["outcome"], ccase.name)


class _Progress:
    """``[done/total] PASS n FAIL n ERROR n TIMEOUT n  last: NAME`` on one line of ``stream`` (None: silent)."""

    def __init__(self, stream: TextIO | None, total: int, skipped: int) -> None:
        self.stream, self.total, self.done = stream, total, skipped
        self.counts = dict.fromkeys(OUTCOMES, 0)
        self.tty = stream is not None and stream.isatty()
        if skipped and stream is not None:
            stream.write(f"resuming: {skipped} of {total} runs already recorded\n")

    def count(self, outcome: str, name: str) -> None:
        self.done += 1
        self.counts[outcome] += 1
        if self.stream is None:
            return
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(24 * frac) + "." * (24 - int(24 * frac))
        tally = "  ".join(f"{o} {n}" for o, n in self.counts.items())
        line = f"[{bar}] {self.done}/{self.total}  {tally}  {outcome}: {name}"
        self.stream.write(("\r\x1b[2K" + line) if self.tty else line + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty:
            self.stream.write("\n")
            self.stream.flush()
