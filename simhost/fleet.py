"""The lockstep transports: how the world loop reaches the vehicles' flight software in memory, over
in-process CAN, or across processes, every vehicle answering once per base tick.

Interface: each is a :class:`simhost.loop.transport.Transport`: ``start()``, ``fly(k, inputs:
TickInputs) -> FleetTick`` for base tick k (``t = k / 100``), ``finish() -> list[list[dict]]``
(each vehicle's rate-group telemetry: name, cycles, slips, max_time_s) and ``close()``.

- :class:`DirectFleet`: ``FlightSoftware.tick`` in memory (the fastest; no quantisation).
- :class:`VirtualBusFleet`: the CAN lockstep over one python-can virtual bus per vehicle in this
  process; the plant flies the ACT_CMD decoded from the bus.
- :class:`ProcessFleet`: one ``python -m fsw`` per vehicle (:mod:`simhost.fsw_process`) over a
  socketcand hub; the same frames, SYNC and ACK as :class:`VirtualBusFleet`, so the same flight
  bit for bit. Radio frames, operator commands and hangs cross on the rig link (:mod:`fsw.rig`).

The in-process fleets optionally give each vehicle a MAVLink endpoint
(:class:`fsw.mavlink.bridge.MavlinkBridge`) polled around its tick; the process fleet passes the
same request to its children. ``FleetTick.mavlink`` and the lockstep's tap feed the bus log.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from fsw.interface import Command, FailureAnswer, FailureRequest, FswInputs, FswOutputs
from fsw.launch import BASE_RATE_HZ, FlightSoftware, MavlinkBridge, mavlink_link, serve_on_bus
from fsw.rig import RigTick
from simhost.can.lockstep import CanLockstep
from simhost.can.transports import BusConfig, open_bus
from simhost.fsw_process import FswProcesses
from simhost.loop.transport import FleetTick, Hangs, TickInputs

__all__ = ["CanTap", "DirectFleet", "FleetTick", "Hangs", "MavlinkOptions", "ProcessFleet", "TickInputs",
           "VirtualBusFleet"]

CanTap = Callable[[int, str, object], None]


@dataclass(frozen=True, slots=True)
class MavlinkOptions:
    """MAVLink endpoints for every vehicle: vehicle N sends to ``gcs_port_base + N`` from
    ``bind_port_base + N``; ``origin_lla`` is home (lat deg, lon deg, alt m WGS-84)."""

    origin_lla: tuple[float, float, float]
    gcs_port_base: int = 14540
    bind_port_base: int = 14580


class _Bridges:
    """The in-process MAVLink endpoints (one per vehicle) and their taps."""

    def __init__(self, vehicles: Sequence[FlightSoftware], options: MavlinkOptions | None) -> None:
        # Appended from the tick and the keepalive thread, drained after the tick: deques (atomic ops).
        self._taps: list[collections.deque] = [collections.deque() for _ in vehicles]
        self.bridges: list[MavlinkBridge] | None = None
        if options is None:
            return
        self.bridges = []
        try:
            self._open(vehicles, options)
        except BaseException:
            self.close()        # the endpoints opened before the one that failed (a port in use)
            raise

    def _open(self, vehicles: Sequence[FlightSoftware], options: MavlinkOptions) -> None:
        for i, sw in enumerate(vehicles):
            vid = sw.vid
            self.bridges.append(mavlink_link(sw, options.origin_lla, gcs_port=options.gcs_port_base + vid,
                                             bind_port=options.bind_port_base + vid,
                                             tap=lambda d, t, data, i=i: self._taps[i].append((t, d, data))))

    def before(self, i: int, t_s: float, answers: tuple[FailureAnswer, ...] = ()) -> tuple[tuple[Command, ...], int]:
        """The host's answers to INJECT_FAILURE are acked, then the GCS's datagrams read."""
        if self.bridges is None:
            return (), 0
        self.bridges[i].answer_failures(answers)
        return self.bridges[i].before_tick(t_s)

    def after(self, i: int, t_s: float, out: FswOutputs) -> tuple[tuple[FailureRequest, ...], tuple]:
        if self.bridges is None:
            return (), ()
        self.bridges[i].after_tick(t_s, out)
        queue = self._taps[i]
        tap = tuple(queue.popleft() for _ in range(len(queue)))
        return self.bridges[i].take_failure_requests(), tap

    def close(self) -> None:
        for bridge in self.bridges or ():
            bridge.close()


class DirectFleet:
    """``FlightSoftware.tick`` in memory, vehicle by vehicle in id order."""

    def __init__(self, vehicles: list[FlightSoftware], mavlink: MavlinkOptions | None = None) -> None:
        self.vehicles = vehicles
        self._links = _Bridges(vehicles, mavlink)

    def start(self) -> None:
        pass

    def fly(self, k: int, inputs: TickInputs) -> FleetTick:
        t = k / BASE_RATE_HZ
        outputs, failures, taps = [], [], []
        for i, sw in enumerate(self.vehicles):
            for rate_hz, hung in inputs.hangs[i]:
                sw.hang_rate_group(rate_hz, hung)
            gcs_commands, heartbeats = self._links.before(i, t, inputs.answers_for(i))
            heartbeats += inputs.heartbeats_for(i)
            out = sw.tick(FswInputs(t, inputs.frames[i], inputs.radio_rx[i], tuple(inputs.commands[i]) + gcs_commands,
                                    heartbeats))
            requests, tap = self._links.after(i, t, out)
            outputs.append((out,))
            failures.append(requests)
            taps.append(tap)
        return FleetTick(np.array([o.actuator.value for (o,) in outputs]), outputs, failures, taps,
                         [o.actuator.seq for (o,) in outputs])

    @property
    def mavlink_links(self) -> _Bridges:
        """The vehicles' MAVLink endpoints (``bridges`` None: none open), polled around each tick."""
        return self._links

    def finish(self) -> list[list[dict]]:
        return [sw.rate_group_report() for sw in self.vehicles]

    def close(self) -> None:
        self._links.close()


