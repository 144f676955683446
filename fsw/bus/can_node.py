"""The flight computer's CAN node: one flight software served over one vehicle's bus, in lockstep.

Interface:

- :class:`CanNode` ``(fsw, bus, node_id=1, icd=None)``: ``fsw`` is anything with
  ``tick(FswInputs) -> FswOutputs`` (a :class:`fsw.topology.FlightSoftware`), ``bus`` a
  python-can ``can.BusABC`` (this vehicle's one bus), ``node_id`` the flight computer's node id
  (the ICD's ACK sender FC, 1; a second flight computer would need its own ACK id first).
- ``CanNode.serve_once(timeout_s, radio_rx=(), commands=()) -> bool``: one lockstep tick (below).
  False if no SYNC arrived (the bus stayed quiet for ``timeout_s``); True once tick t was run
  and ACK(t) sent.
- ``CanNode.last_outputs``: the :class:`~fsw.interface.FswOutputs` of the last tick served (None
  before the first). The in-process harness reads telemetry, events, command acks and the radio
  frame from it; over a real bus those would come over MAVLink, not CAN.
- ``CanNode.run_free(t_s, radio_rx=(), commands=(), gcs_heartbeats=0)``: one free-running tick on the
  flight computer's own clock; ``CanNode.set_reference_tick(k)`` first tells the decoder the tick.
- ``CanNode.stats`` -> :class:`NodeStats`: ticks served, frames received, dropped (malformed)
  and ignored (well-formed but not for the flight software), and the last decode error.

The protocol (``docs/can-icd.md``, Lockstep): the simulator publishes the sensor frames valid at
tick t, then SYNC(t). :meth:`CanNode.serve_once` decodes frames one at a time with the ICD's
:class:`~fsw.icd.codec.Decoder` (reassembling the two-part IMU and four-part GPS samples, and
restoring each sample's validity tick around the latest SYNC) into
:class:`~fsw.interface.SensorFrames` (IMU, GPS, baro, battery, and the 6-DOF vehicle's magnetometer
and ESC telemetry), in arrival order per kind, until SYNC(t); then it calls
``fsw.tick(FswInputs(t_s, sensors, radio_rx, commands))`` with ``t_s`` the SYNC's time
(``tick · 0.01 s``, the same double as the runner's ``k · dt_s``), sends the actuator command
(ACT_CMD) and then ACK(t). Frames read before a timeout stay pending for the next SYNC.

Malformed frames (:class:`~fsw.icd.codec.IcdError`: unknown id, wrong length, out-of-range
value, parts of two samples mixed, a sample failing its end-to-end CRC, ...) are counted and dropped;
the decoder stays usable, so one bad frame never stops the node. The flight software is told how
many were dropped since its last tick, orphaned parts of a sample whose earlier part was lost left out
(``FswInputs.bus_frames_bad``), so that a sustained rate of
them is a fault of the bus (``fsw.fdir.bus``). An actuator command the ICD cannot carry (non-finite, out of
range) raises IcdError from ``serve_once``: that is a flight-software fault, not bus noise.

Radio frames (neighbour messages) and operator commands are not on the CAN ICD: they arrive over
the radio / MAVLink, so for now the caller hands them to ``serve_once`` directly.

Timing: ``timeout_s`` is a wall-clock wait for the next frame (an I/O wait on the bus, how long
it may stay quiet), never an input to flight-software logic, which sees simulated time only.
Units: ticks of 0.01 s on the bus; otherwise SI as in :mod:`fsw.interface`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import can

from fsw.icd.codec import Icd, IcdCodec, IcdError, Sync
from fsw.rig import send_frames
from fsw.interface import (BaroSample, BatterySample, Command, EscSample, FswInputs, FswOutputs, GpsFix, ImuSample,
                           MagSample, NeighborMsg, SensorFrames)

SensorSample = ImuSample | GpsFix | BaroSample | BatterySample | MagSample | EscSample


class TickingSoftware(Protocol):
    """What a CanNode serves: one vehicle's flight software, ticked every 0.01 s of simulated time."""

    def tick(self, inputs: FswInputs) -> FswOutputs: ...


@dataclass(frozen=True, slots=True)
class NodeStats:
    """A CanNode's counts so far: ticks served, frames read, frames dropped as malformed, frames
    ignored (well-formed but not sensor data or SYNC, e.g. heartbeats), and the last decode error."""

    ticks_served: int
    frames_received: int
    frames_dropped: int
    frames_ignored: int
    last_error: str | None


class _Pending:
    """The sensor samples decoded since the last SYNC, per kind, in arrival order."""

    def __init__(self) -> None:
        self._by_kind: dict[type, list[SensorSample]] = {t: [] for t in _SENSOR_TYPES.values()}

    def clear(self) -> None:
        for samples in self._by_kind.values():
            samples.clear()

    def add(self, sample: SensorSample) -> None:
        self._by_kind[type(sample)].append(sample)

    def take(self) -> SensorFrames:
        """The frames gathered so far; starts afresh."""
        frames = SensorFrames(**{kind: tuple(self._by_kind[t]) for kind, t in _SENSOR_TYPES.items()})
        self.clear()
        return frames


