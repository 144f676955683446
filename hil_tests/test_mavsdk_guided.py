"""The orbit and follow-me MAVSDK-Python scripts of tools/missions against ``fsil serve``, with the real mavsdk_server.

Ports of this module's own (no other test file uses them): the vehicle sends to 19040 from 19080, and each
script's mavsdk_server listens for gRPC on 50081. Both scripts fly one after the other against one served
vehicle (each arms on the ground and ends landed and disarmed, as MAVSDK's examples do), which saves a server
start. Wall-clock timeouts here only bound a hung test.
"""
from __future__ import annotations

import pytest

from served import Served, assert_in_order, run_script

pytestmark = pytest.mark.served

GCS_PORT, BIND_PORT, GRPC_PORT = 19040, 19080, 50081
SPEED = 4.0
SCRIPTS = {
    "orbit.py": ["armed", "at takeoff altitude", "do_orbit: radius 5 m", "flight mode POSCTL", "orbiting: radius",
                 "degrees clockwise on the circle", "landed", "disarmed", "done"],
    "follow_me.py": ["armed", "config: height 8 m, distance 4 m, angle 180 deg", "flight mode FOLLOW_ME",
                     "target at N 10 E 0", "following: 4.", "target at N 10 E 8", "following: 4.",
                     "follow-me stopped (hold)", "landed", "disarmed", "done"],
}


def test_orbit_and_follow_me_scripts_fly_one_served_vehicle(tmp_path):
    """orbit.py (a 5 m orbit at 2 m/s: the radius within 1 m and the speed within 0.5 m/s on the vehicle's own
    LOCAL_POSITION_NED, a quarter circle clockwise, flight mode POSCTL) then follow_me.py (set_config read back,
    FOLLOW_ME, 4 m behind a target at two places within 1 m at 8 m up) against one ``fsil serve
    scenarios/mission_single.toml``; each lands and disarms; the server stops cleanly and its summary has the
    vehicle back on the ground, IDLE."""
    served = Served(tmp_path, speed=SPEED, gcs_port=GCS_PORT, bind_port=BIND_PORT)
    try:
        for name, steps in SCRIPTS.items():
            code, lines = run_script(name, "--timeout", "120", "--grpc-port", str(GRPC_PORT), gcs_port=GCS_PORT)
            assert code == 0, "\n".join(lines)
            assert_in_order(lines, steps)
    finally:
        status, output = served.stop()
    assert status == 0, output
    vehicle = served.summary()["vehicles"][0]
    assert vehicle["final_state"] == "IDLE" and not vehicle["airborne_at_end"]
    assert {"TAKEOFF", "CRUISE", "LAND"} <= set(vehicle["states"])
