"""The CAN codec: typed records <-> python-can frames, as the DBC (``fsw/icd/fsil.dbc``) lays them out.

Interface:

- :class:`Icd` — the loaded DBC with its lookup tables (``Icd.load(path=None)``): message specs
  by name and id, the tick period ``tick_s`` (0.01 s) and the node ids.
- :class:`IcdCodec` (the encoder, one per sending side) — ``encode_imu(ImuSample)`` (2 frames),
  ``encode_gps(GpsFix)`` (4 frames), ``encode_baro``, ``encode_battery``, ``encode_mag(MagSample)``,
  ``encode_esc(EscSample)``, ``encode_actuator(ActuatorCmd)`` (any of its three modes),
  ``encode_node_status(NodeStatus)``, ``encode_sync(tick)``, ``encode_ack(tick, node_id)`` and
  ``encode(record)`` (any of these by type); each returns ``list[can.Message]`` in sending order.
  ``decoder()`` makes a :class:`Decoder` on the same ICD.
- :class:`Decoder` (one per receiving side) — ``decode(msg) -> DecodedFrame``: one ``can.Message``
  at a time. ``DecodedFrame.value`` is the decoded record (``ImuSample``, ``GpsFix``,
  ``BaroSample``, ``BatterySample``, ``MagSample``, ``EscSample``, ``ActuatorCmd`` (mode thrust,
  velocity or motors), :class:`NodeStatus`, :class:`Sync`, :class:`Ack`), or None for a frame that opens or continues
  a multi-frame sample. ``DecodedFrame.counter`` is the frame's rolling counter, so a repeat can
  be told from a fresh frame (FDIR's heartbeat compares it with the previous one).
- :class:`IcdError` (a ValueError) — a frame or record the ICD cannot carry: it names the CAN id,
  the message and the reason. A decoder that raises it has dropped the frame and changed nothing
  else, so it stays usable.

Counters. Every periodic frame carries a rolling counter (4 bits; 8 bits for GPS). For records
that carry their own ``counter`` (the sensor samples) the wire counter is that counter modulo
2^bits: the counter belongs to the sending node, so a stuck node that repeats its last frame
(simhost's ``stuck`` fault) stays visible as a repeat after the bus. An ``ActuatorCmd`` carries
its freshness sequence ``seq``; ACT_CMD's counter (in all three modes) is ``seq`` modulo 16, so a
flight software that re-sends a stale command repeats the counter, and the decoded
``ActuatorCmd.seq`` is the wire counter. For the records without one (heartbeats, SYNC, ACK) the encoder keeps one rolling counter per message name, i.e. per
(message, instance). Decoded samples carry the wire counter.

Multi-frame samples. An IMU sample is an ACCEL frame then a GYRO frame; a GPS fix is POS_EN,
POS_U, VEL, STATUS, in that (ascending id) order, all with the fix's sequence counter. The first
part opens a sample (abandoning an unfinished one, which can no longer complete); each later
part must carry the open sample's counter and come next in order, or it is rejected as a mix of
two samples; the last part completes it.

End-to-end protection (AUTOSAR E2E style, in the spirit of DroneCAN's transfer CRC). CAN's own CRC-15
destroys a frame with a bit error on the wire, but not a payload corrupted before it (a node's memory or
controller, a gateway): every sensor sample carries a CRC-8 (:func:`crc8`, SAE J1850, AUTOSAR E2E Profile
1's polynomial 0x1D) over its data id (its first part's CAN id, 2 bytes little-endian) and the payload of
each of its parts with the CRC byte zero, in part order, next to its alive counter. The CRC is a byte of
its own: in a spare byte of the sample (BARO1, GPSi_POS_U, ESCk_STATUS: one more data byte) or, when
its data frames use all 64 bits (IMU, MAG1, BAT1), in an ``_E2E`` part of two bytes (the CRC and the
counter) that completes the sample. The decoder checks it when the sample completes and drops a sample
that does not match (IcdError, counted by the receiver). The actuator command (ACT_CMD) has no CRC: its
four 14-bit motor commands use every bit, and the simulator's ESCs are its receivers.

Time of validity. Sensor frames carry their validity tick modulo 4096 (12 bits, 40.96 s); the
decoder restores the full tick as the one nearest its reference tick, the latest SYNC it decoded
(or :meth:`Decoder.set_reference_tick`). A GPS fix's validity tick travels with it, so its
latency (0.15 s) is known to the receiver. Times are rounded to the tick (0.01 s).

Values are quantised to each signal's resolution (round to nearest) and must lie in the DBC's
[minimum, maximum] after quantisation; a non-finite or out-of-range value raises IcdError.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import IntEnum
from typing import Mapping, Union

import can
import numpy as np
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage
from cantools.database.can import Signal as DbcSignal

from fsw.icd import load_database
from fsw.interface import ActuatorCmd, BaroSample, BatterySample, EscSample, GpsFix, ImuSample, MagSample

HEARTBEAT_BASE_ID = 0x700          # NODE_STATUS_<node> is sent on 0x700 + node id (as CANopen)
IMU_PARTS = ("ACCEL", "GYRO", "E2E")
GPS_PARTS = ("POS_EN", "POS_U", "VEL", "STATUS")
# The parts of each multi-frame sample, in sending (ascending id) order; "" is the message named by its
# prefix and instance alone (MAG1, BAT1). E2E: the sample's CRC frame, for samples whose data frames are full.
SAMPLE_PARTS = {"imu": IMU_PARTS, "gps": GPS_PARTS, "mag": ("", "E2E"), "battery": ("", "E2E")}
NAME_PREFIX = {"imu": "IMU", "gps": "GPS", "mag": "MAG", "battery": "BAT"}
COUNTER = "counter"
CRC = "crc"
ENU = "enu"                        # axis suffixes of world-frame vectors; body-frame ones are x, y, z


class NodeHealth(IntEnum):
    """DroneCAN NodeStatus health."""

    OK = 0
    WARNING = 1
    ERROR = 2
    CRITICAL = 3


class NodeMode(IntEnum):
    """DroneCAN NodeStatus mode."""

    OPERATIONAL = 0
    INITIALIZATION = 1
    MAINTENANCE = 2
    SOFTWARE_UPDATE = 3
    OFFLINE = 7


@dataclass(frozen=True, slots=True)
class Sync:
    """Lockstep SYNC(t): every sensor frame valid at tick ``tick`` (time ``t_s``, s) has been sent."""

    tick: int
    t_s: float


@dataclass(frozen=True, slots=True)
class Ack:
    """Lockstep ACK(t) from flight computer ``node_id``: it ran tick ``tick`` and sent its actuator frames."""

    tick: int
    t_s: float
    node_id: int


@dataclass(frozen=True, slots=True)
class NodeStatus:
    """A node's heartbeat: its node id, health, mode and uptime (whole simulated seconds)."""

    node_id: int
    uptime_s: int
    health: NodeHealth = NodeHealth.OK
    mode: NodeMode = NodeMode.OPERATIONAL


