"""Where a run's wall time goes: an exclusive stopwatch wrapped around the world loop's parts for one
instrumented run (the timed runs carry none of it).

:class:`Stopwatch`: ``wrap(obj, attribute, component)`` replaces a bound method on one instance with a
timed one (public methods only: the parts meet where their interfaces do); a wrapped call's time is charged to its component less the time of the wrapped calls inside
it (as a profiler's "own time"), so the components add up to the time wrapped and nothing is counted
twice. :func:`instrument` wraps a :class:`~simhost.runner.LockstepRunner`'s world, plant, wind, sensors,
fault injectors, transport (in memory: each vehicle's ``tick``; over the bus: the simulator's and the
flight computer's CAN ends; MAVLink endpoints when open) and sinks; :func:`breakdown` adds the flight
software's own rate-group and member times (from its rate-group report, wall s) and the loop's rest.

Cost: two ``perf_counter`` calls and a list push and pop per wrapped call (about 0.5 µs), which lands in
the caller's component: the breakdown's total is a little above an uninstrumented run's.
"""
from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from simhost.fleet import DirectFleet, ProcessFleet, VirtualBusFleet


class Stopwatch:
    """Exclusive time per component (see the module docstring)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._inner: list[float] = []        # per open wrapped call: the time of the wrapped calls inside it

    def wrap(self, obj: Any, attribute: str, component: str) -> None:
        """Time ``obj.attribute(...)`` (a method of this instance) as ``component``."""
        method = getattr(obj, attribute)
        seconds, calls, inner, clock = self.seconds, self.calls, self._inner, time.perf_counter

        def timed(*args, **kwargs):
            inner.append(0.0)
            started = clock()
            try:
                return method(*args, **kwargs)
            finally:
                took = clock() - started
                seconds[component] += took - inner.pop()
                calls[component] += 1
                if inner:
                    inner[-1] += took

        object.__setattr__(obj, attribute, timed)     # a frozen dataclass's instance too (the benchmark's own copy)


@dataclass
class Breakdown:
    """One instrumented run: wall seconds per component (summed over the vehicles), the base ticks flown,
    and the flight software's rate groups (``groups``: name -> s; ``members``: "group/member" -> s)."""

    wall_s: float
    ticks: int
    components: dict[str, float]
    groups: dict[str, float] = field(default_factory=dict)
    members: dict[str, float] = field(default_factory=dict)
    fsw_beside: bool = False        # the flight software ran in other processes (its times are not in wall_s)

    def to_dict(self) -> dict:
        return {"wall_s": self.wall_s, "ticks": self.ticks, "components": self.components, "groups": self.groups,
                "members": self.members, "fsw_beside": self.fsw_beside}


def instrument(runner, sinks=None) -> Stopwatch:
    """Wrap ``runner``'s parts (see the module docstring); call before ``runner.run``."""
    watch = Stopwatch()
    world, fleet = runner.world, runner.fleet
    watch.wrap(world.plant, "step", "plant")
    watch.wrap(world.geometry, "enforce", "plant")                     # the hard constraints after each step
    watch.wrap(world.wind, "step", "wind")
    watch.wrap(world.plant, "imu_truth", "sensors")
    watch.wrap(world.plant, "rotor_thrust_n", "sensors")
    for sensors in world.sensors:
        watch.wrap(sensors, "sample", "sensors")
    for injector in world.injectors:                                    # every effect a fault has, each tick
        for method in ("filter", "plant_faults", "motor_health", "task_faults", "wind", "has_link_fault", "link_up"):
            watch.wrap(injector, method, "faults")
    for monitor, method in ((world.contacts, "measure"), (world.contacts, "events"), (world.waypoints, "update")):
        watch.wrap(monitor, method, "monitors")
    watch.wrap(world.radio, "deliver", "radio")
    watch.wrap(world, "record_row", "record")
    watch.wrap(world, "take", "world: take the answers")
    watch.wrap(world, "sense", "world: sense")
    watch.wrap(world, "tick_inputs", "world: sense")
    watch.wrap(fleet, "fly", "transport")
    if isinstance(fleet, (DirectFleet, VirtualBusFleet)):
        for sw in fleet.vehicles:
            watch.wrap(sw, "tick", "fsw: tick, outside the rate groups")
        links = fleet.mavlink_links
        if links.bridges is not None:
            watch.wrap(links, "before", "MAVLink")
            watch.wrap(links, "after", "MAVLink")
    if isinstance(fleet, VirtualBusFleet):
        for node in fleet.nodes:
            watch.wrap(node, "serve_once", "CAN: flight computer's end")
    if isinstance(fleet, (VirtualBusFleet, ProcessFleet)):
        watch.wrap(fleet.can, "send", "CAN: simulator's end")
        watch.wrap(fleet.can, "collect", "CAN: simulator's end")
    if sinks is not None:
        watch.wrap(sinks, "advance", "recording")
        watch.wrap(sinks, "end", "recording")
    return watch


def breakdown(watch: Stopwatch, wall_s: float, ticks: int, reports: list[list[dict]], in_process: bool) -> Breakdown:
    """The components of an instrumented run of ``wall_s`` (start to end, sinks included), with the rate
    groups of the vehicles' ``reports`` (each group's ``total_time_s`` and ``members``) taken out of the
    tick's own time when the flight software ran in this process."""
    components = dict(watch.seconds)
    groups: dict[str, float] = defaultdict(float)
    members: dict[str, float] = defaultdict(float)
    for report in reports:
        for group in report:
            groups[group["name"]] += group.get("total_time_s", 0.0)
            for name, seconds in group.get("members", {}).items():
                members[f"{group['name']}/{name}"] += seconds
    if in_process:
        key = "fsw: tick, outside the rate groups"
        components[key] = components.get(key, 0.0) - sum(groups.values())
        for name, seconds in groups.items():
            components[f"fsw: {name}"] = seconds
    components["loop and the rest"] = wall_s - sum(components.values())
    return Breakdown(wall_s, ticks, components, dict(groups), dict(members), fsw_beside=not in_process)
