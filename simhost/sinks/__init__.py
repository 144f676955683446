"""Sinks: the outputs of a run, each fed from the :class:`~simhost.record.FlightRecord` by one protocol
(:mod:`~simhost.sinks.base`: ``start(record)``, ``batch(record, first_tick, stop_tick)``, ``end(record)``,
``outputs()``), fanned out by :class:`~simhost.sinks.base.SinkSet`.

- :mod:`~simhost.sinks.summary`: the JSON summary (a contract later issues extend), :class:`SummarySink`,
  and its terminal table, :class:`TableSink`.
- :mod:`~simhost.sinks.plot`: a matplotlib figure of trajectories, obstacles and waypoints, ``PlotSink``
  (import it from there: matplotlib loads only when a plot is asked for).
- :mod:`~simhost.sinks.tlog`: each vehicle's MAVLink traffic as a ``.tlog``, ``TlogSink``.
- :mod:`~simhost.sinks.candump`: every CAN frame as a candump log, ``CandumpSink``.
- :mod:`~simhost.sinks.rerun_sink`: a rerun.io recording (file, spawned or connected viewer), ``RerunSink``,
  live batch by batch; its default layout in :mod:`~simhost.sinks.rerun_blueprint` (rerun is imported
  only when a recording starts).
"""
from simhost.sinks.base import Output, RecordSink, Sink, SinkSet

__all__ = ["Output", "RecordSink", "Sink", "SinkSet"]