Record = Union[ImuSample, GpsFix, BaroSample, BatterySample, MagSample, EscSample, ActuatorCmd, NodeStatus,
               Sync, Ack]


@dataclass(frozen=True, slots=True)
class DecodedFrame:
    """One received frame: its id and DBC name, the source it belongs to (``imu1``, ``gps2``,
    ``baro1``, ``mag1``, ``battery1``, ``esc3``, ``actuator``, ``sync``, ``ack``, ``node:fc``), its rolling
    counter, and the decoded record (None while a multi-frame sample is still incomplete)."""

    frame_id: int
    name: str
    source: str
    counter: int
    value: Record | None


class IcdError(ValueError):
    """A frame or record the ICD cannot carry; ``frame_id`` and ``name`` are None when unknown."""

    def __init__(self, frame_id: int | None, name: str | None, reason: str, orphan: bool = False) -> None:
        self.frame_id, self.name, self.reason = frame_id, name, reason
        # a well-formed part of a sample that cannot complete (an earlier part lost): a loss, not corruption
        self.orphan = orphan
        where = f"CAN id 0x{frame_id:03X}" if frame_id is not None else "CAN id ?"
        super().__init__(f"{where} ({name or 'unknown message'}): {reason}")


def _crc8_table(poly: int = 0x1D) -> bytes:
    table = bytearray(256)
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table[byte] = crc
    return bytes(table)


_CRC8_TABLE = _crc8_table()


def crc8(data: bytes) -> int:
    """CRC-8/SAE-J1850 of ``data`` (poly 0x1D, init 0xFF, xor-out 0xFF; AUTOSAR's Crc_CalculateCRC8):
    one table look-up per byte. ``crc8(b"123456789") == 0x4B``."""
    crc, table = 0xFF, _CRC8_TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ 0xFF


# -- the ICD as tables ------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SignalSpec:
    """One signal: physical = raw · scale + offset, raw limited to [raw_min, raw_max] (the DBC's range)."""

    name: str
    scale: float
    offset: float
    minimum: float
    maximum: float
    unit: str
    length: int
    raw_min: int
    raw_max: int

    @classmethod
    def of(cls, sig: DbcSignal) -> SignalSpec:
        lo = sig.minimum if sig.minimum is not None else _bit_range(sig)[0] * sig.scale + sig.offset
        hi = sig.maximum if sig.maximum is not None else _bit_range(sig)[1] * sig.scale + sig.offset
        spec = cls(sig.name, float(sig.scale), float(sig.offset), float(lo), float(hi), sig.unit or "",
                   sig.length, round((lo - sig.offset) / sig.scale), round((hi - sig.offset) / sig.scale))
        bit_lo, bit_hi = _bit_range(sig)
        if not bit_lo <= spec.raw_min <= spec.raw_max <= bit_hi:
            raise ValueError(f"DBC signal {sig.name}: range [{lo}, {hi}] does not fit {sig.length} bits")
        return spec

    @property
    def modulus(self) -> int:
        return 1 << self.length

    def raw_from_value(self, value: float) -> int:
        """The raw integer for a physical value, rounded to the resolution; ValueError if it cannot be sent."""
        if not math.isfinite(value):
            raise ValueError(f"{self.name} is {value}")
        return self.check_raw(round((value - self.offset) / self.scale), value)

    def check_raw(self, raw: int, value: float | None = None) -> int:
        """``raw`` if it lies in the declared range; ValueError naming the signal otherwise."""
        if not self.raw_min <= raw <= self.raw_max:
            shown = value if value is not None else self.value(raw)
            unit = f" {self.unit}" if self.unit else ""
            raise ValueError(f"{self.name} = {shown:g}{unit} outside [{self.minimum:g}, {self.maximum:g}]{unit}")
        return raw

    def value(self, raw: int) -> float:
        return raw * self.scale + self.offset


