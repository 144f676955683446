#!/usr/bin/env python3
"""A MAVSDK-Python mission, as written for PX4 SITL: arm, take off, upload, start, follow, RTL, land.

Usage (with ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/mission.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 300]

Uses the classic gRPC API of ``mavsdk>=3.17,<4`` (``from mavsdk import System``), whose wheel
ships ``mavsdk_server``. Prints one line per step; exits 0 when the vehicle has flown the
4-waypoint square, returned and landed, 1 on a failure or time-out (wall seconds).
"""
from __future__ import annotations

import argparse
import asyncio
import math
import socket
import sys
import warnings

warnings.filterwarnings("ignore", category=FutureWarning)   # mavsdk 3.x announces 4.x on import

from mavsdk import System  # noqa: E402
from mavsdk.mission import MissionItem, MissionPlan  # noqa: E402

# Offsets from home (north m, east m) of a 4-waypoint square flown at 10 m above home.
SQUARE_NE_M = ((15.0, 0.0), (15.0, 15.0), (0.0, 15.0), (0.0, 0.0))
ALTITUDE_M = 10.0
SPEED_MPS = 3.0
_EARTH_R_M = 6_378_137.0


def log(text: str) -> None:
    print(f"mission: {text}", flush=True)


def offset(lat_deg: float, lon_deg: float, north_m: float, east_m: float) -> tuple[float, float]:
    """A point north_m/east_m from (lat, lon): a flat-earth step, good to centimetres over 100 m."""
    dlat = math.degrees(north_m / _EARTH_R_M)
    dlon = math.degrees(east_m / (_EARTH_R_M * math.cos(math.radians(lat_deg))))
    return lat_deg + dlat, lon_deg + dlon


def mission_item(lat: float, lon: float) -> MissionItem:
    # The 3.17 classic MissionItem takes every field positionally.
    return MissionItem(lat, lon, ALTITUDE_M, SPEED_MPS, True, float("nan"), float("nan"),
                       MissionItem.CameraAction.NONE, float("nan"), float("nan"), float("nan"),
                       float("nan"), float("nan"), MissionItem.VehicleAction.NONE)


async def wait_for(aiter, predicate, what: str):
    async for value in aiter:
        if predicate(value):
            return value
    raise RuntimeError(f"stream ended before {what}")


def check_grpc_port_free(port: int) -> None:
    """Refuse a gRPC port another mavsdk_server listens on: gRPC binds with SO_REUSEPORT, so a
    second server would start silently and this script's calls could fly someone else's vehicle."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            raise RuntimeError(f"gRPC port {port} is in use (another mavsdk_server?): "
                               f"pass a free --grpc-port ({error.strerror})") from None


async def run(url: str, grpc_port: int) -> None:
    check_grpc_port_free(grpc_port)
    drone = System(port=grpc_port)
    try:
        await fly(drone, url)
    finally:
        # mavsdk 3.x has no public close; without this a failed run never exits (the server's log
        # thread is not a daemon while a traceback still holds the System).
        drone._stop_mavsdk_server()


async def fly(drone: System, url: str) -> None:
    await drone.connect(system_address=url)
    log(f"connecting to {url}")
    await wait_for(drone.core.connection_state(), lambda s: s.is_connected, "connection")
    log("connected")
    await wait_for(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok,
                   "health OK")
    log("health OK: global position and home")
    home = await wait_for(drone.telemetry.home(), lambda h: True, "home")
    takeoff_alt = await drone.param.get_param_float("MIS_TAKEOFF_ALT")
    log(f"home {home.latitude_deg:.7f} {home.longitude_deg:.7f} {home.absolute_altitude_m:.2f} m; "
        f"MIS_TAKEOFF_ALT {takeoff_alt:.1f} m")

    await drone.action.arm()
    log("armed")
    await drone.action.takeoff()
    log("taking off")
    await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > takeoff_alt - 0.5,
                   "takeoff altitude")
    log(f"at takeoff altitude ({takeoff_alt:.1f} m)")

    items = [mission_item(*offset(home.latitude_deg, home.longitude_deg, n, e)) for n, e in SQUARE_NE_M]
    await drone.mission.upload_mission(MissionPlan(items))
    log(f"uploaded {len(items)} waypoints")
    await drone.mission.start_mission()
    log("mission started")
    async for progress in drone.mission.mission_progress():
        log(f"progress {progress.current}/{progress.total}")
        if progress.total > 0 and progress.current == progress.total:
            break
    finished = await drone.mission.is_mission_finished()
    log(f"mission finished: {finished}")
    if not finished:
        raise RuntimeError("mission progress complete but is_mission_finished() is False")

    await drone.action.return_to_launch()
    log("returning to launch")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    log("landed")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="udpin://127.0.0.1:14540", help="MAVSDK connection URL")
    parser.add_argument("--grpc-port", type=int, default=50051, help="port of this script's mavsdk_server")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    args = parser.parse_args()
    try:
        asyncio.run(asyncio.wait_for(run(args.url, args.grpc_port), args.timeout))
    except TimeoutError:
        log(f"FAILED: timed out after {args.timeout:g} s")
        return 1
    except Exception as exc:   # noqa: BLE001 - a script reports any failure and exits 1
        log(f"FAILED: {type(exc).__name__}: {exc}")
        return 1
    log("done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
