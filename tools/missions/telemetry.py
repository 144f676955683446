#!/usr/bin/env python3
"""A MAVSDK-Python telemetry script: awaits every stream of MAVSDK 3.x's telemetry plugin that PX4 streams.

Usage (with ``fsil serve scenarios/mission_single.toml`` running, or PX4 SITL)::

    python tools/missions/telemetry.py [--url udpin://127.0.0.1:14540] [--grpc-port 50051] [--timeout 120]
                                       [--stream-timeout 10] [--window 1.5] [--speed 1]

First it sets the rate of several streams with ``set_rate_*`` (SET_MESSAGE_INTERVAL: :data:`SET_RATES_HZ`,
including SCALED_IMU and RAW_IMU, which PX4 keeps off until asked). Then it subscribes to every stream of
:data:`STREAMS` at once and, for each, waits up to ``--stream-timeout`` wall seconds for its first value,
checks that value (a physical fact: a unit quaternion, gravity in the accelerometer, the position near home,
...) and counts its values over ``--window`` wall seconds. One line per stream: the checked value and its
rate — in the vehicle's own time, from the message's timestamp, for the streams that carry one (and, for the
rates set, checked within RATE_TOLERANCE of the rate asked), else the wall rate times ``--speed`` (the pace of
``fsil serve --speed``). Exits 1 naming every stream that is missing, fails its check or misses its rate;
0 when all are there. Not awaited, as not streamed by PX4 on its MAVSDK link or not simulated:
distance_sensor (no range finder), wind, rc_status (no RC receiver: the sticks come over MAVLink),
ground_truth, actuator_control_target, unix_epoch_time (no UTC source: SYSTEM_TIME's time_unix_usec is 0).
"""
from __future__ import annotations

import argparse
import asyncio
import math
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable

from offboard_common import check_grpc_port_free, wait_for

from mavsdk import System

RATE_TOLERANCE = 0.25          # a set rate is met within ±25 % (measured on the vehicle's timestamps)
# set_rate_* name -> Hz asked for (PX4's defaults: imu 50, odometry 30, attitude_quaternion 50; the IMU pair off)
SET_RATES_HZ = {"imu": 10.0, "odometry": 10.0, "attitude_quaternion": 25.0, "scaled_imu": 20.0, "raw_imu": 5.0}


@dataclass(frozen=True)
class Stream:
    """One telemetry stream: its check (value -> (ok, what it shows)) and, if its values carry the vehicle's
    time, how to read it (value -> microseconds)."""

    name: str
    check: Callable[[Any], tuple[bool, str]]
    timestamp_us: Callable[[Any], float] | None = None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _norm(*values: float) -> float:
    return math.sqrt(sum(v * v for v in values))


def _quaternion(q) -> tuple[bool, str]:
    n = _norm(q.w, q.x, q.y, q.z)
    return abs(n - 1.0) < 1e-3, f"|q| = {n:.4f}"


def _accel(imu, unit_g: float) -> tuple[bool, str]:
    a = imu.acceleration_frd
    n = _norm(a.forward_m_s2, a.right_m_s2, a.down_m_s2)
    return 0.5 * unit_g < n < 1.5 * unit_g, f"|specific force| = {n:.1f} (gravity {unit_g:g})"


def _near_home(lat: float, lon: float) -> tuple[bool, str]:
    return abs(lat) <= 90 and abs(lon) <= 180 and (lat, lon) != (0.0, 0.0), f"lat {lat:.6f} lon {lon:.6f}"


