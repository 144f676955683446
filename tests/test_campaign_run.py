"""Campaigns flown end to end (simhost.campaign): the local pool, Dask, resume after SIGKILL, exit codes.

A tiny campaign of mission_single cut to 12 simulated seconds (about a second of wall time a run): two
nominal runs and both GPS receivers lost at 5 s (heartbeat HB_TIMEOUT after 0.31 s, failover, SAFE_MODE by
12 s). The pool's executor is also driven with stand-in run functions (below) for a run that raises and
one that hangs.
"""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from simhost.campaign.executors import LocalPool
from simhost.campaign.results import TIMING_COLUMNS
from simhost.campaign.worker import Task
from simhost.cli import main

ROOT = Path(__file__).resolve().parents[1]
SINGLE = str(ROOT / "scenarios" / "mission_single.toml")


def tiny(tmp_path: Path, *, gps_expect: str = 'final_state = "SAFE_MODE", detector = "heartbeat", '
                                             'recovery = ["failover"], latency_max_s = 0.5',
         seeds=(1, 2), head: str = "") -> Path:
    path = tmp_path / "tiny.toml"
    nominal = f'[nominal]\nseeds = {list(seeds)}\nexpect = {{final_state = "CRUISE"}}' if seeds else ""
    path.write_text(f"""
[campaign]
name = "tiny"
duration_s = 12.0
{head}
[matrix]
scenarios = ["{SINGLE}"]
seeds = [1]
{nominal}
[[faults]]
spec = "gps:off:0"
at_s = 5.0
expect = {{{gps_expect}}}
""", encoding="utf-8")
    return path


def rows(db: Path) -> list[dict]:
    conn = sqlite3.connect(db)
    conn.row_factory = sqlite3.Row
    out = [dict(r) for r in conn.execute("SELECT * FROM runs ORDER BY seq")]
    conn.close()
    return out


def without_timings(rs: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rs]


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory):
    """The tiny campaign on the local pool of 2 workers, with JUnit and a report."""
    tmp = tmp_path_factory.mktemp("pool")
    path = tiny(tmp)
    code = main(["campaign", str(path), "--workers", "2", "--db", str(tmp / "r.sqlite"), "--artifacts",
                 str(tmp / "runs"), "--junit", str(tmp / "j.xml"), "--report", str(tmp / "report"), "--quiet"])
    return tmp, path, code, rows(tmp / "r.sqlite")


def test_pool_campaign_records_each_run_as_flown(pool_run):
    """Three rows, all PASS, exit 0: the GPS run detected by heartbeat HB_TIMEOUT 0.31 s after the
    injection and in SAFE_MODE at 12 s, its summary JSON in its artifacts dir equal to the row's
    (apart from wall-clock fields); JUnit lists the three cases; the report has its three plots."""
    tmp, _, code, rs = pool_run
    assert code == 0
    assert [r["outcome"] for r in rs] == ["PASS"] * 3
    gps = rs[2]
    assert (gps["detector"], gps["fault_id"], gps["latency_s"], gps["final_state"]) == \
        ("heartbeat", "HB_TIMEOUT", pytest.approx(0.31), "SAFE_MODE")
    assert json.loads(gps["case_json"])["faults"][0]["spec"] == "v0/gps:off:0@5"
    artifact = tmp / "runs" / json.loads(gps["artifacts_json"])[0]
    on_disk = json.loads(artifact.read_text())
    summary = json.loads(gps["summary_json"])
    assert on_disk["faults_injected"] == summary["faults_injected"] and on_disk["sim_time_s"] == 12.0
    names = [c.get("name") for c in ET.parse(tmp / "j.xml").getroot().iter("testcase")]
    assert names == [r["name"] for r in rs]
    assert {p.name for p in (tmp / "report").iterdir()} >= {"report.md", "report.html", "outcome-matrix.png",
                                                            "latency.png", "false-alarms.png"}
    assert "- mission_single: 0/2 (0.0%)" in (tmp / "report" / "report.md").read_text()


def test_dask_local_gives_the_pool_rows(pool_run, tmp_path):
    """--dask-local (a LocalCluster on 127.0.0.1, no dashboard) records the same rows as the pool, summaries
    included, apart from the wall times."""
    _, path, _, pool_rows = pool_run
    code = main(["campaign", str(path), "--dask-local", "--workers", "2", "--db", str(tmp_path / "d.sqlite"),
                 "--artifacts", str(tmp_path / "runs"), "--quiet"])
    assert code == 0
    assert without_timings(rows(tmp_path / "d.sqlite")) == without_timings(pool_rows)


def test_scheduler_address_runs_on_that_cluster(pool_run, tmp_path):
    """--scheduler tcp://127.0.0.1:PORT: a Client to a scheduler this test starts (one worker process);
    the rows are the pool's."""
    from distributed import LocalCluster
    _, path, _, pool_rows = pool_run
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        code = main(["campaign", str(path), "--scheduler", address, "--db", str(tmp_path / "s.sqlite"),
                     "--artifacts", str(tmp_path / "runs"), "--quiet"])
    assert code == 0
    assert without_timings(rows(tmp_path / "s.sqlite")) == without_timings(pool_rows)


