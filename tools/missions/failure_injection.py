#!/usr/bin/env python3
"""A MAVSDK-Python failure-injection test, as written for PX4 SITL: GPS lost in flight -> failsafe.

Usage (with a fresh ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/failure_injection.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                               [--timeout 300] [--skip-denied-check]

Steps: connect, wait for health OK, read SYS_FAILURE_EN; with it 0, show that an injection is
refused (FailureError DENIED, or DISABLED when MAVSDK knows the parameter is 0 and does not
send the command); set SYS_FAILURE_EN = 1; reconnect (MAVSDK's Failure plugin reads the
parameter when it connects); arm, take off to MIS_TAKEOFF_ALT; inject GPS OFF on
every instance (instance 0); then print every status text and flight-mode change until a status
text says "Failsafe activated" (PX4's words; fsil's detail names SAFE_MODE) and the vehicle has
landed and disarmed.

Uses the classic gRPC API of ``mavsdk>=3.17,<4`` (``from mavsdk import System``). Exits 0 when
all of that was seen, 1 on a failure or time-out (wall seconds). The vehicle is left in its
failsafe (on fsil: SAFE_MODE, left only by an operator reset), so run it once per vehicle start.
"""
from __future__ import annotations

import argparse
import asyncio
import socket
import sys
import warnings

warnings.filterwarnings("ignore", category=FutureWarning)   # mavsdk 3.x announces 4.x on import

from mavsdk import System
from mavsdk.failure import FailureError, FailureResult, FailureType, FailureUnit
from mavsdk.param import ParamError, ParamResult

FAILSAFE_TEXT = "Failsafe activated"   # PX4's words (commander), which fsil uses too
TEXT_GRACE_S = 0.3               # wall seconds to wait for the status text explaining a refusal
# MAVSDK answers DISABLED when it read SYS_FAILURE_EN = 0 (an INT32, on PX4 SITL as on fsil) and
# never sent the command, DENIED when the vehicle refused it (a vehicle sending the parameter as a
# float, which MAVSDK cannot read as the int it expects).
REFUSALS = (FailureResult.Result.DENIED, FailureResult.Result.DISABLED)


def log(text: str) -> None:
    print(f"failure_injection: {text}", flush=True)


def check_grpc_port_free(port: int) -> None:
    """Refuse a gRPC port another mavsdk_server listens on: gRPC binds with SO_REUSEPORT, so a
    second server on the same port starts silently and the kernel may hand this script's calls
    to the other one, which flies someone else's vehicle."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # a TIME_WAIT is no user
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            raise RuntimeError(f"gRPC port {port} is in use (another mavsdk_server?): "
                               f"pass a free --grpc-port ({error.strerror})") from None


async def wait_for(aiter, predicate, what: str):
    async for value in aiter:
        if predicate(value):
            return value
    raise RuntimeError(f"stream ended before {what}")


async def read_param(drone: System, name: str) -> tuple[float, bool]:
    """(value, is_int). PX4 and fsil declare SYS_FAILURE_EN INT32; a vehicle that sends it as REAL32
    makes MAVSDK refuse the typed read with WRONG_TYPE, so try both."""
    try:
        return float(await drone.param.get_param_int(name)), True
    except ParamError as error:
        if error._result.result != ParamResult.Result.WRONG_TYPE:
            raise
    return await drone.param.get_param_float(name), False


async def write_param(drone: System, name: str, value: float, is_int: bool) -> None:
    """Set with the call matching the vehicle's declared type: MAVSDK checks that the
    PARAM_VALUE echo has the type it sent, so set_param_int on a REAL32 parameter raises
    WRONG_TYPE (even though the vehicle may have stored the value); PX4's and fsil's INT32
    SYS_FAILURE_EN needs set_param_int."""
    if is_int:
        await drone.param.set_param_int(name, round(value))
    else:
        await drone.param.set_param_float(name, float(value))


class Watch:
    """What the vehicle said while we waited: status texts and flight modes, printed as they come."""

    def __init__(self) -> None:
        self.texts: list[str] = []
        self.failsafe_seen = asyncio.Event()

    async def status_texts(self, drone: System) -> None:
        async for status in drone.telemetry.status_text():
            log(f"status_text [{status.type}] {status.text}")
            self.texts.append(status.text)
            if FAILSAFE_TEXT in status.text:
                self.failsafe_seen.set()

    async def flight_modes(self, drone: System) -> None:
        last = None
        async for mode in drone.telemetry.flight_mode():
            if mode != last:
                log(f"flight_mode {mode}")
                last = mode


async def show_refusal(drone: System) -> None:
    try:
        await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    except FailureError as error:
        if error._result.result not in REFUSALS:
            raise
        log(f"injection refused as expected with SYS_FAILURE_EN = 0: FailureError {error._result.result}")
        return
    raise RuntimeError("injection accepted although SYS_FAILURE_EN = 0")


async def run(url: str, grpc_port: int, skip_denied_check: bool) -> None:
    """Two sessions: MAVSDK's Failure plugin reads SYS_FAILURE_EN when it connects (and, in 3.x, does
    not reliably follow a change made over the parameter protocol afterwards: measured, an inject
    after set_param_int(1) was refused DISABLED in about one run in three). So the first session
    shows the refusal and enables injection, the second connects afresh and flies."""
    await session(url, grpc_port, lambda drone, watch: prepare(drone, skip_denied_check))
    log("reconnecting, so that the Failure plugin reads SYS_FAILURE_EN = 1")
    await session(url, grpc_port, fly_and_fail, wait_for_port_s=10.0)


async def session(url: str, grpc_port: int, body, wait_for_port_s: float = 0.0) -> None:
    """One mavsdk_server and System for ``body(drone, watch)``; ``wait_for_port_s``: how long the
    previous session's server may take to release the gRPC port."""
    deadline = asyncio.get_running_loop().time() + wait_for_port_s
    while True:
        try:
            check_grpc_port_free(grpc_port)
            break
        except RuntimeError:
            if asyncio.get_running_loop().time() >= deadline:
                raise
            await asyncio.sleep(0.2)
    drone = System(port=grpc_port)
    try:
        await drone.connect(system_address=url)
        log(f"connecting to {url}")
        await wait_for(drone.core.connection_state(), lambda s: s.is_connected, "connection")
        log("connected")
        watch = Watch()
        tasks = [asyncio.create_task(watch.status_texts(drone)), asyncio.create_task(watch.flight_modes(drone))]
        try:
            await wait_for(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok,
                           "health OK")
            log("health OK: global position and home")
            await body(drone, watch)
        except Exception:
            # A refusal's reason comes as a status text right after the ack: let it print.
            await asyncio.sleep(TEXT_GRACE_S)
            raise
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
    finally:
        stop_server(drone)


