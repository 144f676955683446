"""Helpers for the tests that fly MAVSDK scripts (or another ground station) against a running ``fsil serve``.

- :class:`Served` ``(tmp, *extra, scenario=, speed=, gcs_port=, bind_port=)``: starts ``fsil serve`` and returns
  once it announces "serving"; ``stop()`` sends SIGTERM and returns (exit status, output); ``summary()``.
- :func:`run_script` ``(name, *args, gcs_port=)``: one script of tools/missions, (exit status, its lines).
- :func:`assert_in_order`, :func:`assert_gone`.

Each test file that uses these owns its UDP and gRPC ports (named at its top), so that the files of the served
phase of ``make test`` (``-m served``, several at once: they mostly wait on the wall clock) never share one.
Wall-clock timeouts here only bound a hung test.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FSIL = [sys.executable, "-m", "simhost"]
SPEED = 4.0
GCS_PORT, BIND_PORT = 18540, 18580        # test_mavsdk.py's


class Served:
    """A running ``fsil serve``; ``stop()`` sends SIGTERM and returns its exit status and output."""

    def __init__(self, tmp: Path, *extra: str, scenario: str = "scenarios/mission_single.toml",
                 speed: float = SPEED, gcs_port: int = GCS_PORT, bind_port: int = BIND_PORT) -> None:
        self.summary_path = tmp / "summary.json"
        self.proc = subprocess.Popen(
            FSIL + ["serve", scenario, "--speed", str(speed), "--gcs-port", str(gcs_port),
                    "--bind-port", str(bind_port), "--json", str(self.summary_path), *extra],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.pids: list[int] = []
        while True:               # the announcement comes once every endpoint is open
            line = self.proc.stdout.readline()
            if not line:
                raise AssertionError(f"fsil serve exited: {''.join(self.lines)}")
            self.lines.append(line)
            if line.startswith("flight software processes:"):
                self.pids = [int(p) for p in line.split(":", 1)[1].split()]
            if line.startswith("serving"):
                return

    def stop(self) -> tuple[int, str]:
        self.proc.send_signal(signal.SIGTERM)
        try:
            out, _ = self.proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()          # or its ports stay taken and every later test fails on them
            out, _ = self.proc.communicate()
            raise AssertionError("fsil serve did not stop within 60 s of SIGTERM:\n" + "".join(self.lines) + out)
        return self.proc.returncode, "".join(self.lines) + out

    def summary(self) -> dict:
        return json.loads(self.summary_path.read_text())


def run_script(name: str, *args: str, timeout_s: float = 240.0, gcs_port: int = GCS_PORT) -> tuple[int, list[str]]:
    where = ["--base-port", str(gcs_port)] if name == "multi_vehicle.py" else ["--url", f"udpin://127.0.0.1:{gcs_port}"]
    proc = subprocess.run([sys.executable, f"tools/missions/{name}", *where, *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)
    return proc.returncode, (proc.stdout + proc.stderr).splitlines()


def assert_in_order(lines: list[str], steps: list[str]) -> None:
    at = 0
    for step in steps:
        found = next((i for i in range(at, len(lines)) if step in lines[i]), None)
        assert found is not None, f"step {step!r} missing after line {at}:\n" + "\n".join(lines)
        at = found + 1


def assert_gone(pids: list[int]) -> None:
    deadline = time.monotonic() + 5.0
    for pid in pids:
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            assert time.monotonic() < deadline, f"flight-software process {pid} outlived fsil serve"
            time.sleep(0.05)