# SensorFrames' field for each sample type the bus carries.
_SENSOR_TYPES: dict[str, type] = {"imu": ImuSample, "gps": GpsFix, "baro": BaroSample, "battery": BatterySample,
                                  "mag": MagSample, "esc": EscSample}
_SENSOR_KINDS = frozenset(_SENSOR_TYPES.values())


class CanNode:
    """Serves one flight software over one CAN bus: sensor frames + SYNC(t) in, ACT_CMD + ACK(t) out."""

    def __init__(self, fsw: TickingSoftware, bus: can.BusABC, node_id: int = 1, icd: Icd | None = None) -> None:
        self._fsw = fsw
        self._bus = bus
        self._codec = IcdCodec(icd)
        self._decoder = self._codec.decoder()
        self.node_id = node_id
        _check_ack_sender(self._codec.icd, node_id)
        self._pending = _Pending()
        self.last_outputs: FswOutputs | None = None
        self.last_sync_tick: int | None = None
        self._ticks = self._received = self._dropped = self._ignored = 0
        # frames dropped as malformed or corrupted (not the orphaned parts of a sample whose earlier part was
        # lost: a loss the heartbeats see), and how many of them the flight software was already told of
        self._corrupt = self._corrupt_reported = 0
        self._last_error: str | None = None

    @property
    def stats(self) -> NodeStats:
        return NodeStats(self._ticks, self._received, self._dropped, self._ignored, self._last_error)

    def serve_once(self, timeout_s: float, radio_rx: Sequence[NeighborMsg] = (),
                   commands: Sequence[Command] = (), gcs_heartbeats: int = 0) -> bool:
        """Read until SYNC(t), tick the flight software at t, send ACT_CMD then ACK(t).

        ``radio_rx`` and ``commands`` are not carried by the CAN ICD; they are passed in here
        until the radio and MAVLink links deliver them. False if the bus stayed quiet for
        ``timeout_s`` (wall s) before a SYNC arrived; the frames read so far are kept.
        """
        sync = self._read_until_sync(timeout_s)
        if sync is None:
            return False
        self.last_sync_tick = sync.tick
        outputs = self._tick(sync.t_s, radio_rx, commands, gcs_heartbeats)
        # ACT_CMD then ACK(t), in one write (fsw.rig.send_frames): the simulator steps the plant at the ACK
        send_frames(self._bus, self._codec.encode_actuator(outputs.actuator) + self._codec.encode_ack(sync.tick, self.node_id))
        return True

    def set_reference_tick(self, tick: int) -> None:
        """Free-running: the base tick the decoder restores validity ticks around (the bus carries
        them modulo 4096); in lockstep each SYNC sets it."""
        self._decoder.set_reference_tick(tick)

    def run_free(self, t_s: float, radio_rx: Sequence[NeighborMsg] = (), commands: Sequence[Command] = (),
                 gcs_heartbeats: int = 0) -> FswOutputs:
        """Free-running (no SYNC/ACK): take every frame already on the bus, tick at ``t_s`` (the
        flight computer's own clock) and send ACT_CMD. SYNC frames, if any, are ignored."""
        while True:
            msg = self._bus.recv(timeout=0.0)
            if msg is None:
                break
            self._take(msg)
        outputs = self._tick(t_s, radio_rx, commands, gcs_heartbeats)
        send_frames(self._bus, self._codec.encode_actuator(outputs.actuator))
        return outputs

    def _tick(self, t_s: float, radio_rx: Sequence[NeighborMsg], commands: Sequence[Command],
              gcs_heartbeats: int) -> FswOutputs:
        inputs = FswInputs(t_s, self._pending.take(), tuple(radio_rx), tuple(commands), gcs_heartbeats,
                           self._corrupt - self._corrupt_reported)
        self._corrupt_reported = self._corrupt
        outputs = self._fsw.tick(inputs)
        self.last_outputs = outputs
        self._ticks += 1
        return outputs

    def _read_until_sync(self, timeout_s: float) -> Sync | None:
        while True:
            msg = self._bus.recv(timeout=timeout_s)
            if msg is None:
                return None
            value = self._take(msg)
            if isinstance(value, Sync):
                return value

    def _take(self, msg: can.Message) -> object:
        """Decode one frame: a sensor sample joins the pending frames; returns the decoded value."""
        self._received += 1
        try:
            value = self._decoder.decode(msg).value
        except IcdError as exc:
            self._dropped += 1
            self._corrupt += not exc.orphan
            self._last_error = str(exc)
            return None
        if type(value) in _SENSOR_KINDS:
            self._pending.add(value)
        elif value is not None and not isinstance(value, Sync):   # None: a multi-frame sample in progress
            self._ignored += 1
        return value


def _check_ack_sender(icd: Icd, node_id: int) -> None:
    """The ICD has one ACK id, sent by FC; another node id would need its own ACK message first."""
    sender = icd.message("ACK").sender
    own_id = icd.node_ids[sender]
    if node_id != own_id:
        raise ValueError(f"node id {node_id} cannot send ACK: the ICD's ACK (0x{icd.message('ACK').frame_id:03X}) "
                         f"is sent by {sender}, node id {own_id}; a second flight computer needs its own ACK id")
