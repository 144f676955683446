"""The sink protocol: every output of a run is fed from the flight record in the same three calls.

- ``start(record)``: the run's record is open (no rows yet, or the rows a sink joining late has missed:
  they come in the first batch).
- ``batch(record, first_tick, stop_tick)``: rows ``first_tick .. stop_tick - 1`` of the record (base
  ticks, ``record.times[first_tick:stop_tick]``, simulated s) were added since the last batch. Batches
  come in order and cover every row once; a sink streaming live (a rerun recording during
  ``fsil serve``) writes them as they come, a sink of the whole run (a file written once) ignores them.
- ``end(record)``: the record is finished (final states, wall time, bus log); write the output.

``outputs()`` names what a sink wrote, as ``(label, text)`` pairs for the CLI's closing lines
(``summary: runs/a.json``); empty before ``end``.

:class:`SinkSet` fans the calls out to a list of sinks in order and turns "a row was added" into a
batch every ``batch_ticks`` rows (:meth:`SinkSet.advance`), flushing the rest at ``end``, so a loop
that calls ``advance`` after each tick and ``end`` after finishing hands every row to every sink once.
:class:`RecordSink` is a base for sinks that only write at the end.
"""
from __future__ import annotations

from typing import Protocol, Sequence, runtime_checkable

from simhost.record import FlightRecord

Output = tuple[str, str]      # (label, what was written: a path, with a count where one helps)


@runtime_checkable
class Sink(Protocol):
    """One output of a run, fed from the flight record (see the module docstring for the calls)."""

    def start(self, record: FlightRecord) -> None: ...

    def batch(self, record: FlightRecord, first_tick: int, stop_tick: int) -> None: ...

    def end(self, record: FlightRecord) -> None: ...

    def outputs(self) -> list[Output]: ...


class RecordSink:
    """A sink that writes its output once, from the finished record: start and batch do nothing."""

    def start(self, record: FlightRecord) -> None:
        """Nothing to do until the record is finished."""

    def batch(self, record: FlightRecord, first_tick: int, stop_tick: int) -> None:
        """The whole run is read at the end; batches are not needed."""

    def end(self, record: FlightRecord) -> None:
        raise NotImplementedError

    def outputs(self) -> list[Output]:
        return []


class SinkSet:
    """Sinks fed together, in list order, with batches every ``batch_ticks`` rows (None: one at the end).

    Keeps the next row to hand out (``sent_ticks``): a batch must start there, so no row is handed out
    twice or skipped.
    """

    def __init__(self, sinks: Sequence[Sink], batch_ticks: int | None = None) -> None:
        if batch_ticks is not None and batch_ticks < 1:
            raise ValueError(f"batch_ticks {batch_ticks} must be at least 1 (or None)")
        self.sinks: tuple[Sink, ...] = tuple(sinks)
        self.batch_ticks = batch_ticks
        self.sent_ticks = 0

    def start(self, record: FlightRecord) -> None:
        self.sent_ticks = 0
        for sink in self.sinks:
            sink.start(record)

    def batch(self, record: FlightRecord, first_tick: int, stop_tick: int) -> None:
        """Hand rows ``first_tick .. stop_tick - 1`` to every sink; they must follow the last batch."""
        if first_tick != self.sent_ticks or not first_tick <= stop_tick <= record.n:
            raise ValueError(f"batch [{first_tick}, {stop_tick}) does not follow row {self.sent_ticks} "
                             f"within the record's {record.n} rows")
        if stop_tick == first_tick:
            return
        for sink in self.sinks:
            sink.batch(record, first_tick, stop_tick)
        self.sent_ticks = stop_tick

    def advance(self, record: FlightRecord) -> None:
        """Called after rows were added: a batch once ``batch_ticks`` rows are waiting."""
        if self.batch_ticks is not None and record.n - self.sent_ticks >= self.batch_ticks:
            self.batch(record, self.sent_ticks, record.n)

    def flush(self, record: FlightRecord) -> None:
        """A batch of every row not yet handed out."""
        self.batch(record, self.sent_ticks, record.n)

    def end(self, record: FlightRecord) -> None:
        """The rows not yet handed out, then every sink's end, in list order."""
        self.flush(record)
        for sink in self.sinks:
            sink.end(record)

    def outputs(self) -> list[Output]:
        return [output for sink in self.sinks for output in sink.outputs()]
