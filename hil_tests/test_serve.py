"""`fsil serve` and `fsil run --fsw-process` stop cleanly on a signal and leave no process behind."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.served

ROOT = Path(__file__).resolve().parents[1]
FSIL = [sys.executable, "-m", "simhost"]


def _children(pid: int) -> list[int]:
    """Every process whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            out.append(int(entry.name))
    return out


def _gone(pids: list[int], within_s: float = 5.0) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        alive = []
        for pid in pids:
            try:
                os.kill(pid, 0)
                alive.append(pid)
            except ProcessLookupError:
                pass
        if not alive:
            return True
        time.sleep(0.05)
    return False


def _fsw_children(pid: int) -> list[int]:
    return [c for c in _children(pid) if b"-m\x00fsw" in Path(f"/proc/{c}/cmdline").read_bytes()]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("where", ["in_process", "fsw_process"])
def test_serve_stops_on_a_signal(sig, where):
    """SIGINT or SIGTERM stops `fsil serve` with exit 0 and a stop line; with --fsw-process its flight
    computers (7, for debris3d) were running and are gone afterwards."""
    extra = ["--fsw-process"] if where == "fsw_process" else []
    proc = subprocess.Popen(FSIL + ["serve", "scenarios/debris3d.toml", "--gcs-port", "19540", "--bind-port", "19580",
                                    *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    while not (lines and lines[-1].startswith("serving")):
        line = proc.stdout.readline()
        assert line, "".join(lines)
        lines.append(line)
    time.sleep(1.0)
    children = _fsw_children(proc.pid)
    assert len(children) == (7 if extra else 0)
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, "".join(lines) + out
    assert "stopped (signal)" in out
    assert _gone(children)


def test_ctrl_c_in_fsil_run_stops_its_flight_computers():
    """SIGINT during `fsil run --fsw-process` ends it with exit 130 after stopping its 7 flight computers."""
    # A command started in the background of a non-interactive shell (`pytest ... &` in a script) inherits
    # SIGINT ignored, and so would `fsil run` (POSIX; Python keeps an inherited SIG_IGN). A handled signal is
    # reset to its default across exec, so the child gets a live Ctrl-C however pytest was started.
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(FSIL + ["run", "scenarios/debris3d.toml", "--fsw-process", "--quiet"], cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, saved)
    deadline = time.monotonic() + 60
    children: list[int] = []
    while len(children) < 7 and time.monotonic() < deadline:
        time.sleep(0.2)
        children = _fsw_children(proc.pid)
    assert len(children) == 7
    time.sleep(2.0)                       # flying
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert _gone(children)
