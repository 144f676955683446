#!/usr/bin/env python3
"""A MAVSDK-Python motor-failure test, as written for PX4 SITL: one motor off in flight -> the failsafe.

Usage (with a fresh ``fsil serve scenarios/mission_6dof.toml`` running, or PX4 SITL with its failure
detector enabled)::

    python tools/missions/motor_failure.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                           [--timeout 300] [--motor 1] [--expect terminate|safe_mode]

Steps: connect, wait for health OK, set SYS_FAILURE_EN = 1; reconnect (MAVSDK's Failure plugin reads
the parameter when it connects); arm, take off to MIS_TAKEOFF_ALT; inject SYSTEM_MOTOR OFF on one motor
(``--motor``, 1-based, PX4's quad-X order); then print every status text and flight-mode change until
the vehicle has answered as expected — ``terminate`` (the default; fsil's default recovery policy and
PX4 with FD_ACT_EN): a status text announcing flight termination, then the vehicle on the ground and
disarmed; ``safe_mode`` (a policy naming EMERGENCY): a status text naming SAFE_MODE.

Uses the classic gRPC API of ``mavsdk>=3.17,<4`` (``from mavsdk import System``) and the helpers of
failure_injection.py beside it. Exits 0 when all of that was seen, 1 on a failure or time-out (wall
seconds). The vehicle is left terminated (or in SAFE_MODE), so run it once per vehicle start.
"""
from __future__ import annotations

import argparse
import asyncio
import sys
import warnings

warnings.filterwarnings("ignore", category=FutureWarning)   # mavsdk 3.x announces 4.x on import

from mavsdk import System
from mavsdk.failure import FailureType, FailureUnit

import failure_injection as fi

TERMINATION_TEXT = "termination"     # fsil: "Flight termination: motors cut after MOTOR_FAILURE: ..."
SAFE_MODE_TEXT = "SAFE_MODE"


def log(text: str) -> None:
    print(f"motor_failure: {text}", flush=True)


class Answer:
    """The status texts that say how the vehicle answered, printed as they come."""

    def __init__(self, expect: str) -> None:
        self.needle = TERMINATION_TEXT if expect == "terminate" else SAFE_MODE_TEXT
        self.seen = asyncio.Event()

    async def status_texts(self, drone: System) -> None:
        async for status in drone.telemetry.status_text():
            if self.needle.lower() in status.text.lower():
                self.seen.set()


async def run(url: str, grpc_port: int, motor: int, expect: str) -> None:
    await fi.session(url, grpc_port, lambda drone, watch: fi.prepare(drone, skip_denied_check=True))
    log("reconnecting, so that the Failure plugin reads SYS_FAILURE_EN = 1")
    await fi.session(url, grpc_port, lambda drone, watch: fly_and_fail(drone, motor, expect), wait_for_port_s=10.0)


async def fly_and_fail(drone: System, motor: int, expect: str) -> None:
    answer = Answer(expect)
    texts = asyncio.create_task(answer.status_texts(drone))
    try:
        takeoff_alt_m = await drone.param.get_param_float("MIS_TAKEOFF_ALT")
        await drone.action.arm()
        log("armed")
        await drone.action.takeoff()
        log(f"taking off to MIS_TAKEOFF_ALT {takeoff_alt_m:.1f} m")
        position = await fi.wait_for(drone.telemetry.position(),
                                     lambda p: p.relative_altitude_m > takeoff_alt_m - 0.5, "takeoff altitude")
        log(f"at {position.relative_altitude_m:.1f} m above home")

        await drone.failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, motor)
        log(f"injected MOTOR OFF on motor {motor}")
        await answer.seen.wait()
        log(f"answer announced ({answer.needle} in a status text)")
        if expect == "terminate":
            await fi.wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "ground")
            log("on the ground")
            await fi.wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
            log("disarmed")
    finally:
        texts.cancel()
        await asyncio.gather(texts, return_exceptions=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="udpin://127.0.0.1:14540", help="MAVSDK connection URL")
    parser.add_argument("--grpc-port", type=int, default=50051, help="port of this script's mavsdk_server")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    parser.add_argument("--motor", type=int, default=1, help="the motor to stop, 1-based (PX4's quad-X order)")
    parser.add_argument("--expect", choices=("terminate", "safe_mode"), default="terminate",
                        help="the answer the vehicle's recovery policy names")
    args = parser.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(args.url, args.grpc_port, args.motor, args.expect), args.timeout))
    except TimeoutError:   # asyncio.TimeoutError is TimeoutError since 3.11
        log(f"FAILED: timed out after {args.timeout:g} s")
        return 1
    except Exception as exc:   # noqa: BLE001 - a script reports any failure and exits 1
        log(f"FAILED: {type(exc).__name__}: {exc}")
        return 1
    log("done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
