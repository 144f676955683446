"""The motor-failure check (fsw.fdir.motor) and flight termination (issue 9): measured ESC rpm against the
commanded rpm low-passed with the motor lag, its threshold and persistence, no fault on a commanded step;
the default policy's answer (TERMINATE) reaching the actuation; a silent ESC caught by the heartbeat; the
point mass without the check."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fsw.fdir.fault import Fault
from fsw.fdir.motor import RPM_PER_RAD_S, MotorCheckConfig, MotorFailureCheck
from fsw.fdir.recovery import ActionKind, RecoveryConfig, default_policy, policy_from_specs
from fsw.fsm import State
from fsw.interface import EscSample, FswInputs, RecoveryRuleSpec, VehicleConfig
from fsw.launch import launch

DT_S = 0.01
W_MAX = 2570.0
TAU_S = 0.03
CONFIG = MotorCheckConfig(rpm_frac=0.5, persistence_s=0.1, cmd_min=0.2, omega_max_rps=W_MAX, tau_motor_s=TAU_S)


class Rotor:
    """A rotor as the plant models it: its speed follows u·W_MAX with the lag TAU_S (exactly per tick);
    ``running`` False: no drive, it spins down."""

    def __init__(self, u0: float) -> None:
        self.omega = u0 * W_MAX
        self.running = True

    def step(self, u: float) -> None:
        target = u * W_MAX if self.running else 0.0
        self.omega += (1.0 - math.exp(-DT_S / TAU_S)) * (target - self.omega)


def _settle(check: MotorFailureCheck, u: float, t0_s: float) -> None:
    """Run the check's filter at command ``u`` with no ESC sample for 1 s (33 τ), ending at ``t0_s``: its
    expectation is then the steady rotor speed u·W_MAX, where the rotors start."""
    for k in range(100):
        check.update(t0_s - 1.0 + k * DT_S, (u,) * 4, True, ())


def _fly(check: MotorFailureCheck, commands, rotor: Rotor, n_ticks: int, t0_s: float = 0.0, flying: bool = True,
         stop_at_tick: int | None = None, rpm_scale: float = 1.0) -> list[Fault]:
    """Motor 1 driven by ``commands(k)``, its ESC reporting every second tick (50 Hz); the other three
    healthy at the same command. The check's faults, in order."""
    others = [Rotor(commands(0)) for _ in range(3)]
    _settle(check, commands(0), t0_s)
    faults = []
    counter = 0
    for k in range(1, n_ticks + 1):
        t = t0_s + k * DT_S
        u = commands(k - 1)
        if stop_at_tick is not None and k == stop_at_tick:
            rotor.running = False
        for r in (rotor, *others):
            r.step(u)
        samples = ()
        if k % 2 == 0:
            counter += 1
            samples = tuple(EscSample(i + 1, t, counter, r.omega * RPM_PER_RAD_S * (rpm_scale if i == 0 else 1.0), 4.5)
                            for i, r in enumerate((rotor, *others)))
        faults += check.update(t, (u, u, u, u), flying, samples)
    return faults


def test_a_healthy_rotor_following_a_commanded_step_is_no_fault_even_with_no_persistence():
    """A step 0.25 -> 0.95 of the command: the rotor needs τ·ln((0.95-0.25)/(0.95-0.475)) = 12 ms to reach
    half the new command, so against the raw command it would read below half for a sample; against the
    command low-passed with the same lag it is exactly on it, and even FD_ESC_TTRI = 0 raises nothing."""
    check = MotorFailureCheck(MotorCheckConfig(0.5, 0.0, 0.2, W_MAX, TAU_S), dt_s=DT_S)
    rotor = Rotor(0.25)
    step = lambda k: 0.25 if k < 10 else 0.95
    assert _fly(check, step, rotor, 100) == []
    # the rotor's reading just after the step, against the raw command, is below half: a raw check would fire
    lagging = Rotor(0.25)
    lagging.step(0.95)
    assert lagging.omega < 0.5 * 0.95 * W_MAX


def test_a_stopped_motor_is_raised_after_the_persistence_and_not_before():
    """Motor 1 loses its drive at 0.99 s (the step into tick 100) at hover command 0.7: its rpm falls below
    half the filtered command after τ·ln 2 ≈ 21 ms, seen at the next 50 Hz sample, and the fault follows
    FD_ESC_TTRI (0.1 s) later on the sample times — not earlier, and within one sample period (20 ms) more."""
    check = MotorFailureCheck(CONFIG, dt_s=DT_S)
    faults = _fly(check, lambda k: 0.7, Rotor(0.7), 200, stop_at_tick=100)
    (fault,) = faults
    assert (fault.fault_id, fault.detector, fault.source) == ("MOTOR_FAILURE", "motor", "motor1")
    first_low_s = 0.99 + TAU_S * math.log(2.0)
    assert first_low_s + 0.1 <= fault.t_s + 1e-9 <= first_low_s + 0.1 + 0.02
    assert "motor1" in fault.reason and "FD_ESC_RPM_FRAC" in fault.reason


@pytest.mark.parametrize("scale, raised", [(0.55, False), (0.45, True)])
def test_the_threshold_is_the_fraction_of_the_filtered_command(scale, raised):
    """An ESC reading a steady 55 % of the commanded rpm is healthy, 45 % is a failure (FD_ESC_RPM_FRAC 0.5)."""
    check = MotorFailureCheck(CONFIG, dt_s=DT_S)
    faults = _fly(check, lambda k: 0.7, Rotor(0.7), 50, rpm_scale=scale)
    assert bool(faults) is raised


