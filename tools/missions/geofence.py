#!/usr/bin/env python3
"""A MAVSDK-Python geofence script, as written for PX4 SITL (after MAVSDK's examples/geofence.py): upload an
inclusion polygon, fly out of it, see the breach and GF_ACTION's answer, land.

Usage (with ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/geofence.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 300]
                                      [--gf-action N]

Steps: read home; upload MAVSDK's example fence (``drone.geofence.upload_geofence``: an inclusion square of
±0.0001° about home, about ±11 m north and ±7.5 m east); set GF_ACTION to N if given (PX4's 0 none, 1 warning,
2 hold, 3 return, 4 terminate, 5 land), else read it; arm, start offboard and climb to 3 m inside the fence;
fly east at 3 m/s until the vehicle says "Geofence violation" (its STATUSTEXT, from its own position
estimate) and wait for GF_ACTION's flight mode (0, 1: still OFFBOARD; 2: HOLD; 3: RETURN_TO_LAUNCH; 4, 5:
LAND); land where that leaves it (a return lands by itself), disarmed; clear the fence. Exits 0 when the
breach was announced beyond the fence's east edge and the mode was GF_ACTION's, 1 otherwise or on a time-out.
"""
from __future__ import annotations

import asyncio
import sys

from offboard_common import await_ned, main, ned, start_offboard, wait_for

from mavsdk.geofence import FenceType, GeofenceData, Point, Polygon
from mavsdk.offboard import OffboardError, PositionNedYaw, VelocityNedYaw

HALF_SIDE_DEG = 0.0001          # MAVSDK's example square
ALTITUDE_M = 3.0
EAST_MPS = 3.0
# GF_ACTION -> (its name, the flight mode MAVSDK reports after the breach)
OUTCOMES = {0: ("none", "OFFBOARD"), 1: ("warning", "OFFBOARD"), 2: ("hold", "HOLD"),
            3: ("return", "RETURN_TO_LAUNCH"), 4: ("terminate", "LAND"), 5: ("land", "LAND")}


def add_arguments(parser) -> None:
    parser.add_argument("--gf-action", type=int, choices=sorted(OUTCOMES), default=None,
                        help="set GF_ACTION first (default: fly with the vehicle's)")


async def status_texts(drone, seen: list[str]) -> None:
    async for status in drone.telemetry.status_text():
        seen.append(status.text)


async def fly(drone, log, args) -> None:
    home = await wait_for(drone.telemetry.home(), lambda h: True, "home")
    lat, lon = home.latitude_deg, home.longitude_deg
    square = [Point(lat - HALF_SIDE_DEG, lon - HALF_SIDE_DEG), Point(lat + HALF_SIDE_DEG, lon - HALF_SIDE_DEG),
              Point(lat + HALF_SIDE_DEG, lon + HALF_SIDE_DEG), Point(lat - HALF_SIDE_DEG, lon + HALF_SIDE_DEG)]
    await drone.geofence.upload_geofence(GeofenceData(polygons=[Polygon(square, FenceType.INCLUSION)], circles=[]))
    log("geofence uploaded: inclusion polygon of 4 vertices")
    if args.gf_action is not None:
        await drone.param.set_param_int("GF_ACTION", args.gf_action)
    gf_action = await drone.param.get_param_int("GF_ACTION")
    action, expected_mode = OUTCOMES[gf_action]
    log(f"GF_ACTION = {gf_action} ({action})")
    seen: list[str] = []
    reader = asyncio.ensure_future(status_texts(drone, seen))
    try:
        await start_offboard(drone, log, lambda d: d.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 90.0)))
        await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -ALTITUDE_M, 90.0))
        await await_ned(drone, lambda pv: -ned(pv)[2] > ALTITUDE_M - 0.2, "the climb")
        log(f"inside the fence at {ALTITUDE_M:g} m")
        await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, EAST_MPS, 0.0, 90.0))
        log(f"flying east at {EAST_MPS:g} m/s")
        await await_ned(drone, lambda pv: any("Geofence violation" in t for t in seen), "the breach")
        pv = await await_ned(drone, lambda pv: True, "a position")
        east = ned(pv)[1]
        log(f"breach: vehicle says {next(t for t in seen if 'Geofence violation' in t)!r} at E {east:.1f} m")
        if east < 7.0:
            raise RuntimeError(f"breach announced at E {east:.1f} m, inside the fence's east edge (about 7.5 m)")
        mode = await _mode_after(drone, expected_mode)
        log(f"GF_ACTION outcome: flight mode {mode}")
    finally:
        reader.cancel()
    await _land(drone, log, mode)
    await drone.geofence.clear_geofence()
    log("geofence cleared")


async def _mode_after(drone, expected: str) -> str:
    """The flight mode GF_ACTION leads to; OFFBOARD (none, warning) must still hold a second later."""
    if expected == "OFFBOARD":
        await asyncio.sleep(1.0)
    mode = await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == expected, f"flight mode {expected}")
    return mode.name


async def _land(drone, log, mode: str) -> None:
    if mode in ("OFFBOARD", "HOLD"):
        try:
            await drone.offboard.stop()
        except OffboardError:
            pass                 # offboard already ended by the breach's hold
        await drone.action.land()
        log("landing")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    log("landed")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


if __name__ == "__main__":
    sys.exit(main("geofence", fly, __doc__.splitlines()[0], add_arguments))
