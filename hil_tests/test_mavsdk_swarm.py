"""tools/missions/multi_vehicle.py against the seven vehicles of ``fsil serve scenarios/debris3d.toml``, one real
mavsdk_server each. Ports of this module's own: vehicle i sends to 18340 + i from 18380 + i, and its
mavsdk_server listens for gRPC on 50111 + i."""
from __future__ import annotations

import pytest

from served import Served, run_script

pytestmark = pytest.mark.served
GCS_PORT, BIND_PORT, GRPC_BASE_PORT = 18340, 18380, 50111


def test_mavsdk_seven_vehicles_take_off_together(tmp_path):
    """tools/missions/multi_vehicle.py against debris3d's 7 vehicles: one mavsdk_server each, all healthy,
    armed, above MIS_TAKEOFF_ALT together, then landed and disarmed; every vehicle's summary ends IDLE."""
    served = Served(tmp_path, scenario="scenarios/debris3d.toml", speed=2.0, gcs_port=GCS_PORT, bind_port=BIND_PORT)
    try:
        code, lines = run_script("multi_vehicle.py", "--timeout", "200", "--grpc-base-port", str(GRPC_BASE_PORT),
                                 gcs_port=GCS_PORT)
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(lines)
    assert status == 0, output
    vehicles = served.summary()["vehicles"]
    assert len(vehicles) == 7 and all(v["final_state"] == "IDLE" and "TAKEOFF" in v["states"] for v in vehicles)