def _bit_range(sig: DbcSignal) -> tuple[int, int]:
    return (-(1 << (sig.length - 1)), (1 << (sig.length - 1)) - 1) if sig.is_signed else (0, (1 << sig.length) - 1)


@dataclass(frozen=True, slots=True)
class MessageSpec:
    """One DBC message and its role: ``kind`` (imu, gps, baro, mag, battery, esc, node, actuator, sync,
    ack), ``instance`` (1-based; the node id for heartbeats), ``part`` of ``parts`` for multi-frame
    samples, and ``source``, the name the decoded frames are reported under."""

    frame_id: int
    name: str
    length: int
    sender: str
    kind: str
    instance: int
    part: int
    parts: int
    source: str
    signals: Mapping[str, SignalSpec]
    dbc: DbcMessage
    crc_byte: int | None = None        # the byte of its ``crc`` signal (a whole byte), if it carries one
    layout: BitLayout | None = None    # its signals' bit fields, built once; None: multiplexed (cantools lays it out)

    def pack(self, raws: Mapping[str, int]) -> bytes:
        """The payload of raw integers (every signal's, each already in its range)."""
        if self.layout is None:
            return self.dbc.encode(raws, scaling=False, strict=False, padding=False)
        return self.layout.pack(raws)

    def unpack(self, data: bytes) -> dict[str, int]:
        """Every signal's raw integer in a payload of this message's length."""
        if self.layout is None:
            return {name: int(raw) for name, raw in self.dbc.decode(data, decode_choices=False, scaling=False).items()}
        return self.layout.unpack(data)


class BitLayout:
    """A non-multiplexed message's signals as bit fields of its payload read as one little-endian integer
    (every signal of the ICD is little-endian, Intel order: a signal's start bit is its least significant
    bit's index in that integer). Built once from the DBC, so a frame is packed and unpacked with a few
    integer operations per signal instead of cantools' generic path; the two agree bit for bit
    (tests/test_can_icd.py checks every message against cantools)."""

    __slots__ = ("length", "fields", "checked")

    def __init__(self, m: DbcMessage, ranges: Mapping[str, tuple[int, int]] | None = None) -> None:
        """``ranges``: each signal's declared raw range (:class:`SignalSpec` ``raw_min``, ``raw_max``), which
        :meth:`unpack_in_range` checks as it unpacks."""
        if m.is_multiplexed() or any(s.byte_order != "little_endian" or s.is_float for s in m.signals):
            raise ValueError(f"DBC message {m.name}: a bit layout needs plain little-endian integer signals")
        self.length = m.length
        # (name, start bit, mask, sign bit or 0, two's-complement modulus)
        self.fields = tuple((s.name, s.start, (1 << s.length) - 1, (1 << (s.length - 1)) if s.is_signed else 0,
                             1 << s.length) for s in m.signals)
        bounds = ranges or {}
        self.checked = tuple((*f, *bounds.get(f[0], (-math.inf, math.inf))) for f in self.fields)

    def pack(self, raws: Mapping[str, int]) -> bytes:
        word = 0
        for name, start, mask, _, _ in self.fields:
            word |= (raws[name] & mask) << start
        return word.to_bytes(self.length, "little")

    def unpack(self, data: bytes) -> dict[str, int]:
        word = int.from_bytes(data, "little")
        raws = {}
        for name, start, mask, sign, modulus in self.fields:
            raw = (word >> start) & mask
            raws[name] = raw - modulus if sign and raw & sign else raw
        return raws

    def unpack_in_range(self, data: bytes) -> dict[str, int] | None:
        """:meth:`unpack`, or None if a signal lies outside its declared raw range (the caller says which)."""
        word = int.from_bytes(data, "little")
        raws = {}
        for name, start, mask, sign, modulus, lo, hi in self.checked:
            raw = (word >> start) & mask
            if sign and raw & sign:
                raw -= modulus
            if not lo <= raw <= hi:
                return None
            raws[name] = raw
        return raws


@dataclass(frozen=True, slots=True)
class E2eSpec:
    """A sample's end-to-end check: its data id (2 bytes), where its CRC byte sits in the concatenated
    payloads of its parts (``offset``), and in which part (``part``) and byte of that part (``byte``)."""

    data_id: bytes
    part: int
    byte: int
    offset: int


_ROLES: tuple[tuple[str, str], ...] = (
    (r"IMU(\d+)_(ACCEL|GYRO|E2E)", "imu"), (r"GPS(\d+)_(POS_EN|POS_U|VEL|STATUS)", "gps"),
    (r"BARO(\d+)", "baro"), (r"MAG(\d+)(?:_(E2E))?", "mag"), (r"BAT(\d+)(?:_(E2E))?", "battery"),
    (r"ESC(\d+)_STATUS", "esc"),
    (r"NODE_STATUS_(\w+)", "node"), (r"ACT_CMD", "actuator"), (r"SYNC", "sync"), (r"ACK", "ack"))


