"""How the world loop reaches the flight software: the transport interface and the tick's typed inputs and answers.

A transport (:class:`Transport`) carries one base tick's :class:`TickInputs` to every vehicle's
flight software and brings back a :class:`FleetTick`:

- ``start()``: once, after the record is opened and before tick 0;
- ``fly(k, inputs) -> FleetTick``: base tick k (``t = k · 0.01 s``);
- ``finish() -> list[list[dict]]``: stop the flight software and return each vehicle's rate-group
  report (name, cycles, slips, max_time_s);
- ``close()``: release buses, endpoints and processes (idempotent; also after an exception).

The transports (:mod:`simhost.fleet`, :mod:`simhost.freerun`):

- lockstep: ``DirectFleet`` (in memory), ``VirtualBusFleet`` (the CAN lockstep over python-can
  virtual buses in this process), ``ProcessFleet`` (one ``python -m fsw`` per vehicle, the CAN
  lockstep over a socketcand hub and the rig link). Each answers every vehicle exactly once a tick.
- free-running: ``FreeRunningFleet`` (one ``python -m fsw --clock wall`` per vehicle; sensor
  frames published on CAN without SYNC, whatever actuator commands and reports have arrived
  collected). Each vehicle answers zero or more times a tick.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np

from fsw.interface import Command, FailureAnswer, FailureRequest, FswOutputs, NeighborMsg, SensorFrames

Hangs = tuple[tuple[float, bool], ...]      # (rate_hz, hung) per rate-group hang due this tick


@dataclass(frozen=True, slots=True)
class TickInputs:
    """One tick's inputs, per vehicle in order: the sensor frames (filtered by its fault injector),
    the radio frames delivered, the operator's commands, the rate-group hangs due, the answers
    to the INJECT_FAILURE requests of the last tick (empty: none, or a run without MAVLink) and the
    heartbeats of simhost's ground station (a vehicle with a ``gcs`` fault; empty: none)."""

    frames: Sequence[SensorFrames]
    radio_rx: Sequence[tuple[NeighborMsg, ...]]
    commands: Sequence[tuple[Command, ...]]
    hangs: Sequence[Hangs]
    failure_answers: Sequence[tuple[FailureAnswer, ...]] = ()
    gcs_heartbeats: Sequence[int] = ()      # simhost's ground station's heartbeats this tick (empty: none)

    def answers_for(self, i: int) -> tuple[FailureAnswer, ...]:
        return tuple(self.failure_answers[i]) if self.failure_answers else ()

    def heartbeats_for(self, i: int) -> int:
        """The heartbeats simhost's own ground station delivered to vehicle i this tick (0: none)."""
        return int(self.gcs_heartbeats[i]) if self.gcs_heartbeats else 0


@dataclass(slots=True)
class FleetTick:
    """One tick's answers, per vehicle in order: the actuator commands the plant flies from now
    (N×M, the plant's actuator layout), the flight-software outputs that arrived this tick (in
    order; exactly one per vehicle in lockstep, any number free-running), the INJECT_FAILURE
    requests, MAVLink datagrams (t_s, direction, bytes), and each command's freshness sequence
    (``ActuatorCmd.seq``, over CAN the ACT_CMD counter; None for a vehicle that has sent none yet),
    which the world's ESCs read (None for the whole fleet: no sequences, the ESCs pass through)."""

    actuators: np.ndarray
    outputs: list[tuple[FswOutputs, ...]]
    failure_requests: list[tuple[FailureRequest, ...]]
    mavlink: list[tuple[tuple[float, str, bytes], ...]] = field(default_factory=list)
    actuator_seqs: Sequence[int | None] | None = None


class Transport(Protocol):
    """How the loop reaches every vehicle's flight software (see the module docstring)."""

    def start(self) -> None: ...

    def fly(self, k: int, inputs: TickInputs) -> FleetTick: ...

    def finish(self) -> list[list[dict]]: ...

    def close(self) -> None: ...
