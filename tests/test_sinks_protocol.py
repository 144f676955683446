"""The sink protocol (simhost.sinks.base): every output of a run is fed from the flight record by start,
batches of ticks and end; each sink writes exactly what its write function writes; a SinkSet hands every
row to every sink once, in order; the CLI builds its sinks from its flags."""
from __future__ import annotations

import io
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from simhost.cli import main
from simhost.record import FlightRecord
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks import Sink, SinkSet
from simhost.sinks.candump import CandumpSink, write_candump
from simhost.sinks.plot import PlotSink
from simhost.sinks.summary import SummarySink, TableSink, build_summary, format_table, write_json
from simhost.sinks.tlog import TlogSink, write_tlogs

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = str(ROOT / "scenarios" / "corridor2d.toml")


@pytest.fixture(scope="module")
def flown() -> FlightRecord:
    """corridor2d flown in memory (about 2200 ticks), finished."""
    return LockstepRunner(load_scenario(CORRIDOR)).run()


@pytest.fixture
def bus_record() -> FlightRecord:
    """A record of a two-vehicle scenario whose bus log holds MAVLink datagrams and CAN frames of both."""
    scenario = load_scenario(str(ROOT / "scenarios" / "debris3d.toml"))
    record = FlightRecord(scenario=scenario, seed=1, dt_s=0.01, vehicle_ids=scenario.vehicle_ids,
                          actuator_unit="N", capacity=1)
    for vehicle_id in (0, 3):
        mav = mavlink2.MAVLink(None, srcSystem=vehicle_id + 1, srcComponent=1)
        for k in range(5):
            record.bus_log.add_mavlink(vehicle_id, 0.1 * k, "out", mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav))
            record.bus_log.add_can(vehicle_id, 0.01 * k, "tx" if k % 2 else "rx", 0x100 + k, bytes([k, vehicle_id]))
    return record


class Recorder:
    """A sink that notes every call it gets, and the times of the rows each batch hands it."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def start(self, record: FlightRecord) -> None:
        self.calls.append(("start", record.n))

    def batch(self, record: FlightRecord, first_tick: int, stop_tick: int) -> None:
        self.calls.append(("batch", first_tick, stop_tick, record.times[first_tick:stop_tick].copy()))

    def end(self, record: FlightRecord) -> None:
        self.calls.append(("end", record.n))

    def outputs(self) -> list[tuple[str, str]]:
        return [("recorder", str(len(self.calls)))]

    def batches(self) -> list[tuple]:
        return [c for c in self.calls if c[0] == "batch"]


def _feed(sink: Sink, record: FlightRecord) -> None:
    """As the CLI feeds a finished run: start, one batch of every row, end."""
    sink.start(record)
    sink.batch(record, 0, record.n)
    sink.end(record)


def test_every_sink_has_the_protocol(tmp_path):
    """The summary, table, plot, tlog and candump sinks, and a SinkSet of them, are all Sinks."""
    summary = SummarySink()
    sinks = [summary, TableSink(summary), PlotSink(tmp_path / "p.png"), TlogSink(tmp_path), CandumpSink(tmp_path / "c")]
    assert all(isinstance(sink, Sink) for sink in sinks)
    assert isinstance(SinkSet(sinks), Sink)


def test_summary_sink_is_build_summary_and_writes_the_same_json(flown, tmp_path):
    """The summary sink's summary equals build_summary's, and its JSON file has write_json's bytes."""
    sink = SummarySink(tmp_path / "sink.json")
    _feed(sink, flown)
    expected = build_summary(flown)
    assert sink.summary == expected
    write_json(expected, tmp_path / "direct.json")
    assert (tmp_path / "sink.json").read_bytes() == (tmp_path / "direct.json").read_bytes()
    assert sink.outputs() == [("summary", str(tmp_path / "sink.json"))]


def test_summary_sink_without_a_path_writes_nothing_and_names_nothing(flown, tmp_path, monkeypatch):
    """No --json: the summary is built (for the exit status and the table), no file, no output line."""
    monkeypatch.chdir(tmp_path)
    sink = SummarySink()
    _feed(sink, flown)
    assert sink.summary["passed"] is True
    assert sink.outputs() == [] and list(tmp_path.iterdir()) == []


def test_summary_sink_lays_a_section_over_the_summary(flown):
    """A block the run adds beyond the record (fsil serve's pacing report) is a top-level field."""
    sink = SummarySink()
    sink.add_section("serve", {"stopped_by": "duration", "ticks": 3})
    _feed(sink, flown)
    assert sink.summary == {**build_summary(flown), "serve": {"stopped_by": "duration", "ticks": 3}}


def test_table_sink_prints_format_table_of_the_summary(flown):
    """The table sink prints the table of the summary sink's summary, as fsil run did."""
    summary, out = SummarySink(), io.StringIO()
    _feed(SinkSet([summary, TableSink(summary, out)]), flown)
    assert out.getvalue() == format_table(build_summary(flown)) + "\n"


