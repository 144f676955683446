"""fsil serve's rerun recording is live: each batch reaches the file while the vehicles fly (read back
mid-flight with rerun's reader), stamped with the wall_time timeline. A file sink, no viewer; the
MAVLink endpoints on 127.0.0.1 ports 26540+ / 26580+ (no other test uses them)."""
from __future__ import annotations

from pathlib import Path

import pytest

from simhost.case import Case
from simhost.rrd_inspect import read_recording
from simhost.serve import ServeOptions, serve
from simhost.sinks.base import RecordSink, SinkSet
from simhost.sinks.rerun_sink import RerunSink

ROOT = Path(__file__).resolve().parents[1]
BATCH_TICKS = 10


class MidFlightReader(RecordSink):
    """After the rerun sink's batch that ends at ``at_tick`` or later, flushes it and reads the file back."""

    def __init__(self, sink: RerunSink, path: Path, at_tick: int) -> None:
        self.sink, self.path, self.at_tick = sink, path, at_tick
        self.seen: tuple[int, dict] | None = None

    def batch(self, record, first_tick: int, stop_tick: int) -> None:
        if self.seen is None and stop_tick >= self.at_tick:
            self.sink.flush()
            self.seen = (stop_tick, read_recording(self.path))

    def end(self, record) -> None:
        pass


def test_serve_streams_batches_while_it_flies(tmp_path):
    """Half-way through a 2 s serve, the file already holds every row sent so far (to the batch's last
    tick) and no later one; at the end it holds all of them, on sim_time, tick and wall_time."""
    path = tmp_path / "live.rrd"
    sink = RerunSink(path, wall_time=True)
    reader = MidFlightReader(sink, path, at_tick=100)
    options = ServeOptions(speed=4.0, gcs_port_base=26540, bind_port_base=26580, duration_s=2.0)
    sinks = SinkSet([sink, reader], batch_ticks=BATCH_TICKS)
    result = serve(Case.of(ROOT / "scenarios/mission_single.toml"), options, announce=lambda line: None,
                   sinks=sinks)
    sinks.end(result.record)
    assert reader.seen is not None
    stop_tick, mid = reader.seen
    assert stop_tick < result.record.n                         # read while the flight went on
    assert mid["timelines"]["tick"]["last"] == stop_tick - 1
    assert mid["entities"]["/world/v0/position"]["rows"] - 1 == stop_tick   # one static row + every tick
    final = read_recording(path)
    assert set(final["timelines"]) == {"sim_time", "tick", "wall_time"}
    assert final["timelines"]["tick"]["last"] == result.record.n - 1
    assert final["timelines"]["sim_time"]["last"] == pytest.approx(result.record.times[-1])
    assert final["timelines"]["wall_time"]["first"] <= final["timelines"]["wall_time"]["last"]
