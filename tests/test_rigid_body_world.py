"""The 6-DOF quad in the world (issue 9, the simulator's side): the rigid-body plant chosen by a scenario,
stepped through the World with held motor commands, its IMU and magnetometer, its ground contacts as
events and the ESC failsafe on motor commands (over the bus: tests/test_can_6dof.py)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fsw.interface import MagSample, SensorFrames
from simhost.dynamics.plant import GRAVITY_MPS2
from simhost.dynamics.quadx import QuadParams
from simhost.dynamics.rigid_body import RigidBodyPlant
from simhost.faults import FaultInjector, from_px4, parse_fault
from simhost.faults.effects import MAG_FULL_SCALE_GAUSS
from simhost.loop.clock import Lockstep
from simhost.loop.loop import Loop
from simhost.loop.transport import FleetTick, TickInputs
from simhost.loop.world import World, start_positions, vehicle_configs
from simhost.scenario.loader import load_scenario
from simhost.scenario.model import WindSpec
from simhost.sensors.imu import Imu, ImuConfig
from simhost.sensors.mag import EARTH_FIELD_ENU_GAUSS, Mag, MagConfig, body_field_gauss
from simhost.sinks.summary import build_summary

ROOT = Path(__file__).resolve().parents[1]
SIX_DOF = ROOT / "scenarios" / "mission_6dof.toml"
SINGLE = ROOT / "scenarios" / "mission_single.toml"
QUAD = QuadParams()
STILL_AIR = WindSpec("none", np.zeros(3), np.ones(3))


class HeldCommand:
    """A transport answering every vehicle with the same actuator row and no flight-software output. Its
    freshness sequence advances every tick until ``stale_from`` (then it repeats: a hung flight software)."""

    def __init__(self, command, stale_from: int | None = None) -> None:
        self.command = np.asarray(command, dtype=float)
        self.stale_from = stale_from
        self.inputs: list[TickInputs] = []

    def start(self) -> None:
        pass

    def fly(self, k: int, inputs: TickInputs) -> FleetTick:
        self.inputs.append(inputs)
        n = len(inputs.frames)
        seq = k if self.stale_from is None else min(k, self.stale_from)
        return FleetTick(np.tile(self.command, (n, 1)), [()] * n, [()] * n, [()] * n, [seq] * n)

    def finish(self) -> list[list[dict]]:
        return [[] for _ in self.inputs[0].frames]

    def close(self) -> None:
        pass


def _six_dof(duration_s: float):
    """mission_6dof in still air, cut to ``duration_s``."""
    return dataclasses.replace(load_scenario(SIX_DOF), wind=STILL_AIR, duration_s=duration_s)


def _fly(scenario, transport: HeldCommand, plant=None, seed: int = 1):
    world = World(scenario, seed=seed, plant=plant)
    loop = Loop(world, transport, Lockstep())
    loop.start()
    while loop.step():
        pass
    return world, loop.finish()


def _quat(axis, angle_rad: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.array([math.cos(angle_rad / 2), *(math.sin(angle_rad / 2) * axis)])


def _in_air(height_m: float, quat=None, rotors_rps: float = 0.0) -> RigidBodyPlant:
    pos0 = start_positions(load_scenario(SIX_DOF)) + np.array([0.0, 0.0, height_m])
    return RigidBodyPlant(pos0, np.zeros_like(pos0), QUAD, quat0=None if quat is None else [quat],
                          rotor_speed0=np.full((1, 4), rotors_rps))


# -- the scenario and the world it builds ---------------------------------------------------------

def test_a_rigid_body_scenario_builds_a_quad_on_the_ground_told_it_is_a_quad_x():
    """mission_6dof loads; its world flies a 13-state RigidBodyPlant at the start position (z = 0: on the
    ground), level and at rest, with four motor commands; the vehicle is told airframe quad_x, while
    mission_single's point mass stays point_mass."""
    scenario = load_scenario(SIX_DOF)
    world = World(scenario, seed=1)
    plant = world.plant
    assert isinstance(plant, RigidBodyPlant) and plant.state.shape == (1, 13)
    np.testing.assert_array_equal(plant.pos, start_positions(scenario))
    np.testing.assert_array_equal(plant.quat, [[1.0, 0.0, 0.0, 0.0]])
    assert not plant.vel.any() and not plant.omega.any() and plant.actuator_layout.size == 4
    assert [c.airframe for c in vehicle_configs(scenario)] == ["quad_x"]
    assert [c.airframe for c in vehicle_configs(load_scenario(SINGLE))] == ["point_mass"]


