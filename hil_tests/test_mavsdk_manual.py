"""tools/missions/manual_control.py and tools/missions/telemetry.py against one ``fsil serve``, with the real
mavsdk_server.

Ports of this module's own (no other test file uses them): the vehicle sends to 19240 from 19280, each script's
mavsdk_server listens for gRPC on 50101. Both scripts run one after the other against one served vehicle
(paced at x4, in process), which saves a server start: the manual script ends in PX4's RC-loss failsafe (a
return), and the telemetry script then reads every stream of the returning or landed vehicle. Wall-clock
timeouts here only bound a hung test.
"""
from __future__ import annotations

import pytest

from served import Served, assert_in_order, run_script

GCS_PORT, BIND_PORT, GRPC_PORT = 19240, 19280, 50101
SPEED = 4.0
pytestmark = pytest.mark.served
MANUAL_STEPS = ["armed", "taking off", "position control started: flight mode POSCTL",
                "maximum pitch: forward (north)", "centred: stopped and held", "maximum yaw, then pitch: course",
                "centred: stopped", "maximum throttle: climbing", "altitude control started: flight mode ALTCTL",
                "minimum throttle: descending", "centred throttle: altitude held", "sticks stopped",
                "status_text: Failsafe activated: Return, manual control lost", "RC loss: flight mode RETURN_TO_LAUNCH",
                "done"]
# every stream the telemetry script awaits, each printed once with its checked value and rate
TELEMETRY_STREAMS = ["actuator_output_status", "altitude", "armed", "attitude_angular_velocity_body", "attitude_euler",
                     "attitude_quaternion", "battery", "fixedwing_metrics", "flight_mode", "gps_info", "heading",
                     "health", "health_all_ok", "home", "imu", "in_air", "landed_state", "odometry", "position",
                     "position_velocity_ned", "raw_gps", "raw_imu", "scaled_imu", "scaled_pressure", "velocity_ned",
                     "vtol_state"]


def _script(name: str, *args: str) -> tuple[int, list[str]]:
    return run_script(name, "--timeout", "120", "--grpc-port", str(GRPC_PORT), *args, gcs_port=GCS_PORT)


def test_manual_control_then_telemetry_scripts(tmp_path):
    """manual_control.py: POSCTL refused by MAVSDK until an input is sent, then after a MAVLink takeoff full pitch
    flies north at 0.8 MPC_VEL_MANUAL or more, centred sticks stop and hold within 0.5 m, yaw right turns the
    course east of north, full throttle climbs, ALTCTL's zero throttle descends, and stopping the sticks gives
    PX4's "Failsafe activated" and a return (NAV_RCL_ACT). telemetry.py then, on the same vehicle: every stream
    present with its checked value, the rates set by set_rate_* met (10, 10, 25, 20 and 5 Hz in the vehicle's
    time, within 25 %). The server stops cleanly; its summary shows the return."""
    served = Served(tmp_path, speed=SPEED, gcs_port=GCS_PORT, bind_port=BIND_PORT)
    try:
        code, manual = _script("manual_control.py")
        tcode, telemetry = _script("telemetry.py", "--speed", str(SPEED), "--window", "1.0")
    finally:
        status, output = served.stop()
    assert code == 0, "\n".join(manual)
    assert_in_order(manual, MANUAL_STEPS)
    assert tcode == 0, "\n".join(telemetry)
    for stream in TELEMETRY_STREAMS:
        assert any(line.startswith(f"telemetry: {stream}: ") and " Hz (" in line for line in telemetry), stream
    for stream, hz in {"imu": 10, "odometry": 10, "attitude_quaternion": 25, "scaled_imu": 20, "raw_imu": 5}.items():
        assert any(line.startswith(f"telemetry: {stream}: ") and f"set to {hz} Hz" in line
                   and "(vehicle time)" in line for line in telemetry), stream
    assert status == 0, output
    vehicle = served.summary()["vehicles"][0]
    assert {"TAKEOFF", "CRUISE", "RETURN_TO_HOME"} <= set(vehicle["states"])
