"""MAVLink telemetry logs (``.tlog``) of a run, one per vehicle, as MAVProxy and QGroundControl write them.

Interface:

- :func:`write_tlogs` ``(record, out_dir, epoch_us=DEFAULT_EPOCH_US) -> list[Path]``: writes
  ``out_dir/vehicle{id}.tlog`` for every vehicle with MAVLink traffic in ``record.bus_log``
  (ascending id; the returned paths in that order). Garbage bytes are logged as a warning per vehicle.
- :func:`build_tlog` ``(datagrams, epoch_us) -> Tlog``: one vehicle's file contents, with the
  number of packets and of garbage bytes dropped.
- :func:`split_datagram` ``(datagram) -> DatagramSplit``: the MAVLink packets in one datagram.
- :class:`TlogSink` ``(out_dir, epoch_us=DEFAULT_EPOCH_US)``: the sink (simhost.sinks.base) that writes
  them from the finished record; its outputs name each file (``("tlog", path)``, ascending id).

Format: for every MAVLink packet, in and out, in the order the datagrams crossed, an 8-byte
big-endian unsigned timestamp (µs since the Unix epoch) and then the packet's raw bytes (MAVLink 1
or 2, signature included). The direction is not stored (the tlog format has no field for it).
``pymavlink.mavutil.mavlink_connection(path)`` reads it back, ``msg._timestamp`` in seconds.

Splitting: a UDP datagram may hold several packets; pymavlink's parser (common dialect, robust
parsing) splits it and each packet gets its own timestamp. Bytes that are not a valid packet
(bad prefix, bad CRC, a packet cut off at the end of the datagram: UDP never continues a packet
in the next datagram) are dropped and counted. Well-framed packets of messages outside the common
dialect are kept as they came (a reader with a larger dialect may know them).

Time: timestamp_us = epoch_us + round(t_s · 10⁶), t_s the simulated time the datagram crossed.
The epoch is a fixed constant (2026-01-01T00:00:00Z by default) so a replay with the same seed
writes the same bytes.

Bad input (a negative or non-finite time, a negative epoch): ValueError naming the vehicle, the
entry and the reason; every vehicle is checked before any file is written.
"""
from __future__ import annotations

import logging
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

from simhost.record import FlightRecord
from simhost.sinks.base import Output, RecordSink

log = logging.getLogger(__name__)

DEFAULT_EPOCH_US = 1_767_225_600_000_000   # 2026-01-01T00:00:00Z
_TIMESTAMP = struct.Struct(">Q")
_MAX_TIMESTAMP_US = 2**64 - 1


@dataclass(frozen=True, slots=True)
class DatagramSplit:
    """The packets of one datagram (raw bytes each) and the number of bytes that were no packet."""

    packets: list[bytes]
    garbage_bytes: int


@dataclass(frozen=True, slots=True)
class Tlog:
    """One vehicle's tlog contents, the number of packets in it and of garbage bytes dropped."""

    data: bytes
    packets: int
    garbage_bytes: int


def split_datagram(datagram: bytes) -> DatagramSplit:
    """The MAVLink packets in ``datagram``, in order, and the count of bytes belonging to none."""
    # A fresh parser per datagram (~2 µs): a packet cut off at the end must not swallow the next datagram.
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    packets: list[bytes] = []
    garbage = 0
    for msg in parser.parse_buffer(datagram) or ():
        if msg.get_type() == "BAD_DATA":
            garbage += len(msg.get_msgbuf())
        else:
            packets.append(bytes(msg.get_msgbuf()))
    return DatagramSplit(packets, garbage + parser.buf_len())


def timestamp_us(epoch_us: int, t_s: float) -> int:
    """The tlog timestamp (µs since the Unix epoch) of simulated time ``t_s``."""
    if not math.isfinite(t_s) or t_s < 0:
        raise ValueError(f"time t_s={t_s!r} is not a finite time >= 0 s")
    stamp = epoch_us + round(float(t_s) * 1e6)
    if stamp > _MAX_TIMESTAMP_US:
        raise ValueError(f"time t_s={t_s!r} overflows the 64-bit µs timestamp")
    return stamp


def build_tlog(datagrams: Sequence[tuple[float, str, bytes]], epoch_us: int = DEFAULT_EPOCH_US) -> Tlog:
    """One vehicle's tlog from its ``(t_s, direction, datagram)`` entries, in their order."""
    _check_epoch(epoch_us)
    chunks: list[bytes] = []
    packets = garbage = 0
    for index, (t_s, _direction, datagram) in enumerate(datagrams):
        try:
            prefix = _TIMESTAMP.pack(timestamp_us(epoch_us, t_s))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"MAVLink entry {index}: {exc}") from None
        split = split_datagram(datagram)
        garbage += split.garbage_bytes
        packets += len(split.packets)
        for packet in split.packets:
            chunks.append(prefix)
            chunks.append(packet)
    return Tlog(b"".join(chunks), packets, garbage)


def write_tlogs(record: FlightRecord, out_dir: str | Path, epoch_us: int = DEFAULT_EPOCH_US) -> list[Path]:
    """Write ``vehicle{id}.tlog`` in ``out_dir`` for each vehicle with MAVLink traffic; the paths, by id."""
    tlogs: dict[int, Tlog] = {}
    for vehicle_id in sorted(record.bus_log.mavlink):
        entries = record.bus_log.mavlink[vehicle_id]
        if not entries:
            continue
        try:
            tlogs[vehicle_id] = build_tlog(entries, epoch_us)
        except ValueError as exc:
            raise ValueError(f"tlog of vehicle {vehicle_id}: {exc}") from None
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for vehicle_id, tlog in tlogs.items():
        path = out_dir / f"vehicle{vehicle_id}.tlog"
        path.write_bytes(tlog.data)
        if tlog.garbage_bytes:
            log.warning("%s: dropped %d garbage bytes (not MAVLink packets); wrote %d packets",
                        path, tlog.garbage_bytes, tlog.packets)
        paths.append(path)
    return paths


def _check_epoch(epoch_us: int) -> None:
    if isinstance(epoch_us, bool) or not isinstance(epoch_us, int) or not 0 <= epoch_us <= _MAX_TIMESTAMP_US:
        raise ValueError(f"epoch_us={epoch_us!r} is not a whole number of µs in [0, 2^64)")


class TlogSink(RecordSink):
    """Every vehicle's tlog, written at the end to ``out_dir`` (the record's bus log holds the traffic)."""

    def __init__(self, out_dir: str | Path, epoch_us: int = DEFAULT_EPOCH_US) -> None:
        self.out_dir = out_dir
        self.epoch_us = epoch_us
        self.paths: list[Path] = []

    def end(self, record: FlightRecord) -> None:
        self.paths = write_tlogs(record, self.out_dir, self.epoch_us)

    def outputs(self) -> list[Output]:
        return [("tlog", str(path)) for path in self.paths]