def test_hover_command_holds_the_altitude_in_still_air_through_the_world():
    """At QuadParams.hover_command (rotors at hover speed, level, 10 m up) the thrust equals the weight: over
    3 s stepped through the World the altitude stays within 1 mm and the attitude stays level, while 2 %
    more command climbs (thrust ∝ u², 4 % more: ≈ 0.39 m/s² up, ≈ 1.5 m in 3 s less drag)."""
    hover = QUAD.hover_command
    _, record = _fly(_six_dof(3.0), HeldCommand(np.full(4, hover)),
                     plant=_in_air(10.0, rotors_rps=QUAD.hover_rotor_speed_rps))
    assert record.n == 300
    assert np.max(np.abs(record["pos_m"][:, 0, 2] - 10.0)) < 1e-3
    np.testing.assert_allclose(record["attitude_q"][:, 0], np.tile([1.0, 0.0, 0.0, 0.0], (300, 1)), atol=1e-9)
    _, climbing = _fly(_six_dof(3.0), HeldCommand(np.full(4, 1.02 * hover)),
                       plant=_in_air(10.0, rotors_rps=QUAD.hover_rotor_speed_rps))
    assert 1.0 < climbing["pos_m"][-1, 0, 2] - 10.0 < 2.0


def test_the_record_carries_attitude_body_rates_and_rotor_speeds():
    """A rigid-body record has T×N×4 attitude_q, T×N×3 body_rate_rps and T×N×4 rotor_speed_rps channels
    (units and frames in plant_layout), the motor commands as its N×4 actuator channel, and the rotors
    spinning up from rest to the held command's speed with the motor lag (63 % after τ_m = 0.03 s)."""
    _, record = _fly(_six_dof(0.5), HeldCommand(np.full(4, 0.3)), plant=_in_air(20.0))
    assert record["attitude_q"].shape == (50, 1, 4) and record["body_rate_rps"].shape == (50, 1, 3)
    assert record["rotor_speed_rps"].shape == (50, 1, 4) and record["actuator"].shape == (50, 1, 4)
    units = {c["name"]: c["unit"] for c in record.plant_layout["channels"]}
    assert units == {"attitude_q": "1", "body_rate_rps": "rad/s", "rotor_speed_rps": "rad/s"}
    target = 0.3 * QUAD.omega_max_rps
    # Row k holds the state at t_k; the command (held from tick 0) has acted for 3 plant steps at row 3.
    np.testing.assert_allclose(record["rotor_speed_rps"][3, 0], target * (1 - math.exp(-1.0)), rtol=0.01)
    np.testing.assert_allclose(record["rotor_speed_rps"][-1, 0], target, rtol=1e-3)


# -- the IMU and the magnetometer ------------------------------------------------------------------

def _imu_mean(truth_force, truth_rate, n: int = 400) -> np.ndarray:
    imu = Imu(ImuConfig(), seed=4, vehicle_id=0, instance=1)
    return np.mean([imu.sample(k * 0.01, truth_force, truth_rate).accel_mps2 for k in range(n)], axis=0)


def _accel_tolerance(n: int = 400) -> float:
    c = ImuConfig()
    return 4.0 * math.hypot(c.accel_bias_sigma_mps2, c.accel_white_sigma_mps2 / math.sqrt(n))


def test_imu_at_rest_on_the_ground_reads_plus_g_on_body_z():
    """A quad resting level on the ground (motors stopped, the world stepping it for 2 s) reads the specific
    force (0, 0, +9.80665) m/s² in body FLU from the plant's imu_truth, and the IMU model's mean over its
    samples lies within 4σ of it (bias and white noise as for the point mass)."""
    world, _ = _fly(_six_dof(2.0), HeldCommand(np.zeros(4)))
    truth = world.plant.imu_truth(world.dt_s)
    np.testing.assert_allclose(truth.specific_force_mps2, [[0.0, 0.0, GRAVITY_MPS2]], atol=1e-12)
    np.testing.assert_array_equal(truth.body_rate_rps, np.zeros((1, 3)))
    np.testing.assert_allclose(_imu_mean(truth.specific_force_mps2[0], truth.body_rate_rps[0]),
                               [0.0, 0.0, GRAVITY_MPS2], atol=_accel_tolerance())


