"""The simulator's side of the CAN lockstep: sensor frames and SYNC(t) out, actuator commands and ACK(t) in.

Interface
---------
- :class:`CanLockstep` ``(buses, vehicle_ids=None, icd=None)``: one python-can bus per vehicle, in
  vehicle order; ``vehicle_ids`` names them in errors (default 0, 1, ..., the runner's indices).
- ``CanLockstep.exchange(tick, frames_per_vehicle, wait_s=1.0) -> list[ActuatorCmd]``: one
  lockstep tick against flight computers that run on their own (other processes, a rig):
  :meth:`send` then :meth:`collect`.
- ``CanLockstep.exchange_inprocess(tick, frames_per_vehicle, nodes, radio_rx_per_vehicle=None,
  commands_per_vehicle=None, wait_s=1.0)``: the same protocol in one process without threads:
  send on every bus, call each node's ``serve_once`` in vehicle order, then collect. ``nodes``
  are :class:`fsw.bus.can_node.CanNode`-like (``serve_once(timeout_s, radio_rx, commands)``);
  radio frames and operator commands are not on the CAN ICD, so they are handed to the nodes here.
- ``CanLockstep.send(tick, frames_per_vehicle)`` and ``CanLockstep.collect(tick, wait_s=1.0)``:
  the two halves, for a caller that serves its nodes some other way.
- :class:`LockstepTimeout` (a ``TimeoutError``): raised by :meth:`collect` naming the vehicles
  (and their tick) that did not ACK within ``wait_s``; ``.vehicles``, ``.tick``, ``.wait_s``.
- ``CanLockstep.stats`` -> :class:`LockstepStats`.

The protocol (``docs/can-icd.md``, Lockstep; one bus per vehicle): for tick t, every vehicle's
sensor frames valid at t are encoded with the ICD's :class:`~fsw.icd.codec.IcdCodec` and sent,
then SYNC(t). Each flight computer runs tick t and answers ACT_CMD, then ACK(t). :meth:`collect`
returns each vehicle's latest actuator command once every bus has carried ACK(t); the caller steps
the plant only then. A vehicle that acked without a fresh ACT_CMD keeps its previous command (zero
thrust, motors stopped, before its first). Each command carries the ACT_CMD counter as its
``ActuatorCmd.seq`` (the flight software's freshness sequence modulo 16), which the world's ESCs
read: a command held or re-sent stale keeps it. ACKs of earlier ticks (a late flight computer) and
frames the simulator does not consume (heartbeats) are ignored; the four motor commands of a 6-DOF
vehicle are an ``ActuatorCmd`` of mode ``"motors"`` like any other;
malformed frames are counted and dropped.

A sensor sample the ICD cannot carry (a value outside the DBC range, e.g. an IMU past ±16 g at a
hard ground contact) is not sent: it is counted in ``stats.samples_unsent`` with the error, as a
frame that never reached the bus. Saturating sensors belong in ``simhost.sensors``.

Wall time: ``wait_s`` is wall-clock seconds, the one legitimate wall timeout in a lockstep run: it
only decides when a flight computer is declared dead (no ACK), never what the simulation computes.
Units: ticks of 0.01 s of simulated time on the bus; otherwise SI as in :mod:`fsw.interface`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

import can
import numpy as np

from fsw.icd.codec import Ack, Icd, IcdCodec, IcdError
from fsw.interface import ActuatorCmd, Command, NeighborMsg, SensorFrames
from fsw.rig import send_frames


class ServedNode(Protocol):
    """A flight computer served in this process (fsw.bus.can_node.CanNode)."""

    def serve_once(self, timeout_s: float, radio_rx: Sequence[NeighborMsg] = (),
                   commands: Sequence[Command] = ()) -> bool: ...


class LockstepTimeout(TimeoutError):
    """No ACK(tick) within ``wait_s`` wall seconds from ``vehicles`` (their flight computers are dead or hung)."""

    def __init__(self, tick: int, vehicles: tuple[int, ...], channels: tuple[str, ...], wait_s: float) -> None:
        self.tick, self.vehicles, self.wait_s = tick, vehicles, wait_s
        named = ", ".join(f"vehicle {vid} (bus {ch!r})" for vid, ch in zip(vehicles, channels))
        super().__init__(f"lockstep tick {tick}: no ACK within {wait_s:g} s (wall time) from {named}")


@dataclass(frozen=True, slots=True)
class LockstepStats:
    """Counts so far: ticks completed, frames sent and received, received frames dropped as
    malformed, sensor samples not sent (the ICD cannot carry them), and the last error of either kind."""

    ticks: int
    frames_sent: int
    frames_received: int
    frames_dropped: int
    samples_unsent: int
    last_error: str | None


def encode_samples(codec: IcdCodec, frames: SensorFrames) -> tuple[list[can.Message], list[str]]:
    """The CAN frames of every sample (imu, gps, baro, battery, mag, esc order: the point mass's four
    kinds first, as before the 6-DOF vehicle's two) and the errors of those the ICD cannot carry (not sent)."""
    messages: list[can.Message] = []
    errors: list[str] = []
    for sample in (*frames.imu, *frames.gps, *frames.baro, *frames.battery, *frames.mag, *frames.esc):
        try:
            messages += codec.encode(sample)
        except IcdError as exc:
            errors.append(str(exc))
    return messages, errors


class BusFaults(Protocol):
    """One vehicle's CAN faults (simhost.faults.injectors.FaultInjector.can_frames): the frames of tick
    ``tick`` that cross in ``direction`` (1 simulator -> flight computer, 2 back), SYNC and ACK excluded."""

    @property
    def has_can_fault(self) -> bool: ...

    def can_frames(self, tick: int, direction: int, frames: list[can.Message]) -> list[can.Message]: ...


SIM_TO_FC, FC_TO_SIM = 1, 2
LOCKSTEP_IDS = frozenset({0x010, 0x019})       # SYNC and ACK: the rig's clock, exempt from the bus faults


class VehicleLink:
    """One vehicle's bus with its encoder, decoder and the latest actuator command it sent."""

    def __init__(self, vehicle_id: int, bus: can.BusABC, icd: Icd, idle: ActuatorCmd | None = None) -> None:
        self.vehicle_id = vehicle_id
        self.bus = bus
        self.codec = IcdCodec(icd)          # the simulator's counters (SYNC) are per bus
        self.decoder = self.codec.decoder()
        self.latest = idle if idle is not None else ActuatorCmd("thrust", np.zeros(3))

    @property
    def channel(self) -> str:
        return str(getattr(self.bus, "channel_info", self.bus))


class SimulatorBuses:
    """The simulator's end of one CAN bus per vehicle: sending encoded samples, receiving decoded
    frames, and the counts both directions keep (shared by lockstep and free-running)."""

    def __init__(self, buses: Sequence[can.BusABC], vehicle_ids: Sequence[int] | None = None,
                 icd: Icd | None = None, idle: ActuatorCmd | None = None) -> None:
        """``idle``: the command a vehicle holds before its first ACT_CMD (default zero thrust; a
        6-DOF vehicle's is its four motors stopped, ``ActuatorCmd("motors", zeros(4))``)."""
        ids = list(range(len(buses))) if vehicle_ids is None else list(vehicle_ids)
        if len(ids) != len(buses):
            raise ValueError(f"{len(ids)} vehicle ids for {len(buses)} buses")
        icd = icd if icd is not None else Icd.load()
        self._links = [VehicleLink(vid, bus, icd, idle) for vid, bus in zip(ids, buses)]
        self._sent = self._received = self._dropped = self._unsent = 0
        self._last_error: str | None = None
        # Every frame sent ("tx") or received ("rx"), by vehicle index, for a bus recording.
        self.tap: Callable[[int, str, can.Message], None] | None = None
        # Each vehicle's CAN faults (by index; None: none), between the simulator and its flight computer.
        self.faults: Sequence[BusFaults | None] = [None] * len(self._links)
        # The ActuatorCmd mode the plant flies ("thrust", "motors"; None: any). An ACT_CMD of another mode
        # (a corrupted multiplexer the ICD's checks let through) is refused as malformed, as an ESC would.
        self.actuator_mode: str | None = None

    def _send_all(self, index: int, messages: list[can.Message]) -> None:
        """A tick's frames on one bus at once (:func:`fsw.rig.send_frames`: one write on a socketcand bus)."""
        send_frames(self._links[index].bus, messages)
        self._sent += len(messages)
        if self.tap is not None:
            for msg in messages:
                self.tap(index, "tx", msg)

    def _encode_frames(self, codec: IcdCodec, frames: SensorFrames) -> list[can.Message]:
        messages, errors = encode_samples(codec, frames)
        if errors:
            self._unsent += len(errors)
            self._last_error = errors[-1]
        return messages

    def _receive(self, index: int, timeout_s: float) -> tuple[bool, object]:
        """(False, None) if the bus stayed quiet; else (True, the decoded value, None if malformed)."""
        msg = self._links[index].bus.recv(timeout=timeout_s)
        if msg is None:
            return False, None
        return True, self._decode(index, msg)

    def _decode(self, index: int, msg: can.Message) -> object:
        """One received frame, counted and tapped: its decoded value, None if malformed."""
        link = self._links[index]
        self._received += 1
        if self.tap is not None:
            self.tap(index, "rx", msg)
        try:
            value = link.decoder.decode(msg).value
        except IcdError as exc:
            self._dropped += 1
            self._last_error = str(exc)
            return None
        if isinstance(value, ActuatorCmd) and self.actuator_mode is not None and value.mode != self.actuator_mode:
            self._dropped += 1
            self._last_error = (f"CAN id 0x{msg.arbitration_id:03X} (ACT_CMD): mode {value.mode!r}, but this "
                                f"plant flies {self.actuator_mode!r}")
            return None
        return value


class CanLockstep(SimulatorBuses):
    """The lockstep master of one or more vehicles, one CAN bus each."""

    def __init__(self, buses: Sequence[can.BusABC], vehicle_ids: Sequence[int] | None = None,
                 icd: Icd | None = None, idle: ActuatorCmd | None = None) -> None:
        super().__init__(buses, vehicle_ids, icd, idle)
        self._ticks = 0

    @property
    def stats(self) -> LockstepStats:
        return LockstepStats(self._ticks, self._sent, self._received, self._dropped, self._unsent, self._last_error)

    # -- the whole tick --------------------------------------------------------------------------
    def exchange(self, tick: int, frames_per_vehicle: Sequence[SensorFrames],
                 wait_s: float = 1.0) -> list[ActuatorCmd]:
        """Publish tick ``tick`` on every bus and wait (at most ``wait_s`` wall s) for every ACK."""
        self.send(tick, frames_per_vehicle)
        return self.collect(tick, wait_s)

    def exchange_inprocess(self, tick: int, frames_per_vehicle: Sequence[SensorFrames],
                           nodes: Sequence[ServedNode],
                           radio_rx_per_vehicle: Sequence[Sequence[NeighborMsg]] | None = None,
                           commands_per_vehicle: Sequence[Sequence[Command]] | None = None,
                           wait_s: float = 1.0) -> list[ActuatorCmd]:
        """:meth:`exchange` with the flight computers served here, in vehicle order, between send and collect."""
        n = len(self._links)
        radio = radio_rx_per_vehicle if radio_rx_per_vehicle is not None else [()] * n
        commands = commands_per_vehicle if commands_per_vehicle is not None else [()] * n
        for what, per_vehicle in (("nodes", nodes), ("radio frame lists", radio), ("command lists", commands)):
            _check_count(what, len(per_vehicle), n)
        self.send(tick, frames_per_vehicle)
        for node, rx, cmds in zip(nodes, radio, commands):
            node.serve_once(wait_s, rx, cmds)
        return self.collect(tick, wait_s)

    # -- the two halves --------------------------------------------------------------------------
    def send(self, tick: int, frames_per_vehicle: Sequence[SensorFrames]) -> None:
        """Every vehicle's sensor frames, then SYNC(tick), on its own bus."""
        _check_count("sensor frame sets", len(frames_per_vehicle), len(self._links))
        for i, (link, frames) in enumerate(zip(self._links, frames_per_vehicle)):
            messages = self._encode_frames(link.codec, frames)
            faults = self.faults[i]
            if faults is not None and faults.has_can_fault:
                messages = faults.can_frames(tick, SIM_TO_FC, messages)
            self._send_all(i, messages + link.codec.encode_sync(tick))

    def collect(self, tick: int, wait_s: float = 1.0) -> list[ActuatorCmd]:
        """Each vehicle's latest actuator command once every bus carried ACK(tick); LockstepTimeout otherwise."""
        deadline = time.monotonic() + wait_s
        # Buses are read in order; once the deadline has passed the rest are still drained without
        # waiting, so a vehicle whose ACK is already queued is never blamed for another's silence.
        silent = [link for i, link in enumerate(self._links) if not self._collect_one(i, link, tick, deadline)]
        if silent:
            raise LockstepTimeout(tick, tuple(link.vehicle_id for link in silent),
                                  tuple(link.channel for link in silent), wait_s)
        self._ticks += 1
        return [link.latest for link in self._links]

    # -- helpers -----------------------------------------------------------------------------------
    def _collect_one(self, index: int, link: VehicleLink, tick: int, deadline: float) -> bool:
        """Read ``link``'s bus until ACK(tick) (True) or the deadline (False), keeping its latest ACT_CMD.
        With CAN faults, the flight computer's frames before ACK(tick) pass them at the ACK (SYNC and ACK
        are exempt), so a lost ACT_CMD leaves the command held and a tick never waits for it."""
        faults = self.faults[index]
        if faults is not None and not faults.has_can_fault:
            faults = None            # a vehicle without CAN faults: its frames are taken as they come
        held: list[can.Message] = []
        while True:
            msg = link.bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            if msg is None:
                return False
            if faults is not None and msg.arbitration_id not in LOCKSTEP_IDS:
                held.append(msg)
                continue
            value = self._decode(index, msg)
            if isinstance(value, ActuatorCmd):
                link.latest = value
            elif isinstance(value, Ack) and value.tick == tick:
                for passed in (faults.can_frames(tick, FC_TO_SIM, held) if faults is not None else ()):
                    value = self._decode(index, passed)
                    if isinstance(value, ActuatorCmd):
                        link.latest = value
                return True


def _check_count(what: str, count: int, n_buses: int) -> None:
    if count != n_buses:
        raise ValueError(f"{count} {what} for {n_buses} vehicle buses")
