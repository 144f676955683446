#!/usr/bin/env python3
"""A MAVSDK-Python manual-control script (after MAVSDK's examples/manual_control.py): PX4's POSCTL and ALTCTL.

Usage (with ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/manual_control.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 300]

The example's logic: one manual-control input before arming, arm, take off, the input again, then
``start_position_control()`` (MAVSDK refuses it with InputNotSet before any input, PX4 without a stick stream)
and a loop of stick inputs (x pitch forward, y roll right, z throttle 0..1 with 0.5 the centre, r yaw right;
MAVSDK's meaning of ``set_manual_control_input(x, y, z, r)``). Here the inputs are the example's list, taken in
order rather than at random, each checked on the vehicle's own LOCAL_POSITION_NED against its parameters
(MPC_VEL_MANUAL, MPC_Z_VEL_MAX_UP/DN): full pitch flies forward (north) at 0.8 MPC_VEL_MANUAL or more; centred
sticks stop and hold the position within HOLD_TOLERANCE_M; yaw right then forward flies east of north; full
throttle climbs. ``start_altitude_control()`` then switches to ALTCTL, where zero throttle descends. Last the
sticks stop, as a pilot's radio would fail: PX4's RC-loss failsafe after COM_RC_LOSS_T ("Failsafe activated"
in status_text, NAV_RCL_ACT's default Return: flight mode RETURN_TO_LAUNCH). The sticks are resent every
STICK_PERIOD_S wall seconds (PX4 counts silence in its own time; fsil serve runs faster than the wall).
Exits 0 when every input did what it should, 1 on a failure or time-out (wall s).
"""
from __future__ import annotations

import asyncio
import math
import sys

from offboard_common import await_ned, main, ned, ned_velocity, wait_for

STICK_PERIOD_S = 0.02          # wall seconds between MANUAL_CONTROL messages
MIN_ALTITUDE_M = 3.0           # above home before manual control starts (MIS_TAKEOFF_ALT's climb)
HOLD_TOLERANCE_M = 0.5
HOLD_SAMPLES = 30              # LOCAL_POSITION_NED readings (PX4: 30 Hz): about a second of flight
MAX_SAMPLES = 300              # at most this many readings for a response (about 10 s of flight)
CENTRE = (0.0, 0.0, 0.5, 0.0)


class Sticks:
    """The stick stream: the latest (x, y, z, r) resent every STICK_PERIOD_S until ``stop()``."""

    def __init__(self, drone) -> None:
        self.drone = drone
        self.value = CENTRE
        self._task: asyncio.Task | None = None

    def start(self) -> None:
        self._task = asyncio.ensure_future(self._run())

    async def _run(self) -> None:
        while True:
            await self.drone.manual_control.set_manual_control_input(*self.value)
            await asyncio.sleep(STICK_PERIOD_S)

    def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            self._task = None


def speed(pv) -> float:
    vn, ve, _ = ned_velocity(pv)
    return math.hypot(vn, ve)


async def within(drone, predicate, what: str, samples: int = MAX_SAMPLES):
    """The first position_velocity_ned() reading satisfying ``predicate`` within ``samples`` readings."""
    n = 0
    async for pv in drone.telemetry.position_velocity_ned():
        if predicate(pv):
            return pv
        n += 1
        if n >= samples:
            raise RuntimeError(f"not {what} within {samples} readings (velocity NED {ned_velocity(pv)})")
    raise RuntimeError(f"stream ended before {what}")


async def stop_and_hold(drone, log) -> None:
    await within(drone, lambda pv: speed(pv) < 0.3 and abs(ned_velocity(pv)[2]) < 0.3, "stopped")
    start = ned(await await_ned(drone, lambda pv: True, "a reading"))
    pv = await await_ned(drone, lambda pv: True, "the hold", HOLD_SAMPLES)
    drift = math.dist(start, ned(pv))
    if drift > HOLD_TOLERANCE_M:
        raise RuntimeError(f"centred sticks drifted {drift:.2f} m in {HOLD_SAMPLES} readings")
    log(f"centred: stopped and held within {drift:.2f} m")


