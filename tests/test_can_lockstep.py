"""The CAN lockstep in one process: simhost's CanLockstep against fsw's CanNode over python-can virtual buses.

Every test opens its own virtual channels (named after the test), so tests never hear each other.
The flight test builds the vehicle as simhost.runner does (scenario, plant, wind, sensors, launch)
but closes the loop through the bus: sensors -> frames -> exchange_inprocess -> actuator -> plant.
Run with ``-s`` to see the exchange cost per tick.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import can
import numpy as np
import pytest

from fsw.bus.can_node import CanNode
from fsw.interface import Command, FswInputs, FswOutputs, NeighborMsg, SensorFrames
from fsw.launch import BASE_RATE_HZ, launch
from simhost.can.lockstep import CanLockstep, LockstepTimeout
from simhost.can.transports import BusConfig, open_bus
from simhost.dynamics.point_mass import PointMassPlant
from simhost.runner import build_geometry, start_positions, vehicle_configs
from simhost.scenario.loader import load_scenario
from simhost.scenario.model import Scenario
from simhost.sensors.gps import GpsAtmosphere
from simhost.sensors.suite import SensorSuite, SensorSuiteConfig
from simhost.wind.gauss_markov import GaussMarkovWind

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "mission_single.toml"
FLIGHT_S = 60.0
DT_S = 1.0 / BASE_RATE_HZ
PAST_TAKEOFF = ("CRUISE", "WAYPOINT_TRACK", "RETURN_TO_HOME", "LAND")
FAULT_STATES = ("EMERGENCY", "SAFE_MODE")
DEAD_WAIT_S = 0.05     # wall time a silent flight computer is given in the timeout test


class _TimedFsw:
    """Wraps a flight software: records every FswInputs and the wall time spent in tick (for the cost print)."""

    def __init__(self, fsw) -> None:
        self._fsw = fsw
        self.inputs: list[FswInputs] = []
        self.tick_wall_s = 0.0

    def tick(self, inputs: FswInputs) -> FswOutputs:
        self.inputs.append(inputs)
        start = time.perf_counter()
        out = self._fsw.tick(inputs)
        self.tick_wall_s += time.perf_counter() - start
        return out


class _SilentNode:
    """A dead flight computer: it is served but never answers."""

    def serve_once(self, timeout_s: float, radio_rx: Sequence[NeighborMsg] = (),
                   commands: Sequence[Command] = ()) -> bool:
        return False


@dataclass(frozen=True, slots=True)
class FlightResult:
    """One bus-in-the-loop flight: the plant's positions and velocities per tick, the FSW states
    per tick, the fault events, the bus counters and the wall cost per tick (µs)."""

    pos_m: np.ndarray
    vel_mps: np.ndarray
    states: tuple[str, ...]
    fault_events: tuple[str, ...]
    node_dropped: int
    lockstep_dropped: int
    samples_unsent: int
    exchange_us: float
    bus_overhead_us: float


@pytest.fixture
def channel(request: pytest.FixtureRequest) -> str:
    return f"{__name__}.{request.node.name}"


@pytest.fixture
def buses() -> Iterator[list[can.BusABC]]:
    """The buses a test opens with :func:`_open`; all shut down afterwards."""
    opened: list[can.BusABC] = []
    yield opened
    for bus in opened:
        bus.shutdown()


def _open(opened: list[can.BusABC], channel: str) -> can.BusABC:
    bus = open_bus(BusConfig("virtual", channel))
    opened.append(bus)
    return bus


def _operator_due(scenario: Scenario, tick: int) -> tuple[Command, ...]:
    """The scenario's operator commands due at ``tick`` (arm at 1 s, mission_start at 2 s)."""
    return tuple(Command(c.command, seq) for seq, c in enumerate(scenario.operator, start=1)
                 if round(c.at_s * BASE_RATE_HZ) == tick)