def _streams() -> list[Stream]:
    g = 9.80665
    return [
        Stream("position", lambda p: _near_home(p.latitude_deg, p.longitude_deg)),
        Stream("home", lambda h: _near_home(h.latitude_deg, h.longitude_deg)),
        Stream("in_air", lambda v: (isinstance(v, bool), f"in_air {v}")),
        Stream("landed_state", lambda s: (s.name != "UNKNOWN", s.name)),
        Stream("armed", lambda v: (isinstance(v, bool), f"armed {v}")),
        Stream("flight_mode", lambda m: (m.name != "UNKNOWN", m.name)),
        Stream("health", lambda h: (h.is_global_position_ok and h.is_home_position_ok, "global position and home OK")),
        Stream("health_all_ok", lambda v: (isinstance(v, bool), f"all ok {v}")),
        Stream("vtol_state", lambda v: (v.name in ("UNDEFINED", "MC"), v.name)),
        Stream("attitude_quaternion", _quaternion, lambda q: q.timestamp_us),
        Stream("attitude_euler", lambda e: (_finite(e.roll_deg, e.pitch_deg, e.yaw_deg)
                                            and abs(e.roll_deg) < 90 and abs(e.pitch_deg) < 90,
                                            f"roll {e.roll_deg:.1f}° pitch {e.pitch_deg:.1f}° "
                                            f"yaw {e.yaw_deg:.1f}°")),
        Stream("attitude_angular_velocity_body",
               lambda w: (_finite(w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s),
                          f"{_norm(w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s):.3f} rad/s")),
        Stream("velocity_ned", lambda v: (_norm(v.north_m_s, v.east_m_s, v.down_m_s) < 50,
                                          f"{_norm(v.north_m_s, v.east_m_s, v.down_m_s):.2f} m/s")),
        Stream("position_velocity_ned", lambda pv: (_finite(pv.position.north_m, pv.position.down_m)
                                                    and _norm(pv.position.north_m, pv.position.east_m) < 1000,
                                                    f"NED ({pv.position.north_m:.1f}, {pv.position.east_m:.1f}, "
                                                    f"{pv.position.down_m:.1f}) m")),
        Stream("odometry", lambda o: _quaternion(o.q), lambda o: o.time_usec),
        Stream("gps_info", lambda i: (i.num_satellites > 0 and i.fix_type.name in ("FIX_3D", "FIX_DGPS", "RTK_FLOAT",
                                                                                  "RTK_FIXED"),
                                      f"{i.fix_type.name}, {i.num_satellites} satellites")),
        Stream("raw_gps", lambda r: (r.horizontal_uncertainty_m > 0 and _finite(r.horizontal_uncertainty_m),
                                     f"h_acc {r.horizontal_uncertainty_m:.2f} m, "
                                     f"v_acc {r.vertical_uncertainty_m:.2f} m"),
               lambda r: r.timestamp_us),
        Stream("battery", lambda b: (b.voltage_v > 0 and 0 <= b.remaining_percent <= 100,
                                     f"{b.voltage_v:.2f} V, {b.remaining_percent:.0f} %")),
        Stream("imu", lambda i: _accel(i, g), lambda i: i.timestamp_us),
        # MAVSDK scales SCALED_IMU's milli-g to m/s² but passes RAW_IMU's integers on as they are (milli-g here)
        Stream("scaled_imu", lambda i: _accel(i, g), lambda i: i.timestamp_us),
        Stream("raw_imu", lambda i: _accel(i, 1000.0), lambda i: i.timestamp_us),
        Stream("fixedwing_metrics", lambda f: (f.groundspeed_m_s >= 0 and 0 <= f.throttle_percentage <= 100,
                                               f"ground speed {f.groundspeed_m_s:.1f} m/s, throttle "
                                               f"{f.throttle_percentage:.0f} %")),
        Stream("actuator_output_status", lambda a: (a.active in (0, 4), f"{a.active} active outputs")),
        # AMSL minus local is the local origin's altitude: somewhere between the Dead Sea and Everest
        Stream("altitude", lambda a: (_finite(a.altitude_amsl_m, a.altitude_local_m)
                                      and -500.0 < a.altitude_amsl_m - a.altitude_local_m < 9000.0,
                                      f"AMSL {a.altitude_amsl_m:.1f} m, relative {a.altitude_relative_m:.1f} m")),
        Stream("heading", lambda h: (0.0 <= h.heading_deg < 360.0, f"{h.heading_deg:.0f}°")),
        Stream("scaled_pressure", lambda p: (800.0 < p.absolute_pressure_hpa < 1100.0,
                                             f"{p.absolute_pressure_hpa:.1f} hPa, {p.temperature_deg:.1f} °C"),
               lambda p: p.timestamp_us),
    ]


