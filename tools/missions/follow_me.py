#!/usr/bin/env python3
"""A MAVSDK-Python follow-me script, as written for PX4 SITL (after MAVSDK's examples/follow_me_example.py).

Usage (with a fresh ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/follow_me.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 300]

Steps: arm; ``follow_me.set_config`` (FLW_TGT_HT HEIGHT_M, FLW_TGT_DST DISTANCE_M, behind: FLW_TGT_FA 180,
altitude mode constant above home), read back with ``get_config``; take off; ``follow_me.start()`` and wait for
flight mode FOLLOW_ME; then a target that stands TARGETS (north, east m from home) one after the other, its
location sent every SEND_PERIOD_S wall seconds (``set_target_location``, as a phone's GPS would), and at each
the vehicle's own LOCAL_POSITION_NED held within TOLERANCE_M of DISTANCE_M behind the target (behind its last
move; the first: on the vehicle's side) at HEIGHT_M for HOLD_SAMPLES readings (half a second); ``follow_me.stop()`` (PX4:
HOLD), land, landed, disarmed. Exits 0 when all of it happened, 1 on a failure or the wall time-out.
"""
from __future__ import annotations

import asyncio
import math
import sys

from offboard_common import await_ned, main, ned, wait_for

from mavsdk.follow_me import Config, FollowMeError, TargetLocation

HEIGHT_M = 8.0
DISTANCE_M = 4.0
TARGETS = ((10.0, 0.0), (10.0, 8.0))
TOLERANCE_M = 1.0
HOLD_SAMPLES = 15
SEND_PERIOD_S = 0.2
EARTH_RADIUS_M = 6_378_137.0


def _latlon(home, north: float, east: float) -> tuple[float, float]:
    lat = home.latitude_deg + math.degrees(north / EARTH_RADIUS_M)
    return lat, home.longitude_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat))))


async def _send_target(drone, target: dict) -> None:
    """Send the current target location every SEND_PERIOD_S until cancelled."""
    while True:
        try:
            await drone.follow_me.set_target_location(target["location"])
        except FollowMeError:       # not active yet: MAVSDK waits for the mode in the heartbeat
            pass
        await asyncio.sleep(SEND_PERIOD_S)


async def fly(drone, log) -> None:
    home = await wait_for(drone.telemetry.home(), lambda h: True, "home")
    await drone.action.arm()
    log("armed")
    await drone.follow_me.set_config(Config(
        follow_height_m=HEIGHT_M, follow_distance_m=DISTANCE_M, responsiveness=0.1,
        altitude_mode=Config.FollowAltitudeMode.CONSTANT, max_tangential_vel_m_s=5.0, follow_angle_deg=180.0))
    config = await drone.follow_me.get_config()
    log(f"config: height {config.follow_height_m:g} m, distance {config.follow_distance_m:g} m, "
        f"angle {config.follow_angle_deg:g} deg")
    await drone.action.takeoff()
    log("taking off")
    await wait_for(drone.telemetry.in_air(), lambda in_air: in_air, "the climb")
    await drone.follow_me.start()
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "FOLLOW_ME", "flight mode FOLLOW_ME")
    log("flight mode FOLLOW_ME")
    start = await wait_for(drone.telemetry.position_velocity_ned(), lambda pv: True, "a local position")
    last = ned(start)[:2]
    target = {"location": None}
    sender = None
    try:
        for north, east in TARGETS:
            lat, lon = _latlon(home, north, east)
            target["location"] = TargetLocation(lat, lon, home.absolute_altitude_m, 0.0, 0.0, 0.0)
            sender = sender or asyncio.ensure_future(_send_target(drone, target))
            course = (north - last[0], east - last[1])
            norm = math.hypot(*course)
            goal = (north - DISTANCE_M * course[0] / norm, east - DISTANCE_M * course[1] / norm, -HEIGHT_M)
            log(f"target at N {north:g} E {east:g}")
            pv = await await_ned(drone, lambda pv: math.dist(ned(pv), goal) < TOLERANCE_M, "the follow point",
                                 HOLD_SAMPLES)
            n, e, d = ned(pv)
            log(f"following: {math.hypot(n - north, e - east):.1f} m behind the target within {TOLERANCE_M:g} m, "
                f"{-d:.1f} m up")
            last = (north, east)
    finally:
        if sender is not None:
            sender.cancel()
    await drone.follow_me.stop()
    log("follow-me stopped (hold)")
    await drone.action.land()
    log("landing")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    log("landed")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


if __name__ == "__main__":
    sys.exit(main("follow_me", fly, __doc__.splitlines()[0]))