def test_table_sink_before_its_summary_is_refused(flown):
    """The table reads the summary, so the summary sink must end first."""
    summary = SummarySink()
    with pytest.raises(RuntimeError, match="summary sink has not ended"):
        _feed(SinkSet([TableSink(summary, io.StringIO()), summary]), flown)


def test_plot_sink_writes_the_figure(flown, tmp_path):
    """The plot sink writes write_plot's PNG and names it."""
    sink = PlotSink(tmp_path / "fig.png")
    assert sink.outputs() == []
    _feed(sink, flown)
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sink.outputs() == [("plot", str(tmp_path / "fig.png"))]


def test_tlog_sink_writes_write_tlogs_bytes(bus_record, tmp_path):
    """The tlog sink writes the same files, byte for byte, as write_tlogs, and names each (by vehicle id)."""
    sink = TlogSink(tmp_path / "sink")
    _feed(sink, bus_record)
    direct = write_tlogs(bus_record, tmp_path / "direct")
    assert [p.name for p in sink.paths] == [p.name for p in direct] == ["vehicle0.tlog", "vehicle3.tlog"]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(sink.paths, direct))
    assert sink.outputs() == [("tlog", str(p)) for p in sink.paths]


def test_candump_sink_writes_write_candumps_bytes(bus_record, tmp_path):
    """The candump sink writes the same log, byte for byte, as write_candump, and names it with its frames."""
    sink = CandumpSink(tmp_path / "sink.log")
    _feed(sink, bus_record)
    frames = write_candump(bus_record, tmp_path / "direct.log")
    assert frames == 10
    assert (tmp_path / "sink.log").read_bytes() == (tmp_path / "direct.log").read_bytes()
    assert sink.outputs() == [("candump", f"{tmp_path / 'sink.log'} (10 frames)")]


def test_sink_set_streams_every_tick_once_in_batches_of_n():
    """A loop that calls advance after each tick and end after finishing: every sink gets start first,
    batches of exactly N rows (the last one the rest) that together cover rows 0..n-1 once and in order,
    each row already filled when its batch comes, then end; in list order."""
    runner = LockstepRunner(load_scenario(CORRIDOR))
    first, second = Recorder(), Recorder()
    sinks = SinkSet([first, second], batch_ticks=64)
    record = runner.start()
    sinks.start(record)
    while runner.step():
        sinks.advance(record)
    record = runner.finish()
    sinks.end(record)
    assert first.calls[0] == ("start", 0) and first.calls[-1] == ("end", record.n)
    batches = first.batches()
    covered = [k for _, lo, hi, _ in batches for k in range(lo, hi)]
    assert covered == list(range(record.n))
    assert all(hi - lo == 64 for _, lo, hi, _ in batches[:-1]) and 0 < batches[-1][2] - batches[-1][1] <= 64
    for _, lo, hi, times in batches:
        assert (times == record.times[lo:hi]).all()
    assert [c[:3] for c in second.calls] == [c[:3] for c in first.calls]
    assert sinks.outputs() == [("recorder", str(len(first.calls))), ("recorder", str(len(second.calls)))]


def test_sink_set_without_a_batch_size_hands_the_run_over_in_one_batch(flown):
    """batch_ticks None: advance hands nothing out; end hands every row over in one batch, then ends."""
    recorder = Recorder()
    sinks = SinkSet([recorder])
    sinks.start(flown)
    sinks.advance(flown)
    sinks.end(flown)
    assert [c[:3] for c in recorder.calls] == [("start", flown.n), ("batch", 0, flown.n), ("end", flown.n)]


@pytest.mark.parametrize("first_tick, stop_tick", [(5, 20), (0, 10**9), (10, 5)])
def test_sink_set_refuses_a_batch_that_skips_repeats_or_overruns_rows(flown, first_tick, stop_tick):
    """After rows 0..9 went out, a batch must start at row 10 and stay within the record."""
    sinks = SinkSet([Recorder()])
    sinks.start(flown)
    sinks.batch(flown, 0, 10)
    with pytest.raises(ValueError, match="does not follow"):
        sinks.batch(flown, first_tick, stop_tick)


def test_cli_builds_its_sinks_from_its_flags(tmp_path, capsys):
    """fsil run --json --plot: the JSON and the figure written, then the table and one line per output;
    --quiet: the same files and nothing printed."""
    summary, plot = tmp_path / "s.json", tmp_path / "p.png"
    assert main(["run", CORRIDOR, "--json", str(summary), "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("scenario corridor2d  seed 1  ")
    assert out.endswith(f"result: PASS\nsummary: {summary}\nplot: {plot}\n")
    assert summary.exists() and plot.exists()
    summary.unlink(), plot.unlink()
    assert main(["run", CORRIDOR, "--quiet", "--json", str(summary), "--plot", str(plot)]) == 0
    assert capsys.readouterr().out == ""
    assert summary.exists() and plot.exists()
