"""MAVSDK-Python scripts written for PX4 SITL, unchanged, against ``fsil serve`` with the real mavsdk_server.

Each test starts ``fsil serve scenarios/mission_single.toml`` (paced at x4, the flight software in
this process or in its own) on ports of its own, runs a script from tools/missions with its
classic-API MAVSDK (3.x; the wheel's mavsdk_server), stops the server with SIGTERM and checks
the script's steps, the server's clean exit, that no flight-software process outlived it, and
the summary it wrote. Wall-clock timeouts here only bound a hung test.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FSIL = [sys.executable, "-m", "simhost"]
SPEED = 4.0
GCS_PORT, BIND_PORT = 18540, 18580
MISSION_STEPS = ["connected", "health OK", "armed", "taking off", "at takeoff altitude", "uploaded 4 waypoints",
                 "mission started", "progress 4/4", "mission finished: True", "returning to launch", "landed",
                 "disarmed", "done"]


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


def _fly_the_mission_script(tmp_path, where: str, scenario: str = "scenarios/mission_single.toml") -> dict:
    """tools/missions/mission.py against ``fsil serve scenario``: its steps in order, a clean stop on SIGTERM
    (exit 0, no flight-software process left); the served vehicle's summary row."""
    served = Served(tmp_path, *(["--fsw-process"] if where == "fsw_process" else []), scenario=scenario)
    try:
        code, lines = run_script("mission.py", "--timeout", "200")
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(lines)
    assert_in_order(lines, MISSION_STEPS)
    assert status == 0, output
    assert_gone(served.pids)
    assert (where == "fsw_process") == bool(served.pids)
    vehicle = served.summary()["vehicles"][0]
    assert vehicle["final_state"] == "IDLE" and not vehicle["airborne_at_end"]
    assert "TAKEOFF" in vehicle["states"] and "RETURN_TO_HOME" in vehicle["states"]
    return vehicle


@pytest.mark.parametrize("where", ["in_process", "fsw_process"])
def test_the_mavsdk_mission_script_flies_against_fsil_serve(tmp_path, where):
    """tools/missions/mission.py: connect, health OK, arm, take off to MIS_TAKEOFF_ALT, upload 4 waypoints,
    start, progress to 4/4 and finished, RTL, landed, disarmed; fsil serve then stops cleanly on SIGTERM
    (exit 0, no flight-software process left) and its summary has the vehicle back on the ground, IDLE."""
    _fly_the_mission_script(tmp_path, where)


@pytest.mark.parametrize("where", ["in_process", "fsw_process"])
def test_the_mavsdk_mission_script_flies_the_6dof_quad(tmp_path, where):
    """The same unchanged script against ``fsil serve scenarios/mission_6dof.toml``: the rigid-body quad X with
    its attitude chain and mixer flies every step and touches down under 1 m/s without a crash, in process and
    with one flight-software process over the CAN ICD."""
    vehicle = _fly_the_mission_script(tmp_path, where, "scenarios/mission_6dof.toml")
    assert vehicle["crashes"] == [] and vehicle["last_touchdown_speed_mps"] < 1.0


@pytest.mark.parametrize("where", ["in_process", "fsw_process"])
def test_mavsdk_failure_injection_is_denied_then_gps_loss_ends_in_safe_mode(tmp_path, where):
    """tools/missions/failure_injection.py through MAVSDK's Failure plugin: DENIED while SYS_FAILURE_EN = 0;
    with SYS_FAILURE_EN = 1, GPS off on every instance in flight ends in SAFE_MODE, which the script sees
    in status_text, and in the vehicle landing and disarming. The summary names the GPS heartbeat fault.
    (The refusal is DENIED by the vehicle, or DISABLED by MAVSDK itself once its Failure plugin has read the
    INT32 SYS_FAILURE_EN = 0, as against PX4; the script accepts either and prints which.)"""
    served = Served(tmp_path, *(["--fsw-process"] if where == "fsw_process" else []))
    try:
        code, lines = run_script("failure_injection.py", "--timeout", "200")
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(lines)
    assert any("refused as expected" in line for line in lines)
    assert any("status_text" in line and "SAFE_MODE" in line for line in lines)
    assert status == 0, output
    vehicle = served.summary()["vehicles"][0]
    assert "SAFE_MODE" in vehicle["states"] and vehicle["final_state"] == "SAFE_MODE"
    assert vehicle["first_fault"]["source"].startswith("gps")


@pytest.mark.parametrize("where", ["in_process", "fsw_process"])
def test_mavsdk_motor_failure_ends_in_flight_termination(tmp_path, where):
    """tools/missions/motor_failure.py against ``fsil serve scenarios/mission_6dof.toml``: with SYS_FAILURE_EN
    = 1, INJECT_FAILURE SYSTEM_MOTOR OFF on motor 1 at the takeoff altitude is detected by the motor check
    within 0.5 s and ends as the default policy names: flight termination (a status text says so), the quad
    falls, and is on the ground and disarmed; the summary's injection row names the detector, the latency and
    the outcome, as for ``fsil run --fault motor:off:1@T`` (hil_tests/test_motor_failure.py)."""
    served = Served(tmp_path, *(["--fsw-process"] if where == "fsw_process" else []),
                    scenario="scenarios/mission_6dof.toml")
    try:
        code, lines = run_script("motor_failure.py", "--timeout", "200")
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(lines)
    assert_in_order(lines, ["armed", "at ", "injected MOTOR OFF on motor 1", "answer announced", "on the ground",
                            "disarmed", "done"])
    assert any("status_text" in line and "Flight termination" in line for line in lines)
    assert status == 0, output
    summary = served.summary()
    (injected,) = summary["faults_injected"]
    assert (injected["unit"], injected["type"], injected["instance"]) == ("motor", "off", 1)
    assert injected["detected_by"] == {"fault_id": "MOTOR_FAILURE", "detector": "motor", "source": "motor1"}
    assert 0.0 < injected["latency_s"] <= 0.5
    assert injected["recovery"] == ["terminate"] and injected["outcome"] == "FLIGHT_TERMINATION"
    assert summary["vehicles"][0]["final_state"] == "SAFE_MODE"


def test_mavsdk_parameters_script(tmp_path):
    """tools/missions/parameters.py: the whole table lists, MPC_XY_CRUISE changes and reads back, an
    out-of-range MIS_TAKEOFF_ALT is refused and reads back unchanged."""
    served = Served(tmp_path)
    try:
        code, lines = run_script("parameters.py", "--timeout", "60")
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(lines)
    assert status == 0, output


def test_mavsdk_seven_vehicles_take_off_together(tmp_path):
    """tools/missions/multi_vehicle.py against debris3d's 7 vehicles: one mavsdk_server each, all healthy,
    armed, above MIS_TAKEOFF_ALT together, then landed and disarmed; every vehicle's summary ends IDLE."""
    served = Served(tmp_path, scenario="scenarios/debris3d.toml", speed=2.0)
    try:
        code, lines = run_script("multi_vehicle.py", "--timeout", "200")
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(lines)
    assert status == 0, output
    vehicles = served.summary()["vehicles"]
    assert len(vehicles) == 7 and all(v["final_state"] == "IDLE" and "TAKEOFF" in v["states"] for v in vehicles)