async def measure(drone: System, stream: Stream, args, lines: list[str], failures: list[str]) -> None:
    """Await the stream's first value, check it, count values over the window; one line of the result."""
    subscription = getattr(drone.telemetry, stream.name)()
    try:
        first = await asyncio.wait_for(subscription.__anext__(), args.stream_timeout)
    except TimeoutError:
        failures.append(f"{stream.name}: missing (nothing in {args.stream_timeout:g} s)")
        return
    ok, shown = stream.check(first)
    values, start = [first], time.monotonic()
    deadline = start + args.window
    while time.monotonic() < deadline:
        try:
            values.append(await asyncio.wait_for(subscription.__anext__(), deadline - time.monotonic()))
        except TimeoutError:
            break
    await subscription.aclose()
    rate, where = _rate(stream, values, time.monotonic() - start, args.speed)
    asked = SET_RATES_HZ.get(stream.name)
    rate_ok = asked is None or stream.timestamp_us is None or abs(rate - asked) <= RATE_TOLERANCE * asked
    line = f"{stream.name}: {shown}; {rate:.1f} Hz ({where})" + (f", set to {asked:g} Hz" if asked else "")
    lines.append(line)
    if not ok:
        failures.append(f"{stream.name}: check failed: {shown}")
    if not rate_ok:
        failures.append(f"{stream.name}: {rate:.1f} Hz, asked for {asked:g} Hz")


def _rate(stream: Stream, values: list, wall_s: float, speed: float) -> tuple[float, str]:
    if stream.timestamp_us is not None and len(values) >= 3:
        stamps = [stream.timestamp_us(v) for v in values]
        span_s = (stamps[-1] - stamps[0]) * 1e-6
        if span_s > 0:
            return (len(values) - 1) / span_s, "vehicle time"
    return (len(values) / wall_s * speed if wall_s > 0 else 0.0), f"wall x {speed:g}"


async def run(args) -> int:
    check_grpc_port_free(args.grpc_port)
    drone = System(port=args.grpc_port)
    try:
        await drone.connect(system_address=args.url)
        await wait_for(drone.core.connection_state(), lambda s: s.is_connected, "connection")
        print("telemetry: connected", flush=True)
        for name, hz in SET_RATES_HZ.items():
            await getattr(drone.telemetry, f"set_rate_{name}")(hz)
            print(f"telemetry: set_rate_{name}({hz:g}) accepted", flush=True)
        lines: list[str] = []
        failures: list[str] = []
        await asyncio.gather(*(measure(drone, s, args, lines, failures) for s in _streams()))
        for line in sorted(lines):
            print(f"telemetry: {line}", flush=True)
        for failure in sorted(failures):
            print(f"telemetry: FAILED {failure}", flush=True)
        print(f"telemetry: {len(lines)} of {len(_streams())} streams", flush=True)
        return 1 if failures else 0
    finally:
        drone._stop_mavsdk_server()    # mavsdk 3.x has no public close (see failure_injection.py)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="udpin://127.0.0.1:14540", help="MAVSDK connection URL")
    parser.add_argument("--grpc-port", type=int, default=50051, help="port of this script's mavsdk_server")
    parser.add_argument("--timeout", type=float, default=120.0, help="give up after this many wall seconds")
    parser.add_argument("--stream-timeout", type=float, default=10.0, help="wall seconds to wait for a stream")
    parser.add_argument("--window", type=float, default=1.5, help="wall seconds over which each rate is counted")
    parser.add_argument("--speed", type=float, default=1.0, help="the vehicle's pace (fsil serve --speed)")
    args = parser.parse_args()
    try:
        code = asyncio.run(asyncio.wait_for(run(args), args.timeout))
    except TimeoutError:
        print(f"telemetry: FAILED: timed out after {args.timeout:g} s", flush=True)
        return 1
    except Exception as exc:   # noqa: BLE001 - a script reports any failure and exits 1
        print(f"telemetry: FAILED: {type(exc).__name__}: {exc}", flush=True)
        return 1
    print("telemetry: done" if code == 0 else "telemetry: some streams failed", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
