#!/usr/bin/env python3
"""A MAVSDK-Python offboard attitude script (after MAVSDK's offboard_attitude.py), for a multicopter with an
attitude: ``fsil serve scenarios/mission_6dof.toml`` (the point mass refuses SET_ATTITUDE_TARGET), or PX4 SITL.

Usage::

    python tools/missions/offboard_attitude.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                               [--timeout 300]

Steps: arm, take off to MIS_TAKEOFF_ALT (the attitude set-points alone do not hold a height); the hover
thrust from MPC_THR_HOVER (PX4), or from the vehicle model's VEH_MASS and CA_ROTOR_CT (fsil) when the
vehicle has no MPC_THR_HOVER; a level first set-point at the current heading, start offboard; then each of
ATTITUDES (roll, pitch in degrees), its thrust raised by 1/cos(tilt) so the height holds, until the
vehicle's own ATTITUDE is within TOLERANCE_DEG of it on roll and pitch for HOLD_SAMPLES readings, each
tilt followed by the opposite one so the vehicle comes back to rest; level again; stop offboard (PX4:
HOLD), land, disarmed. Exits 0 when every attitude was reached, 1 on a failure or time-out (wall seconds).
"""
from __future__ import annotations

import math
import sys

from offboard_common import land_and_disarm, main, wait_for

from mavsdk.offboard import Attitude, OffboardError
from mavsdk.param import ParamError

GRAVITY_MPS2 = 9.80665
ATTITUDES = ((8.0, 0.0), (-8.0, 0.0), (0.0, 8.0), (0.0, -8.0), (0.0, 0.0))   # roll, pitch deg
TOLERANCE_DEG = 2.0
HOLD_SAMPLES = 5


async def hover_thrust(drone) -> float:
    try:
        return await drone.param.get_param_float("MPC_THR_HOVER")
    except ParamError:
        mass = await drone.param.get_param_float("VEH_MASS")
        ct = await drone.param.get_param_float("CA_ROTOR_CT")
        return mass * GRAVITY_MPS2 / (4.0 * ct)


async def reach(drone, roll: float, pitch: float) -> tuple[float, float]:
    run = 0
    async for e in drone.telemetry.attitude_euler():
        ok = abs(e.roll_deg - roll) < TOLERANCE_DEG and abs(e.pitch_deg - pitch) < TOLERANCE_DEG
        run = run + 1 if ok else 0
        if run >= HOLD_SAMPLES:
            return e.roll_deg, e.pitch_deg
    raise RuntimeError("attitude stream ended")


async def fly(drone, log) -> None:
    takeoff_alt_m = await drone.param.get_param_float("MIS_TAKEOFF_ALT")
    hover = await hover_thrust(drone)
    log(f"hover thrust {hover:.3f}")
    await drone.action.arm()
    log("armed")
    await drone.action.takeoff()
    await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > takeoff_alt_m - 0.5, "takeoff")
    log(f"at {takeoff_alt_m:g} m")
    yaw = (await wait_for(drone.telemetry.attitude_euler(), lambda e: True, "attitude")).yaw_deg
    await drone.offboard.set_attitude(Attitude(0.0, 0.0, yaw, hover))
    try:
        await drone.offboard.start()
    except OffboardError as error:
        raise RuntimeError(f"offboard start refused: {error._result.result}") from None
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "OFFBOARD", "flight mode OFFBOARD")
    log("offboard started: flight mode OFFBOARD")
    for roll, pitch in ATTITUDES:
        tilt = math.acos(math.cos(math.radians(roll)) * math.cos(math.radians(pitch)))
        await drone.offboard.set_attitude(Attitude(roll, pitch, yaw, min(1.0, hover / math.cos(tilt))))
        got_roll, got_pitch = await reach(drone, roll, pitch)
        log(f"attitude roll {roll:g} pitch {pitch:g}: reached roll {got_roll:.1f} pitch {got_pitch:.1f} deg")
    await land_and_disarm(drone, log)


if __name__ == "__main__":
    sys.exit(main("offboard_attitude", fly, __doc__.splitlines()[0]))