def _fly(channel: str, duration_s: float = FLIGHT_S) -> FlightResult:
    """mission_single's one vehicle for ``duration_s``, every tick's sensors and command over its CAN bus."""
    sc = load_scenario(SCENARIO)
    assert sc.plant == "point_mass" and sc.physics_hz == BASE_RATE_HZ
    ids = sc.vehicle_ids
    plant = PointMassPlant(start_positions(sc), np.zeros((len(ids), 3)), sc.mass_kg, sc.drag_nspm)
    wind = GaussMarkovWind(ids, sc.wind.sigma_mps, sc.wind.tau_s, DT_S, sc.seed)
    geometry = build_geometry(sc)
    sensor_config = SensorSuiteConfig.with_overrides(sc.sensor_params)
    sensors = SensorSuite(ids[0], sc.seed, sensor_config, GpsAtmosphere(sensor_config.gps, sc.seed))
    fsw = _TimedFsw(launch(vehicle_configs(sc)[0], sc.params))
    sim_bus, fc_bus = open_bus(BusConfig("virtual", channel)), open_bus(BusConfig("virtual", channel))
    try:
        node, lockstep = CanNode(fsw, fc_bus), CanLockstep([sim_bus])
        command = np.zeros((1, 3))
        pos, vel, states, faults = [], [], [], []
        exchange_wall_s = 0.0
        n_ticks = int(round(duration_s * BASE_RATE_HZ))
        for k in range(n_ticks):
            t = k * DT_S
            imu = plant.imu_truth(DT_S)
            frames = sensors.sample(t, plant.pos[0], plant.vel[0], imu.specific_force_mps2[0],
                                    float(plant.rotor_thrust_n(command)[0]), DT_S, imu.body_rate_rps[0])
            start = time.perf_counter()
            actuators = lockstep.exchange_inprocess(k, [frames], [node], commands_per_vehicle=[_operator_due(sc, k)])
            exchange_wall_s += time.perf_counter() - start
            command[0] = actuators[0].value
            out = node.last_outputs
            states.append(out.telemetry.state)
            faults += [ev.detail for ev in out.events if ev.kind == "fault"]
            plant.step(DT_S, command, wind.step())
            geometry.enforce(plant.pos, plant.vel)
            pos.append(plant.pos.copy())
            vel.append(plant.vel.copy())
    finally:
        sim_bus.shutdown()
        fc_bus.shutdown()
    return FlightResult(np.array(pos), np.array(vel), tuple(states), tuple(faults), node.stats.frames_dropped,
                        lockstep.stats.frames_dropped, lockstep.stats.samples_unsent,
                        1e6 * exchange_wall_s / n_ticks, 1e6 * (exchange_wall_s - fsw.tick_wall_s) / n_ticks)


@pytest.fixture(scope="module")
def flights() -> tuple[FlightResult, FlightResult]:
    """The same 60 s flight twice, on separate channels; prints the exchange cost of the first."""
    first, second = _fly(f"{__name__}.flight1"), _fly(f"{__name__}.flight2")
    print(f"\nCAN lockstep, 1 vehicle: exchange {first.exchange_us:.0f} µs/tick, of which bus and codec "
          f"{first.bus_overhead_us:.0f} µs/tick (the rest is FlightSoftware.tick)")
    return first, second


def test_flight_over_the_bus_takes_off_and_reaches_cruise_without_fault(flights) -> None:
    """Flying mission_single for 60 s through CanLockstep/CanNode, the vehicle climbs past most of
    MIS_TAKEOFF_ALT (5 m), reaches CRUISE or a later flight phase, and never faults or drops a frame."""
    result = flights[0]
    assert "TAKEOFF" in result.states
    assert any(s in PAST_TAKEOFF for s in result.states)
    assert not any(s in FAULT_STATES for s in result.states)
    assert result.fault_events == ()
    assert result.pos_m[:, 0, 2].max() > 4.0
    assert (result.node_dropped, result.lockstep_dropped, result.samples_unsent) == (0, 0, 0)