def test_unmet_expectation_exits_1_with_its_sentence(tmp_path):
    """A campaign whose one run ends otherwise than expected: FAIL, exit 1, the row's failure sentence
    naming expected and actual."""
    path = tiny(tmp_path, gps_expect='final_state = "IDLE"', seeds=())
    code = main(["campaign", str(path), "--workers", "1", "--db", str(tmp_path / "r.sqlite"), "--artifacts",
                 str(tmp_path / "runs"), "--quiet"])
    (row,) = rows(tmp_path / "r.sqlite")
    assert code == 1 and row["outcome"] == "FAIL"
    assert json.loads(row["failures_json"]) == ["final state: expected IDLE, got SAFE_MODE"]


def test_timeout_is_recorded_and_the_campaign_goes_on(tmp_path):
    """A wall bound far below any run's (timeout_factor 1e-4 s per simulated s, no base): every run stops
    at its first check and is TIMEOUT with the bound in its message; exit 1."""
    path = tiny(tmp_path, head="timeout_factor = 0.0001\ntimeout_base_s = 0.0", seeds=[1])
    code = main(["campaign", str(path), "--workers", "1", "--db", str(tmp_path / "r.sqlite"), "--artifacts",
                 str(tmp_path / "runs"), "--quiet"])
    rs = rows(tmp_path / "r.sqlite")
    assert code == 1 and [r["outcome"] for r in rs] == ["TIMEOUT", "TIMEOUT"]
    assert "over the 0.0 s bound" in rs[0]["message"]


def raising_run(task: Task) -> dict:
    """Stand-in run function: the second task's run raises, as a bug in a run would."""
    if task.slug == "boom":
        from simhost.campaign.worker import run_task
        return run_task(Task(task.case, task.timeout_s, None, "boom", bus="no-such-bus"))
    return {"status": "DONE", "summary": {"slug": task.slug}, "wall_s": 0.0, "artifacts": []}


def hanging_run(task: Task) -> dict:
    """Stand-in run function: hangs without ever reaching a timeout check (a tick that never returns)."""
    if task.slug == "hang":
        time.sleep(3600)
    return {"status": "DONE", "summary": {"slug": task.slug}, "wall_s": 0.0, "artifacts": []}


def test_pool_records_a_raising_run_as_error_and_a_hung_one_as_timeout():
    """The pool with a run that raises (ERROR with the exception's last traceback line) and a run hung in
    one tick (its process killed after bound + grace: TIMEOUT); every task answered once."""
    from simhost.case import Case
    case = Case.of(SINGLE, duration_s=1.0)
    tasks = [Task(case, 60.0, None, "ok1"), Task(case, 60.0, None, "boom")]
    got = dict(LocalPool(1, raising_run).run(tasks))
    assert got[0]["summary"] == {"slug": "ok1"}
    assert got[1]["status"] == "ERROR"
    assert got[1]["message"] == "ValueError: bus 'no-such-bus' is not one of direct, virtual (or socketcand with fsw_process)"
    tasks = [Task(case, 0.2, None, "hang"), Task(case, 60.0, None, "ok2")]
    got = dict(LocalPool(1, hanging_run, grace_s=0.3).run(tasks))
    assert got[0]["status"] == "TIMEOUT" and "worker process was killed" in got[0]["message"]
    assert got[1]["summary"] == {"slug": "ok2"}


def test_resume_after_sigkill_loses_and_duplicates_nothing(tmp_path):
    """fsil campaign (4 runs, 1 worker) killed with SIGKILL once its first row is committed; --resume
    flies only what is missing: every case has one row, the rows committed before the kill are unchanged,
    and the JUnit file lists every case once."""
    path = tiny(tmp_path, seeds=[1, 2, 3])
    db, junit = tmp_path / "r.sqlite", tmp_path / "j.xml"
    argv = [sys.executable, "-m", "simhost", "campaign", str(path), "--workers", "1", "--db", str(db),
            "--artifacts", str(tmp_path / "runs"), "--junit", str(junit), "--quiet"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    process = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        before: list[dict] = []
        deadline = time.monotonic() + 120.0       # a guard against a hung test, not a measured time
        while not before and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
            if db.exists():
                try:
                    before = rows(db)
                except sqlite3.OperationalError:      # the table not created yet
                    pass
        process.send_signal(signal.SIGKILL)
    finally:
        process.wait()
    assert process.returncode == -signal.SIGKILL, "the campaign finished before it could be killed"
    assert 1 <= len(before) < 4 and not junit.exists()
    resumed = subprocess.run([*argv, "--resume"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    after = rows(db)
    assert len(after) == 4 and len({r["case_id"] for r in after}) == 4
    assert all(r in after for r in before)       # the rows committed before the kill, kept as they were
    names = [c.get("name") for c in ET.parse(junit).getroot().iter("testcase")]
    assert sorted(names) == sorted(r["name"] for r in after) and len(set(names)) == 4
