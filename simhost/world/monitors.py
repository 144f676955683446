"""Monitors: derived channels computed once per step from the true state, written to the flight record.

Distances are between vehicle hulls (a sphere of ``vehicle_radius_m``) and
obstacle surfaces or walls: a clearance ≤ 0 is contact. Separation is between
vehicle centres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simhost.world.geometry import Geometry


@dataclass(frozen=True, slots=True)
class WorldEvent:
    t_s: float
    vehicle_id: int
    kind: str          # "collision" | "waypoint_reached"
    detail: str


class ContactMonitor:
    """Clearances and separations each step; a collision event at each contact onset."""

    def __init__(self, world: Geometry, vehicle_ids: list[int]) -> None:
        self.world = world
        self.ids = vehicle_ids
        n = len(vehicle_ids)
        self._in_contact: set[tuple[int, str]] = set()
        self._eye = np.eye(n, dtype=bool)

    def measure(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(obstacle clearance N, wall clearance N, nearest-neighbour separation N), metres; inf if none."""
        r = self.world.vehicle_radius_m
        n = len(pos)
        if len(self.world.radii_m):
            d = np.linalg.norm(pos[:, None, :] - self.world.centers_m[None], axis=2) - self.world.radii_m - r
            self._obstacle_clearances = d
            obstacle = d.min(axis=1)
        else:
            self._obstacle_clearances = np.empty((n, 0))
            obstacle = np.full(n, np.inf)
        c = self.world.corridor
        if c is not None:
            wall = np.minimum(c.x_half_m - np.abs(pos[:, 0]), c.y_half_m - np.abs(pos[:, 1])) - r
        else:
            wall = np.full(n, np.inf)
        if n > 1:
            sep = np.linalg.norm(pos[:, None, :] - pos[None], axis=2)
            sep[self._eye] = np.inf
            self._separations = sep
            nearest = sep.min(axis=1)
        else:
            self._separations = np.full((1, 1), np.inf)
            nearest = np.full(n, np.inf)
        self._nearest = (obstacle, nearest)
        return obstacle, wall, nearest

    def events(self, t_s: float, wall: np.ndarray) -> list[WorldEvent]:
        """Collision onsets since the last call, from the distances of the last :meth:`measure`."""
        if not self._in_contact and self._clear(wall):
            return []
        touching: set[tuple[int, str]] = set()
        for i, k in zip(*np.nonzero(self._obstacle_clearances <= 0.0)):
            touching.add((int(i), f"obstacle:{int(k)}"))
        for i in np.nonzero(wall <= 0.0)[0]:
            touching.add((int(i), "wall"))
        two_r = 2.0 * self.world.vehicle_radius_m
        for i, j in zip(*np.nonzero(self._separations <= two_r)):
            touching.add((int(i), f"vehicle:{self.ids[int(j)]}"))
        onsets = sorted(touching - self._in_contact)
        self._in_contact = touching
        return [WorldEvent(t_s, self.ids[i], "collision", what) for i, what in onsets]

    def _clear(self, wall: np.ndarray) -> bool:
        """Every vehicle clear of every obstacle, wall and other vehicle (a NaN is not clear: the full check
        then decides), from the nearest distances alone: the common tick, with no onset to look for."""
        obstacle, nearest = self._nearest
        two_r = 2.0 * self.world.vehicle_radius_m
        return (all(d > 0.0 for d in obstacle.tolist()) and all(d > 0.0 for d in wall.tolist())
                and all(d > two_r for d in nearest.tolist()))


class WaypointMonitor:
    """Ground-truth mission progress.

    Vehicle i reaches waypoint k, in order, when it passes within its reach radius of
    it: the acceptance radius plus the scenario's navigation-error margin for the leader,
    plus the slot's distance from the leader for a follower.
    """

    def __init__(self, waypoints_m: np.ndarray, reach_radius_m: np.ndarray, vehicle_ids: list[int]) -> None:
        self.waypoints = waypoints_m
        self.reach_sq = reach_radius_m ** 2
        self.ids = vehicle_ids
        self.reached = np.zeros(len(vehicle_ids), dtype=int)

    @property
    def all_complete(self) -> bool:
        return bool((self.reached >= len(self.waypoints)).all())

    def update(self, t_s: float, pos: np.ndarray) -> list[WorldEvent]:
        events = []
        for i in range(len(pos)):
            k = self.reached[i]
            if k >= len(self.waypoints):
                continue
            diff = pos[i] - self.waypoints[k]
            if diff @ diff <= self.reach_sq[i]:
                self.reached[i] = k + 1
                events.append(WorldEvent(t_s, self.ids[i], "waypoint_reached", str(k)))
        return events
