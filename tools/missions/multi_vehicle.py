#!/usr/bin/env python3
"""A MAVSDK-Python multi-vehicle flight, as written for PX4 SITL: N vehicles take off and land together.

Usage (with ``fsil serve scenarios/debris3d.toml`` running, 7 vehicles, or PX4 SITL multi-vehicle)::

    python tools/missions/multi_vehicle.py [--count 7] [--base-port 14540] [--grpc-base-port 50051]
                                           [--timeout 300]

One ``System`` per vehicle, as the classic API does several systems: vehicle i gets its own
``mavsdk_server`` (gRPC port ``grpc_base_port + i``, started by ``System(port=...)``) listening
on ``udpin://127.0.0.1:(base_port + i)``, where PX4 SITL instance i (and fsil's vehicle i,
MAVLink system i + 1) sends. Steps, each for all vehicles at once (asyncio.gather): wait for
health OK, arm, take off, wait until every vehicle is above MIS_TAKEOFF_ALT - 0.5 m and print
the positions, land, wait until every vehicle has landed and disarmed.

Uses the classic gRPC API of ``mavsdk>=3.17,<4`` (``from mavsdk import System``). Exits 0 when
every vehicle has flown and landed, 1 on a failure or time-out (wall seconds).
"""
from __future__ import annotations

import argparse
import asyncio
import socket
import sys
import warnings
from dataclasses import dataclass

warnings.filterwarnings("ignore", category=FutureWarning)   # mavsdk 3.x announces 4.x on import

from mavsdk import System

ALTITUDE_MARGIN_M = 0.5     # "at takeoff altitude" once within this of MIS_TAKEOFF_ALT


def log(text: str) -> None:
    print(f"multi_vehicle: {text}", flush=True)


@dataclass(frozen=True, slots=True)
class Link:
    """Where vehicle ``index`` is reached: its MAVLink URL and its mavsdk_server's gRPC port."""

    index: int
    url: str
    grpc_port: int


def links(count: int, base_port: int, grpc_base_port: int) -> tuple[Link, ...]:
    return tuple(Link(i, f"udpin://127.0.0.1:{base_port + i}", grpc_base_port + i) for i in range(count))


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
                               f"pass a free --grpc-base-port ({error.strerror})") from None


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


class Vehicle:
    """One vehicle's System and the steps of the flight, each logged with the vehicle's index."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self.drone = System(port=link.grpc_port)
        self.takeoff_alt_m = float("nan")

    def log(self, text: str) -> None:
        log(f"[{self.link.index}] {text}")

    async def connect(self) -> None:
        await self.drone.connect(system_address=self.link.url)
        await wait_for(self.drone.core.connection_state(), lambda s: s.is_connected, "connection")
        self.log(f"connected on {self.link.url} (mavsdk_server gRPC {self.link.grpc_port})")

    async def wait_healthy(self) -> None:
        await wait_for(self.drone.telemetry.health(),
                       lambda h: h.is_global_position_ok and h.is_home_position_ok, "health OK")
        self.takeoff_alt_m = await self.drone.param.get_param_float("MIS_TAKEOFF_ALT")
        self.log(f"health OK; MIS_TAKEOFF_ALT {self.takeoff_alt_m:.1f} m")

    async def arm(self) -> None:
        await self.drone.action.arm()
        self.log("armed")

    async def takeoff(self) -> None:
        await self.drone.action.takeoff()
        self.log("taking off")

    async def wait_takeoff_altitude(self):
        position = await wait_for(self.drone.telemetry.position(),
                                  lambda p: p.relative_altitude_m > self.takeoff_alt_m - ALTITUDE_MARGIN_M,
                                  "takeoff altitude")
        self.log(f"at {position.relative_altitude_m:.1f} m above home")
        return position

    async def land(self) -> None:
        await self.drone.action.land()
        self.log("landing")

    async def wait_landed_disarmed(self) -> None:
        await wait_for(self.drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
        self.log("landed")
        await wait_for(self.drone.telemetry.armed(), lambda armed: not armed, "disarm")
        self.log("disarmed")


async def all_of(vehicles: list[Vehicle], step: str):
    """Run one step on every vehicle at once; the results in vehicle order."""
    return await asyncio.gather(*(getattr(v, step)() for v in vehicles))


async def fly(vehicles: list[Vehicle]) -> None:
    await all_of(vehicles, "connect")
    log(f"all {len(vehicles)} connected")
    await all_of(vehicles, "wait_healthy")
    log("all healthy")
    await all_of(vehicles, "arm")
    await all_of(vehicles, "takeoff")
    positions = await all_of(vehicles, "wait_takeoff_altitude")
    log("all at takeoff altitude:")
    for vehicle, p in zip(vehicles, positions):
        log(f"  [{vehicle.link.index}] lat {p.latitude_deg:.7f} lon {p.longitude_deg:.7f} "
            f"alt {p.absolute_altitude_m:.2f} m AMSL, {p.relative_altitude_m:.2f} m above home")
    await all_of(vehicles, "land")
    await all_of(vehicles, "wait_landed_disarmed")
    log("all landed and disarmed")


async def run(count: int, base_port: int, grpc_base_port: int) -> None:
    plan = links(count, base_port, grpc_base_port)
    for link in plan:
        check_grpc_port_free(link.grpc_port)
    vehicles: list[Vehicle] = []
    try:
        vehicles.extend(Vehicle(link) for link in plan)
        await fly(vehicles)
    finally:
        for vehicle in vehicles:
            stop_server(vehicle.drone)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=7, help="number of vehicles (debris3d flies 7)")
    parser.add_argument("--base-port", type=int, default=14540, help="UDP port of vehicle 0's link (+i)")
    parser.add_argument("--grpc-base-port", type=int, default=50051, help="gRPC port of vehicle 0's mavsdk_server (+i)")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    args = parser.parse_args()
    if args.count < 1:
        parser.error(f"--count {args.count}: at least one vehicle")
    try:
        asyncio.run(asyncio.wait_for(run(args.count, args.base_port, args.grpc_base_port), args.timeout))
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
