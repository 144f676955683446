"""The 6-DOF quad's traffic over the CAN lockstep (issue 9, the bus), without the flight software's 6-DOF
chain: a stand-in flight software answering fixed motor commands is served over virtual CAN and in memory,
and the ESC telemetry model is checked against the plant's rotor speeds."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from fsw.interface import ActuatorCmd, EscSample, FswInputs, FswOutputs, MagSample
from simhost.can.plants import bus_refusal
from simhost.dynamics.quadx import QuadParams
from simhost.fleet import DirectFleet, VirtualBusFleet
from simhost.loop.clock import Lockstep
from simhost.loop.loop import Loop
from simhost.loop.world import BOOT_TELEMETRY, World
from simhost.scenario.loader import load_scenario
from simhost.scenario.model import WindSpec
from simhost.sensors.esc import RPM_PER_RAD_S, Esc, EscConfig

ROOT = Path(__file__).resolve().parents[1]
SIX_DOF = ROOT / "scenarios" / "mission_6dof.toml"
SINGLE = ROOT / "scenarios" / "mission_single.toml"
QUAD = QuadParams()
CLIMB = 0.75   # on the ICD's 1e-4 grid, above the 0.7075 hover command: the quad lifts off and climbs


class MotorSoftware:
    """A stand-in flight software: motors at ``command`` from tick 0, its freshness sequence the tick; it keeps
    the sensor frames it was handed."""

    def __init__(self, vid: int, command: float) -> None:
        self.vid = vid
        self.command = command
        self.inputs: list[FswInputs] = []

    def tick(self, inputs: FswInputs) -> FswOutputs:
        self.inputs.append(inputs)
        seq = len(self.inputs)
        return FswOutputs(ActuatorCmd("motors", np.full(4, self.command), seq), None, BOOT_TELEMETRY)

    def hang_rate_group(self, rate_hz: float, hung: bool) -> None:
        pass

    def rate_group_report(self) -> list[dict]:
        return []


def _fly(transport_of, duration_s: float = 2.0):
    scenario = dataclasses.replace(load_scenario(SIX_DOF), duration_s=duration_s,
                                   wind=WindSpec("none", np.zeros(3), np.ones(3)))
    world = World(scenario, seed=1)
    software = [MotorSoftware(vid, CLIMB) for vid in scenario.vehicle_ids]
    transport = transport_of(software, scenario.vehicle_ids)
    loop = Loop(world, transport, Lockstep())
    loop.start()
    try:
        while loop.step():
            pass
        record = loop.finish()
    finally:
        transport.close()
    return world, record, software[0]


def test_the_rigid_body_is_no_longer_refused_on_the_bus_but_the_kinematic_plant_is():
    """The refusal table keeps the kinematic plant (its one-step velocity changes exceed ±16 g) and no longer
    lists the rigid body, whose motor commands, magnetometer and ESC frames the ICD now carries."""
    assert bus_refusal("rigid_body") is None and bus_refusal("point_mass") is None
    assert "IMU range" in bus_refusal("kinematic")


def test_motor_commands_on_the_resolution_grid_fly_bit_for_bit_as_in_memory():
    """Four motor commands of 0.75 (exact at the ICD's 1e-4) served over virtual CAN lift the quad exactly as
    in memory: the plant's state, rotor speeds and actuator channel are equal bit for bit after 2 s, and the
    quad has climbed (thrust 1.12 × its weight)."""
    _, direct, _ = _fly(lambda sw, ids: DirectFleet(sw))
    _, bus, _ = _fly(lambda sw, ids: VirtualBusFleet(sw, ids, "fsil-test-6dof"))
    for channel in ("pos_m", "vel_mps", "attitude_q", "rotor_speed_rps", "actuator"):
        np.testing.assert_array_equal(bus[channel], direct[channel], err_msg=channel)
    assert bus["pos_m"][-1, 0, 2] > 1.0 and np.all(bus["actuator"][:, 0] == CLIMB)


def test_mag_and_esc_samples_reach_the_flight_software_over_the_bus_to_the_icd_resolution():
    """Over virtual CAN the flight software gets every MagSample and EscSample the world published in memory,
    in the same ticks, with the same instance, counter and validity time, the field to 1.25e-4 gauss, the
    rotor speed to 1 rpm and the current to 10 mA (half a step, rounding)."""
    _, _, in_memory = _fly(lambda sw, ids: DirectFleet(sw))
    _, _, over_bus = _fly(lambda sw, ids: VirtualBusFleet(sw, ids, "fsil-test-6dof-frames"))
    n_mag = n_esc = 0
    for mem, bus in zip(in_memory.inputs, over_bus.inputs, strict=True):
        assert len(mem.sensors.mag) == len(bus.sensors.mag) and len(mem.sensors.esc) == len(bus.sensors.esc)
        for a, b in zip(mem.sensors.mag, bus.sensors.mag):
            assert (b.instance, b.counter % 16, b.t_s) == (a.instance, a.counter % 16, a.t_s)
            assert np.max(np.abs(np.subtract(b.field_gauss, a.field_gauss))) <= 0.5 * 1.25e-4 + 1e-12
            n_mag += 1
        for a, b in zip(mem.sensors.esc, bus.sensors.esc):
            assert (b.instance, b.counter, b.t_s) == (a.instance, a.counter % 16, a.t_s)
            assert abs(b.rpm - a.rpm) <= 0.5 and abs(b.current_a - a.current_a) <= 0.005 + 1e-9
            n_esc += 1
    assert n_mag == 100 and n_esc == 4 * 100      # 50 Hz for 2 s


def test_esc_rpm_is_the_true_rotor_speed_at_50_hz():
    """The world's ESC frames report each rotor's true speed as ω·60/2π (no error), one frame per ESC every
    second base tick (50 Hz), instances 1..4 in PX4's quad-X order; the point mass publishes none."""
    world = World(dataclasses.replace(load_scenario(SIX_DOF), duration_s=1.0), seed=1)
    world.plant.rotor_speed_rps[:] = [[1000.0, 1500.0, 2000.0, 2500.0]]   # a view: rotors spinning, on the ground
    world.start()
    frames = world.sense(0.0).frames[0]
    assert [e.instance for e in frames.esc] == [1, 2, 3, 4]
    assert [e.rpm for e in frames.esc] == pytest.approx([w * 60.0 / (2.0 * math.pi) for w in (1000, 1500, 2000, 2500)],
                                                        rel=1e-15)
    world.k = 1
    assert world.sense(0.01).frames[0].esc == ()
    single = World(dataclasses.replace(load_scenario(SINGLE), duration_s=1.0), seed=1)
    single.start()
    assert single.sense(0.0).frames[0].esc == ()


def test_esc_current_at_hover_is_the_shaft_power_over_efficiency_and_voltage():
    """At hover (ω = √(m·g/4k_f) = 1818 rad/s, 17 362 rpm) each motor turns k_m·ω³ = 58.9 W of shaft power; at
    η = 0.8 and a full 4S pack's 16.5 V it draws 4.46 A, 17.8 A and 294 W for the vehicle: 4.0 g/W, within the
    3-5 g/W of 5-inch props. The current scales as ω³ (doubling the speed: ×8)."""
    config = EscConfig()
    omega = QUAD.hover_rotor_speed_rps
    assert omega == pytest.approx(1818.1, abs=0.1) and omega * RPM_PER_RAD_S == pytest.approx(17362, abs=1)
    shaft_w = QUAD.k_m * omega ** 3
    assert shaft_w == pytest.approx(58.9, abs=0.1)
    sample = Esc(config, 1).sample(0.0, omega, 16.5)
    assert sample.current_a == pytest.approx(shaft_w / (0.8 * 16.5)) == pytest.approx(4.46, abs=0.01)
    grams_per_watt = QUAD.mass_kg * 1000.0 / (4 * sample.current_a * 16.5)
    assert 3.0 < grams_per_watt < 5.0
    assert config.current_a(2 * omega, 16.5) == pytest.approx(8 * sample.current_a)


def test_esc_config_refuses_an_impossible_efficiency():
    """η must lie in (0, 1]: 0 or 1.2 raise a ValueError naming the field."""
    for bad in (0.0, 1.2):
        with pytest.raises(ValueError, match="EscConfig.efficiency"):
            EscConfig(efficiency=bad)


def test_mag_and_esc_samples_are_sensor_frames_of_the_interface():
    """SensorFrames carries mag and esc tuples, empty by default, so the point mass's frames are unchanged."""
    from fsw.interface import SensorFrames
    frames = SensorFrames()
    assert frames.mag == () and frames.esc == ()
    assert EscSample(1, 0.0, 0, 0.0, 0.0).rpm == 0.0 and MagSample(1, 0.0, 0, (0.0, 0.0, 0.0)).instance == 1
