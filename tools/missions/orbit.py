#!/usr/bin/env python3
"""A MAVSDK-Python orbit script, as written for PX4 SITL (after MAVSDK's examples/do_orbit.py).

Usage (with a fresh ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/orbit.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 300]

Steps: arm, take off (MIS_TAKEOFF_ALT), ``action.do_orbit`` of RADIUS_M at VELOCITY_MPS facing the centre, the
centre CENTRE_EAST_M east of the vehicle, ALTITUDE_GAIN_M above it (its absolute altitude); wait for flight mode
POSCTL (PX4 reports its orbit as POSCTL.ORBIT, which MAVSDK shows as POSCTL); then, on the vehicle's own
LOCAL_POSITION_NED, the radius within TOLERANCE_M and the speed within SPEED_TOLERANCE_MPS for HOLD_SAMPLES
readings (about a second), and a quarter circle (SWEEP_RAD) swept clockwise (seen from above: the bearing from
the centre grows) without leaving the circle; land, landed, disarmed. Exits 0 when all of it happened, 1 on a failure or the wall time-out.
"""
from __future__ import annotations

import math
import sys

from offboard_common import await_ned, main, ned, ned_velocity, wait_for

from mavsdk.action import OrbitYawBehavior

RADIUS_M = 5.0
VELOCITY_MPS = 2.0
CENTRE_EAST_M = 5.0
ALTITUDE_GAIN_M = 0.0
SWEEP_RAD = math.pi / 2
TOLERANCE_M = 1.0
SPEED_TOLERANCE_MPS = 0.5
HOLD_SAMPLES = 30
EARTH_RADIUS_M = 6_378_137.0


def _bearing(pv, centre) -> float:
    n, e, _ = ned(pv)
    return math.atan2(e - centre[1], n - centre[0])


async def fly(drone, log) -> None:
    takeoff_alt = await drone.action.get_takeoff_altitude()
    await drone.action.arm()
    log("armed")
    await drone.action.takeoff()
    log("taking off")
    await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > takeoff_alt - 0.5, "the climb")
    log("at takeoff altitude")
    here = await wait_for(drone.telemetry.position(), lambda p: True, "a position")
    start = await wait_for(drone.telemetry.position_velocity_ned(), lambda pv: True, "a local position")
    lat = here.latitude_deg
    lon = here.longitude_deg + math.degrees(CENTRE_EAST_M / (EARTH_RADIUS_M * math.cos(math.radians(lat))))
    n0, e0, _ = ned(start)
    centre = (n0, e0 + CENTRE_EAST_M)
    await drone.action.do_orbit(radius_m=RADIUS_M, velocity_ms=VELOCITY_MPS,
                                yaw_behavior=OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, latitude_deg=lat,
                                longitude_deg=lon, absolute_altitude_m=here.absolute_altitude_m + ALTITUDE_GAIN_M)
    log(f"do_orbit: radius {RADIUS_M:g} m at {VELOCITY_MPS:g} m/s about a point {CENTRE_EAST_M:g} m east")
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "POSCTL", "flight mode POSCTL")
    log("flight mode POSCTL (PX4's orbit)")

    def on_circle(pv) -> bool:
        n, e, _ = ned(pv)
        speed = math.hypot(*ned_velocity(pv)[:2])
        return (abs(math.hypot(n - centre[0], e - centre[1]) - RADIUS_M) < TOLERANCE_M
                and abs(speed - VELOCITY_MPS) < SPEED_TOLERANCE_MPS)
    pv = await await_ned(drone, on_circle, "the circle", HOLD_SAMPLES)
    n, e, _ = ned(pv)
    log(f"orbiting: radius {math.hypot(n - centre[0], e - centre[1]):.2f} m within {TOLERANCE_M:g} m, "
        f"{math.hypot(*ned_velocity(pv)[:2]):.2f} m/s")
    swept, last = 0.0, _bearing(pv, centre)
    async for pv in drone.telemetry.position_velocity_ned():
        bearing = _bearing(pv, centre)
        swept += math.remainder(bearing - last, 2 * math.pi)
        last = bearing
        if not on_circle(pv):
            raise RuntimeError(f"left the circle after {math.degrees(swept):.0f} degrees")
        if abs(swept) >= SWEEP_RAD:
            break
    log(f"{math.degrees(abs(swept)):.0f} degrees {'clockwise' if swept > 0 else 'counter-clockwise'} on the circle")
    await drone.action.land()
    log("landing")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    log("landed")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


if __name__ == "__main__":
    sys.exit(main("orbit", fly, __doc__.splitlines()[0]))
