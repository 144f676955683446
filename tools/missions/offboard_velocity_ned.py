#!/usr/bin/env python3
"""A MAVSDK-Python offboard velocity script in the local NED frame (after MAVSDK's offboard_velocity_ned.py).

Usage (with a fresh ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/offboard_velocity_ned.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                                   [--timeout 300]

Steps: arm, a zero-velocity first set-point, start offboard; climb at 1.5 m/s to CLIMB_TO_M above home;
then fly each of VELOCITIES and check that the vehicle's own LOCAL_POSITION_NED velocity holds it within
TOLERANCE_MPS on every axis for HOLD_SAMPLES readings (about a second); stop (zero velocity), stop offboard
(PX4: HOLD), land, disarmed. Exits 0 when every velocity was held, 1 on a failure or time-out (wall s).
"""
from __future__ import annotations

import sys

from offboard_common import await_ned, land_and_disarm, main, ned, ned_velocity, start_offboard

from mavsdk.offboard import VelocityNedYaw

CLIMB_TO_M = 6.0
VELOCITIES = ((2.0, 0.0, 0.0, 0.0), (0.0, -2.0, 0.0, 270.0), (-1.5, 1.5, 0.0, 135.0))   # north, east, down m/s, yaw
TOLERANCE_MPS = 0.3
HOLD_SAMPLES = 30


def holds(target: tuple[float, float, float]):
    return lambda pv: all(abs(v - t) < TOLERANCE_MPS for v, t in zip(ned_velocity(pv), target))


async def fly(drone, log) -> None:
    await start_offboard(drone, log, lambda d: d.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0)))
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -1.5, 0.0))
    log("climbing at 1.5 m/s")
    await await_ned(drone, lambda pv: -ned(pv)[2] > CLIMB_TO_M, "the climb")
    log(f"above {CLIMB_TO_M:g} m")
    for north, east, down, yaw in VELOCITIES:
        await drone.offboard.set_velocity_ned(VelocityNedYaw(north, east, down, yaw))
        log(f"velocity N {north:g} E {east:g} D {down:g} m/s, yaw {yaw:g}")
        await await_ned(drone, holds((north, east, down)), "the velocity")
        pv = await await_ned(drone, holds((north, east, down)), "the velocity held", HOLD_SAMPLES)
        vn, ve, vd = ned_velocity(pv)
        log(f"held N {vn:.2f} E {ve:.2f} D {vd:.2f} m/s (within {TOLERANCE_MPS} m/s)")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    await await_ned(drone, holds((0.0, 0.0, 0.0)), "the stop", HOLD_SAMPLES)
    log("stopped")
    await land_and_disarm(drone, log)


if __name__ == "__main__":
    sys.exit(main("offboard_velocity_ned", fly, __doc__.splitlines()[0]))
