"""What the offboard scripts (and orbit.py, follow_me.py) share: the session, the arm-and-start of PX4's offboard examples, waits on the
vehicle's own telemetry, and the landing at the end. MAVSDK-Python classic API (``mavsdk>=3.17,<4``) and the
standard library only; nothing from fsil.

- :func:`main` ``(name, body, description, add_arguments=None)``: argument parsing (``--url``, ``--grpc-port``,
  ``--timeout``, and a script's own through ``add_arguments(parser)``, whose parsed ``args`` then reach
  ``body(drone, log, args)``), one mavsdk_server and System for ``body(drone, log)``, exit status 0 (done) or 1
  (a failure or the wall time-out); every step printed as ``<name>: <text>``.
- :func:`start_offboard` ``(drone, log, initial)``: arm, send the first set-point (``initial``: a coroutine
  function of the drone, e.g. ``lambda d: d.offboard.set_position_ned(...)``) and start offboard, as
  MAVSDK's examples do (PX4 refuses the switch until a set-point streams).
- :func:`await_ned` ``(drone, predicate, what, samples=1)``: wait for ``samples`` consecutive
  ``position_velocity_ned()`` readings that satisfy ``predicate`` (a hold over that many readings: the
  vehicle streams LOCAL_POSITION_NED at 30 Hz of its own time, so 30 readings are about a second of flight
  whatever the pace).
- :func:`land_and_disarm` ``(drone, log)``: offboard.stop() (PX4: HOLD), land, wait on the ground, disarmed.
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


async def wait_for(aiter, predicate, what: str):
    async for value in aiter:
        if predicate(value):
            return value
    raise RuntimeError(f"stream ended before {what}")


def check_grpc_port_free(port: int) -> None:
    """Refuse a gRPC port another mavsdk_server listens on: gRPC binds with SO_REUSEPORT, so a second
    server would start silently and this script's calls could fly someone else's vehicle."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", port))
        except OSError as error:
            raise RuntimeError(f"gRPC port {port} is in use (another mavsdk_server?): "
                               f"pass a free --grpc-port ({error.strerror})") from None


def distance(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return math.dist(a, b)


def ned(pv) -> tuple[float, float, float]:
    p = pv.position
    return p.north_m, p.east_m, p.down_m


def ned_velocity(pv) -> tuple[float, float, float]:
    v = pv.velocity
    return v.north_m_s, v.east_m_s, v.down_m_s


async def await_ned(drone: System, predicate, what: str, samples: int = 1):
    """The last of ``samples`` consecutive position_velocity_ned() readings satisfying ``predicate``."""
    run = 0
    async for pv in drone.telemetry.position_velocity_ned():
        run = run + 1 if predicate(pv) else 0
        if run >= samples:
            return pv
    raise RuntimeError(f"stream ended before {what}")


async def start_offboard(drone: System, log, initial) -> None:
    from mavsdk.offboard import OffboardError
    await drone.action.arm()
    log("armed")
    await initial(drone)
    log("initial set-point sent")
    try:
        await drone.offboard.start()
    except OffboardError as error:
        raise RuntimeError(f"offboard start refused: {error._result.result}") from None
    await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "OFFBOARD", "flight mode OFFBOARD")
    log("offboard started: flight mode OFFBOARD")


async def land_and_disarm(drone: System, log) -> None:
    await drone.offboard.stop()
    log("offboard stopped (hold)")
    await drone.action.land()
    log("landing")
    await wait_for(drone.telemetry.in_air(), lambda in_air: not in_air, "landing")
    log("landed")
    await wait_for(drone.telemetry.armed(), lambda armed: not armed, "disarm")
    log("disarmed")


async def session(url: str, grpc_port: int, body, log) -> None:
    check_grpc_port_free(grpc_port)
    drone = System(port=grpc_port)
    try:
        await drone.connect(system_address=url)
        await wait_for(drone.core.connection_state(), lambda s: s.is_connected, "connection")
        log("connected")
        await wait_for(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok,
                       "health OK")
        log("health OK")
        await body(drone, log)
    finally:
        drone._stop_mavsdk_server()    # mavsdk 3.x has no public close (see failure_injection.py)


def main(name: str, body, description: str, add_arguments=None) -> int:
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--url", default="udpin://127.0.0.1:14540", help="MAVSDK connection URL")
    parser.add_argument("--grpc-port", type=int, default=50051, help="port of this script's mavsdk_server")
    parser.add_argument("--timeout", type=float, default=300.0, help="give up after this many wall seconds")
    if add_arguments is not None:
        add_arguments(parser)
    args = parser.parse_args()
    if add_arguments is not None:
        body = (lambda fly: lambda drone, log: fly(drone, log, args))(body)

    def log(text: str) -> None:
        print(f"{name}: {text}", flush=True)

    try:
        asyncio.run(asyncio.wait_for(session(args.url, args.grpc_port, body, log), args.timeout))
    except TimeoutError:
        log(f"FAILED: timed out after {args.timeout:g} s")
        return 1
    except Exception as exc:   # noqa: BLE001 - a script reports any failure and exits 1
        log(f"FAILED: {type(exc).__name__}: {exc}")
        return 1
    log("done")
    return 0


if __name__ == "__main__":
    sys.exit("offboard_common is imported by the offboard_*.py scripts; run one of them")
