"""The one world loop (simhost.loop): a plant of any layout slots into the world, the point mass's IMU truth
keeps today's arithmetic, and each clock policy follows its stated late-tick rule."""
from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from simhost.dynamics.kinematic import KinematicPlant
from simhost.dynamics.plant import (GRAVITY_MPS2, PV_STATE, ActuatorLayout, ImuTruth, StateField, StateLayout)
from simhost.dynamics.point_mass import PointMassPlant
from simhost.loop.clock import FreeRunning, Lockstep, Paced, TickPacer
from simhost.loop.loop import Loop
from simhost.loop.transport import FleetTick, TickInputs
from simhost.loop.world import World, start_positions
from simhost.scenario.loader import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "mission_single.toml"
DT_S = 0.01
MASS_KG = 1.2


class FourMotorBody:
    """A stand-in for a rigid-body plant: state [p, v, q, ω] (13 columns), four motor thrusts (N) along
    body up, a constant body rate, level attitude. Enough to show the loop takes any layout."""

    state_layout = StateLayout((StateField("pos_m", 0, 3, "m", "ENU"), StateField("vel_mps", 3, 6, "m/s", "ENU"),
                                StateField("att_q", 6, 10, "1", "ENU to FLU"),
                                StateField("rate_rps", 10, 13, "rad/s", "FLU")))
    actuator_layout = ActuatorLayout("motors", ("m1", "m2", "m3", "m4"), "N")

    def __init__(self, pos0: np.ndarray, rate_rps: np.ndarray) -> None:
        n = len(pos0)
        self.state = np.zeros((n, 13))
        self.state[:, 0:3] = pos0
        self.state[:, 6] = 1.0
        self.state[:, 10:13] = rate_rps
        self._thrust_n = np.zeros(n)

    @property
    def pos(self) -> np.ndarray:
        return self.state[:, 0:3]

    @property
    def vel(self) -> np.ndarray:
        return self.state[:, 3:6]

    def step(self, dt_s: float, motors_n: np.ndarray, wind_mps: np.ndarray) -> None:
        self._thrust_n = motors_n.sum(axis=1)
        accel_up = self._thrust_n / MASS_KG - GRAVITY_MPS2
        self.state[:, 5] += dt_s * accel_up
        self.state[:, 2] += dt_s * self.state[:, 5]

    def imu_truth(self, dt_s: float) -> ImuTruth:
        force = np.zeros((len(self.state), 3))
        force[:, 2] = np.where(self.pos[:, 2] > 0.0, self._thrust_n / MASS_KG, GRAVITY_MPS2)
        return ImuTruth(force, self.state[:, 10:13].copy())

    def rotor_thrust_n(self, motors_n: np.ndarray) -> np.ndarray:
        return motors_n.sum(axis=1)


class HeldMotors:
    """A transport answering every vehicle with the same four motor thrusts and no flight-software output;
    it keeps the inputs it was handed."""

    def __init__(self, motors_n: np.ndarray) -> None:
        self.motors_n = motors_n
        self.inputs: list[TickInputs] = []

    def start(self) -> None:
        pass

    def fly(self, k: int, inputs: TickInputs) -> FleetTick:
        self.inputs.append(inputs)
        n = len(inputs.frames)
        return FleetTick(np.tile(self.motors_n, (n, 1)), [()] * n, [()] * n, [()] * n)

    def finish(self) -> list[list[dict]]:
        return [[] for _ in self.inputs[0].frames]

    def close(self) -> None:
        pass


def test_a_four_motor_rigid_body_flies_in_the_world_loop_unchanged():
    """A 13-state plant with four motor commands slots into the world beside the point mass: the record's
    actuator channel is N×4 with the plant's layout, the hover thrust holds it at its start height, and
    the IMUs read the plant's specific force (1 g up) and body rate (0.1, -0.2, 0.3 rad/s) within 4σ."""
    scenario = load_scenario(SCENARIO)
    rate = np.array([0.1, -0.2, 0.3])
    pos0 = start_positions(scenario) + np.array([0.0, 0.0, 5.0])
    transport = HeldMotors(np.full(4, MASS_KG * GRAVITY_MPS2 / 4))
    world = World(scenario, seed=3, plant=FourMotorBody(pos0, rate))
    loop = Loop(world, transport, Lockstep())
    loop.start()
    for _ in range(200):
        assert loop.step()
    record = loop.finish()
    assert record["actuator"].shape == (200, 1, 4) and record.actuator_size == 4
    assert record.plant_layout["actuator"] == {"kind": "motors", "labels": ["m1", "m2", "m3", "m4"], "unit": "N"}
    assert [f["name"] for f in record.plant_layout["state"]] == ["pos_m", "vel_mps", "att_q", "rate_rps"]
    np.testing.assert_allclose(record["pos_m"][:, 0, 2], pos0[0, 2], atol=1e-9)
    imu = [f for inputs in transport.inputs for f in inputs.frames[0].imu]
    n = len(imu)
    config = world.sensors[0].config.imu
    gyro_tol = 4.0 * np.hypot(config.gyro_bias_sigma_rps, config.gyro_white_sigma_rps / np.sqrt(n))
    accel_tol = 4.0 * np.hypot(config.accel_bias_sigma_mps2, config.accel_white_sigma_mps2 / np.sqrt(n))
    np.testing.assert_allclose(np.mean([f.gyro_rps for f in imu], axis=0), rate, atol=gyro_tol)
    np.testing.assert_allclose(np.mean([f.accel_mps2 for f in imu], axis=0), [0.0, 0.0, GRAVITY_MPS2], atol=accel_tol)


