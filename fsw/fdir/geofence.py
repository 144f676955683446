"""The uploaded geofence (PX4's polygon and circle fence), in ENU metres, and how far outside it a point is.

PX4 reference: src/modules/navigator/geofence.cpp (``Geofence::isInsidePolygonOrCircle``; the polygons and
circles a ground station uploads with mission_type FENCE). PX4's rule, kept here: a point breaks the fence
when there is at least one inclusion zone and it is inside none of them, or when it is inside any exclusion
zone; an empty fence accepts every point. The MAVLink edge (:mod:`fsw.mavlink.fence_rally`) converts the
WGS-84 vertices to ENU; nothing here knows latitudes.

Interface:

- :class:`~fsw.interface.FenceZone` (the command's plain data): ``shape`` ``"polygon"`` (``vertices_m``,
  east/north m, in order, not closed) or ``"circle"`` (``center_m``, ``radius_m``), ``inclusion``.
- :func:`zone_error` ``(zone) -> str | None``: why a zone cannot be a fence (fewer than 3 vertices, not
  finite, no area, edges that cross, a radius that is not positive), or None.
- :func:`signed_distance_m` ``(zone, xy) -> float``: the distance from the zone's boundary, negative inside,
  positive outside (m); a point on the boundary is 0 (inside, as the fence counts it).
- :func:`fence_violation_m` ``(zones, xy) -> float | None``: how far the point breaks the fence (m; > 0 a
  breach, ≤ 0 inside it by that much); None for an empty fence. It is
  max(min over inclusion zones of the signed distance, max over exclusion zones of minus it), so it is
  positive exactly when PX4's rule says the point is outside.
- :class:`GeofenceStore`: the fence in force (``zones``), replaced by ``load(zones) -> (accepted, reason)``
  (the commander's ``set_geofence``; bad zones change nothing), ``violation_m(xy)``.

The breach is a limit of FDIR's limit checker (value ``fence_violation_m`` in :mod:`fsw.fdir.limits`,
fault LIMIT_FENCE, "Geofence violation"); its answer is GF_ACTION's row in the recovery policy
(:mod:`fsw.recovery_policy`).
"""
from __future__ import annotations

import math
from collections.abc import Sequence

from fsw.interface import FenceZone

XY = tuple[float, float]
MAX_VERTICES = 255          # PX4 / MAVLink: a vertex count is carried in param1 and stored in 8 bits
FENCE_SHAPES = ("polygon", "circle")


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def polygon_area_m2(vertices: Sequence[XY]) -> float:
    """The signed (shoelace) area of a polygon, m² (positive counter-clockwise)."""
    n = len(vertices)
    return 0.5 * sum(vertices[i][0] * vertices[(i + 1) % n][1] - vertices[(i + 1) % n][0] * vertices[i][1]
                     for i in range(n))


def _cross(o: XY, a: XY, b: XY) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _segments_cross(p1: XY, p2: XY, q1: XY, q2: XY) -> bool:
    """Whether two segments properly cross (touching at an end does not count)."""
    d1, d2 = _cross(q1, q2, p1), _cross(q1, q2, p2)
    d3, d4 = _cross(p1, p2, q1), _cross(p1, p2, q2)
    return d1 * d2 < 0.0 and d3 * d4 < 0.0


def _self_intersecting(vertices: Sequence[XY]) -> bool:
    n = len(vertices)
    edges = [(vertices[i], vertices[(i + 1) % n]) for i in range(n)]
    for i in range(n):
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:       # neighbours through the closing edge
                continue
            if _segments_cross(*edges[i], *edges[j]):
                return True
    return False


def zone_error(zone: FenceZone) -> str | None:
    """Why ``zone`` cannot be a fence zone, or None when it can."""
    if zone.shape not in FENCE_SHAPES:
        return f"unknown fence shape {zone.shape!r}"
    if zone.shape == "circle":
        if not _finite(*zone.center_m):
            return "circle centre is not finite"
        if not (math.isfinite(zone.radius_m) and zone.radius_m > 0.0):
            return f"circle radius {zone.radius_m:g} m is not positive"
        return None
    vertices = zone.vertices_m
    if not 3 <= len(vertices) <= MAX_VERTICES:
        return f"a polygon needs 3 to {MAX_VERTICES} vertices, got {len(vertices)}"
    if not all(_finite(*v) for v in vertices):
        return "a polygon vertex is not finite"
    if _self_intersecting(vertices):
        return "the polygon's edges cross"
    if abs(polygon_area_m2(vertices)) < 1e-6:
        return "the polygon has no area"
    return None


def _inside_polygon(vertices: Sequence[XY], xy: XY) -> bool:
    """Even-odd ray casting (PX4's insidePolygon), toward +x."""
    x, y = xy
    inside = False
    n = len(vertices)
    for i in range(n):
        (x1, y1), (x2, y2) = vertices[i], vertices[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < (x2 - x1) * (y - y1) / (y2 - y1) + x1:
            inside = not inside
    return inside


def _segment_distance_m(a: XY, b: XY, p: XY) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    length2 = ax * ax + ay * ay
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / length2))
    return math.hypot(p[0] - (a[0] + t * ax), p[1] - (a[1] + t * ay))


def signed_distance_m(zone: FenceZone, xy: XY) -> float:
    """Distance from the zone's boundary (m): negative inside, positive outside, 0 on it."""
    if zone.shape == "circle":
        return math.hypot(xy[0] - zone.center_m[0], xy[1] - zone.center_m[1]) - zone.radius_m
    v = zone.vertices_m
    edge = min(_segment_distance_m(v[i], v[(i + 1) % len(v)], xy) for i in range(len(v)))
    return -edge if _inside_polygon(v, xy) else edge


def fence_violation_m(zones: Sequence[FenceZone], xy: XY) -> float | None:
    """How far ``xy`` breaks the fence (m, > 0 a breach), None for an empty fence; see the module docstring."""
    if not zones:
        return None
    inclusion = [signed_distance_m(z, xy) for z in zones if z.inclusion]
    exclusion = [-signed_distance_m(z, xy) for z in zones if not z.inclusion]
    terms = ([min(inclusion)] if inclusion else []) + ([max(exclusion)] if exclusion else [])
    return max(terms)


class GeofenceStore:
    """The geofence in force; see the module docstring. Empty until a ground station uploads one."""

    def __init__(self) -> None:
        self.zones: tuple[FenceZone, ...] = ()

    def load(self, zones: Sequence[FenceZone]) -> tuple[bool, str]:
        """Replace the fence (an empty one clears it); a bad zone refuses the whole fence, changing nothing."""
        for i, zone in enumerate(zones):
            error = zone_error(zone)
            if error is not None:
                return False, f"rejected: fence zone {i}: {error}"
        self.zones = tuple(zones)
        kinds = sorted({f"{'inclusion' if z.inclusion else 'exclusion'} {z.shape}" for z in self.zones})
        return True, (f"geofence of {len(self.zones)} zones ({', '.join(kinds)})" if self.zones
                      else "geofence cleared")

    def violation_m(self, xy: XY) -> float | None:
        return fence_violation_m(self.zones, xy)