class Icd:
    """The loaded ICD: message specs by name and by id, the tick period (s) and the node ids."""

    def __init__(self, db: Database) -> None:
        self.db = db
        self.node_ids: Mapping[str, int] = {n.name: int(n.dbc.attributes["NodeId"].value) for n in db.nodes}
        self.node_names: Mapping[int, str] = {nid: name for name, nid in self.node_ids.items()}
        specs = [self._spec(m) for m in db.messages]
        self.by_name: Mapping[str, MessageSpec] = {s.name: s for s in specs}
        self.by_id: Mapping[int, MessageSpec] = {s.frame_id: s for s in specs}
        self.tick_s = self.by_name["SYNC"].signals["tick"].scale
        self._check_part_order()
        self.e2e: Mapping[str, E2eSpec] = self._e2e_specs()

    @classmethod
    def load(cls, path: str | None = None) -> Icd:
        return cls(load_database(path))

    def message(self, name: str) -> MessageSpec:
        try:
            return self.by_name[name]
        except KeyError:
            raise IcdError(None, name, "no such message in the ICD") from None

    def tick_of(self, t_s: float) -> int:
        """The tick nearest ``t_s`` (s)."""
        if not math.isfinite(t_s):
            raise ValueError(f"time is {t_s}")
        return round(t_s / self.tick_s)

    def time_of(self, tick: int) -> float:
        return tick * self.tick_s

    def _spec(self, m: DbcMessage) -> MessageSpec:
        if m.is_extended_frame or m.is_fd or m.length > 8:
            raise ValueError(f"DBC message {m.name}: not a classic CAN 2.0A frame")
        for pattern, kind in _ROLES:
            match = re.fullmatch(pattern, m.name)
            if match:
                break
        else:
            raise ValueError(f"DBC message {m.name}: no role in the codec")
        instance, part, parts, source = 1, 0, 1, kind
        if kind in SAMPLE_PARTS:
            names = SAMPLE_PARTS[kind]
            instance, part, parts = int(match.group(1)), names.index(match.group(2) or ""), len(names)
            source = f"{kind}{instance}"
        elif kind in ("baro", "esc"):
            instance = int(match.group(1))
            source = f"{kind}{instance}"
        elif kind == "node":
            instance = self.node_ids[match.group(1)]
            source = f"node:{match.group(1).lower()}"
            if m.frame_id != HEARTBEAT_BASE_ID + instance:
                raise ValueError(f"DBC message {m.name}: id 0x{m.frame_id:03X} is not 0x700 + node id {instance}")
        signals = {s.name: SignalSpec.of(s) for s in m.signals}
        if COUNTER not in signals:
            raise ValueError(f"DBC message {m.name}: no rolling counter")
        crc_byte = None
        if CRC in signals:
            sig = next(s for s in m.signals if s.name == CRC)
            if sig.start % 8 or sig.length != 8 or sig.is_signed:
                raise ValueError(f"DBC message {m.name}: its crc must be one unsigned whole byte")
            crc_byte = sig.start // 8
        layout = None if m.is_multiplexed() else BitLayout(m, {n: (g.raw_min, g.raw_max) for n, g in signals.items()})
        return MessageSpec(m.frame_id, m.name, m.length, m.senders[0], kind, instance, part, parts, source,
                           signals, m, crc_byte, layout)

    def parts_of(self, source: str) -> tuple[MessageSpec, ...]:
        """The message specs of a sample source (``imu1``), in part order."""
        return tuple(sorted((s for s in self.by_name.values() if s.source == source), key=lambda s: s.part))

    def _e2e_specs(self) -> dict[str, E2eSpec]:
        """Every sensor sample's end-to-end check: one CRC byte per sample, in one of its parts."""
        out: dict[str, E2eSpec] = {}
        for source in sorted({s.source for s in self.by_name.values() if s.kind in _SENSOR_KINDS}):
            parts = self.parts_of(source)
            carriers = [p for p in parts if p.crc_byte is not None]
            if len(carriers) != 1:
                raise ValueError(f"DBC: the sample {source} must carry exactly one crc byte, has {len(carriers)}")
            k = carriers[0].part
            offset = sum(p.length for p in parts[:k]) + carriers[0].crc_byte
            out[source] = E2eSpec(parts[0].frame_id.to_bytes(2, "little"), k, carriers[0].crc_byte, offset)
        return out

    def _check_part_order(self) -> None:
        """Parts are sent in ascending id order, so a queue that arbitrates by id cannot reorder them."""
        for source in sorted({s.source for s in self.by_name.values() if s.parts > 1}):
            parts = sorted((s for s in self.by_name.values() if s.source == source), key=lambda s: s.part)
            if [p.frame_id for p in parts] != sorted(p.frame_id for p in parts) or len(parts) != parts[0].parts:
                raise ValueError(f"DBC: the parts of {source} are incomplete or not in ascending id order")


# -- encoding -----------------------------------------------------------------------------------


