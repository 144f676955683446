"""ENU <-> WGS-84 at the MAVLink edge only.

Interface:
- :class:`GeoOrigin` (lat_deg, lon_deg, alt_m): the home point; ENU origin at it.
- :func:`enu_to_lla` (origin, east_m, north_m, up_m) -> (lat_deg, lon_deg, alt_m)
- :func:`lla_to_enu` (origin, lat_deg, lon_deg, alt_m) -> (east_m, north_m, up_m)
- :func:`enu_to_ned` (vector) -> (north, east, down), for velocities (any unit).
- :func:`ned_to_enu` (vector, any component None) -> (east, north, up); :func:`frd_to_flu` (forward,
  right, down) -> (forward, left, up); :func:`yaw_ned_to_enu` (rad from north, clockwise) -> rad from
  east, counter-clockwise, in (−π, π]. Offboard set-points arrive in NED and leave the edge in ENU.

The local frame is the tangent plane at the origin of the WGS-84 ellipsoid
(geodetic -> ECEF -> rotate into ENU), exact in both directions; altitudes are
heights above the ellipsoid (treated as AMSL: there is no geoid model here).
Note the tangent plane leaves the curved surface: 5 km from the origin a point at
constant altitude sits about 2 m below the plane (up_m ~ -d^2 / 2R).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A_M = 6378137.0                      # semi-major axis
WGS84_F = 1.0 / 298.257223563              # flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)       # first eccentricity squared

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """The ENU origin: geodetic latitude, longitude (degrees) and ellipsoidal height (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float


def lla_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    """Geodetic (deg, deg, m) -> Earth-centred Earth-fixed (m)."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sin_lat = math.sin(lat)
    n_m = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return ((n_m + alt_m) * math.cos(lat) * math.cos(lon),
            (n_m + alt_m) * math.cos(lat) * math.sin(lon),
            (n_m * (1.0 - WGS84_E2) + alt_m) * sin_lat)


def ecef_to_lla(x_m: float, y_m: float, z_m: float) -> Vec3:
    """ECEF (m) -> geodetic (deg, deg, m), by fixed-point iteration on latitude
    (converges to below a micrometre in a few steps away from the poles)."""
    p_m = math.hypot(x_m, y_m)
    lon = math.atan2(y_m, x_m)
    lat = math.atan2(z_m, p_m * (1.0 - WGS84_E2))
    alt_m = 0.0
    for _ in range(8):
        sin_lat = math.sin(lat)
        n_m = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        alt_m = p_m / math.cos(lat) - n_m
        lat = math.atan2(z_m, p_m * (1.0 - WGS84_E2 * n_m / (n_m + alt_m)))
    return math.degrees(lat), math.degrees(lon), alt_m


def _enu_axes(origin: GeoOrigin) -> tuple[Vec3, Vec3, Vec3]:
    """Unit vectors east, north, up of the tangent plane, in ECEF."""
    lat, lon = math.radians(origin.lat_deg), math.radians(origin.lon_deg)
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return (-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl)


def lla_to_enu(origin: GeoOrigin, lat_deg: float, lon_deg: float, alt_m: float) -> Vec3:
    """Geodetic point -> ENU metres about ``origin``."""
    x0, y0, z0 = lla_to_ecef(origin.lat_deg, origin.lon_deg, origin.alt_m)
    x, y, z = lla_to_ecef(lat_deg, lon_deg, alt_m)
    d = (x - x0, y - y0, z - z0)
    return tuple(sum(a * b for a, b in zip(axis, d)) for axis in _enu_axes(origin))  # type: ignore[return-value]


def enu_to_lla(origin: GeoOrigin, east_m: float, north_m: float, up_m: float) -> Vec3:
    """ENU metres about ``origin`` -> geodetic (deg, deg, m)."""
    e, n, u = _enu_axes(origin)
    x0, y0, z0 = lla_to_ecef(origin.lat_deg, origin.lon_deg, origin.alt_m)
    return ecef_to_lla(x0 + east_m * e[0] + north_m * n[0] + up_m * u[0],
                       y0 + east_m * e[1] + north_m * n[1] + up_m * u[1],
                       z0 + east_m * e[2] + north_m * n[2] + up_m * u[2])


def enu_to_ned(vec_enu: Vec3) -> Vec3:
    """An ENU vector (e.g. velocity, m/s) -> NED (north, east, down), same unit."""
    east, north, up = vec_enu
    return north, east, -up


def _neg(x: float | None) -> float | None:
    return None if x is None else -x


def ned_to_enu(vec_ned: tuple) -> tuple:
    """A NED vector (north, east, down; a component may be None: not given) -> ENU, same unit."""
    north, east, down = vec_ned
    return east, north, _neg(down)


def frd_to_flu(vec_frd: tuple) -> tuple:
    """A body-frame vector (forward, right, down; components may be None) -> (forward, left, up)."""
    forward, right, down = vec_frd
    return forward, _neg(right), _neg(down)


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """MAVLink's yaw (from north, clockwise) -> fsw's (from east, counter-clockwise), in (−π, π]."""
    return -math.remainder(yaw_ned_rad - math.pi / 2, 2.0 * math.pi)