def test_imu_rolled_ninety_degrees_reads_plus_g_on_body_y():
    """Held still rolled +90° about body x (FLU: the left side up), the accelerometer's up axis is body +y:
    it reads (0, +9.80665, 0) m/s²; rolled −90°, (0, −9.80665, 0)."""
    for roll, sign in ((math.pi / 2, 1.0), (-math.pi / 2, -1.0)):
        plant = _in_air(10.0, quat=_quat([1, 0, 0], roll))
        truth = plant.imu_truth(0.01)                   # not stepped over the tick: held still
        np.testing.assert_allclose(truth.specific_force_mps2, [[0.0, sign * GRAVITY_MPS2, 0.0]], atol=1e-12)
        np.testing.assert_allclose(_imu_mean(truth.specific_force_mps2[0], truth.body_rate_rps[0]),
                                   [0.0, sign * GRAVITY_MPS2, 0.0], atol=_accel_tolerance())


def test_earth_field_is_the_documented_wmm_value_at_home():
    """The constant field (ENU, gauss) has the WMM2025 figures at PX4 SITL's home: 0.4836 gauss total,
    63.52° inclination down, 3.55° declination east."""
    east, north, up = EARTH_FIELD_ENU_GAUSS
    assert np.linalg.norm(EARTH_FIELD_ENU_GAUSS) == pytest.approx(0.48364, abs=1e-4)
    assert math.degrees(math.atan2(-up, math.hypot(east, north))) == pytest.approx(63.52, abs=0.01)
    assert math.degrees(math.atan2(east, north)) == pytest.approx(3.55, abs=0.01)


def test_mag_reads_the_field_rotated_by_the_true_attitude_within_its_noise():
    """For an attitude (yaw 40°, pitch 15°, roll −10°) the mag's readings minus R(q)ᵀ·B have a mean within
    4σ of its fixed bias (σ_b 0.005 gauss per axis) and a spread equal to its white σ (0.004 gauss)."""
    q = _quat([0, 0, 1], math.radians(40.0))
    q = _hamilton(q, _quat([0, 1, 0], math.radians(15.0)))
    q = _hamilton(q, _quat([1, 0, 0], math.radians(-10.0)))
    mag = Mag(MagConfig(), seed=2, vehicle_id=0)
    errors = np.array([mag.sample(k * 0.02, q).field_gauss for k in range(2000)]) - body_field_gauss(q)
    c = MagConfig()
    assert np.all(np.abs(errors.mean(axis=0)) < 4.0 * math.hypot(c.bias_sigma_gauss, c.white_sigma_gauss / 44.7))
    np.testing.assert_allclose(errors.std(axis=0), c.white_sigma_gauss, rtol=0.1)
    # R(q)ᵀ·B keeps the field's size: a rotation, not a scaling.
    assert np.linalg.norm(body_field_gauss(q)) == pytest.approx(np.linalg.norm(EARTH_FIELD_ENU_GAUSS), rel=1e-12)