class IcdCodec:
    """The encoder of one sending side: records -> ``can.Message`` lists, one rolling counter per message."""

    def __init__(self, icd: Icd | None = None) -> None:
        self.icd = icd if icd is not None else Icd.load()
        self._counters: dict[str, int] = {}
        self._imu_specs: dict[int, tuple[MessageSpec, ...]] = {}     # per IMU instance: its parts' specs

    def decoder(self, reference_tick: int = 0) -> Decoder:
        """A decoder on the same ICD."""
        return Decoder(self.icd, reference_tick)

    def encode(self, record: Record) -> list[can.Message]:
        """Any record this codec carries, by its type."""
        encoders = ((ImuSample, self.encode_imu), (GpsFix, self.encode_gps), (BaroSample, self.encode_baro),
                    (BatterySample, self.encode_battery), (MagSample, self.encode_mag),
                    (EscSample, self.encode_esc), (ActuatorCmd, self.encode_actuator),
                    (NodeStatus, self.encode_node_status))
        for record_type, encoder in encoders:
            if isinstance(record, record_type):
                return encoder(record)
        if isinstance(record, Sync):
            return self.encode_sync(record.tick)
        if isinstance(record, Ack):
            return self.encode_ack(record.tick, record.node_id)
        raise IcdError(None, None, f"no message carries a {type(record).__name__}")

    # -- sensor samples: the sample's own counter, modulo the field ---------------------------
    def encode_imu(self, sample: ImuSample) -> list[can.Message]:
        """An IMU sample as its ACCEL and GYRO frames (specific force m/s², rates rad/s, body FLU)."""
        specs = self._imu_specs.get(sample.instance)
        if specs is None:
            specs = self._imu_specs[sample.instance] = tuple(self.icd.message(f"IMU{sample.instance}_{part}")
                                                              for part in IMU_PARTS)
        accel, gyro, e2e = specs
        tick = self._tick(accel, sample.t_s)
        counter = sample.counter % accel.signals[COUNTER].modulus
        return self._seal(accel.source, [
            self._frame(accel, _axes(accel, "accel", sample.accel_mps2), {COUNTER: counter, "t_valid": tick}),
            self._frame(gyro, _axes(gyro, "gyro", sample.gyro_rps), {COUNTER: counter}),
            self._frame(e2e, {}, {COUNTER: counter})])

    def encode_gps(self, fix: GpsFix) -> list[can.Message]:
        """A GPS fix as its four parts, all carrying the fix's sequence counter (ENU m, m/s)."""
        pos_en, pos_u, vel, status = (self.icd.message(f"GPS{fix.instance}_{part}") for part in GPS_PARTS)
        seq = {COUNTER: fix.counter % pos_en.signals[COUNTER].modulus}
        pos = _axes(pos_en, "pos", fix.pos_m, ENU)
        return self._seal(pos_en.source, [
            self._frame(pos_en, {"pos_e": pos["pos_e"], "pos_n": pos["pos_n"]}, seq),
            self._frame(pos_u, {"pos_u": pos["pos_u"]}, {**seq, "t_valid": self._tick(pos_u, fix.t_s)}),
            self._frame(vel, _axes(vel, "vel", fix.vel_mps, ENU), seq),
            self._frame(status, {"h_acc": fix.h_acc_m, "v_acc": fix.v_acc_m, "s_acc": fix.s_acc_mps,
                                 "fix_type": fix.fix_type, "satellites": fix.satellites}, seq),
        ])

    def encode_baro(self, sample: BaroSample) -> list[can.Message]:
        """Altitude above home (m)."""
        spec = self.icd.message(f"BARO{sample.instance}")
        return self._seal(spec.source, [self._frame(spec, {"alt": sample.alt_m}, self._sample_raw(spec, sample))])

    def encode_battery(self, sample: BatterySample) -> list[can.Message]:
        """Voltage (V), current (A, discharging positive), remaining (0..1)."""
        spec = self.icd.message(f"BAT{sample.instance}")
        e2e = self.icd.message(f"BAT{sample.instance}_E2E")
        values = {"voltage": sample.voltage_v, "current": sample.current_a, "remaining": sample.remaining}
        raw = self._sample_raw(spec, sample)
        return self._seal(spec.source, [self._frame(spec, values, raw), self._frame(e2e, {}, {COUNTER: raw[COUNTER]})])

    def encode_mag(self, sample: MagSample) -> list[can.Message]:
        """The magnetic field (gauss, body FLU) as one MAG frame."""
        spec = self.icd.message(f"MAG{sample.instance}")
        e2e = self.icd.message(f"MAG{sample.instance}_E2E")
        raw = self._sample_raw(spec, sample)
        return self._seal(spec.source, [self._frame(spec, _axes(spec, "field", sample.field_gauss), raw),
                                        self._frame(e2e, {}, {COUNTER: raw[COUNTER]})])

    def encode_esc(self, sample: EscSample) -> list[can.Message]:
        """One ESC's rotor speed (rpm) and motor current (A) as its ESCk_STATUS frame."""
        spec = self.icd.message(f"ESC{sample.instance}_STATUS")
        values = {"speed": sample.rpm, "current": sample.current_a}
        return self._seal(spec.source, [self._frame(spec, values, self._sample_raw(spec, sample))])

    # -- records without a counter: the encoder's rolling counter ------------------------------
    def encode_actuator(self, cmd: ActuatorCmd) -> list[can.Message]:
        """The thrust vector (N, ENU), velocity set-point (m/s, ENU) or four motor commands ([0, 1],
        quad-X order) as one ACT_CMD frame, its counter the command's freshness sequence ``cmd.seq``
        modulo 16."""
        spec = self.icd.message("ACT_CMD")
        modes = {"thrust": 0, "velocity": 1, "motors": 2}
        if cmd.mode not in modes:
            raise IcdError(spec.frame_id, spec.name, f"unknown actuator mode {cmd.mode!r}")
        mode = modes[cmd.mode]
        flat = np.asarray(cmd.value, dtype=float).reshape(-1)
        if cmd.mode == "motors":
            if len(flat) != len(MOTOR_SIGNALS):
                raise IcdError(spec.frame_id, spec.name, f"motors: {len(flat)} commands, not {len(MOTOR_SIGNALS)}")
            values = dict(zip(MOTOR_SIGNALS, (float(u) for u in flat)))
        else:
            values = _axes(spec, "thrust" if mode == 0 else "vel", flat, ENU)
        # The counter is the command's freshness sequence, not the encoder's: a hung flight
        # software that re-sends its last command repeats its counter, which the ESCs see.
        counter = cmd.seq % spec.signals[COUNTER].modulus
        return [self._frame(spec, values, {"mode": mode, COUNTER: counter})]

    def encode_node_status(self, status: NodeStatus) -> list[can.Message]:
        node = self.icd.node_names.get(status.node_id)
        if node is None:
            raise IcdError(None, None, f"no node with node id {status.node_id}")
        spec = self.icd.message(f"NODE_STATUS_{node}")
        values = {"uptime": status.uptime_s, "node_id": status.node_id, "health": int(status.health),
                  "mode": int(status.mode)}
        return [self._frame(spec, values, self._next(spec))]

    def encode_sync(self, tick: int) -> list[can.Message]:
        """SYNC(tick): sent after every sensor frame valid at ``tick``."""
        spec = self.icd.message("SYNC")
        return [self._frame(spec, {}, {"tick": tick, **self._next(spec)})]

    def encode_ack(self, tick: int, node_id: int | None = None) -> list[can.Message]:
        """ACK(tick) from flight computer ``node_id`` (default: the ACK message's sender), after its actuator frames."""
        spec = self.icd.message("ACK")
        own_id = self.icd.node_ids[spec.sender]
        node_id = own_id if node_id is None else node_id
        if node_id != own_id:
            raise IcdError(spec.frame_id, spec.name, f"node id {node_id} does not send ACK (its sender is "
                                                     f"{spec.sender}, node id {own_id})")
        return [self._frame(spec, {"node_id": node_id}, {"tick": tick, **self._next(spec)})]

    # -- helpers ---------------------------------------------------------------------------------
    def _seal(self, source: str, frames: list[can.Message]) -> list[can.Message]:
        """The sample's frames with its CRC byte set (it was encoded as zero): see the module docstring."""
        e2e = self.icd.e2e[source]
        payload = b"".join(bytes(m.data) for m in frames)
        frames[e2e.part].data[e2e.byte] = crc8(e2e.data_id + payload)
        return frames

    def _next(self, spec: MessageSpec) -> dict[str, int]:
        """This message's rolling counter for the frame being built; advanced only when the frame is."""
        return {COUNTER: self._counters.get(spec.name, 0)}

    def _sample_raw(self, spec: MessageSpec,
                    sample: BaroSample | BatterySample | MagSample | EscSample) -> dict[str, int]:
        return {COUNTER: sample.counter % spec.signals[COUNTER].modulus, "t_valid": self._tick(spec, sample.t_s)}

    def _tick(self, spec: MessageSpec, t_s: float) -> int:
        try:
            return self.icd.tick_of(t_s)
        except ValueError as exc:
            raise IcdError(spec.frame_id, spec.name, f"time of validity: {exc}") from None

    def _frame(self, spec: MessageSpec, values: Mapping[str, float], raw: Mapping[str, int]) -> can.Message:
        """One frame from physical ``values`` and raw integers (counter, ticks, multiplexer)."""
        raws: dict[str, int] = {CRC: 0} if spec.crc_byte is not None else {}
        try:
            for name, value in values.items():
                raws[name] = spec.signals[name].raw_from_value(float(value))
            for name, value in raw.items():
                sig = spec.signals[name]
                wrapped = value % sig.modulus if name == "t_valid" else int(value)
                raws[name] = sig.check_raw(wrapped)
        except ValueError as exc:
            raise IcdError(spec.frame_id, spec.name, str(exc)) from None
        data = spec.pack(raws)
        if spec.kind in _COUNTED_KINDS:
            self._counters[spec.name] = (raws[COUNTER] + 1) % spec.signals[COUNTER].modulus
        return can.Message(arbitration_id=spec.frame_id, data=bytearray(data), is_extended_id=False, dlc=spec.length)