def test_same_flight_twice_is_bit_identical(flights) -> None:
    """Two runs of the same flight over two buses give the same plant trajectory, bit for bit."""
    first, second = flights
    assert first.pos_m.tobytes() == second.pos_m.tobytes()
    assert first.vel_mps.tobytes() == second.vel_mps.tobytes()
    assert first.states == second.states


def test_missing_ack_raises_timeout_naming_only_the_silent_vehicle(buses, channel) -> None:
    """With vehicle 0 served and vehicle 1's flight computer silent, the exchange raises
    LockstepTimeout (a TimeoutError) that names vehicle 1 and not vehicle 0."""
    sc = load_scenario(SCENARIO)
    live_sim, live_fc = _open(buses, f"{channel}.v0"), _open(buses, f"{channel}.v0")
    dead_sim = _open(buses, f"{channel}.v1")
    node = CanNode(launch(vehicle_configs(sc)[0], sc.params), live_fc)
    lockstep = CanLockstep([live_sim, dead_sim])
    with pytest.raises(TimeoutError) as excinfo:
        lockstep.exchange_inprocess(0, [_no_frames(), _no_frames()], [node, _SilentNode()], wait_s=DEAD_WAIT_S)
    assert isinstance(excinfo.value, LockstepTimeout)
    assert excinfo.value.vehicles == (1,) and excinfo.value.tick == 0
    assert "vehicle 1" in str(excinfo.value) and "vehicle 0" not in str(excinfo.value)
    assert node.stats.ticks_served == 1


def test_exchange_without_a_flight_computer_times_out(buses, channel) -> None:
    """exchange() on a bus where nothing answers raises TimeoutError naming that vehicle after wait_s."""
    lockstep = CanLockstep([_open(buses, channel)], vehicle_ids=[7])
    with pytest.raises(TimeoutError, match="vehicle 7"):
        lockstep.exchange(3, [_no_frames()], wait_s=DEAD_WAIT_S)


def test_garbage_frames_are_counted_and_dropped_without_breaking_the_exchange(buses, channel) -> None:
    """Frames the ICD rejects (an unknown id, a wrong length, a GPS part with no open fix), put on the
    bus before the tick's sensor frames, are counted as dropped by the node; the tick still runs with
    every real sample (2 IMUs, baro, battery at t = 0) and the next tick too."""
    sc = load_scenario(SCENARIO)
    sim_bus, fc_bus, rogue = (_open(buses, channel) for _ in range(3))
    fsw = _TimedFsw(launch(vehicle_configs(sc)[0], sc.params))
    node, lockstep = CanNode(fsw, fc_bus), CanLockstep([sim_bus])
    garbage = (can.Message(arbitration_id=0x7FF, data=b"\x00", is_extended_id=False),
               can.Message(arbitration_id=0x020, data=b"\x01\x02", is_extended_id=False),
               can.Message(arbitration_id=0x102, data=bytes(8), is_extended_id=False))
    for msg in garbage:
        rogue.send(msg)
    config = SensorSuiteConfig.with_overrides(sc.sensor_params)
    sensors = SensorSuite(0, sc.seed, config, GpsAtmosphere(config.gps, sc.seed))
    for k in (0, 1):
        frames = sensors.sample(k * DT_S, np.zeros(3), np.zeros(3), np.zeros(3), 0.0, DT_S)
        actuators = lockstep.exchange_inprocess(k, [frames], [node])
        assert len(actuators) == 1
    assert node.stats.frames_dropped == len(garbage)
    assert node.stats.ticks_served == 2
    first = fsw.inputs[0].sensors
    assert (len(first.imu), len(first.baro), len(first.battery)) == (2, 1, 1)
    assert [f.t_s for f in first.imu] == [0.0, 0.0]


def _no_frames() -> SensorFrames:
    return SensorFrames()