def test_a_short_dip_below_the_threshold_is_not_a_fault():
    """Below the threshold for 0.06 s (three samples), then healthy: shorter than FD_ESC_TTRI, no fault."""
    check = MotorFailureCheck(CONFIG, dt_s=DT_S)
    expected = 0.7 * W_MAX * RPM_PER_RAD_S
    _settle(check, 0.7, 0.0)
    faults = []
    for k, rpm in enumerate([expected] * 5 + [0.3 * expected] * 3 + [expected] * 20):
        t = 0.02 * (k + 1)
        check.update(t - 0.01, (0.7,) * 4, True, ())
        faults += check.update(t, (0.7,) * 4, True, (EscSample(1, t, k, rpm, 4.5),))
    assert faults == []


def test_no_fault_below_the_command_floor_or_when_not_flying():
    """A dead rotor at a filtered command under FD_ESC_CMD_MIN (0.15 < 0.2), or while the command is not a
    flight command (on the ground, disarmed), is not judged."""
    low = MotorFailureCheck(CONFIG, dt_s=DT_S)
    assert _fly(low, lambda k: 0.15, Rotor(0.15), 100, stop_at_tick=10) == []
    grounded = MotorFailureCheck(CONFIG, dt_s=DT_S)
    assert _fly(grounded, lambda k: 0.7, Rotor(0.7), 100, stop_at_tick=10, flying=False) == []


def test_each_motor_is_raised_once():
    """A motor that stays dead is one fault for the flight, not one per sample."""
    check = MotorFailureCheck(CONFIG, dt_s=DT_S)
    assert len(_fly(check, lambda k: 0.7, Rotor(0.7), 300, stop_at_tick=10)) == 1


def test_the_default_policy_terminates_on_a_motor_failure_and_a_scenario_may_name_emergency():
    """MOTOR_FAILURE -> TERMINATE by default; ESC telemetry silence -> EMERGENCY; a scenario's rule with the
    step "terminate" or "emergency" is taken as written."""
    policy = default_policy(RecoveryConfig())
    motor = Fault("MOTOR_FAILURE", "motor", "motor1", 1.0, "dead")
    assert policy.rule_for(motor).escalation == (ActionKind.TERMINATE,)
    assert policy.rule_for(Fault("HB_TIMEOUT", "heartbeat", "esc2", 1.0, "silent")).escalation == (ActionKind.EMERGENCY,)
    scenario = policy_from_specs((RecoveryRuleSpec("motor", None, None, ("emergency",)),))
    assert scenario.rule_for(motor).escalation == (ActionKind.EMERGENCY,)


def _quad():
    return launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),), airframe="quad_x"))


def test_termination_latches_safe_mode_and_cuts_the_motors_for_good():
    """The recovery dispatch's TERMINATE on a launched quad: the termination latch is set, the machine ends in
    SAFE_MODE, a termination event is logged and the actuator command is zero from then on, tick after tick."""
    sw = _quad()
    sw.tick(FswInputs(0.0))
    fault = Fault("MOTOR_FAILURE", "motor", "motor1", 0.01, "dead")
    sw.recovery.handle(0.01, sw.fdir.report(fault))
    assert sw.termination.terminated and sw.termination.t_s == 0.01
    events = [e.kind for e in sw.events.events]
    assert "termination" in events
    for k in range(2, 50):
        out = sw.tick(FswInputs(k * DT_S))
        assert not np.any(out.actuator.value)
    assert sw.state is State.SAFE_MODE


def test_the_quad_watches_its_escs_and_the_point_mass_has_no_motor_check():
    """quad_x: a motor_check member and ESC heartbeats (esc1..esc4 time out after the start-up grace when no
    ESC telemetry comes); the point mass has neither."""
    sw = _quad()
    assert [m for m, _ in sw.driver.group("rg_100hz").members].count("motor_check") == 1
    for k in range(0, 260):
        sw.tick(FswInputs(k * DT_S))
    timed_out = {f.source for f in sw.fdir.history if f.fault_id == "HB_TIMEOUT"}
    assert {"esc1", "esc2", "esc3", "esc4"} <= timed_out
    pm = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),)))
    assert not hasattr(pm, "motor_check")
    assert "motor_check" not in [m for m, _ in pm.driver.group("rg_100hz").members]
    assert not any(i.startswith("esc") for i in pm.fdir.health.instances)


def test_a_terminated_vehicle_is_on_the_ground_once_its_imu_says_it_lies_still():
    """The rest detector after a termination: a falling vehicle (specific force ~0) or a tumbling one (3 rad/s)
    is not at rest; a wreck reading g (on its side: along body y) with no rotation is, after LNDMC_TRIG_TIME
    (0.5 s) of it and not before."""
    from fsw.interface import ImuSample
    from fsw.mode.termination import GRAVITY_MPS2, RestDetector
    rest = RestDetector(0.5)
    falling = [ImuSample(1, k * DT_S, k, (0.0, 0.0, 0.3), (0.0, 0.0, 0.0)) for k in range(100)]
    tumbling = [ImuSample(1, 1.0 + k * DT_S, k, (0.0, 0.0, GRAVITY_MPS2), (3.0, 0.0, 0.0)) for k in range(100)]
    for s in falling + tumbling:
        assert not rest.update(s.t_s, (s,))
    wreck = [ImuSample(1, 2.0 + k * DT_S, k, (0.0, GRAVITY_MPS2, 0.05), (0.01, 0.0, 0.0)) for k in range(60)]
    results = [rest.update(s.t_s, (s,)) for s in wreck]
    assert results.index(True) == 50
