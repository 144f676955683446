"""Free-running mode, unit level: the flight computer's wall-clock loop (fsw.computer), the simulator's
CAN side without SYNC/ACK (simhost.can.freerun), the rig link's reader threads (simhost.fsw_process)
and the pieces of the free-running loop (simhost.freerun).

The flight computer's loop runs for a few hundred milliseconds of real time in a thread, against a
python-can virtual bus and a pipe standing in for the rig link; every test opens its own channel.
"""
from __future__ import annotations

import gc
import os
import subprocess
import sys
import threading
import time
from itertools import pairwise
from pathlib import Path

import can
import numpy as np
import pytest

from fsw.bus.can_node import CanNode
from fsw.computer import FlightComputer
from fsw.icd.codec import IcdCodec, Sync
from fsw.interface import ActuatorCmd, BaroSample, FswInputs, ImuSample, NeighborMsg, SensorFrames
from fsw.launch import BASE_RATE_HZ, launch
from fsw.scheduler.executive import ExecutiveRun, lateness_stats
from fsw.rig import RigReport, RigStop, RigTick, read_message, write_message
from simhost.can.freerun import ActuatorArrival, CanFreeRun
from simhost.cli import main as cli_main
from simhost.freerun import _VehicleTally
from simhost.fsw_process import FswProcessError, FswProcesses
from simhost.loop.clock import TickPacer, lateness_summary
from simhost.runner import vehicle_configs
from simhost.scenario.loader import load_scenario

pytestmark = pytest.mark.realtime   # wall-clock timing: run alone (see the Makefile)

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "mission_single.toml"
PERIOD_S = 1.0 / BASE_RATE_HZ
GROUPS = [("rg_100hz", 1), ("rg_50hz", 2), ("rg_10hz", 10), ("rg_1hz", 100)]


def _bus_pair(name: str) -> tuple[can.BusABC, can.BusABC]:
    channel = f"fsil-test-freerun-{name}-{os.getpid()}"
    return (can.Bus(interface="virtual", channel=channel, receive_own_messages=False),
            can.Bus(interface="virtual", channel=channel, receive_own_messages=False))


class _Recorder:
    """The flight software, with every tick's inputs kept and an optional stall on one tick."""

    def __init__(self, stall_at_call: int | None = None, stall_s: float = 0.0) -> None:
        scenario = load_scenario(SCENARIO)
        self._sw = launch(vehicle_configs(scenario)[0], scenario.params)
        self.driver = self._sw.driver
        self.inputs: list[FswInputs] = []
        self._stall_at, self._stall_s = stall_at_call, stall_s

    def tick(self, inputs: FswInputs):
        if len(self.inputs) == self._stall_at:
            time.sleep(self._stall_s)
        self.inputs.append(inputs)
        return self._sw.tick(inputs)

    def hang_rate_group(self, rate_hz: float, hung: bool) -> None:
        self._sw.hang_rate_group(rate_hz, hung)


class _FreeComputer:
    """A FlightComputer free-running in a thread, fed through a pipe; ``reports()`` reads its output."""

    def __init__(self, name: str, software: _Recorder, wait_s: float = 2.0) -> None:
        self.sim_bus, fc_bus = _bus_pair(name)
        self._buses = (self.sim_bus, fc_bus)
        rig_r, self._rig_w = os.pipe()
        self._out_r, out_w = os.pipe()
        self.rig_writer = os.fdopen(self._rig_w, "wb")
        self.computer = FlightComputer(CanNode(software, fc_bus), software, None, os.fdopen(rig_r, "rb"),
                                       os.fdopen(out_w, "wb"), wait_s)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            self.computer.run_wall_clock()
        except BaseException as exc:   # noqa: BLE001 - the test asserts on it
            self.error = exc
        finally:
            self.computer.rig_out.close()

    def start(self) -> None:
        self._thread.start()

    def send(self, message: object) -> None:
        write_message(self.rig_writer, message)

    def finish(self, timeout_s: float = 5.0) -> list[RigReport]:
        """RigStop, wait for the loop to end, and every report it wrote."""
        try:
            self.send(RigStop())
        except (BrokenPipeError, ValueError):
            pass
        self._thread.join(timeout_s)
        assert not self._thread.is_alive(), "the free-running loop did not stop on RigStop"
        reports = []
        with os.fdopen(self._out_r, "rb") as out:
            while (message := read_message(out)) is not None:
                reports.append(message)
        self.rig_writer.close()
        for bus in self._buses:
            bus.shutdown()
        gc.unfreeze()          # run_wall_clock froze this (test) process's heap
        return reports