class VirtualBusFleet:
    """The CAN lockstep over one python-can virtual bus per vehicle, the nodes served in this process."""

    def __init__(self, vehicles: list[FlightSoftware], ids: Sequence[int], channel_prefix: str,
                 mavlink: MavlinkOptions | None = None, can_tap: CanTap | None = None) -> None:
        self.vehicles = vehicles
        sim = [open_bus(BusConfig("virtual", f"{channel_prefix}-v{vid}")) for vid in ids]
        fc = [open_bus(BusConfig("virtual", f"{channel_prefix}-v{vid}")) for vid in ids]
        self._buses = sim + fc
        self.can = CanLockstep(sim, ids)
        self.can.tap = can_tap
        self.nodes = [serve_on_bus(v, b) for v, b in zip(vehicles, fc)]
        try:
            self._links = _Bridges(vehicles, mavlink)
        except BaseException:
            for bus in self._buses:
                bus.shutdown()
            raise

    def start(self) -> None:
        pass

    def fly(self, k: int, inputs: TickInputs) -> FleetTick:
        t = k / BASE_RATE_HZ
        self.can.send(k, inputs.frames)
        failures, taps = [], []
        for i, (sw, node) in enumerate(zip(self.vehicles, self.nodes)):
            for rate_hz, hung in inputs.hangs[i]:
                sw.hang_rate_group(rate_hz, hung)
            gcs_commands, heartbeats = self._links.before(i, t, inputs.answers_for(i))
            heartbeats += inputs.heartbeats_for(i)
            node.serve_once(1.0, inputs.radio_rx[i], tuple(inputs.commands[i]) + gcs_commands, heartbeats)
            requests, tap = self._links.after(i, t, node.last_outputs)
            failures.append(requests)
            taps.append(tap)
        actuators = self.can.collect(k)
        return FleetTick(np.array([a.value for a in actuators]), [(n.last_outputs,) for n in self.nodes],
                         failures, taps, [a.seq for a in actuators])

    @property
    def mavlink_links(self) -> _Bridges:
        """The vehicles' MAVLink endpoints (``bridges`` None: none open), polled around each tick."""
        return self._links

    def finish(self) -> list[list[dict]]:
        return [sw.rate_group_report() for sw in self.vehicles]

    def close(self) -> None:
        self._links.close()
        for bus in self._buses:
            bus.shutdown()
        self._buses = []


class ProcessFleet:
    """One ``python -m fsw`` (lockstep clock) per vehicle: the CAN lockstep over a socketcand hub (or
    the rig's buses) and the rig link; started by the constructor."""

    def __init__(self, processes: FswProcesses, ids: Sequence[int], can_tap: CanTap | None = None) -> None:
        self.processes = processes
        buses = processes.start()
        try:
            self.can = CanLockstep(buses, ids)
        except BaseException:
            processes.close()
            raise
        self.can.tap = can_tap
        self._finals: list | None = None

    def start(self) -> None:
        pass

    def fly(self, k: int, inputs: TickInputs) -> FleetTick:
        self.processes.send([RigTick(k, tuple(inputs.radio_rx[i]), tuple(inputs.commands[i]), tuple(inputs.hangs[i]),
                                     inputs.answers_for(i))
                             for i in range(len(inputs.frames))])
        self.can.send(k, inputs.frames)
        actuators = self.can.collect(k, wait_s=self.processes.options.wait_s)
        reports = self.processes.reports()
        return FleetTick(np.array([a.value for a in actuators]), [(r.outputs,) for r in reports],
                         [r.failure_requests for r in reports], [r.mavlink for r in reports],
                         [a.seq for a in actuators])

    def finish(self) -> list[list[dict]]:
        if self._finals is None:
            self._finals = self.processes.stop()
        return [list(f.rate_groups) if f is not None else [] for f in self._finals]

    def close(self) -> None:
        self.processes.close()
