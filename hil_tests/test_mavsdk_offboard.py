"""The offboard MAVSDK-Python scripts of tools/missions against ``fsil serve``, with the real mavsdk_server.

Ports of this module's own (no other test file uses them, so it runs beside any): the vehicle sends to
18640 from 18680, and each script's mavsdk_server listens for gRPC on 50071 (test_mavsdk.py's scripts keep
the default 50051). The three point-mass scripts fly one after the other against one served vehicle (each
starts on the ground, armed by itself, and ends landed and disarmed, as MAVSDK's examples do), which saves a
server start each; the attitude script flies the 6-DOF quad; the position script also flies with the flight
software in its own process. Wall-clock timeouts here only bound a hung test.
"""
from __future__ import annotations

import pytest

from served import Served, assert_gone, assert_in_order, run_script

pytestmark = pytest.mark.served

GCS_PORT, BIND_PORT, GRPC_PORT = 18640, 18680, 50071
SPEED = 4.0
POINT_MASS_SCRIPTS = {
    "offboard_position_ned.py": ["offboard started: flight mode OFFBOARD", "reached and held", "reached and held",
                                 "reached and held", "offboard stopped", "landed", "disarmed", "done"],
    "offboard_velocity_ned.py": ["offboard started: flight mode OFFBOARD", "above 6 m", "held N", "held N", "held N",
                                 "stopped", "landed", "disarmed", "done"],
    "offboard_velocity_body.py": ["offboard started: flight mode OFFBOARD", "facing east", "flew N", "flew N",
                                  "stopped", "landed", "disarmed", "done"],
}


def _script(name: str) -> list[str]:
    code, lines = run_script(name, "--timeout", "150", "--grpc-port", str(GRPC_PORT), gcs_port=GCS_PORT)
    assert code == 0, "\n".join(lines)
    return lines


def _serve(tmp_path, *extra: str, scenario: str = "scenarios/mission_single.toml") -> Served:
    return Served(tmp_path, *extra, scenario=scenario, speed=SPEED, gcs_port=GCS_PORT, bind_port=BIND_PORT)


def test_offboard_position_and_velocity_scripts_fly_the_point_mass(tmp_path):
    """offboard_position_ned.py (three NED points reached within 0.5 m and held), offboard_velocity_ned.py
    (three NED velocities held within 0.3 m/s) and offboard_velocity_body.py (forward and right facing east
    fly east and south) one after the other against one ``fsil serve scenarios/mission_single.toml``; each
    starts offboard from the ground, lands and disarms; the server stops cleanly and its summary has every
    flight's phases and the vehicle back on the ground, IDLE."""
    served = _serve(tmp_path)
    try:
        for name, steps in POINT_MASS_SCRIPTS.items():
            assert_in_order(_script(name), steps)
    finally:
        status, output = served.stop()
    assert status == 0, output
    vehicle = served.summary()["vehicles"][0]
    assert vehicle["final_state"] == "IDLE" and not vehicle["airborne_at_end"]
    assert {"TAKEOFF", "CRUISE", "LAND"} <= set(vehicle["states"])


def test_offboard_attitude_script_flies_the_6dof_quad(tmp_path):
    """offboard_attitude.py against ``fsil serve scenarios/mission_6dof.toml``: take off, start offboard on a level
    attitude set-point, reach ±8° of roll and of pitch within 2° (SET_ATTITUDE_TARGET straight to the quad's
    attitude loop), level, stop, land and disarm, without a crash."""
    served = _serve(tmp_path, scenario="scenarios/mission_6dof.toml")
    try:
        lines = _script("offboard_attitude.py")
    finally:
        status, output = served.stop()
    assert_in_order(lines, ["offboard started: flight mode OFFBOARD", "attitude roll 8 pitch 0: reached",
                            "attitude roll -8 pitch 0: reached", "attitude roll 0 pitch 8: reached",
                            "attitude roll 0 pitch -8: reached", "landed", "disarmed", "done"])
    assert status == 0, output
    vehicle = served.summary()["vehicles"][0]
    assert vehicle["final_state"] == "IDLE" and vehicle["crashes"] == []


def test_offboard_position_script_with_the_flight_software_in_its_own_process(tmp_path):
    """offboard_position_ned.py against ``fsil serve --fsw-process``: the set-points cross the flight computer's
    own MAVLink endpoint, the sensor and actuator frames the CAN ICD; every point reached and held, landed,
    disarmed, and no flight-software process outlives the server."""
    served = _serve(tmp_path, "--fsw-process")
    try:
        lines = _script("offboard_position_ned.py")
    finally:
        status, output = served.stop()
    assert_in_order(lines, POINT_MASS_SCRIPTS["offboard_position_ned.py"])
    assert status == 0, output
    assert served.pids
    assert_gone(served.pids)