# ---- the flight computer's clock ---------------------------------------------------------------------
def test_lateness_stats_count_each_skipped_cycle_tick_as_a_slip_of_its_group():
    """Ticks 0..3 run, 4..11 skipped (a stall), 12 runs: 8 skipped ticks, the longest run 8; the 100 Hz
    group slipped 8 times, the 50 Hz group on the even ticks 4, 6, 8, 10, the 10 Hz group on tick 10."""
    ticks = [0, 1, 2, 3, 12]
    stats = lateness_stats(ExecutiveRun(ticks, [0.0] * 5, [0.001] * 5), PERIOD_S, GROUPS)
    assert stats["skipped_ticks"] == 8 and stats["skipped_max_run"] == 8
    assert stats["slips"] == {"rg_100hz": 8, "rg_50hz": 4, "rg_10hz": 1, "rg_1hz": 0}


def test_lateness_stats_count_a_cycle_longer_than_its_period_as_a_slip():
    """A tick that ran 15 ms (longer than the 100 Hz period, shorter than the 50 Hz one) slips the 100 Hz
    group only; a tick that started 25 ms late slips the 100 Hz and 50 Hz groups that ran in it."""
    stats = lateness_stats(ExecutiveRun([0, 1, 2], [0.0, 0.0, 0.025], [0.015, 0.001, 0.001]), PERIOD_S, GROUPS)
    assert stats["slips"] == {"rg_100hz": 2, "rg_50hz": 1, "rg_10hz": 0, "rg_1hz": 0}
    assert stats["late_ticks"] == 1 and stats["lateness_max_s"] == pytest.approx(0.025)


def test_free_running_ticks_on_the_simulators_tick_grid():
    """The rig sends RigTick 300 (the simulator is 3 s into its run): the flight computer's ticks
    continue the simulator's numbering from 300, in order, with t_s = tick · 0.01 s."""
    software = _Recorder()
    fc = _FreeComputer("grid", software)
    fc.start()
    fc.send(RigTick(300))
    time.sleep(0.25)
    reports = fc.finish()
    assert fc.error is None
    ticks = [r.tick for r in reports]
    assert 300 <= ticks[0] <= 301 and len(ticks) >= 15
    assert all(b > a for a, b in pairwise(ticks)), ticks      # consecutive unless the host stalled
    assert [round(i.t_s * BASE_RATE_HZ) for i in software.inputs] == ticks
    assert fc.computer.clock_stats["aligned_to"] == "rig" and fc.computer.clock_stats["phase_s"] == 0.005


def test_sensor_validity_past_the_12_bit_wrap_is_restored_around_the_own_tick():
    """The bus carries validity ticks modulo 4096 (40.96 s). An IMU sample valid at 50.00 s (tick 5000),
    sent without any SYNC, reaches the estimator stamped 50.00 s, not 50.00 − 40.96 s."""
    software = _Recorder()
    fc = _FreeComputer("wrap", software)
    codec = IcdCodec()
    for msg in codec.encode(ImuSample(1, 50.0, 7, (0.0, 0.0, 9.80665), (0.0, 0.0, 0.0))):
        fc.sim_bus.send(msg)
    fc.start()
    fc.send(RigTick(5000))
    time.sleep(0.1)
    fc.finish()
    assert fc.error is None
    imu = [s for i in software.inputs for s in i.sensors.imu]
    assert len(imu) == 1 and imu[0].t_s == pytest.approx(50.0)


def test_a_stall_skips_ticks_and_never_bursts():
    """A 45 ms stall inside one tick: the next tick run is the latest one due (a gap of at least four
    tick numbers), no tick runs twice or in a burst, and the clock reports the skipped ticks as slips."""
    software = _Recorder(stall_at_call=5, stall_s=0.045)
    fc = _FreeComputer("stall", software)
    fc.start()
    fc.send(RigTick(0))
    time.sleep(0.3)
    reports = fc.finish()
    ticks = [r.tick for r in reports]
    gaps = [b - a for a, b in pairwise(ticks)]
    assert min(gaps) == 1 and max(gaps) >= 4
    stats = fc.computer.clock_stats
    assert stats["skipped_max_run"] >= 3 and stats["skipped_ticks"] == sum(g - 1 for g in gaps)
    assert stats["slips"]["rg_100hz"] >= stats["skipped_ticks"]


def test_no_rig_message_within_wait_s_is_a_timeout():
    """A flight computer launched free-running whose rig never speaks gives up after --wait-s."""
    fc = _FreeComputer("silent", _Recorder(), wait_s=0.2)
    fc.start()
    time.sleep(0.4)
    fc.finish()
    assert isinstance(fc.error, TimeoutError)


