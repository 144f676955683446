"""The simulator's side of CAN in free-running mode: sensor frames out, actuator commands in, no SYNC/ACK.

Interface
---------
- :class:`CanFreeRun` ``(buses, vehicle_ids=None, icd=None)``: one python-can bus per vehicle, in
  vehicle order; ``vehicle_ids`` names them (default 0, 1, ..., the runner's indices).
- ``CanFreeRun.publish(frames_per_vehicle)``: every vehicle's sensor samples, encoded with the
  ICD's :class:`~fsw.icd.codec.IcdCodec` (each sample's own counter on the wire), on its own bus.
  No SYNC follows: the flight computers take the frames whenever they tick.
- ``CanFreeRun.collect() -> list[ActuatorArrival]``: drains every bus without waiting and returns,
  per vehicle, the latest actuator command received so far and how many ACT_CMD arrived in this
  drain (0: the flight computer's command is late this tick, and the vehicle keeps its last one;
  zero thrust before its first).
- ``CanFreeRun.stats`` -> :class:`FreeRunStats`; ``CanFreeRun.tap``: called ``(vehicle index,
  "tx" | "rx", can.Message)`` for every frame sent or received, for a bus recording.

Frames the simulator does not consume (ACK or heartbeats from a flight computer, ESC status,
6-DOF motor commands) are counted as ignored. Malformed frames (:class:`~fsw.icd.codec.IcdError`)
are counted and dropped; the decoder stays usable. A sensor sample the ICD cannot carry (a value
outside the DBC range) is not sent and is counted in ``samples_unsent``, as in
:mod:`simhost.can.lockstep`.

Nothing here waits: ``collect`` reads what is already queued (``recv(timeout=0)``), so the
simulator's loop keeps its own deadlines. Units: validity ticks of 0.01 s on the bus; otherwise SI
as in :mod:`fsw.interface`.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import can
import numpy as np

from fsw.icd.codec import Icd, IcdCodec, IcdError
from fsw.interface import ActuatorCmd, SensorFrames


@dataclass(frozen=True, slots=True)
class ActuatorArrival:
    """One vehicle's actuator command after a drain: the latest received (``command``) and how many
    ACT_CMD frames arrived in that drain (``arrived``; 0 means the command is held from before)."""

    command: ActuatorCmd
    arrived: int


@dataclass(frozen=True, slots=True)
class FreeRunStats:
    """Counts so far: frames sent and received, received frames dropped as malformed or ignored (not
    for the simulator), actuator commands received, sensor samples not sent, and the last error."""

    frames_sent: int
    frames_received: int
    frames_dropped: int
    frames_ignored: int
    commands_received: int
    samples_unsent: int
    last_error: str | None


class _Link:
    """One vehicle's bus with its encoder, decoder and the latest actuator command it carried."""

    def __init__(self, vehicle_id: int, bus: can.BusABC, icd: Icd) -> None:
        self.vehicle_id = vehicle_id
        self.bus = bus
        self.codec = IcdCodec(icd)
        self.decoder = self.codec.decoder()
        self.latest = ActuatorCmd("thrust", np.zeros(3))


class CanFreeRun:
    """The simulator's CAN side of free-running flight computers, one bus per vehicle."""

    def __init__(self, buses: Sequence[can.BusABC], vehicle_ids: Sequence[int] | None = None,
                 icd: Icd | None = None) -> None:
        ids = list(range(len(buses))) if vehicle_ids is None else list(vehicle_ids)
        if len(ids) != len(buses):
            raise ValueError(f"{len(ids)} vehicle ids for {len(buses)} buses")
        icd = icd if icd is not None else Icd.load()
        self._links = [_Link(vid, bus, icd) for vid, bus in zip(ids, buses)]
        self._sent = self._received = self._dropped = self._ignored = self._commands = self._unsent = 0
        self._last_error: str | None = None
        self.tap: Callable[[int, str, can.Message], None] | None = None

    @property
    def stats(self) -> FreeRunStats:
        return FreeRunStats(self._sent, self._received, self._dropped, self._ignored, self._commands,
                            self._unsent, self._last_error)

    def publish(self, frames_per_vehicle: Sequence[SensorFrames]) -> None:
        """Every vehicle's sensor samples on its own bus, in the order imu, gps, baro, battery."""
        if len(frames_per_vehicle) != len(self._links):
            raise ValueError(f"{len(frames_per_vehicle)} sensor frame sets for {len(self._links)} vehicle buses")
        for i, (link, frames) in enumerate(zip(self._links, frames_per_vehicle)):
            for msg in self._encode(link.codec, frames):
                link.bus.send(msg)
                self._sent += 1
                if self.tap is not None:
                    self.tap(i, "tx", msg)

    def collect(self) -> list[ActuatorArrival]:
        """Drain every bus (no wait); each vehicle's latest actuator command and this drain's count."""
        return [self._drain(i, link) for i, link in enumerate(self._links)]

    def _encode(self, codec: IcdCodec, frames: SensorFrames) -> list[can.Message]:
        messages: list[can.Message] = []
        for sample in (*frames.imu, *frames.gps, *frames.baro, *frames.battery):
            try:
                messages += codec.encode(sample)
            except IcdError as exc:
                self._unsent += 1
                self._last_error = str(exc)
        return messages

    def _drain(self, index: int, link: _Link) -> ActuatorArrival:
        arrived = 0
        while True:
            msg = link.bus.recv(timeout=0.0)
            if msg is None:
                return ActuatorArrival(link.latest, arrived)
            self._received += 1
            if self.tap is not None:
                self.tap(index, "rx", msg)
            try:
                value = link.decoder.decode(msg).value
            except IcdError as exc:
                self._dropped += 1
                self._last_error = str(exc)
                continue
            if isinstance(value, ActuatorCmd):
                link.latest = value
                arrived += 1
                self._commands += 1
            elif value is not None:
                self._ignored += 1