_COUNTED_KINDS = frozenset({"actuator", "node", "sync", "ack"})   # the encoder owns their counters
_SENSOR_KINDS = frozenset({"imu", "gps", "baro", "mag", "battery", "esc"})   # samples, end-to-end protected
MOTOR_SIGNALS = ("motor1", "motor2", "motor3", "motor4")         # ACT_CMD mode 2, quad-X order


def _axes(spec: MessageSpec, prefix: str, vec, axes: str = "xyz") -> dict[str, float]:
    """A 3-vector as its signals ``<prefix>_<axis>``."""
    comps = tuple(vec)
    if len(comps) != 3:
        raise IcdError(spec.frame_id, spec.name, f"{prefix}: {len(comps)} components, not 3")
    return {name: float(c) for name, c in zip(_vec_names(prefix, axes), comps)}


# -- decoding -----------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _OpenSample:
    """A multi-frame sample being reassembled: its counter, the next part expected, the raws so far."""

    counter: int
    next_part: int
    raws: Mapping[str, int]
    payload: bytes                     # the parts' data so far, for the sample's CRC


class Decoder:
    """The decoder of one receiving side: ``decode(msg)`` per frame, raising IcdError on a bad frame."""

    def __init__(self, icd: Icd | None = None, reference_tick: int = 0) -> None:
        self.icd = icd if icd is not None else Icd.load()
        self._reference_tick = reference_tick
        self._open: dict[str, _OpenSample] = {}
        self._parts: dict[str, tuple[str, ...]] = {}                  # per message: its sample's part names
        self._sample_signals: dict[str, dict[str, SignalSpec]] = {}   # per last part: every part's signals

    @property
    def reference_tick(self) -> int:
        """The tick that 12-bit validity ticks are restored around: the latest SYNC's."""
        return self._reference_tick

    def set_reference_tick(self, tick: int) -> None:
        """For a receiver without SYNC frames: the current tick, from its own clock."""
        self._reference_tick = tick

    def decode(self, msg: can.Message) -> DecodedFrame:
        """One received frame; IcdError (naming the id and the reason) if it is malformed."""
        spec = self._spec_of(msg)
        data = bytes(msg.data)
        raws = self._raws(spec, data)
        counter = raws[COUNTER]
        if spec.parts > 1:
            return DecodedFrame(spec.frame_id, spec.name, spec.source, counter, self._reassemble(spec, raws, data))
        if spec.crc_byte is not None:
            self._check_e2e(spec, data)
        value = self._single(spec, raws)
        if isinstance(value, Sync):
            self._reference_tick = value.tick
        return DecodedFrame(spec.frame_id, spec.name, spec.source, counter, value)

    # -- frame checks --------------------------------------------------------------------------
    def _spec_of(self, msg: can.Message) -> MessageSpec:
        frame_id = msg.arbitration_id
        spec = self.icd.by_id.get(frame_id)
        if (spec is not None and not (msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or msg.is_fd)
                and msg.dlc == spec.length and len(msg.data) == spec.length):
            return spec                 # the common frame; anything else is judged below, in this order
        flags = ((msg.is_error_frame, "an error frame"), (msg.is_remote_frame, "a remote frame"),
                 (msg.is_extended_id, "an extended (29-bit) id"), (msg.is_fd, "a CAN FD frame"))
        for bad, what in flags:
            if bad:
                raise IcdError(frame_id, None, f"{what}; the ICD carries classic data frames with 11-bit ids")
        spec = self.icd.by_id.get(frame_id)
        if spec is None:
            raise IcdError(frame_id, None, "unknown id")
        if len(msg.data) != spec.length or msg.dlc != spec.length:
            raise IcdError(frame_id, spec.name, f"wrong length {len(msg.data)} (DLC {msg.dlc}), expected {spec.length}")
        return spec

    def _raws(self, spec: MessageSpec, data: bytes) -> dict[str, int]:
        if spec.layout is not None:
            raws = spec.layout.unpack_in_range(data)
            if raws is not None:
                return raws             # else the checks below name the signal out of range
        try:
            raws = spec.unpack(data)
        except Exception as exc:   # cantools raises several types on undecodable payloads
            raise IcdError(spec.frame_id, spec.name, f"undecodable payload {data.hex()}: {exc}") from None
        signals = spec.signals
        try:
            for name, raw in raws.items():
                signals[name].check_raw(raw)
        except ValueError as exc:
            raise IcdError(spec.frame_id, spec.name, f"out of range: {exc}") from None
        return raws

    # -- single-frame records --------------------------------------------------------------------
    def _single(self, spec: MessageSpec, raws: Mapping[str, int]) -> Record:
        v = _Values(spec.signals, raws)
        kind = spec.kind
        if kind == "baro":
            return BaroSample(spec.instance, self._t_valid(raws), raws[COUNTER], v["alt"])
        if kind == "actuator":
            return _actuator(v, raws["mode"], raws[COUNTER])
        if kind == "esc":
            return EscSample(spec.instance, self._t_valid(raws), raws[COUNTER], v["speed"], v["current"])
        if kind == "node":
            return self._node_status(spec, raws)
        if kind == "sync":
            return Sync(raws["tick"], self.icd.time_of(raws["tick"]))
        if kind == "ack":
            own_id = self.icd.node_ids[spec.sender]
            if raws["node_id"] != own_id:
                raise IcdError(spec.frame_id, spec.name, f"node_id {raws['node_id']} is not its sender "
                                                         f"{spec.sender}'s node id {own_id}")
            return Ack(raws["tick"], self.icd.time_of(raws["tick"]), raws["node_id"])
        raise IcdError(spec.frame_id, spec.name, f"no decoder for kind {kind}")

    def _node_status(self, spec: MessageSpec, raws: Mapping[str, int]) -> NodeStatus:
        if raws["node_id"] != spec.instance:
            raise IcdError(spec.frame_id, spec.name, f"node_id {raws['node_id']} does not match the id's node "
                                                     f"{spec.instance} (0x700 + node id)")
        try:
            mode = NodeMode(raws["mode"])
        except ValueError:
            raise IcdError(spec.frame_id, spec.name, f"undefined node mode {raws['mode']}") from None
        return NodeStatus(raws["node_id"], raws["uptime"], NodeHealth(raws["health"]), mode)

    def _t_valid(self, raws: Mapping[str, int]) -> float:
        """The full validity tick nearest the reference tick, as a time (s)."""
        modulus = 1 << 12
        delta = (raws["t_valid"] - self._reference_tick) % modulus
        if delta >= modulus // 2:
            delta -= modulus
        return self.icd.time_of(self._reference_tick + delta)

    # -- multi-frame samples -----------------------------------------------------------------------
    def _check_e2e(self, spec: MessageSpec, payload: bytes) -> None:
        """The sample's CRC (see the module docstring) against its payload; IcdError if they differ."""
        e2e = self.icd.e2e[spec.source]
        sent = payload[e2e.offset]
        computed = crc8(e2e.data_id + payload[:e2e.offset] + b"\x00" + payload[e2e.offset + 1:])
        if sent != computed:
            raise IcdError(spec.frame_id, spec.name, f"E2E: {spec.source} sample CRC 0x{sent:02X} does not match "
                                                     f"its payload's 0x{computed:02X} (a corrupted sample)")

    def _reassemble(self, spec: MessageSpec, raws: Mapping[str, int], data: bytes) -> Record | None:
        counter = raws[COUNTER]
        parts = self._part_names(spec)
        if spec.part == 0:      # opens a sample; an unfinished one can no longer complete
            self._open[spec.source] = _OpenSample(counter, 1, dict(raws), data)
            return None
        open_ = self._open.get(spec.source)
        if open_ is None:
            raise IcdError(spec.frame_id, spec.name, f"no {spec.source} sample open: its first part "
                                                     f"{parts[0]} was not received", orphan=True)
        if open_.counter != counter:
            raise IcdError(spec.frame_id, spec.name, f"sequence {counter} does not match the open {spec.source} "
                                                     f"sample's {open_.counter}: parts of two samples", orphan=True)
        if open_.next_part != spec.part:
            raise IcdError(spec.frame_id, spec.name, f"out of order: {parts[open_.next_part]} expected next",
                           orphan=True)
        merged = {**open_.raws, **raws}
        payload = open_.payload + data
        if spec.part + 1 < spec.parts:
            self._open[spec.source] = _OpenSample(counter, spec.part + 1, merged, payload)
            return None
        del self._open[spec.source]
        self._check_e2e(spec, payload)
        return self._complete(spec, merged)

    def _part_names(self, spec: MessageSpec) -> tuple[str, ...]:
        names = self._parts.get(spec.name)
        if names is None:
            base = f"{NAME_PREFIX[spec.kind]}{spec.instance}"
            names = self._parts[spec.name] = tuple(f"{base}_{n}" if n else base for n in SAMPLE_PARTS[spec.kind])
        return names

    def _complete(self, spec: MessageSpec, raws: Mapping[str, int]) -> Record:
        """The sample from all its parts' raws (each scaled by the part that carried it)."""
        signals = self._sample_signals.get(spec.name)
        if signals is None:
            parts = [self.icd.by_name[n] for n in self._part_names(spec)]
            signals = self._sample_signals[spec.name] = {name: s for part in parts for name, s in part.signals.items()}
        v = _Values(signals, raws)
        t_s, counter = self._t_valid(raws), raws[COUNTER]
        if spec.kind == "imu":
            return ImuSample(spec.instance, t_s, counter, v.vec("accel", "xyz"), v.vec("gyro", "xyz"))
        if spec.kind == "mag":
            return MagSample(spec.instance, t_s, counter, v.vec("field", "xyz"))
        if spec.kind == "battery":
            return BatterySample(spec.instance, t_s, counter, v["voltage"], v["current"], v["remaining"])
        return GpsFix(spec.instance, t_s, counter, v.vec("pos", ENU), v.vec("vel", ENU), raws["fix_type"],
                      raws["satellites"], v["h_acc"], v["v_acc"], v["s_acc"])


