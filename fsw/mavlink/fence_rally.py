"""The geofence (mission_type FENCE, 1) and rally points (mission_type RALLY, 2) of the mission protocol:
their items checked, stored and turned into ENU for the flight software.

PX4 references: src/modules/mavlink/mavlink_mission.cpp (``parse_mavlink_mission_item``: the fence and rally
commands, vertex_count = param1, circle_radius = param1) and src/modules/navigator/geofence.cpp
(``_updateFence``: consecutive vertices form a polygon; a FENCE_RETURN_POINT is stored and not used);
MAVSDK's geofence plugin (``upload_geofence``: one polygon's vertices in order, each with param1 = the
vertex count; a circle's param1 its radius) and mission_raw (``upload_rally_points``,
``import_qgroundcontrol_mission``: NAV_RALLY_POINT items).

The transfer itself (MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT, MISSION_ACK, download, clear) is
:class:`fsw.mavlink.mission.MissionProtocol`'s, the same for every mission_type; this module is the two
stores it hands the items to (the :class:`~fsw.mavlink.mission.ItemStore` protocol):

- :class:`FenceItems` (``link``): MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION 5001 / _EXCLUSION 5002 (param1 the
  polygon's vertex count, 3..255, its vertices consecutive, in order), MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION 5003
  / _EXCLUSION 5004 (param1 the radius, m, > 0) and MAV_CMD_NAV_FENCE_RETURN_POINT 5000 (accepted and
  downloaded, not used: PX4's geofence skips it too). The accepted fence reaches the port as
  :class:`~fsw.interface.FenceZone` s (``VehiclePort.set_geofence``); the breach check is the flight
  software's (:mod:`fsw.fdir.geofence`). Stricter than PX4: a polygon without area or whose edges cross is
  refused (MAV_MISSION_ERROR), since the breach distance needs a simple polygon.
- :class:`RallyItems` (``link``): MAV_CMD_NAV_RALLY_POINT 5100 items, reaching the port as ENU points
  (``VehiclePort.set_rally``), where the return chooses among them by RTL_TYPE (:mod:`fsw.guidance.rally`).

Frames: GLOBAL / GLOBAL_INT (z AMSL) and GLOBAL_RELATIVE_ALT(_INT) (z above home); a fence's altitudes are
ignored (its zones are horizontal). Latitude and longitude in degE7, converted to ENU at this edge only
(:mod:`fsw.mavlink.geo`). A bad item refuses the whole upload with its MAV_MISSION_RESULT (UNSUPPORTED
for another command, UNSUPPORTED_FRAME, INVALID_PARAM1 for a vertex count or radius, INVALID_PARAM5/6/7
for latitude, longitude, altitude) and a STATUSTEXT naming why; what was stored before stays.
"""
from __future__ import annotations

import math

from fsw.fdir.geofence import MAX_VERTICES, zone_error
from fsw.interface import FenceZone
from fsw.mavlink.geo import lla_to_enu
from fsw.mavlink.link import Link, Vec3
from fsw.mavlink.mission import (FRAME_GLOBAL_ABS, FRAME_GLOBAL_REL, MISSION_ERROR, MISSION_INVALID_PARAM1,
                                 MISSION_INVALID_PARAM5, MISSION_INVALID_PARAM6, MISSION_INVALID_PARAM7,
                                 MISSION_TYPE_FENCE, MISSION_TYPE_RALLY, MISSION_UNSUPPORTED,
                                 MISSION_UNSUPPORTED_FRAME, MissionItem)

FENCE_RETURN_POINT, FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION = 5000, 5001, 5002
FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION, RALLY_POINT = 5003, 5004, 5100
POLYGON_COMMANDS = frozenset({FENCE_POLYGON_INCLUSION, FENCE_POLYGON_EXCLUSION})
CIRCLE_COMMANDS = frozenset({FENCE_CIRCLE_INCLUSION, FENCE_CIRCLE_EXCLUSION})
FENCE_COMMANDS = POLYGON_COMMANDS | CIRCLE_COMMANDS | {FENCE_RETURN_POINT}
INCLUSION_COMMANDS = frozenset({FENCE_POLYGON_INCLUSION, FENCE_CIRCLE_INCLUSION})
FRAMES = FRAME_GLOBAL_ABS | FRAME_GLOBAL_REL


def _position_error(item: MissionItem, what: str) -> tuple[int, str] | None:
    """Frame, latitude and longitude (and a finite altitude) of a positioned item."""
    if item.frame not in FRAMES:
        return MISSION_UNSUPPORTED_FRAME, f"{what}: frame {item.frame} (use GLOBAL(_INT) or GLOBAL_RELATIVE_ALT(_INT))"
    if not -900_000_000 <= item.x <= 900_000_000:
        return MISSION_INVALID_PARAM5, f"{what}: latitude {item.x * 1e-7:g} deg out of range"
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return MISSION_INVALID_PARAM6, f"{what}: longitude {item.y * 1e-7:g} deg out of range"
    if not math.isfinite(item.z):
        return MISSION_INVALID_PARAM7, f"{what}: altitude is not finite"
    return None


