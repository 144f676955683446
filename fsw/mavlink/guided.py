"""Orbit and follow-me at one vehicle's MAVLink endpoint: MAV_CMD_DO_ORBIT's parameters, FOLLOW_TARGET, and
ORBIT_EXECUTION_STATUS (PX4: src/modules/mavlink/mavlink_receiver.cpp handle_message_command_int/_long and
handle_message_follow_target; streams/ORBIT_EXECUTION_STATUS.hpp, 2 Hz in mavlink_main.cpp, sent while an orbit
flies; FlightTaskOrbit::sendTelemetry fills it).

Interface:
- :func:`decode_orbit` ``(params, origin) -> OrbitRequest | str``: DO_ORBIT's seven parameters as the command
  protocol hands them (param5/param6 in degE7 for both COMMAND_INT and COMMAND_LONG; the latter is scaled by
  the caller) -> an :class:`~fsw.interface.OrbitRequest` in ENU, or the reason it is refused. NaN is "not
  given" (PX4's rule: the current orbit's value or the default); for x/y also INT32_MAX (MAVLink's "unused")
  and INT32_MIN (what MAVSDK's ``round(NaN * 1e7)`` becomes). z is the centre's altitude AMSL whatever the
  frame (PX4 reads param7 as AMSL; MAVSDK's ``absolute_altitude_m``). Param4 (orbits) is ignored, as PX4 does.
  Refused: a latitude or longitude out of range, an infinite altitude, a yaw behaviour that is not a whole
  number (the flight software refuses the rest: :func:`fsw.mode.orbit.plan_orbit`).
- :class:`FollowTargetInput` ``(link)``: ``handlers()`` for FOLLOW_TARGET: a message with the POS capability
  (est_capabilities bit 0, which MAVSDK sets), a valid lat/lon and a finite alt (AMSL) becomes a
  :class:`~fsw.interface.FollowTargetFix` (ENU position; the NED velocity, converted, when all three are
  finite) for the port's ``follow_target``; otherwise it is ignored with a WARNING STATUSTEXT (at most one per
  reason per simulated second).
- :func:`send_orbit_status` ``(link, snap)``: ORBIT_EXECUTION_STATUS from the snapshot's ``orbit`` (radius
  signed, positive clockwise; frame 0 GLOBAL as PX4: x, y the centre in degE7, z its altitude AMSL).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from fsw.interface import FollowTargetFix, OrbitRequest
from fsw.mavlink.geo import GeoOrigin, enu_to_lla, lla_to_enu, ned_to_enu
from fsw.mavlink.link import Link, SpacedWarnings, VehicleSnapshot

INT32_MAX, INT32_MIN = 2**31 - 1, -(2**31)
POS_CAPABILITY = 1
FRAME_GLOBAL = 0


def _given(v: float) -> float | None:
    return None if math.isnan(v) else float(v)


def _centre_given(lat_e7: float, lon_e7: float) -> bool:
    unused = (INT32_MAX, INT32_MIN)
    return not (math.isnan(lat_e7) or math.isnan(lon_e7) or lat_e7 in unused or lon_e7 in unused)


def decode_orbit(p: tuple[float, ...], origin: GeoOrigin) -> OrbitRequest | str:
    """DO_ORBIT (param1 radius m, signed; param2 velocity m/s; param3 ORBIT_YAW_BEHAVIOUR; param4 orbits, ignored;
    x/y the centre in degE7; z its altitude AMSL m) -> the request in ENU, or why it is refused."""
    radius, velocity, yaw_f, _orbits, lat_e7, lon_e7, alt = p
    yaw = None
    if not math.isnan(yaw_f):
        yaw = int(yaw_f) if math.isfinite(yaw_f) and yaw_f == int(yaw_f) else -1
    centre_xy = None
    lat, lon = origin.lat_deg, origin.lon_deg
    if _centre_given(lat_e7, lon_e7):
        lat, lon = lat_e7 * 1e-7, lon_e7 * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return f"centre latitude {lat:g} / longitude {lon:g} out of range"
        east, north, _ = lla_to_enu(origin, lat, lon, origin.alt_m)
        centre_xy = (east, north)
    up = None
    if not math.isnan(alt):
        if not math.isfinite(alt):
            return "the centre's altitude is not finite"
        up = lla_to_enu(origin, lat, lon, float(alt))[2]
    return OrbitRequest(_given(radius), _given(velocity), yaw, centre_xy, up)


def send_orbit_status(link: Link, snap: VehicleSnapshot) -> None:
    """ORBIT_EXECUTION_STATUS while orbiting (nothing otherwise)."""
    orbit = snap.orbit
    if orbit is None:
        return
    lat, lon, alt = enu_to_lla(link.origin, *orbit.centre_m)
    link.mav.orbit_execution_status_send(int(round(snap.t_s * 1e6)), orbit.radius_m, FRAME_GLOBAL,
                                         int(round(lat * 1e7)), int(round(lon * 1e7)), alt)


class FollowTargetInput:
    """FOLLOW_TARGET of one endpoint; see the module docstring."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self._warnings = SpacedWarnings(link)
        self.accepted = 0
        self.refused = 0

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"FOLLOW_TARGET": self._on_follow_target}

    def _on_follow_target(self, msg: Any) -> None:
        fix = self._decode(msg)
        if isinstance(fix, str):
            self.refused += 1
            self._warnings.warn(f"FOLLOW_TARGET ignored: {fix}")
            return
        self.accepted += 1
        self.link.port.follow_target(fix)

    def _decode(self, msg: Any) -> FollowTargetFix | str:
        if not msg.est_capabilities & POS_CAPABILITY:
            return "no position (est_capabilities bit 0 clear)"
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, float(msg.alt)
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            return f"lat {msg.lat} / lon {msg.lon} out of range"
        if not math.isfinite(alt):
            return "alt is not finite"
        vel = tuple(float(v) for v in msg.vel)
        return FollowTargetFix(lla_to_enu(self.link.origin, lat, lon, alt),
                               ned_to_enu(vel) if all(map(math.isfinite, vel)) else None)