def test_rig_ticks_are_taken_as_they_arrive():
    """Radio frames and operator commands of several RigTicks that arrive between two of the flight
    computer's ticks all reach the flight software, none twice."""
    software = _Recorder()
    fc = _FreeComputer("inbox", software)
    fc.start()
    fc.send(RigTick(0))
    time.sleep(0.05)
    msg = NeighborMsg(3, 0.05, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 0)
    fc.send(RigTick(5, radio_rx=(msg,)))
    fc.send(RigTick(6, radio_rx=(msg,)))
    time.sleep(0.05)
    fc.finish()
    assert sum(len(i.radio_rx) for i in software.inputs) == 2


# ---- the simulator's CAN side ------------------------------------------------------------------------
def test_publish_sends_the_samples_and_no_sync():
    """publish() puts each sensor sample on the bus (an IMU sample is three frames, its E2E one included, a baro
    one) and no SYNC: the receiver decodes the same samples, with their validity time and counter."""
    sim, fc = _bus_pair("publish")
    try:
        freerun = CanFreeRun([sim])
        imu = ImuSample(1, 0.5, 3, (0.1, -0.2, 9.8), (0.01, 0.0, -0.01))
        baro = BaroSample(1, 0.5, 4, 12.25)
        freerun.publish([SensorFrames(imu=(imu,), baro=(baro,))])
        decoder = IcdCodec().decoder()
        values = [decoder.decode(m).value for m in iter(lambda: fc.recv(timeout=0.1), None)]
        samples = [v for v in values if v is not None]
        assert not any(isinstance(v, Sync) for v in values)
        assert [type(s) for s in samples] == [ImuSample, BaroSample]
        assert samples[0].t_s == pytest.approx(0.5) and samples[0].counter == 3
        assert samples[1].alt_m == pytest.approx(12.25, abs=0.01)
        assert freerun.stats.frames_sent == 4
    finally:
        sim.shutdown()
        fc.shutdown()


def test_collect_keeps_the_latest_command_and_holds_it_when_none_arrives():
    """Two ACT_CMD in one drain: the latest wins and two are counted; a drain with none holds it (0 arrived)."""
    sim, fc = _bus_pair("collect")
    try:
        freerun = CanFreeRun([sim], [4])
        codec = IcdCodec()
        for value in ((1.0, 0.0, 9.0), (2.0, 0.0, 9.5)):
            for msg in codec.encode_actuator(ActuatorCmd("thrust", np.array(value))):
                fc.send(msg)
        time.sleep(0.01)
        first = freerun.collect()[0]
        second = freerun.collect()[0]
        assert first.arrived == 2 and np.allclose(first.command.value, (2.0, 0.0, 9.5), atol=0.01)
        assert second.arrived == 0 and np.allclose(second.command.value, first.command.value)
        assert freerun.stats.commands_received == 2
    finally:
        sim.shutdown()
        fc.shutdown()


def test_collect_counts_a_malformed_frame_and_stays_usable():
    """A frame of the wrong length on the ACT_CMD id is dropped and counted; the next good command is taken."""
    sim, fc = _bus_pair("malformed")
    try:
        freerun = CanFreeRun([sim])
        codec = IcdCodec()
        good = codec.encode_actuator(ActuatorCmd("thrust", np.array([0.0, 1.0, 9.8])))[0]
        fc.send(can.Message(arbitration_id=good.arbitration_id, data=b"\x01", is_extended_id=False))
        fc.send(good)
        time.sleep(0.01)
        arrival = freerun.collect()[0]
        assert freerun.stats.frames_dropped == 1 and freerun.stats.last_error
        assert arrival.arrived == 1 and np.allclose(arrival.command.value, (0.0, 1.0, 9.8), atol=0.01)
    finally:
        sim.shutdown()
        fc.shutdown()


# ---- the simulator's loop ---------------------------------------------------------------------------
class _FakeTime:
    def __init__(self) -> None:
        self.now_s = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now_s

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.now_s += s


def test_pacer_sleeps_to_absolute_deadlines_and_a_late_tick_runs_at_once():
    """Tick 1's deadline is 10 ms after the start; a tick already 25 ms late returns at once with its lateness."""
    clock = _FakeTime()
    pacer = TickPacer(PERIOD_S, time_source=clock, sleep=clock.sleep)
    pacer.start()
    assert pacer.wait(0) == 0.0
    clock.now_s += 0.004
    assert pacer.wait(1) == pytest.approx(0.0) and clock.slept[-1] == pytest.approx(0.006)
    clock.now_s += 0.035                     # a stall: tick 2 (due at +20 ms) starts at +45 ms
    assert pacer.wait(2) == pytest.approx(0.025) and len(clock.slept) == 1


def test_lateness_summary_counts_ticks_later_than_one_period():
    """Of lateness 0, 1, 12 and 30 ms, two are later than the 10 ms period; the maximum is 30 ms."""
    summary = lateness_summary([0.0, 0.001, 0.012, 0.030], PERIOD_S)
    assert summary["ticks"] == 4 and summary["late_ticks"] == 2
    assert summary["lateness_max_s"] == pytest.approx(0.030)


