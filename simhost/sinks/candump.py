"""The CAN traffic of a run as one candump log (``candump -L`` format), written by python-can.

Interface:

- :func:`write_candump` ``(record, path) -> int``: writes every CAN frame of every vehicle in
  ``record.bus_log`` to ``path`` and returns the number of frames written. A run without CAN
  traffic writes an empty file and returns 0.
- :func:`can_messages` ``(bus_log) -> list[can.Message]``: the same frames as python-can messages,
  in the order they are written.
- :class:`CandumpSink` ``(path)``: the sink (simhost.sinks.base) that writes the log from the finished
  record; its output names the file and the number of frames (``("candump", "PATH (N frames)")``).

Format: python-can's :class:`can.CanutilsLogWriter`, one line per frame,
``(t_s) vcan{vehicle_id} III#DATA T|R``: the channel names the vehicle whose bus carried the
frame (one bus per vehicle; so also on a rig's own buses, ``--can``, whatever they are called), ``III`` the 11-bit id in hex, ``DATA`` the data bytes in hex.
``can.LogReader(path)`` (or :class:`can.CanutilsLogReader`) reads it back.

Time: the timestamp is the simulated time in seconds from the start of the run (not the Unix
epoch), printed with 6 decimals (µs resolution). Frames of all vehicles are merged in time order;
ties go by vehicle id, then by the order they crossed.

Direction: the log is the simulator's view of each bus. ``"tx"`` (simulator -> flight computer)
is written as transmitted (``T``, ``is_rx=False``), ``"rx"`` (flight computer -> simulator) as
received (``R``, ``is_rx=True``).

Bad input (a non-finite or negative time, an id outside 11 bits, more than 8 data bytes): ValueError
naming the vehicle, the entry and the reason, raised before the file is opened.
"""
from __future__ import annotations

import math
from pathlib import Path

import can

from simhost.record import BusLog, FlightRecord
from simhost.sinks.base import Output, RecordSink

CHANNEL_PREFIX = "vcan"


def can_messages(bus_log: BusLog) -> list[can.Message]:
    """Every logged frame as a ``can.Message`` (timestamp = simulated s), merged in time order."""
    messages: list[can.Message] = []
    for vehicle_id in sorted(bus_log.can):
        channel = f"{CHANNEL_PREFIX}{vehicle_id}"
        for index, entry in enumerate(bus_log.can[vehicle_id]):
            try:
                messages.append(_message(channel, *entry))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"CAN entry {index} of vehicle {vehicle_id}: {exc}") from None
    # sorted() is stable: built in (vehicle id, crossing order), ties keep that order.
    return sorted(messages, key=lambda m: m.timestamp)


def write_candump(record: FlightRecord, path: str | Path) -> int:
    """Write every CAN frame of the run to ``path`` in candump format; the number of frames written."""
    messages = can_messages(record.bus_log)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with can.CanutilsLogWriter(path) as writer:
        for msg in messages:
            writer.on_message_received(msg)
    return len(messages)


def _message(channel: str, t_s: float, direction: str, arbitration_id: int, data: bytes) -> can.Message:
    if not math.isfinite(t_s) or t_s < 0:
        raise ValueError(f"time t_s={t_s!r} is not a finite time >= 0 s")
    # check=True makes python-can reject an id above 0x7FF or more than 8 bytes (classic CAN 2.0A).
    return can.Message(timestamp=float(t_s), arbitration_id=arbitration_id, is_extended_id=False,
                       data=data, channel=channel, is_rx=direction == "rx", check=True)


class CandumpSink(RecordSink):
    """The candump log of every CAN bus of the run, written at the end to ``path``.

    At the end, not batch by batch: frames of all vehicles are merged in time order over the whole run."""

    def __init__(self, path: str | Path) -> None:
        self.path = path
        self.frames: int | None = None      # written, once ended

    def end(self, record: FlightRecord) -> None:
        self.frames = write_candump(record, self.path)

    def outputs(self) -> list[Output]:
        return [] if self.frames is None else [("candump", f"{self.path} ({self.frames} frames)")]
