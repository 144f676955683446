#!/usr/bin/env python3
"""A MAVSDK-Python parameter session, as written for PX4 SITL: list, read, set, read back, refuse.

Usage (with ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/parameters.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051]
                                        [--timeout 60] [--cruise-mps 5.0]

Steps: list every parameter (count and a few values); read MPC_XY_CRUISE, set it to
``--cruise-mps`` and read it back; try MIS_TAKEOFF_ALT = 500 m (outside its 80 m maximum) and
check that the value read back is unchanged; put MPC_XY_CRUISE back.

A refused PARAM_SET has no error reply in the MAVLink parameter protocol: the vehicle answers
with the value it kept. MAVSDK takes a reply that differs from what it sent for a stale one,
sends the PARAM_SET again (6 times in all), then raises ParamError TIMEOUT; that, and the
unchanged value, is what this script counts as refused. (PX4 does not check ranges on the
vehicle, so against PX4 SITL the out-of-range step fails: the value is stored.)

Uses the classic gRPC API of ``mavsdk>=3.17,<4`` (``from mavsdk import System``). Exits 0 when
every step holds, 1 on a failure or time-out (wall seconds).
"""
from __future__ import annotations

import argparse
import asyncio
import math
import socket
import sys
import warnings

warnings.filterwarnings("ignore", category=FutureWarning)   # mavsdk 3.x announces 4.x on import

from mavsdk import System
from mavsdk.param import ParamError

SHOWN_PARAMS = 8                 # how many parameters to print from the full list
OUT_OF_RANGE_TAKEOFF_ALT_M = 500.0
FLOAT_TOLERANCE = 1e-4           # the value goes over the link as a 32-bit float


def log(text: str) -> None:
    print(f"parameters: {text}", flush=True)


def check_grpc_port_free(port: int) -> None:
    """Refuse a gRPC port another mavsdk_server listens on: gRPC binds with SO_REUSEPORT, so a
    second server on the same port starts silently and the kernel may hand this script's calls
    to the other one, which talks to someone else's vehicle."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # a TIME_WAIT is no user
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            raise RuntimeError(f"gRPC port {port} is in use (another mavsdk_server?): "
                               f"pass a free --grpc-port ({error.strerror})") from None


def stop_server(drone: System) -> None:
    """Stop this System's mavsdk_server. mavsdk 3.x has no public close: System.__del__ kills the
    server, and the server's log thread is not a daemon, so while a traceback still holds the
    System (a failed or timed-out run) the interpreter would wait for it forever at exit."""
    drone._stop_mavsdk_server()


async def wait_for(aiter, predicate, what: str):
    async for value in aiter:
        if predicate(value):
            return value
    raise RuntimeError(f"stream ended before {what}")


async def list_params(drone: System) -> None:
    every = await drone.param.get_all_params()
    values = {p.name: p.value for p in every.int_params}
    values.update({p.name: p.value for p in every.float_params})
    values.update({p.name: p.value for p in every.custom_params})
    log(f"{len(values)} parameters ({len(every.int_params)} int, {len(every.float_params)} float, "
        f"{len(every.custom_params)} custom)")
    if not values:
        raise RuntimeError("get_all_params() returned no parameter")
    for name in sorted(values)[:SHOWN_PARAMS]:
        log(f"  {name} = {values[name]}")


async def set_and_read_back(drone: System, name: str, value: float) -> None:
    await drone.param.set_param_float(name, value)
    read_back = await drone.param.get_param_float(name)
    log(f"set {name} = {value:g}, read back {read_back:g}")
    if not math.isclose(read_back, value, abs_tol=FLOAT_TOLERANCE):
        raise RuntimeError(f"{name} reads back {read_back:g} after setting {value:g}")


async def check_refused(drone: System, name: str, value: float) -> None:
    before = await drone.param.get_param_float(name)
    try:
        await drone.param.set_param_float(name, value)
        log(f"set {name} = {value:g}: no error raised")
    except ParamError as error:
        log(f"set {name} = {value:g}: ParamError {error._result.result}")
    after = await drone.param.get_param_float(name)
    log(f"{name} was {before:g}, reads back {after:g}")
    if not math.isclose(after, before, abs_tol=FLOAT_TOLERANCE):
        raise RuntimeError(f"out-of-range {name} = {value:g} was stored (reads back {after:g})")


async def session(drone: System, cruise_mps: float) -> None:
    await list_params(drone)
    # Every parameter used here is a float (REAL32) on PX4 as on fsil.
    cruise_before = await drone.param.get_param_float("MPC_XY_CRUISE")
    log(f"MPC_XY_CRUISE = {cruise_before:g} m/s")
    if math.isclose(cruise_before, cruise_mps, abs_tol=FLOAT_TOLERANCE):
        raise RuntimeError(f"MPC_XY_CRUISE is already {cruise_mps:g}: pass another --cruise-mps")
    try:
        await set_and_read_back(drone, "MPC_XY_CRUISE", cruise_mps)
        await check_refused(drone, "MIS_TAKEOFF_ALT", OUT_OF_RANGE_TAKEOFF_ALT_M)
    finally:
        await drone.param.set_param_float("MPC_XY_CRUISE", cruise_before)
    log(f"MPC_XY_CRUISE restored to {await drone.param.get_param_float('MPC_XY_CRUISE'):g} m/s")


async def run(url: str, grpc_port: int, cruise_mps: float) -> None:
    check_grpc_port_free(grpc_port)
    drone = System(port=grpc_port)
    try:
        await drone.connect(system_address=url)
        log(f"connecting to {url}")
        await wait_for(drone.core.connection_state(), lambda s: s.is_connected, "connection")
        log("connected")
        await session(drone, cruise_mps)
    finally:
        stop_server(drone)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="udpin://127.0.0.1:14540", help="MAVSDK connection URL")
    parser.add_argument("--grpc-port", type=int, default=50051, help="port of this script's mavsdk_server")
    parser.add_argument("--timeout", type=float, default=60.0, help="give up after this many wall seconds")
    parser.add_argument("--cruise-mps", type=float, default=5.0, help="the MPC_XY_CRUISE value to set (m/s)")
    args = parser.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(args.url, args.grpc_port, args.cruise_mps), args.timeout))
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
