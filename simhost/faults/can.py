"""CAN bus faults: one class per effect on one vehicle's CAN frames, between the simulator's end of the
bus and the flight computer's (``--bus virtual``, ``--fsw-process``; refused on ``--bus direct``).

Interface: :class:`CanEffect` (the kind; ``on_frames(tick, direction, frames, active) -> frames``) and
its five effects, registered in :mod:`simhost.faults.catalog` on the unit ``can``:

============  ===================  ==========================================================================
type          class                what it does to the frames of the directions it names, while active
============  ===================  ==========================================================================
``off``       :class:`CanBusOff`   bus-off: no frame crosses (both directions by default)
``drop``      :class:`CanDrop`     each frame is lost with probability ``magnitude`` (a fraction, default 0.2)
``garbage``   :class:`CanCorrupt`  a fraction ``magnitude`` (default 0.1) of frames gets one payload bit flipped
``delayed``   :class:`CanDelay`    frames are held ``magnitude`` ticks (default 10, 0.1 s); never reordered
``babble``    :class:`CanBabble`   a babbling node wins every arbitration and holds ``magnitude`` (default 1.0)
                                   of the bus time; the other frames share what is left, FIFO, queued
============  ===================  ==========================================================================

Type names follow the catalogue's (PX4's FAILURE_TYPE names where one fits: ``off``, ``garbage``,
``delayed``); ``drop`` (independent frame loss at a rate, not PX4's ``intermittent`` bursts) and
``babble`` are our own. PX4 has no FAILURE_UNIT for a CAN bus, so MAV_CMD_INJECT_FAILURE cannot name
one (a CAN fault comes from the CLI, a scenario's ``[[faults]]`` or the Python API).

Direction is the instance (:class:`simhost.faults.registry.CanDirections`): 0 both (the default),
1 simulator -> flight computer (the sensor frames: ``SIM_TO_FC``), 2 flight computer -> simulator
(ACT_CMD: ``FC_TO_SIM``). ``babble`` takes 0 only: a babbler holds the whole bus.

The lockstep's own frames, SYNC (0x010) and ACK (0x019), are exempt (:data:`EXEMPT_IDS`): they are the
rig's clock, not the vehicle's traffic (on a rig they would be the HIL rig's, and a lost SYNC would stop
the rig, not fault the vehicle). Everything else the ICD carries is affected.

Random draws (drop, corruption) come from a stream of each spec's own (``fault-can:SPEC:DIRECTION``),
one draw per frame the effect sees in that direction, so a run is the same bit for bit for a seed and
other faults change nothing. Ticks are the lockstep's (0.01 s of simulated time); bits are bus bit
times (:func:`fsw.icd.busload.bus_bits_per_frame`, the worst case with stuffing).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import can

from fsw.icd.busload import bus_bits_per_frame
from simhost.faults.effects import Effect, EffectContext, MagnitudeRange

if TYPE_CHECKING:
    from simhost.faults.registry import Unit
    from simhost.faults.spec import FaultSpec

__all__ = ["BUS_BITS_PER_TICK", "EXEMPT_IDS", "FC_TO_SIM", "QUEUE_LIMIT_FRAMES", "SIM_TO_FC", "CanBabble",
           "CanBusOff", "CanCorrupt", "CanDelay", "CanDrop", "CanEffect", "WholeRange"]

SIM_TO_FC = 1            # the sensor frames (instance 1)
FC_TO_SIM = 2            # the actuator command (instance 2)
DIRECTION_NAMES = {SIM_TO_FC: "sim_to_fc", FC_TO_SIM: "fc_to_sim"}
EXEMPT_IDS = frozenset({0x010, 0x019})        # SYNC and ACK: the rig's lockstep frames
BUS_BITRATE_BPS = 1_000_000                   # the ICD's 1 Mbit/s (fsil.dbc, attribute Baudrate)
TICK_S = 0.01
BUS_BITS_PER_TICK = int(BUS_BITRATE_BPS * TICK_S)   # 10 000 bit times per 10 ms tick
# A node's transmit queue: beyond it a send fails (SocketCAN's ENOBUFS) and the frame is lost. 64 frames
# hold about four busy ticks of the simulator's sensor frames.
QUEUE_LIMIT_FRAMES = 64


class WholeRange(MagnitudeRange):
    """A magnitude range of whole numbers only (a count of ticks)."""

    def contains(self, value: float) -> bool:
        return MagnitudeRange.contains(self, value) and float(value).is_integer()


class CanEffect(Effect):
    """Acts on one vehicle's CAN frames in the directions its instance names; see the module docstring.

    ``on_frames(tick, direction, frames, active)`` is called for every lockstep tick and direction, in
    ``order`` (values 20, loss 40-45, timing 70-80), with ``active`` whether the fault acts at this tick
    (in its window, not cleared), so an effect that holds frames still releases them once it ends."""

    order: ClassVar[int]

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.part == "CAN bus" else f"{unit.name} is not a CAN bus"

    def directions(self) -> tuple[int, ...]:
        return (SIM_TO_FC, FC_TO_SIM) if self.spec.instance == 0 else (self.spec.instance,)

    def on_frames(self, tick: int, direction: int, frames: list[can.Message], active: bool) -> list[can.Message]:
        raise NotImplementedError


class _Random(CanEffect):
    """A CAN effect drawing from a stream of its own per direction."""

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._rngs = {d: context.own_stream(f"fault-can:{spec.describe()}:{DIRECTION_NAMES[d]}")
                      for d in self.directions()}


class CanBusOff(CanEffect):
    """``off``: bus-off. From the start (until the end, or for good) no frame crosses in the directions
    named: the flight computer hears no sensor (instance 1), the simulator no ACT_CMD (2), or both (0)."""

    type = "off"
    shows_as = "bus_off"
    order = 40

    def on_frames(self, tick: int, direction: int, frames: list[can.Message], active: bool) -> list[can.Message]:
        return [] if active else frames


class CanDrop(_Random):
    """``drop``: each frame is lost, independently, with probability ``magnitude`` (a fraction in (0, 1]).
    A lost part of a multi-frame sample (IMU 2 parts, GPS 4) loses that sample."""

    type = "drop"
    shows_as = "frame_loss"
    order = 45
    magnitude_unit = "fraction"
    magnitude_meaning = "the fraction of frames lost"
    magnitude_range = MagnitudeRange(0.0, 1.0, "(0, 1]")

    def on_frames(self, tick: int, direction: int, frames: list[can.Message], active: bool) -> list[can.Message]:
        if not active:
            return frames
        rng, rate = self._rngs[direction], float(self.spec.magnitude or 0.0)
        return [msg for msg, u in zip(frames, rng.random(len(frames))) if u >= rate]


class CanCorrupt(_Random):
    """``garbage``: a fraction ``magnitude`` (in (0, 1]) of the frames get one payload bit flipped, at a
    uniform place among their 8·DLC data bits. On a wire, CAN's CRC-15 would catch a flip and the frame
    would be retransmitted; these are errors the CRC does not see (a node's memory, its controller, a
    gateway), which reach the receiver's decoder. What the decoder's checks (length, range, the
    multiplexer, node ids, the multi-frame counters) do not reject is decoded as a wrong value."""

    type = "garbage"
    shows_as = "corrupt"
    order = 20
    magnitude_unit = "fraction"
    magnitude_meaning = "the fraction of frames with a flipped bit"
    magnitude_range = MagnitudeRange(0.0, 1.0, "(0, 1]")

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self.flipped: list[tuple[int, int, int]] = []      # (tick, CAN id, bit) of every flip, in order

    def on_frames(self, tick: int, direction: int, frames: list[can.Message], active: bool) -> list[can.Message]:
        if not active:
            return frames
        rng, rate = self._rngs[direction], float(self.spec.magnitude or 0.0)
        out = []
        for msg in frames:
            hit, place = rng.random(), rng.random()       # two draws per frame, hit or not: a fixed pattern
            if hit < rate and msg.data:
                bit = int(place * 8 * len(msg.data))
                msg = flip_bit(msg, bit)
                self.flipped.append((tick, msg.arbitration_id, bit))
            out.append(msg)
        return out


def flip_bit(msg: can.Message, bit: int) -> can.Message:
    """A copy of ``msg`` with data bit ``bit`` (LSB-first within each byte, byte 0 first) inverted."""
    data = bytearray(msg.data)
    data[bit // 8] ^= 1 << (bit % 8)
    return can.Message(arbitration_id=msg.arbitration_id, data=bytes(data), is_extended_id=msg.is_extended_id,
                       dlc=msg.dlc, timestamp=msg.timestamp)


class CanDelay(CanEffect):
    """``delayed``: frames are held ``magnitude`` ticks (a whole number in [1, 1000]; 0.01 s each) before
    they cross. A direction never reorders: once the fault ends, newer frames queue behind the held ones,
    which still cross at their time."""

    type = "delayed"
    shows_as = "bus_delay"
    order = 70
    magnitude_unit = "ticks"
    magnitude_meaning = "the hold in ticks of 0.01 s"
    magnitude_range = WholeRange(0.0, 1000.0, "{1, 2, ..., 1000}")

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._held: dict[int, list[tuple[int, can.Message]]] = {d: [] for d in self.directions()}

    def on_frames(self, tick: int, direction: int, frames: list[can.Message], active: bool) -> list[can.Message]:
        held = self._held[direction]
        if not active and not held:
            return frames
        release = tick + int(self.spec.magnitude or 0) if active else tick
        if held:
            release = max(release, held[-1][0])
        held.extend((release, msg) for msg in frames)
        due = [msg for when, msg in held if when <= tick]
        del held[:len(due)]
        return due


class CanBabble(CanEffect):
    """``babble``: a babbling node (a failed controller sending id 0x000, the highest priority, back to
    back) wins every arbitration and holds a share ``magnitude`` (in (0, 1]; 1: the whole bus) of the
    bus time. The other frames of a tick, both directions, get the rest of its 10 000 bit times: the
    simulator's frames first (they are sent before SYNC), then the flight computer's, each direction
    first come, first served (the ICD's FIFO transmit queues), each frame the bit times
    :func:`~fsw.icd.busload.bus_bits_per_frame` gives it. What does not fit waits in its direction's
    queue for the next tick; a queue of :data:`QUEUE_LIMIT_FRAMES` drops what comes after (a full
    transmit queue). Once the babbler stops, the queues drain at the bus's full rate. The babbler's own
    frames are not delivered to the flight computer (they would be dropped there as an unknown id)."""

    type = "babble"
    shows_as = "babble"
    order = 80
    magnitude_unit = "fraction"
    magnitude_meaning = "the babbler's share of the bus time"
    magnitude_range = MagnitudeRange(0.0, 1.0, "(0, 1]")

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._queues: dict[int, list[can.Message]] = {d: [] for d in self.directions()}
        self._tick: int | None = None
        self._left_bits = 0
        self.overflowed = 0          # frames lost to a full transmit queue

    def on_frames(self, tick: int, direction: int, frames: list[can.Message], active: bool) -> list[can.Message]:
        queue = self._queues[direction]
        if not active and not queue:
            return frames
        if tick != self._tick:
            share = float(self.spec.magnitude or 0.0) if active else 0.0
            self._tick, self._left_bits = tick, int(round(BUS_BITS_PER_TICK * (1.0 - share)))
        queue.extend(frames)
        sent = 0
        for msg in queue:
            bits = bus_bits_per_frame(len(msg.data))
            if bits > self._left_bits:
                break
            self._left_bits -= bits
            sent += 1
        out = queue[:sent]
        del queue[:sent]
        # what is still waiting at the end of the tick beyond the queue's room is lost, newest first
        self.overflowed += max(0, len(queue) - QUEUE_LIMIT_FRAMES)
        del queue[QUEUE_LIMIT_FRAMES:]
        return out