def _enu(link: Link, item: MissionItem) -> Vec3:
    alt_m = item.z + link.origin.alt_m if item.frame in FRAME_GLOBAL_REL else item.z
    return lla_to_enu(link.origin, item.x * 1e-7, item.y * 1e-7, alt_m)


def _refusal(code: int, seq: int, kind: str, reason: str) -> tuple[int, str]:
    return code, f"{kind} item {seq} rejected: {reason} (error {code})"


class FenceItems:
    """mission_type FENCE: the geofence's items; see the module docstring."""

    mission_type = MISSION_TYPE_FENCE

    def __init__(self, link: Link) -> None:
        self.link = link
        self.items: tuple[MissionItem, ...] = ()

    def item_error(self, item: MissionItem) -> tuple[int, str] | None:
        if item.command not in FENCE_COMMANDS:
            return _refusal(MISSION_UNSUPPORTED, item.seq, "Fence", f"command {item.command} is not a fence item")
        error = _position_error(item, f"command {item.command}")
        if error is not None:
            return _refusal(error[0], item.seq, "Fence", error[1])
        p1 = item.params[0]
        if item.command in POLYGON_COMMANDS and not (math.isfinite(p1) and p1 == round(p1)
                                                     and 3 <= p1 <= MAX_VERTICES):
            return _refusal(MISSION_INVALID_PARAM1, item.seq, "Fence",
                            f"polygon vertex count {p1:g} is not a whole number from 3 to {MAX_VERTICES}")
        if item.command in CIRCLE_COMMANDS and not (math.isfinite(p1) and p1 > 0.0):
            return _refusal(MISSION_INVALID_PARAM1, item.seq, "Fence", f"circle radius {p1:g} m is not positive")
        return None

    def list_error(self, items: tuple[MissionItem, ...]) -> tuple[int, str] | None:
        zones, error = self._zones(items)
        return error

    def commit(self, items: tuple[MissionItem, ...]) -> None:
        zones, _ = self._zones(items)
        self.items = items
        self.link.port.set_geofence(zones)

    def _zones(self, items: tuple[MissionItem, ...]) -> tuple[tuple[FenceZone, ...], tuple[int, str] | None]:
        """The zones the items make, or the refusal of the first polygon that is not well formed."""
        zones: list[FenceZone] = []
        i = 0
        while i < len(items):
            item = items[i]
            if item.command in CIRCLE_COMMANDS:
                x, y, _ = _enu(self.link, item)
                zones.append(FenceZone("circle", item.command in INCLUSION_COMMANDS, center_m=(x, y),
                                       radius_m=float(item.params[0])))
                i += 1
                continue
            if item.command not in POLYGON_COMMANDS:       # the return point: kept, not a zone
                i += 1
                continue
            count = round(item.params[0])
            group = items[i:i + count]
            if len(group) < count or any(g.command != item.command or round(g.params[0]) != count for g in group):
                return (), _refusal(MISSION_INVALID_PARAM1, item.seq, "Fence",
                                    f"polygon of {count} vertices, but only {_run(items, i)} consecutive items "
                                    "of its command and vertex count")
            zone = FenceZone("polygon", item.command in INCLUSION_COMMANDS,
                             vertices_m=tuple(_enu(self.link, g)[:2] for g in group))
            reason = zone_error(zone)
            if reason is not None:
                return (), _refusal(MISSION_ERROR, item.seq, "Fence", reason)
            zones.append(zone)
            i += count
        return tuple(zones), None


def _run(items: tuple[MissionItem, ...], start: int) -> int:
    """How many items from ``start`` share its command and vertex count."""
    first = items[start]
    n = 0
    while (start + n < len(items) and items[start + n].command == first.command
           and items[start + n].params[0] == first.params[0]):
        n += 1
    return n


class RallyItems:
    """mission_type RALLY: the rally points; see the module docstring."""

    mission_type = MISSION_TYPE_RALLY

    def __init__(self, link: Link) -> None:
        self.link = link
        self.items: tuple[MissionItem, ...] = ()

    def item_error(self, item: MissionItem) -> tuple[int, str] | None:
        if item.command != RALLY_POINT:
            return _refusal(MISSION_UNSUPPORTED, item.seq, "Rally",
                            f"command {item.command} is not NAV_RALLY_POINT ({RALLY_POINT})")
        error = _position_error(item, "rally point")
        return None if error is None else _refusal(error[0], item.seq, "Rally", error[1])

    def list_error(self, items: tuple[MissionItem, ...]) -> tuple[int, str] | None:
        return None

    def commit(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items
        self.link.port.set_rally(tuple(_enu(self.link, item) for item in items))