class _Values:
    """Physical values of decoded raws, by signal name."""

    def __init__(self, signals: Mapping[str, SignalSpec], raws: Mapping[str, int]) -> None:
        self._signals = signals
        self._raws = raws

    def __getitem__(self, name: str) -> float:
        return self._signals[name].value(self._raws[name])

    def vec(self, prefix: str, axes: str) -> tuple[float, float, float]:
        signals, raws = self._signals, self._raws
        x, y, z = (signals[n].value(raws[n]) for n in _vec_names(prefix, axes))
        return (x, y, z)


_VEC_NAMES: dict[tuple[str, str], tuple[str, ...]] = {}      # (prefix, axes) -> the three signal names


def _vec_names(prefix: str, axes: str) -> tuple[str, ...]:
    """A 3-vector's signal names ``<prefix>_<axis>``, built once per (prefix, axes)."""
    names = _VEC_NAMES.get((prefix, axes))
    if names is None:
        names = _VEC_NAMES[(prefix, axes)] = tuple(f"{prefix}_{a}" for a in axes)
    return names


def _actuator(v: _Values, mode: int, counter: int) -> ActuatorCmd:
    if mode == 0:
        return ActuatorCmd("thrust", np.array(v.vec("thrust", ENU)), counter)
    if mode == 1:
        return ActuatorCmd("velocity", np.array(v.vec("vel", ENU)), counter)
    return ActuatorCmd("motors", np.array([v[name] for name in MOTOR_SIGNALS]), counter)
