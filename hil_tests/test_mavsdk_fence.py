"""The geofence and rally MAVSDK-Python scripts of tools/missions against ``fsil serve``, with the real mavsdk_server.

Ports of this module's own (no other test file uses them, so it runs beside any): the vehicle sends to 19140
from 19180, and each script's mavsdk_server listens for gRPC on 50091. rally.py then geofence.py fly one after
the other against one served vehicle (each starts on the ground, arms, and ends landed and disarmed): the rally
flight first, since the geofence breach stays latched as a fault (FDIR's faults are kept for the flight), which
the pre-arm check would then refuse. The geofence script flies once more with the flight software in its own
process (campaign tier: the suite's budget). Wall-clock timeouts here only bound a hung test.
"""
from __future__ import annotations

import pytest

from served import Served, assert_gone, assert_in_order, run_script

pytestmark = pytest.mark.served

GCS_PORT, BIND_PORT, GRPC_PORT = 19140, 19180, 50091
SPEED = 4.0
RALLY_STEPS = ["imported 0 mission items and 1 rally items", "uploaded 1 rally point", "RTL_TYPE = 0", "armed",
               "at the takeoff altitude", "going to 11 m east", "returning (RTL)", "landed at the rally point",
               "disarmed", "done"]


def geofence_steps(action: str, mode: str) -> list[str]:
    return ["geofence uploaded: inclusion polygon of 4 vertices", f"({action})", "offboard started",
            "inside the fence at 3 m", "flying east", "breach: vehicle says 'Geofence violation",
            f"GF_ACTION outcome: flight mode {mode}", "landed", "disarmed", "geofence cleared", "done"]


def _script(name: str, *args: str) -> list[str]:
    code, lines = run_script(name, "--timeout", "150", "--grpc-port", str(GRPC_PORT), *args, gcs_port=GCS_PORT)
    assert code == 0, "\n".join(lines)
    return lines


def _serve(tmp_path, *extra: str) -> Served:
    return Served(tmp_path, *extra, scenario="scenarios/mission_single.toml", speed=SPEED, gcs_port=GCS_PORT,
                  bind_port=BIND_PORT)


def test_rally_and_geofence_scripts_fly_one_served_vehicle(tmp_path):
    """rally.py (a rally point 14 m east imported from a QGroundControl plan and uploaded as mission_type RALLY;
    take off, go 11 m east, RTL: RTL_TYPE 0 picks the closer rally point, and the vehicle lands within 1.5 m of
    it, 14 m from home) then geofence.py with GF_ACTION 2 (MAVSDK's example fence uploaded; flown east out of it
    in offboard, the vehicle announces "Geofence violation" beyond the east edge and holds: HOLD; landed) against
    one ``fsil serve scenarios/mission_single.toml``; the server stops cleanly, its summary has both flights'
    phases (a return and a landing), the fence fault LIMIT_FENCE, and the vehicle back on the ground, IDLE."""
    served = _serve(tmp_path)
    try:
        assert_in_order(_script("rally.py"), RALLY_STEPS)
        assert_in_order(_script("geofence.py", "--gf-action", "2"), geofence_steps("hold", "HOLD"))
    finally:
        status, output = served.stop()
    assert status == 0, output
    vehicle = served.summary()["vehicles"][0]
    assert vehicle["final_state"] == "IDLE" and not vehicle["airborne_at_end"]
    assert {"TAKEOFF", "CRUISE", "RETURN_TO_HOME", "LAND"} <= set(vehicle["states"])
    assert [f["fault_id"] for f in vehicle["faults"]] == ["LIMIT_FENCE"]


@pytest.mark.campaign
def test_geofence_script_with_the_flight_software_in_its_own_process(tmp_path):
    """geofence.py with GF_ACTION 5 (land) against ``fsil serve --fsw-process``: the fence crosses the flight
    computer's own MAVLink endpoint as mission_type FENCE, the breach is found on its own estimate and answered
    with AUTO.LAND (MAVSDK LAND); landed, disarmed, and no flight-software process outlives the server."""
    served = _serve(tmp_path, "--fsw-process")
    try:
        lines = _script("geofence.py", "--gf-action", "5")
    finally:
        status, output = served.stop()
    assert_in_order(lines, geofence_steps("land", "LAND"))
    assert status == 0, output
    assert served.pids
    assert_gone(served.pids)