@pytest.mark.parametrize("plant_class", [PointMassPlant, KinematicPlant])
def test_point_mass_and_kinematic_imu_truth_is_the_finite_difference_minus_gravity(plant_class):
    """Body frame = ENU and no rotation: the specific force is exactly (v_k − v_{k−1}) / dt + (0, 0, g), as
    the runner computed it before plants gave it (bit for bit), and the body rates are zero."""
    pos0, vel0 = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 3.0]]), np.array([[0.5, 0.0, 0.0], [0.0, -1.0, 0.2]])
    plant = PointMassPlant(pos0, vel0, MASS_KG, 0.15) if plant_class is PointMassPlant else KinematicPlant(pos0, vel0)
    assert plant.state_layout == PV_STATE and plant.state.shape[1] == plant.state_layout.size
    command = np.array([[0.3, 0.0, 12.0], [0.0, 0.1, 11.5]])
    prev = plant.vel.copy()
    for _ in range(3):
        plant.step(DT_S, command, np.zeros((2, 3)))
        truth = plant.imu_truth(DT_S)
        expected = (plant.vel - prev) / DT_S + np.array([0.0, 0.0, 9.80665])
        prev = plant.vel.copy()
        assert np.array_equal(truth.specific_force_mps2, expected)
        assert np.array_equal(truth.body_rate_rps, np.zeros((2, 3)))


class _FakeTime:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


def test_paced_tick_late_by_more_than_a_period_restarts_the_pacing_without_a_burst():
    """Paced at x1: a tick 5 ms late runs at once and keeps the origin (the next is due on the old grid); a
    tick 25 ms late counts as late and the pacing restarts from it, so the tick after is due 10 ms later."""
    clock = _FakeTime()
    paced = Paced(1.0, threading.Event(), time_source=clock)
    paced.start()
    assert paced.wait(0)
    clock.now_s = 100.015                                # tick 1 due at 100.010: 5 ms late
    assert paced.wait(1) and paced.late_ticks == 0
    clock.now_s = 100.045                                # tick 2 due at 100.020: 25 ms late
    assert paced.wait(2) and paced.late_ticks == 1
    assert paced.max_lateness_s == pytest.approx(0.025)
    clock.now_s = 100.054                                # tick 3 due at 100.055 (the new origin + 10 ms)
    assert paced.wait(3) and paced.late_ticks == 1 and paced.max_lateness_s == pytest.approx(0.025)


def test_paced_and_lockstep_stop_before_the_next_tick():
    """A set stop event ends the run before the next tick: wait returns False and the loop says it stopped."""
    stop = threading.Event()
    stop.set()
    assert not Paced(2.0, stop).wait(0)
    assert not Lockstep(stop).wait(0)
    assert Lockstep().wait(0)


def test_free_running_runs_every_late_tick_at_once_and_keeps_its_lateness():
    """Free-running: absolute deadlines from the start, never moved; after a 35 ms stall the late ticks run
    at once (no skip), each with its lateness."""
    clock = _FakeTime()
    slept: list[float] = []

    def sleep(s: float) -> None:
        slept.append(s)
        clock.now_s += s

    policy = FreeRunning(realtime=False, pacer=TickPacer(DT_S, time_source=clock, sleep=sleep))
    policy.start()
    try:
        assert policy.wait(0)
        clock.now_s += 0.045                              # a stall: ticks 1..4 are due already
        for k in (1, 2, 3, 4):
            assert policy.wait(k)
        assert policy.wait(5) and slept[-1] == pytest.approx(0.005)
    finally:
        policy.finish()
    assert policy.lateness_s == pytest.approx([0.0, 0.035, 0.025, 0.015, 0.005, 0.0])
    assert policy.summary()["late_ticks"] == 3


def test_serve_paces_the_lockstep_loop_to_its_duration():
    """`fsil serve` in process at x50 for 0.5 simulated s: the paced loop runs its 50 ticks and stops on the
    duration (the scenario's end conditions are off), and the record holds them."""
    from simhost.serve import ServeOptions, serve
    result = serve(load_scenario(SCENARIO), ServeOptions(speed=50.0, duration_s=0.5, gcs_port_base=24540,
                                                         bind_port_base=24580), announce=lambda line: None)
    assert (result.stopped_by, result.ticks, result.record.n) == ("duration", 50, 50)
    assert result.max_lateness_s >= 0.0 and 0 <= result.late_ticks <= 50


class _BatchLog:
    """A sink that notes each call and how many rows the record held at that moment."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def start(self, record) -> None:
        self.calls.append(("start", record.n))

    def batch(self, record, first_tick: int, stop_tick: int) -> None:
        self.calls.append(("batch", first_tick, stop_tick, record.n))

    def end(self, record) -> None:
        self.calls.append(("end", record.n))

    def outputs(self) -> list:
        return []


def test_serve_streams_its_sinks_batch_by_batch_while_it_flies():
    """`fsil serve` hands its sinks the record as it grows (a live recording): start before the first tick,
    a batch of every 10 new rows while the loop runs — each batch is handed over when its rows are the
    newest in the record — and the rest at the end, every row exactly once."""
    from simhost.serve import ServeOptions, serve
    from simhost.sinks.base import SinkSet
    log = _BatchLog()
    sinks = SinkSet([log], batch_ticks=10)
    result = serve(load_scenario(SCENARIO), ServeOptions(speed=50.0, duration_s=0.5, gcs_port_base=24640,
                                                         bind_port_base=24680), announce=lambda line: None,
                   sinks=sinks)
    assert log.calls[0] == ("start", 0)
    live = [c for c in log.calls if c[0] == "batch"]
    assert [c[1:3] for c in live] == [(0, 10), (10, 20), (20, 30), (30, 40)]
    assert all(record_rows == stop for _, _, stop, record_rows in live)     # handed over as they were added
    sinks.end(result.record)
    assert log.calls[-2:] == [("batch", 40, 50, 50), ("end", 50)]