def _hamilton(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_heading_from_the_mag_turns_by_the_yaw():
    """Level, yawed by ψ (ENU, counter-clockwise), the horizontal field seen in the body turns by −ψ: the
    heading computed from the mag's mean reading changes by the yaw, within 0.5° (white noise only)."""
    mag = Mag(MagConfig(bias_sigma_gauss=0.0), seed=3, vehicle_id=0)

    def field_angle(yaw_deg: float) -> float:
        q = _quat([0, 0, 1], math.radians(yaw_deg))
        m = np.mean([mag.sample(k * 0.02, q).field_gauss for k in range(100)], axis=0)
        return math.atan2(m[1], m[0])

    a0 = field_angle(0.0)
    for yaw in (30.0, 90.0, -120.0, 175.0):
        turned = math.degrees(math.remainder(a0 - field_angle(yaw), 2 * math.pi))
        assert turned == pytest.approx(yaw, abs=0.5)


def test_mag_frames_only_for_the_rigid_body_at_50_hz():
    """The rigid body's vehicle gets one magnetometer at 50 Hz (every other tick, counters 0, 1, 2, ..., time
    of validity the tick's); the point mass gets no mag frames at all."""
    transport = HeldCommand(np.zeros(4))
    _fly(_six_dof(1.0), transport)
    mags = [(k, f) for k, inputs in enumerate(transport.inputs) for f in inputs.frames[0].mag]
    assert [k for k, _ in mags] == list(range(0, 100, 2))
    assert [f.counter for _, f in mags] == list(range(50)) and all(f.instance == 1 for _, f in mags)
    assert all(f.t_s == pytest.approx(k * 0.01) for k, f in mags)
    point_mass = HeldCommand(np.zeros(3))
    _fly(dataclasses.replace(load_scenario(SINGLE), duration_s=1.0), point_mass)
    assert all(inputs.frames[0].mag == () for inputs in point_mass.inputs)


# -- the mag's faults ------------------------------------------------------------------------------

def _mag_frames(k: int) -> SensorFrames:
    t_s = k * 0.02
    return SensorFrames(mag=(MagSample(1, t_s, k, (0.2 + 0.001 * k, 0.01, -0.43)),))


def _through(spec_text: str, n: int = 100) -> list[tuple[int, MagSample]]:
    injector = FaultInjector(0, [parse_fault(spec_text)], seed=1)
    return [(k, f) for k in range(n) for f in injector.filter(k * 0.02, _mag_frames(k)).mag]


def test_mag_off_drops_its_frames_while_it_lasts():
    """mag:off@1+0.5: no mag frame with a time of validity in [1, 1.5) s reaches the flight software; the
    others pass unchanged."""
    out = _through("mag:off@1+0.5")
    assert [k for k, _ in out] == [k for k in range(100) if not 1.0 <= k * 0.02 < 1.5 - 1e-9]
    assert all(f == _mag_frames(k).mag[0] for k, f in out)


def test_mag_stuck_repeats_the_last_good_frame_and_its_counter():
    """mag:stuck@1: from 1 s on every frame carries the values and counter of the last frame before it
    (k = 49), with its own time of validity."""
    out = dict(_through("mag:stuck@1"))
    frozen = _mag_frames(49).mag[0]
    for k in range(50, 100):
        assert out[k].field_gauss == frozen.field_gauss and out[k].counter == frozen.counter
        assert out[k].t_s == pytest.approx(k * 0.02)
    assert out[49] == frozen


def test_mag_garbage_is_uniform_over_the_full_scale_with_a_live_counter():
    """mag:garbage@0: every axis uniform over ±4 gauss (mean ≈ 0, σ ≈ 4/√3 over 500 frames, none beyond the
    range), nothing like the true field; the counter keeps counting."""
    out = _through("mag:garbage@0", n=500)
    values = np.array([f.field_gauss for _, f in out])
    assert np.all(np.abs(values) <= MAG_FULL_SCALE_GAUSS)
    np.testing.assert_allclose(values.std(axis=0), MAG_FULL_SCALE_GAUSS / math.sqrt(3.0), rtol=0.1)
    assert np.all(np.abs(values.mean(axis=0)) < 0.4)
    assert [f.counter for _, f in out] == list(range(500))


def test_mag_wrong_adds_its_offset_on_every_axis():
    """mag:wrong@0 (default 0.2 gauss): every reading is the true one plus 0.2 gauss on each body axis."""
    for k, f in _through("mag:wrong@0"):
        np.testing.assert_allclose(f.field_gauss, np.array(_mag_frames(k).mag[0].field_gauss) + 0.2, atol=1e-15)


def test_a_mag_fault_acts_on_the_rigid_body_in_the_world():
    """mission_6dof with mag:off@0.5 (the CLI's text): the world's injector drops the vehicle's mag frames from
    0.5 s on and passes the 25 before it; the IMU frames are untouched (two every tick)."""
    transport = HeldCommand(np.zeros(4))
    world = World(_six_dof(1.0), seed=1, extra_faults=(parse_fault("mag:off@0.5"),))
    loop = Loop(world, transport, Lockstep())
    loop.start()
    while loop.step():
        pass
    mags = [f for inputs in transport.inputs for f in inputs.frames[0].mag]
    assert [f.counter for f in mags] == list(range(25)) and all(f.t_s < 0.5 for f in mags)
    assert all(len(inputs.frames[0].imu) == 2 for inputs in transport.inputs)


def test_px4_sensor_mag_maps_to_the_mag_unit():
    """INJECT_FAILURE with FAILURE_UNIT SENSOR_MAG (2) and types off, stuck, garbage is simulated: the mag
    unit's spec, instance kept."""
    for type_id, type_ in ((1, "off"), (2, "stuck"), (3, "garbage")):
        spec = from_px4(2, type_id, 1, 3.0, vehicle=0)
        assert (spec.unit, spec.type, spec.instance, spec.t_start_s) == ("mag", type_, 1, 3.0)


# -- ground contact and the ESCs -------------------------------------------------------------------

def test_a_drop_from_one_metre_is_a_touchdown_at_free_fall_speed_in_the_summary():
    """Motors stopped 1 m up: one world `touchdown` event at ≈ 0.45 s with the downward speed √(2gh) = 4.43 m/s
    less the drag's share (between 97 % and 100 %), no crash (below 5 m/s); the summary's
    last_touchdown_speed_mps and touchdown_speed_mps are that speed."""
    _, record = _fly(_six_dof(1.0), HeldCommand(np.zeros(4)), plant=_in_air(1.0))
    touchdowns = record.events_of("touchdown", "world")
    assert len(touchdowns) == 1 and not record.events_of("crash", "world")
    speed = touchdowns[0].data["speed_mps"]
    assert 0.97 * math.sqrt(2 * GRAVITY_MPS2) < speed < math.sqrt(2 * GRAVITY_MPS2)
    assert touchdowns[0].t_s == pytest.approx(math.sqrt(2 / GRAVITY_MPS2), abs=0.02)
    row = build_summary(record)["vehicles"][0]
    assert row["last_touchdown_speed_mps"] == speed and row["touchdown_speed_mps"] == speed
    assert row["crashes"] == []


def test_too_fast_or_tipped_over_touchdowns_are_crash_events_with_their_reason():
    """Dropped from 3 m (7.4 m/s with drag, > 5 m/s) the quad crashes on impact; dropped from 0.3 m rolled
    70° (> 60°) it tips over: each a world `crash` event after its `touchdown`, naming the cause, and in the summary."""
    _, hard = _fly(_six_dof(1.5), HeldCommand(np.zeros(4)), plant=_in_air(3.0))
    crash = hard.events_of("crash", "world")
    assert len(crash) == 1 and crash[0].detail.startswith("impact") and "above 5 m/s" in crash[0].detail
    _, tipped = _fly(_six_dof(1.0), HeldCommand(np.zeros(4)), plant=_in_air(0.3, quat=_quat([1, 0, 0],
                                                                                              math.radians(70))))
    crash = tipped.events_of("crash", "world")
    assert len(crash) == 1 and crash[0].detail.startswith("tip-over") and crash[0].data["tilt_deg"] > 60.0
    assert build_summary(tipped)["vehicles"][0]["crashes"] == [{"t_s": crash[0].t_s, "reason": crash[0].detail}]


def test_esc_stops_the_motors_when_the_motor_commands_go_stale():
    """Hovering on held motor commands whose sequence stops advancing at tick 100 (1 s): the ESCs cut all four
    motors at 1.5 s (ESC_TIMEOUT_S), the world records esc_timeout, the rotors spin down and the quad falls
    onto the ground from 10 m (a crash: faster than 5 m/s)."""
    _, record = _fly(_six_dof(4.0), HeldCommand(np.full(4, QUAD.hover_command), stale_from=100),
                     plant=_in_air(10.0, rotors_rps=QUAD.hover_rotor_speed_rps))
    cut = record.events_of("esc_timeout", "world")
    assert len(cut) == 1 and cut[0].t_s == pytest.approx(1.5)
    k_cut = int(round(1.5 / 0.01))
    assert np.all(record["actuator"][k_cut:, 0] == 0.0) and np.all(record["actuator"][:k_cut, 0] > 0.0)
    assert np.all(record["rotor_speed_rps"][k_cut + 20, 0] < 0.01 * QUAD.hover_rotor_speed_rps)
    touchdown = record.events_of("touchdown", "world")
    assert len(touchdown) == 1 and touchdown[0].data["speed_mps"] > QUAD.crash_speed_mps
    assert record.events_of("crash", "world")


def test_summary_table_and_plot_sinks_take_a_rigid_body_record(tmp_path):
    """The sinks read a 13-state, four-motor record as they read the point mass's: the JSON summary (with the
    rigid body's touchdown), the table (its touchdown speed on the vehicle's line) and the plot are written."""
    import io
    import json

    from simhost.sinks.base import SinkSet
    from simhost.sinks.plot import PlotSink
    from simhost.sinks.summary import SummarySink, TableSink
    _, record = _fly(_six_dof(1.0), HeldCommand(np.zeros(4)), plant=_in_air(1.0))
    summary, table = SummarySink(tmp_path / "s.json"), io.StringIO()
    sinks = SinkSet([summary, PlotSink(tmp_path / "p.png"), TableSink(summary, table)])
    sinks.start(record)
    sinks.end(record)                   # every row in one batch, then each sink's end
    written = json.loads((tmp_path / "s.json").read_text())
    speed = record.events_of("touchdown", "world")[0].data["speed_mps"]
    assert written["vehicles"][0]["last_touchdown_speed_mps"] == pytest.approx(speed)
    assert f"{speed:.3f}" in table.getvalue()
    assert (tmp_path / "p.png").stat().st_size > 10_000
