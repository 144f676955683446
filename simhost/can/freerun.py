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
  zero thrust before its first, or ``idle``: the 6-DOF vehicle's motors stopped).
- ``CanFreeRun.stats`` -> :class:`FreeRunStats`; ``CanFreeRun.tap``: called ``(vehicle index,
  "tx" | "rx", can.Message)`` for every frame sent or received, for a bus recording.

Frames the simulator does not consume (ACK or heartbeats from a flight computer) are counted as
ignored; a 6-DOF vehicle's motor commands are an ``ActuatorCmd`` of mode ``"motors"`` like any other. Malformed frames (:class:`~fsw.icd.codec.IcdError`)
are counted and dropped; the decoder stays usable. A sensor sample the ICD cannot carry (a value
outside the DBC range) is not sent and is counted in ``samples_unsent``, as in
:mod:`simhost.can.lockstep`.

Nothing here waits: ``collect`` reads what is already queued (``recv(timeout=0)``), so the
simulator's loop keeps its own deadlines. Units: validity ticks of 0.01 s on the bus; otherwise SI
as in :mod:`fsw.interface`.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import can

from fsw.icd.codec import Icd
from fsw.interface import ActuatorCmd, SensorFrames
from simhost.can.lockstep import SimulatorBuses, VehicleLink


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


class CanFreeRun(SimulatorBuses):
    """The simulator's CAN side of free-running flight computers, one bus per vehicle."""

    def __init__(self, buses: Sequence[can.BusABC], vehicle_ids: Sequence[int] | None = None,
                 icd: Icd | None = None, idle: ActuatorCmd | None = None) -> None:
        super().__init__(buses, vehicle_ids, icd, idle)
        self._ignored = self._commands = 0

    @property
    def stats(self) -> FreeRunStats:
        return FreeRunStats(self._sent, self._received, self._dropped, self._ignored, self._commands,
                            self._unsent, self._last_error)

    def publish(self, frames_per_vehicle: Sequence[SensorFrames]) -> None:
        """Every vehicle's sensor samples on its own bus, in the order imu, gps, baro, battery."""
        if len(frames_per_vehicle) != len(self._links):
            raise ValueError(f"{len(frames_per_vehicle)} sensor frame sets for {len(self._links)} vehicle buses")
        for i, (link, frames) in enumerate(zip(self._links, frames_per_vehicle)):
            self._send_all(i, self._encode_frames(link.codec, frames))

    def collect(self) -> list[ActuatorArrival]:
        """Drain every bus (no wait); each vehicle's latest actuator command and this drain's count."""
        return [self._drain(i, link) for i, link in enumerate(self._links)]

    def _drain(self, index: int, link: VehicleLink) -> ActuatorArrival:
        arrived = 0
        while True:
            got, value = self._receive(index, 0.0)
            if not got:
                return ActuatorArrival(link.latest, arrived)
            if isinstance(value, ActuatorCmd):
                link.latest = value
                arrived += 1
                self._commands += 1
            elif value is not None:
                self._ignored += 1
