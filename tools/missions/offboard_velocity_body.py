#!/usr/bin/env python3
"""A MAVSDK-Python offboard velocity script in the body frame (after MAVSDK's offboard_velocity_body.py).

Usage (with a fresh ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/offboard_velocity_body.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                                    [--timeout 300]

Steps: arm, a zero-velocity first set-point, start offboard; climb to CLIMB_TO_M above home facing east
(a NED velocity set-point with yaw 90°); then body-frame velocities (MAV_FRAME_BODY_NED: forward, right,
down, rotated by the heading): forward 2 m/s must fly east, right 2 m/s south, and each is checked on the
vehicle's own LOCAL_POSITION_NED velocity within TOLERANCE_MPS for HOLD_SAMPLES readings (about a
second); stop, stop offboard (PX4: HOLD), land, disarmed. Exits 0 when each body velocity flew the
world velocity its heading makes of it, 1 on a failure or time-out (wall seconds).
"""
from __future__ import annotations

import sys

from offboard_common import await_ned, land_and_disarm, main, ned, ned_velocity, start_offboard

from mavsdk.offboard import VelocityBodyYawspeed, VelocityNedYaw

CLIMB_TO_M = 6.0
FACING_DEG = 90.0     # east
# body (forward, right, down) m/s -> the NED velocity it is facing east
BODY_TO_NED = (((2.0, 0.0, 0.0), (0.0, 2.0, 0.0)), ((0.0, 2.0, 0.0), (-2.0, 0.0, 0.0)))
TOLERANCE_MPS = 0.3
HOLD_SAMPLES = 30


def holds(target: tuple[float, float, float]):
    return lambda pv: all(abs(v - t) < TOLERANCE_MPS for v, t in zip(ned_velocity(pv), target))


async def fly(drone, log) -> None:
    await start_offboard(drone, log, lambda d: d.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0)))
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -1.5, FACING_DEG))
    log(f"climbing, turning to yaw {FACING_DEG:g}")
    await await_ned(drone, lambda pv: -ned(pv)[2] > CLIMB_TO_M, "the climb")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, FACING_DEG))
    await await_ned(drone, holds((0.0, 0.0, 0.0)), "the stop", HOLD_SAMPLES)
    log(f"hovering above {CLIMB_TO_M:g} m facing east")
    for (forward, right, down), world in BODY_TO_NED:
        await drone.offboard.set_velocity_body(VelocityBodyYawspeed(forward, right, down, 0.0))
        log(f"body velocity forward {forward:g} right {right:g} down {down:g} m/s")
        await await_ned(drone, holds(world), "the velocity")
        pv = await await_ned(drone, holds(world), "the velocity held", HOLD_SAMPLES)
        vn, ve, vd = ned_velocity(pv)
        log(f"flew N {vn:.2f} E {ve:.2f} D {vd:.2f} m/s, as facing east makes of it")
    await drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
    await await_ned(drone, holds((0.0, 0.0, 0.0)), "the stop", HOLD_SAMPLES)
    log("stopped")
    await land_and_disarm(drone, log)


if __name__ == "__main__":
    sys.exit(main("offboard_velocity_body", fly, __doc__.splitlines()[0]))
