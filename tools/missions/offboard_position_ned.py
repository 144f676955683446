#!/usr/bin/env python3
"""A MAVSDK-Python offboard position script, as written for PX4 SITL (after MAVSDK's offboard_position_ned.py).

Usage (with a fresh ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/offboard_position_ned.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                                   [--timeout 300]

Steps: arm on the ground, send the first set-point (here, 0 m down), start offboard (PX4 refuses until a
set-point streams); then fly three local NED points with a yaw each, waiting at each until the vehicle's
own LOCAL_POSITION_NED is within TOLERANCE_M of it and stays there for HOLD_SAMPLES readings (about a
second); stop offboard (PX4: HOLD), land, disarmed. Exits 0 when every point was reached and held, 1 on a
failure or time-out (wall seconds).
"""
from __future__ import annotations

import sys

from offboard_common import await_ned, distance, land_and_disarm, main, ned, start_offboard

from mavsdk.offboard import PositionNedYaw

# (north m, east m, down m, yaw deg) about home
POINTS = ((0.0, 0.0, -6.0, 0.0), (8.0, 0.0, -6.0, 90.0), (8.0, 6.0, -8.0, 180.0))
TOLERANCE_M = 0.5
HOLD_SAMPLES = 30


async def fly(drone, log) -> None:
    await start_offboard(drone, log, lambda d: d.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    for north, east, down, yaw in POINTS:
        await drone.offboard.set_position_ned(PositionNedYaw(north, east, down, yaw))
        log(f"go to N {north:g} E {east:g} D {down:g} yaw {yaw:g}")
        target = (north, east, down)
        await await_ned(drone, lambda pv: distance(ned(pv), target) < TOLERANCE_M, "arrival")
        pv = await await_ned(drone, lambda pv: distance(ned(pv), target) < TOLERANCE_M, "the hold", HOLD_SAMPLES)
        n, e, d = ned(pv)
        log(f"reached and held N {n:.2f} E {e:.2f} D {d:.2f} (within {TOLERANCE_M} m)")
    await land_and_disarm(drone, log)


if __name__ == "__main__":
    sys.exit(main("offboard_position_ned", fly, __doc__.splitlines()[0]))
