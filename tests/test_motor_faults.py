"""Motor faults on the 6-DOF quad (issue 9, item 4): ``motor:off`` and ``motor:wrong`` through the rigid
body's ``set_motor_health`` hook, their physics in hover, the fault's path from the CLI, a scenario and
MAVLink's INJECT_FAILURE, and their refusal on the point mass.

Signs, from the allocation matrix (simhost.dynamics.quadx, body FLU): motor 1 is front right (+d, −d) and
CCW (yaw reaction −k_m·Ω² on the body). With it stopped in hover the body loses its +z thrust at front
right and its −z reaction torque: τ_x = k_f·d·(Ω2² + Ω3² − Ω1² − Ω4²) rises (rolls right side down),
τ_y = k_f·d·(Ω2² + Ω4² − Ω1² − Ω3²) rises (pitches nose down: +y is left, so +τ_y drops the nose),
τ_z = k_m·(Ω3² + Ω4² − Ω1² − Ω2²) rises (yaws left, counter-clockwise seen from above)."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fsw.interface import FailureAnswer, FailureRequest
from simhost.cli import main
from simhost.dynamics.quadx import GRAVITY_MPS2, QuadParams
from simhost.dynamics.rigid_body import RigidBodyPlant
from simhost.faults import (FaultInjector, FaultSpec, FaultSpecError, MotorHealth, Px4FailureUnit, Px4Unsupported,
                            from_px4, parse_fault, to_px4)
from simhost.loop.clock import Lockstep
from simhost.loop.loop import Loop
from simhost.loop.transport import FleetTick
from simhost.loop.world import World, start_positions
from simhost.scenario.errors import ScenarioError
from simhost.scenario.loader import load_scenario
from simhost.scenario.model import WindSpec
from simhost.sinks.summary import build_summary

ROOT = Path(__file__).resolve().parents[1]
SIX_DOF = ROOT / "scenarios" / "mission_6dof.toml"
SINGLE = ROOT / "scenarios" / "mission_single.toml"
QUAD = QuadParams()
HOVER_RPS = QUAD.hover_rotor_speed_rps
U_HOVER = HOVER_RPS / QUAD.omega_max_rps
STILL_AIR = WindSpec("none", np.zeros(3), np.ones(3))
HEALTHY = ([True] * 4, [1.0] * 4)


def _hovering(n: int = 1, **kwargs) -> RigidBodyPlant:
    """n quads 10 m up, level, at rest, every rotor at the hover speed (away from the ground)."""
    pos0 = np.array([[3.0 * i, 0.0, 10.0] for i in range(n)])
    return RigidBodyPlant(pos0, np.zeros_like(pos0), QUAD, rotor_speed0=np.full((n, 4), HOVER_RPS),
                          ground=False, **kwargs)


def _hover_command(n: int = 1) -> np.ndarray:
    return np.full((n, 4), U_HOVER)


def _step(plant: RigidBodyPlant, dt_s: float, n_steps: int) -> None:
    n = len(plant.pos)
    for _ in range(n_steps):
        plant.step(dt_s, _hover_command(n), np.zeros((n, 3)))


# -- the physics, on the plant --------------------------------------------------------------------

def test_motor_1_off_in_hover_rolls_right_pitches_nose_down_and_yaws_left():
    """Motor 1 (front right, CCW) off in hover, the others held at the hover command: after 0.1 s the body
    rates are roll +x (right side down), pitch +y (nose down) and yaw +z (left), as the allocation predicts;
    roll and pitch equal (d and I the same about x and y, within 2 %); the collective thrust falls, so the
    vehicle sinks."""
    plant = _hovering()
    plant.set_motor_health(0, [False, True, True, True], [1.0] * 4)
    _step(plant, 0.001, 100)
    wx, wy, wz = plant.omega[0]
    assert wx > 0.0 and wy > 0.0 and wz > 0.0
    assert wx == pytest.approx(wy, rel=0.02)
    assert plant.vel[0, 2] < 0.0


def test_a_stopped_rotor_decays_with_the_motor_time_constant():
    """motor:off as the plant flies it: the rotor is not driven and spins down from the hover speed with the
    motor lag; it falls to 1/e of its speed in τ_m = 0.03 s (measured within 10 %), and the other three hold."""
    plant = _hovering()
    plant.set_motor_health(0, [False, True, True, True], [1.0] * 4)
    dt_s, speeds = 1e-4, [HOVER_RPS]
    for _ in range(600):
        _step(plant, dt_s, 1)
        speeds.append(float(plant.rotor_speed_rps[0, 0]))
    e_fold_s = dt_s * int(np.argmax(np.array(speeds) <= HOVER_RPS / math.e))
    assert e_fold_s == pytest.approx(QUAD.tau_motor_s, rel=0.10)
    np.testing.assert_allclose(plant.rotor_speed_rps[0, 1:], HOVER_RPS, rtol=1e-12)


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.9])
def test_a_degraded_motor_gives_its_fraction_of_thrust_at_the_same_command(fraction):
    """motor:wrong with fraction f on motor 2: at the hover command its rotor turns at the hover speed as
    before (the ESC holds its rpm), and the vehicle's upward acceleration falls by (1 − f)·k_f·Ω²/m — the
    motor gives f of its thrust; rotor_thrust_n (the battery's load) says the same."""
    plant = _hovering()
    plant.set_motor_health(0, [True] * 4, [1.0, fraction, 1.0, 1.0])
    dt_s = 1e-4
    v0 = plant.vel[0, 2]
    _step(plant, dt_s, 1)
    motor_thrust_n = QUAD.k_f * HOVER_RPS ** 2
    assert (plant.vel[0, 2] - v0) / dt_s == pytest.approx(-(1.0 - fraction) * motor_thrust_n / QUAD.mass_kg,
                                                          rel=1e-3)
    np.testing.assert_allclose(plant.rotor_speed_rps[0], HOVER_RPS, rtol=1e-12)
    assert plant.rotor_thrust_n(_hover_command())[0] == pytest.approx((3.0 + fraction) * motor_thrust_n, rel=1e-12)


def test_a_healthy_vehicle_flies_bit_for_bit_beside_a_faulted_one():
    """Two quads, motor 3 of the second off and its motor 1 at 0.5: the first flies exactly as it does alone,
    in both kernels (plain floats and numpy columns); a fault set and then cleared leaves no trace."""
    for vectorise_from in (32, 1):
        alone, pair = _hovering(1, vectorise_from=vectorise_from), _hovering(2, vectorise_from=vectorise_from)
        pair.set_motor_health(1, [True, True, False, True], [0.5, 1.0, 1.0, 1.0])
        _step(alone, 0.01, 50)
        _step(pair, 0.01, 50)
        np.testing.assert_array_equal(pair.state[0], alone.state[0])
        np.testing.assert_array_equal(pair.rotor_speed_rps[0], alone.rotor_speed_rps[0])
        assert not np.array_equal(pair.state[1, 3:], alone.state[0, 3:])
    cleared, never = _hovering(), _hovering()
    cleared.set_motor_health(0, [False] * 4, [0.3] * 4)
    cleared.set_motor_health(0, *HEALTHY)
    _step(cleared, 0.01, 20)
    _step(never, 0.01, 20)
    np.testing.assert_array_equal(cleared.state, never.state)


def test_the_plant_refuses_a_bad_health():
    """set_motor_health takes four flags and four fractions in [0, 1]; anything else is a ValueError."""
    plant = _hovering()
    with pytest.raises(ValueError, match="four motors"):
        plant.set_motor_health(0, [True] * 3, [1.0] * 4)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        plant.set_motor_health(0, [True] * 4, [1.0, 1.0, 1.5, 1.0])


# -- the effects, through the injector ------------------------------------------------------------

def test_instance_0_fails_every_motor_and_a_duration_ends_it():
    """motor:off:0@1+0.5: from 1 s to 1.5 s every motor is off, healthy before and after; motor:wrong:3@0
    (default 0.5) degrades motor 3 only; no motor fault at all leaves the plant alone (None)."""
    injector = FaultInjector(0, [parse_fault("motor:off:0@1+0.5")], seed=1)
    assert injector.motor_health(0.99) == (MotorHealth(),) * 4
    assert injector.motor_health(1.0) == (MotorHealth(running=False),) * 4
    assert injector.motor_health(1.5) == (MotorHealth(),) * 4
    wrong = FaultInjector(0, [parse_fault("motor:wrong:3@0")], seed=1).motor_health(2.0)
    assert [m.thrust_fraction for m in wrong] == [1.0, 1.0, 0.5, 1.0] and all(m.running for m in wrong)
    assert FaultInjector(0, [parse_fault("gps:off@0")], seed=1).motor_health(1.0) is None


def test_ok_clears_a_motor_fault():
    """motor:off:2@1 then motor:ok:2@2: motor 2 runs again from 2 s, and the log ends the off there."""
    injector = FaultInjector(0, [parse_fault("motor:off:2@1"), parse_fault("motor:ok:2@2")], seed=1)
    assert not injector.motor_health(1.5)[1].running
    assert injector.motor_health(2.0)[1].running
    assert [(t.t_s, t.spec.type, t.event) for t in injector.log] == [(1.0, "off", "start"), (2.0, "off", "end"),
                                                                      (2.0, "ok", "start")]


def test_a_motor_instance_beyond_the_quad_is_refused():
    """motor:off:5@1: a quad X has motors 1..4 (0 = all); the spec is refused saying so."""
    with pytest.raises(FaultSpecError, match=r"not a motor: expected 0 \(all\) or 1\.\.4"):
        parse_fault("motor:off:5@1")


# -- in the world -----------------------------------------------------------------------------------

class HeldCommand:
    """Every vehicle held at ``command``, fresh every tick; ``requests`` maps a tick to the INJECT_FAILURE
    requests the flight software would pass on then."""

    def __init__(self, command, requests: dict[int, tuple[FailureRequest, ...]] | None = None) -> None:
        self.command, self.requests, self.n = np.asarray(command, dtype=float), requests or {}, 0
        self.answers: dict[int, tuple] = {}      # tick -> the host's FailureAnswers handed over then (vehicle 0)

    def start(self) -> None:
        pass

    def fly(self, k: int, inputs) -> FleetTick:
        self.n = len(inputs.frames)
        if inputs.answers_for(0):
            self.answers[k] = inputs.answers_for(0)
        return FleetTick(np.tile(self.command, (self.n, 1)), [()] * self.n,
                         [self.requests.get(k, ())] * self.n, [()] * self.n, [k] * self.n)

    def finish(self) -> list[list[dict]]:
        return [[] for _ in range(self.n)]

    def close(self) -> None:
        pass


def _fly_hover(extra_faults=(), requests=None, scenario_path=SIX_DOF, duration_s: float = 1.0):
    scenario = dataclasses.replace(load_scenario(scenario_path), wind=STILL_AIR, duration_s=duration_s)
    plant = None
    if scenario.plant == "rigid_body":
        pos0 = start_positions(scenario) + np.array([0.0, 0.0, 10.0])
        plant = RigidBodyPlant(pos0, np.zeros_like(pos0), QUAD, rotor_speed0=np.full((1, 4), HOVER_RPS))
        command = np.full(4, U_HOVER)
    else:
        command = np.array([0.0, 0.0, QUAD.mass_kg * GRAVITY_MPS2])
    world = World(scenario, seed=1, extra_faults=tuple(extra_faults), plant=plant)
    loop = Loop(world, HeldCommand(command, requests), Lockstep())
    loop.start()
    while loop.step():
        pass
    return loop.transport, loop.finish()


def test_motor_off_for_a_while_in_the_world_shows_in_the_record_and_the_summary():
    """mission_6dof hovering open loop with motor:off:1@0.5+0.2: rotor 1 holds the hover speed until 0.5 s,
    spins down while off (below 1/e of it 0.1 s in) and back up after 0.7 s; the body rates turn + roll, + pitch,
    + yaw; the record's fault_injection events start at 0.5 s and end at 0.7 s, and the summary lists it."""
    _, record = _fly_hover([parse_fault("motor:off:1@0.5+0.2")])
    times, rotor, rates = record.times, record["rotor_speed_rps"][:, 0], record["body_rate_rps"][:, 0]
    assert np.allclose(rotor[times <= 0.5, 0], HOVER_RPS, rtol=1e-9)
    assert rotor[np.isclose(times, 0.6), 0][0] < HOVER_RPS / math.e
    assert rotor[-1, 0] > 0.9 * HOVER_RPS
    assert np.all(rates[np.isclose(times, 0.7)][0] > 0.0)
    events = [(e.t_s, e.detail) for e in record.events_of("fault_injection", "harness")]
    assert events == [(0.5, "start"), (pytest.approx(0.7), "end")]
    summary = build_summary(record)
    assert [f["spec"] for f in summary["faults_injected"]] == ["v0/motor:off:1@0.5+0.2"]


def test_inject_failure_motor_off_reaches_the_rigid_body_and_is_refused_on_the_point_mass():
    """The FailureRequest the flight software passes on for MAVSDK's inject(SYSTEM_MOTOR, OFF, 2) (unit 101,
    type 1, instance 2, ticket 7), at tick 20: on mission_6dof rotor 2 spins down from the next tick and the
    answer handed to the flight software with tick 21's inputs accepts ticket 7; on mission_single it is
    refused ("failure_refused": the point mass has no motors), nothing is injected, and tick 21's answer
    refuses ticket 7 with that reason (the flight software acks it UNSUPPORTED)."""
    request = {20: (FailureRequest(101, 1, 2, 0.2, ticket=7),)}
    transport, record = _fly_hover(requests=request, duration_s=0.5)
    assert transport.answers == {21: (FailureAnswer(7, True),)}
    (asked,) = record.events_of("failure_requested")
    (injected,) = record.faults_injected
    assert asked.detail == "motor:off:2" and (injected["unit"], injected["type"], injected["instance"]) == \
        ("motor", "off", 2) and injected["t_start_s"] == pytest.approx(0.21)
    rotor = record["rotor_speed_rps"][:, 0]
    assert rotor[-1, 1] < 0.01 * HOVER_RPS and np.allclose(rotor[-1, [0, 2, 3]], HOVER_RPS, rtol=1e-9)
    transport, point_mass = _fly_hover(requests=request, scenario_path=SINGLE, duration_s=0.5)
    (refused,) = point_mass.events_of("failure_refused")
    assert "the point_mass plant has no motors" in refused.detail and point_mass.faults_injected == []
    assert transport.answers == {21: (FailureAnswer(7, False, refused.detail),)}


def test_a_world_given_a_motor_fault_without_motors_refuses_it():
    """A World of mission_single (the point mass) handed motor:off:1@1 directly stops before flying."""
    with pytest.raises(ValueError, match="has no motors"):
        World(load_scenario(SINGLE), seed=1, extra_faults=(parse_fault("motor:off:1@1"),))


# -- refusals before anything flies, and PX4's numbering ------------------------------------------

def test_the_cli_refuses_a_motor_fault_on_the_point_mass(capsys):
    """fsil run mission_single --fault motor:off:1@5: exit 2, the spec, the file and the reason."""
    code = main(["run", str(SINGLE), "--fault", "motor:off:1@5", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert "motor:off:1@5" in err and str(SINGLE) in err and "the point_mass plant has no motors" in err


def test_a_scenario_refuses_a_motor_fault_on_the_point_mass(tmp_path):
    """A point-mass scenario with a [[faults]] motor entry is refused at loading: file, faults[0].unit, reason;
    the same entry on the rigid body loads."""
    text = SINGLE.read_text() + '\n[[faults]]\nunit = "motor"\ntype = "wrong"\ninstance = 1\nat_s = 3.0\n'
    path = tmp_path / "motor_on_point_mass.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"faults\[0\]\.unit: the point_mass plant has no motors") as exc:
        load_scenario(path)
    assert str(path) in str(exc.value)
    six = tmp_path / "motor_on_quad.toml"
    six.write_text(SIX_DOF.read_text() + '\n[[faults]]\nunit = "motor"\ntype = "wrong"\ninstance = 1\nat_s = 3.0\n')
    assert load_scenario(six).faults == (FaultSpec(0, "motor", "wrong", 1, 3.0, None, 0.5),)


def test_px4_system_motor_maps_to_the_motor_unit_and_back():
    """FAILURE_UNIT_SYSTEM_MOTOR is 101 in MAVLink's common.xml; on the rigid body its OFF, WRONG and OK
    (PX4's FailureInjector's three) are the motor unit's off, wrong (default 0.5) and ok, instance kept, and
    to_px4 goes back; STUCK, GARBAGE, SLOW, DELAYED and INTERMITTENT are UNSUPPORTED, as in PX4."""
    assert Px4FailureUnit.SYSTEM_MOTOR == mavlink2.FAILURE_UNIT_SYSTEM_MOTOR == 101
    for type_id, type_ in ((1, "off"), (4, "wrong"), (0, "ok")):
        spec = from_px4(101, type_id, 3, 2.0, plant="rigid_body")
        assert (spec.unit, spec.type, spec.instance, spec.t_start_s) == ("motor", type_, 3, 2.0)
        assert to_px4(spec) == (101, type_id, 3)
    assert from_px4(101, 4, 0, 2.0, plant="rigid_body").magnitude == 0.5
    for type_id in (2, 3, 5, 6, 7):
        refused = from_px4(101, type_id, 1, 2.0, plant="rigid_body")
        assert isinstance(refused, Px4Unsupported) and "motor supports off, wrong, ok" in refused.reason