async def fly(drone, log) -> None:
    vel_manual = await drone.param.get_param_float("MPC_VEL_MANUAL")
    climb_up = await drone.param.get_param_float("MPC_Z_VEL_MAX_UP")
    climb_dn = await drone.param.get_param_float("MPC_Z_VEL_MAX_DN")
    sticks = Sticks(drone)
    seen: list[str] = []

    async def collect() -> None:      # from the start: the failsafe's text may come before a late subscription
        async for status in drone.telemetry.status_text():
            seen.append(status.text)

    collector = asyncio.ensure_future(collect())
    await drone.manual_control.set_manual_control_input(*CENTRE)    # the example: an input before arming
    await drone.action.arm()
    log("armed")
    await drone.action.takeoff()
    log("taking off")
    await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > MIN_ALTITUDE_M, "the climb")
    sticks.start()
    await asyncio.sleep(5 * STICK_PERIOD_S)
    await drone.manual_control.start_position_control()
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "POSCTL", "flight mode POSCTL")
    log("position control started: flight mode POSCTL")

    sticks.value = (1.0, 0.0, 0.5, 0.0)           # maximum pitch: forward, the vehicle facing north
    pv = await within(drone, lambda pv: ned_velocity(pv)[0] > 0.8 * vel_manual, "flying forward")
    log(f"maximum pitch: forward (north) at {ned_velocity(pv)[0]:.1f} m/s (MPC_VEL_MANUAL {vel_manual:g})")
    sticks.value = CENTRE
    await stop_and_hold(drone, log)

    sticks.value = (0.0, 0.0, 0.5, 1.0)           # maximum yaw: turn right ...
    await await_ned(drone, lambda pv: True, "the turn", HOLD_SAMPLES // 2)
    sticks.value = (1.0, 0.0, 0.5, 0.0)           # ... then forward flies the new heading
    pv = await within(drone, lambda pv: speed(pv) > 2.0, "flying the new heading")
    vn, ve, _ = ned_velocity(pv)
    course = math.degrees(math.atan2(ve, vn)) % 360.0
    if not 20.0 < course < 160.0:
        raise RuntimeError(f"after yaw right, forward flies a course of {course:.0f}°, not east of north")
    log(f"maximum yaw, then pitch: course {course:.0f}° (turned right)")
    sticks.value = CENTRE
    await within(drone, lambda pv: speed(pv) < 0.3, "stopped")
    log("centred: stopped")

    sticks.value = (0.0, 0.0, 1.0, 0.0)           # maximum throttle
    pv = await within(drone, lambda pv: -ned_velocity(pv)[2] > 0.8 * climb_up, "climbing")
    log(f"maximum throttle: climbing at {-ned_velocity(pv)[2]:.1f} m/s (MPC_Z_VEL_MAX_UP {climb_up:g})")
    sticks.value = CENTRE
    await drone.manual_control.start_altitude_control()
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "ALTCTL", "flight mode ALTCTL")
    log("altitude control started: flight mode ALTCTL")
    sticks.value = (0.0, 0.0, 0.0, 0.0)           # minimum throttle
    pv = await within(drone, lambda pv: ned_velocity(pv)[2] > 0.8 * climb_dn, "descending")
    log(f"minimum throttle: descending at {ned_velocity(pv)[2]:.1f} m/s (MPC_Z_VEL_MAX_DN {climb_dn:g})")
    sticks.value = CENTRE
    await within(drone, lambda pv: abs(ned_velocity(pv)[2]) < 0.3, "holding altitude")
    log("centred throttle: altitude held")

    sticks.stop()
    log("sticks stopped (the radio fails)")
    while not any(t.startswith("Failsafe activated") for t in seen):
        await asyncio.sleep(STICK_PERIOD_S)
    log(f"status_text: {next(t for t in seen if t.startswith('Failsafe activated'))}")
    collector.cancel()
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "RETURN_TO_LAUNCH", "the return")
    log("RC loss: flight mode RETURN_TO_LAUNCH")


if __name__ == "__main__":
    sys.exit(main("manual_control", fly, __doc__.splitlines()[0]))
