"""MAVSDK-Python scripts written for PX4 SITL, unchanged, against ``fsil serve`` with the real mavsdk_server.

Each test starts ``fsil serve scenarios/mission_single.toml`` (paced at x4, the flight software in
this process or in its own) on ports of its own, runs a script from tools/missions with its
classic-API MAVSDK (3.x; the wheel's mavsdk_server), stops the server with SIGTERM and checks
the script's steps, the server's clean exit, that no flight-software process outlived it, and
the summary it wrote. Wall-clock timeouts here only bound a hung test.
"""
from __future__ import annotations

import pytest

from served import Served, assert_gone, assert_in_order, run_script

pytestmark = pytest.mark.served
MISSION_STEPS = ["connected", "health OK", "armed", "taking off", "at takeoff altitude", "uploaded 4 waypoints",
                 "mission started", "progress 4/4", "mission finished: True", "returning to launch", "landed",
                 "disarmed", "done"]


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
