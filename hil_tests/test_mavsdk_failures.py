"""MAVSDK's Failure plugin against ``fsil serve`` (INJECT_FAILURE), with the real mavsdk_server: GPS loss and a
motor failure, the flight software in this process or in its own. Ports of this module's own: the vehicle
sends to 18440 from 18480, each script's mavsdk_server listens for gRPC on 50061."""
from __future__ import annotations

import pytest

from served import Served, assert_in_order, run_script

pytestmark = pytest.mark.served
GCS_PORT, BIND_PORT, GRPC_PORT = 18440, 18480, 50061


def _serve(tmp_path, where: str, scenario: str = "scenarios/mission_single.toml") -> Served:
    return Served(tmp_path, *(["--fsw-process"] if where == "fsw_process" else []), scenario=scenario,
                  gcs_port=GCS_PORT, bind_port=BIND_PORT)


def _run(name: str) -> tuple[int, list[str]]:
    return run_script(name, "--timeout", "200", "--grpc-port", str(GRPC_PORT), gcs_port=GCS_PORT)


@pytest.mark.parametrize("where", ["in_process", "fsw_process"])
def test_mavsdk_failure_injection_is_denied_then_gps_loss_ends_in_safe_mode(tmp_path, where):
    """tools/missions/failure_injection.py through MAVSDK's Failure plugin: DENIED while SYS_FAILURE_EN = 0;
    with SYS_FAILURE_EN = 1, GPS off on every instance in flight ends in SAFE_MODE, which the script sees
    in status_text, and in the vehicle landing and disarming. The summary names the GPS heartbeat fault.
    (The refusal is DENIED by the vehicle, or DISABLED by MAVSDK itself once its Failure plugin has read the
    INT32 SYS_FAILURE_EN = 0, as against PX4; the script accepts either and prints which.)"""
    served = _serve(tmp_path, where)
    try:
        code, lines = _run("failure_injection.py")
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
    served = _serve(tmp_path, where, "scenarios/mission_6dof.toml")
    try:
        code, lines = _run("motor_failure.py")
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
