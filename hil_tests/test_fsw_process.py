"""The flight software as its own process: start-up handshake, clean shutdown, and no orphans."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from fsw.interface import SensorFrames
from fsw.rig import RigTick
from simhost.can.lockstep import CanLockstep
from simhost.fsw_process import FswProcessError, FswProcesses
from simhost.runner import vehicle_configs
from simhost.scenario import load_scenario


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _wait_gone(pids: list[int], within_s: float = 5.0) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if not any(_alive(pid) for pid in pids):
            return True
        time.sleep(0.05)
    return False


@pytest.fixture
def two_vehicles():
    sc = load_scenario("scenarios/debris3d.toml")
    configs = vehicle_configs(sc)[:2]
    processes = FswProcesses(configs, dict(sc.params))
    yield processes
    processes.close()


def test_handshake_ticks_and_a_clean_stop(two_vehicles):
    """Two flight computers say hello with their pids, answer 10 lockstep ticks (ACK on CAN and a report on
    the rig link for each), then stop with RigStop: each sends its rate-group telemetry (10 cycles of the
    100 Hz group) and exits 0."""
    processes = two_vehicles
    buses = processes.start()
    assert [h.vehicle_id for h in processes.hellos] == [0, 1] and all(h.pid > 0 for h in processes.hellos)
    lockstep = CanLockstep(buses, [0, 1])
    for k in range(10):
        processes.send([RigTick(k), RigTick(k)])
        commands = lockstep.exchange(k, [SensorFrames(), SensorFrames()], wait_s=10.0)
        reports = processes.reports()
        assert [r.tick for r in reports] == [k, k]
        assert all(np.all(c.value == 0.0) for c in commands)        # disarmed: motors off
    pids = processes.pids
    finals = processes.stop()
    assert [f.rate_groups[0]["cycles"] for f in finals] == [10, 10]
    assert _wait_gone(pids)


def test_a_crashed_child_is_named_and_the_others_reaped(two_vehicles):
    """A flight computer killed mid-run is reported with its vehicle id and exit status on the next tick;
    close() leaves no process behind."""
    processes = two_vehicles
    buses = processes.start()
    lockstep = CanLockstep(buses, [0, 1])
    processes.send([RigTick(0), RigTick(0)])
    lockstep.exchange(0, [SensorFrames(), SensorFrames()], wait_s=10.0)
    processes.reports()
    pids = processes.pids
    os.kill(pids[1], signal.SIGKILL)
    time.sleep(0.2)
    with pytest.raises(FswProcessError, match="vehicle 1 .*exit status -9"):
        processes.send([RigTick(1), RigTick(1)])
        processes.reports()
    processes.close()
    assert _wait_gone(pids)


def test_a_child_exits_when_its_supervisor_goes_away(two_vehicles):
    """Closing the rig input (what the kernel does when a supervisor dies, even by SIGKILL) ends the flight
    computer by itself within seconds."""
    processes = two_vehicles
    processes.start()
    for process in processes.processes:
        process.stdin.close()
    # wait() reaps the child (a dead child stays a zombie, visible to kill(pid, 0), until reaped)
    assert [process.wait(timeout=10) for process in processes.processes] == [0, 0]
