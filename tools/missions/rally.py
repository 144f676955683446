#!/usr/bin/env python3
"""A MAVSDK-Python rally-point script, as written for PX4 SITL: rally points imported the way MAVSDK's
examples/mission_import.py does (a QGroundControl plan through ``mission_raw.import_qgroundcontrol_mission``,
here from a string, then ``mission_raw.upload_rally_points``), a flight, a return that lands at the rally point.

Usage (with ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/rally.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 300]

Steps: read home; import a plan whose one rally point is RALLY_EAST_M east of home and upload it (mission_type
RALLY), and read it back; read RTL_TYPE (PX4's 0: the closest of home and the rally points); set the takeoff
and return altitudes to 3 m (``set_takeoff_altitude``, ``set_return_to_launch_altitude``: a short flight);
arm, take off, go to a point GOTO_EAST_M east of home (``goto_location``), command the return; wait on the
ground, disarmed. Exits 0 when the vehicle's own position on the ground (GLOBAL_POSITION_INT) is within
TOLERANCE_M of the rally point and more than 10 m from home, 1 otherwise or on a time-out (wall seconds).
"""
from __future__ import annotations

import json
import math
import sys

from offboard_common import main, wait_for

RALLY_EAST_M = 14.0
GOTO_EAST_M = 11.0
ALTITUDE_M = 3.0
TOLERANCE_M = 1.5
WGS84_A_M, WGS84_E2 = 6378137.0, 6.69437999014e-3


def east_of(lat_deg: float, lon_deg: float, east_m: float) -> tuple[float, float]:
    """The point ``east_m`` east of (lat, lon) on the WGS-84 ellipsoid (exact enough over tens of metres)."""
    lat = math.radians(lat_deg)
    prime_vertical_m = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * math.sin(lat) ** 2)
    return lat_deg, lon_deg + math.degrees(east_m / (prime_vertical_m * math.cos(lat)))


def metres_between(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Horizontal distance (m) between two nearby points (local tangent plane on the WGS-84 ellipsoid)."""
    lat = math.radians((lat1_deg + lat2_deg) / 2.0)
    s = math.sin(lat) ** 2
    north_m = math.radians(lat2_deg - lat1_deg) * WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s) ** 1.5
    east_m = math.radians(lon2_deg - lon1_deg) * WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s) * math.cos(lat)
    return math.hypot(north_m, east_m)


def qgc_plan(home, rally_points: list[tuple[float, float, float]]) -> str:
    """A QGroundControl .plan with no mission items and the given rally points (lat, lon, relative alt)."""
    return json.dumps({
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                    "plannedHomePosition": [home.latitude_deg, home.longitude_deg, home.absolute_altitude_m],
                    "items": []},
        "geoFence": {"version": 2, "polygons": [], "circles": []},
        "rallyPoints": {"version": 2, "points": [list(p) for p in rally_points]},
    })


async def fly(drone, log) -> None:
    home = await wait_for(drone.telemetry.home(), lambda h: True, "home")
    rally_lat, rally_lon = east_of(home.latitude_deg, home.longitude_deg, RALLY_EAST_M)
    plan = await drone.mission_raw.import_qgroundcontrol_mission_from_string(
        qgc_plan(home, [(rally_lat, rally_lon, ALTITUDE_M)]))
    log(f"imported {len(plan.mission_items)} mission items and {len(plan.rally_items)} rally items")
    await drone.mission_raw.upload_rally_points(plan.rally_items)
    stored = await drone.mission_raw.download_rallypoints()
    log(f"uploaded {len(stored)} rally point, {RALLY_EAST_M:g} m east of home")
    rtl_type = await drone.param.get_param_int("RTL_TYPE")
    log(f"RTL_TYPE = {rtl_type}")
    await drone.action.set_takeoff_altitude(ALTITUDE_M)
    await drone.action.set_return_to_launch_altitude(ALTITUDE_M)
    await drone.action.arm()
    log("armed")
    await drone.action.takeoff()
    log("taking off")
    await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > ALTITUDE_M - 0.5, "the takeoff")
    log("at the takeoff altitude")
    goto_lat, goto_lon = east_of(home.latitude_deg, home.longitude_deg, GOTO_EAST_M)
    await drone.action.goto_location(goto_lat, goto_lon, home.absolute_altitude_m + ALTITUDE_M, 90.0)
    log(f"going to {GOTO_EAST_M:g} m east of home")
    await wait_for(drone.telemetry.position(),
                   lambda p: metres_between(p.latitude_deg, p.longitude_deg, goto_lat, goto_lon) < 1.0,
                   "the goto point")
    await drone.action.return_to_launch()
    log("returning (RTL)")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    p = await wait_for(drone.telemetry.position(), lambda p: True, "a position")
    from_rally = metres_between(p.latitude_deg, p.longitude_deg, rally_lat, rally_lon)
    from_home = metres_between(p.latitude_deg, p.longitude_deg, home.latitude_deg, home.longitude_deg)
    log(f"landed {from_rally:.2f} m from the rally point, {from_home:.1f} m from home")
    if from_rally > TOLERANCE_M or from_home < 10.0:
        raise RuntimeError(f"landed {from_rally:.2f} m from the rally point (tolerance {TOLERANCE_M} m)")
    log("landed at the rally point")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


if __name__ == "__main__":
    sys.exit(main("rally", fly, __doc__.splitlines()[0]))