def stop_server(drone: System) -> None:
    """Stop this System's mavsdk_server. mavsdk 3.x has no public close: System.__del__ kills the
    server, and the server's log thread is not a daemon, so while a traceback still holds the
    System (a failed or timed-out run) the interpreter would wait for it forever at exit."""
    drone._stop_mavsdk_server()


async def prepare(drone: System, skip_denied_check: bool) -> None:
    """Show that an injection is refused while SYS_FAILURE_EN = 0, then set it to 1."""
    enabled, is_int = await read_param(drone, "SYS_FAILURE_EN")
    log(f"SYS_FAILURE_EN = {enabled:g} ({'INT32' if is_int else 'REAL32'})")
    if not skip_denied_check:
        if enabled >= 0.5:
            raise RuntimeError("SYS_FAILURE_EN is already 1: the refusal cannot be shown "
                               "(restart the vehicle or pass --skip-denied-check)")
        await show_refusal(drone)
    await write_param(drone, "SYS_FAILURE_EN", 1, is_int)
    enabled, _ = await read_param(drone, "SYS_FAILURE_EN")
    if enabled < 0.5:
        raise RuntimeError(f"SYS_FAILURE_EN reads back {enabled:g} after setting it to 1")
    log("SYS_FAILURE_EN = 1")


async def fly_and_fail(drone: System, watch: Watch) -> None:
    takeoff_alt_m = await drone.param.get_param_float("MIS_TAKEOFF_ALT")
    await drone.action.arm()
    log("armed")
    await drone.action.takeoff()
    log(f"taking off to MIS_TAKEOFF_ALT {takeoff_alt_m:.1f} m")
    position = await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > takeoff_alt_m - 0.5,
                              "takeoff altitude")
    log(f"at {position.relative_altitude_m:.1f} m above home")

    await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    log("injected GPS OFF on all instances")
    await watch.failsafe_seen.wait()
    log(f"failsafe announced ({FAILSAFE_TEXT} in a status text)")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    log("landed")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="udpin://127.0.0.1:14540", help="MAVSDK connection URL")
    parser.add_argument("--grpc-port", type=int, default=50051, help="port of this script's mavsdk_server")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    parser.add_argument("--skip-denied-check", action="store_true",
                        help="do not first show that an injection is refused while SYS_FAILURE_EN = 0")
    args = parser.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(args.url, args.grpc_port, args.skip_denied_check), args.timeout))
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