def test_tally_counts_held_commands_only_after_the_first():
    """Before a vehicle's first command nothing is held; afterwards each tick without a fresh command is
    held, and the longest run of them is kept."""
    tally = _VehicleTally(0.0)
    cmd = ActuatorCmd("thrust", np.zeros(3))
    for n in (0, 0, 1, 0, 0, 0, 1, 0, 2):
        tally.command(ActuatorArrival(cmd, n), 0.0)
    summary = tally.summary({})
    assert summary["held_ticks"] == 4 and summary["held_max_run"] == 3
    assert summary["commands_per_tick"] == {"0": 6, "1": 2, "2": 1}


def test_wall_clock_without_fsw_process_is_refused(capsys):
    """--clock wall in process is refused with exit status 2 and a message naming --fsw-process."""
    assert cli_main(["run", str(SCENARIO), "--clock", "wall", "--quiet"]) == 2
    assert "--fsw-process" in capsys.readouterr().err


# ---- the rig link's reader threads -------------------------------------------------------------------
def _fake_child(tmp_path: Path, script: str) -> FswProcesses:
    procs = FswProcesses([], {})
    process = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, cwd=Path(__file__).resolve().parents[1])
    procs.adopt(0, process, tmp_path / "stderr")
    return procs


def test_poll_reports_raises_when_a_child_dies_without_its_final(tmp_path):
    """A flight-software process that exits mid-run (no RigFinal) is reported as a FswProcessError naming it."""
    procs = _fake_child(tmp_path, "pass")
    try:
        procs.poll_reports()
        procs.processes[0].wait(10)
        time.sleep(0.1)
        with pytest.raises(FswProcessError, match="vehicle 0"):
            procs.poll_reports()
    finally:
        procs.close()


def test_poll_reports_then_the_final_on_stop(tmp_path):
    """The reports a child wrote come out of poll_reports in order, and its RigFinal out of stop()."""
    script = ("import sys; import numpy as np\n"
              "from fsw.rig import RigFinal, RigReport, write_message, read_message\n"
              "from fsw.interface import ActuatorCmd, FswOutputs\n"
              "out = sys.stdout.buffer\n"
              "for k in (7, 8):\n"
              "    write_message(out, RigReport(k, FswOutputs(ActuatorCmd('thrust', np.zeros(3)), None, None)))\n"
              "read_message(sys.stdin.buffer)\n"
              "write_message(out, RigFinal((), {'ticks': 2}))\n")
    procs = _fake_child(tmp_path, script)
    try:
        procs.poll_reports()
        deadline = time.monotonic() + 10.0
        got: list[RigReport] = []
        while len(got) < 2 and time.monotonic() < deadline:
            got += procs.poll_reports()[0]
            time.sleep(0.02)
        assert [r.tick for r in got] == [7, 8]
        finals = procs.stop()
        assert finals[0] is not None and finals[0].clock == {"ticks": 2}
    finally:
        procs.close()


def _free(sim_late_s: float, skipped_run: int) -> dict:
    return {"simulator": {"lateness_max_s": sim_late_s},
            "vehicles": {"0": {"fsw_clock": {"skipped_max_run": skipped_run}}}}


def test_stalls_beyond_the_allowances_follow_the_launch_parameters():
    """A 168 ms simulator stall with 15 skipped ticks (measured on a CI host) is beyond the defaults
    (EKF_IMU_TOUT 50 ms, FD_WDG_MISSES 3), inside GENERAL_PURPOSE_HOST_PARAMS; 2 skipped ticks and a
    49 ms stall are inside the defaults. fsil run's lines then name the wider allowances."""
    from fsw.params import ParamStore
    from simhost.freerun import GENERAL_PURPOSE_HOST_PARAMS, format_free_running, stalls_beyond_allowances

    beyond = stalls_beyond_allowances(_free(0.168, 15), ParamStore())
    assert beyond == ["simulator 168 ms late (EKF_IMU_TOUT 50 ms)",
                      "vehicle 0's flight computer skipped 15 ticks in a row (FD_WDG_MISSES 3)"]
    assert stalls_beyond_allowances(_free(0.168, 15), ParamStore(GENERAL_PURPOSE_HOST_PARAMS)) == []
    assert stalls_beyond_allowances(_free(0.049, 2), ParamStore()) == []
    free = {**_free(0.168, 15), "beyond_allowances": beyond}
    free["simulator"].update(lateness_p50_s=0.0, lateness_p99_s=0.0, late_ticks=1, ticks=100)
    free["vehicles"]["0"].update(held_ticks=15, held_max_run=15, report_lag_ticks={"p50": 1.0, "max": 16})
    assert "--param FD_WDG_MISSES=30" in format_free_running(free)
