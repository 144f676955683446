"""A motor failure on the 6-DOF quad, flown in the loop (issue 9): ``motor:off:1@30`` on mission_6dof is
detected by the motor check (fsw.fdir.motor: ESC rpm against the lag-filtered command) within 0.5 s and
ends in the outcome the recovery policy names — flight termination by default (the motors cut for the
rest of the flight: the quad falls), SAFE_MODE where a scenario's rules name EMERGENCY; the summary
reports the detector, the latency and the outcome. A damaged propeller (``motor:wrong:1@30``, half its
thrust) keeps its rotor speed, so the motor check sees nothing, and the quad flies its mission on.

The same injection through MAVSDK's Failure plugin (INJECT_FAILURE SYSTEM_MOTOR OFF) against ``fsil serve``
is in hil_tests/test_mavsdk.py (test_mavsdk_motor_failure_ends_in_flight_termination).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simhost.faults import parse_fault
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary

SCENARIO = Path("scenarios/mission_6dof.toml")
INJECT_S = 30.0
DETECTION_BUDGET_S = 0.5          # the figure
# A scenario policy preferring SAFE_MODE: its rows replace the default policy, so it keeps a catch-all.
EMERGENCY_RULES = """
[[recovery]]
detector = "motor"
escalation = ["emergency"]

[[recovery]]
escalation = ["emergency"]
"""


def _fly(scenario_path: Path, fault: str):
    record = LockstepRunner(load_scenario(scenario_path), extra_faults=(parse_fault(fault),)).run()
    return record, build_summary(record)


@pytest.fixture(scope="module")
def motor_off():
    return _fly(SCENARIO, f"motor:off:1@{INJECT_S:g}")


@pytest.fixture(scope="module")
def motor_off_emergency(tmp_path_factory):
    path = tmp_path_factory.mktemp("motor") / "mission_6dof_emergency.toml"
    path.write_text(SCENARIO.read_text() + EMERGENCY_RULES)
    return _fly(path, f"motor:off:1@{INJECT_S:g}")


def _motor_fault(summary):
    return next(f for f in summary["vehicles"][0]["faults"] if f["fault_id"] == "MOTOR_FAILURE")


def test_a_dead_motor_is_detected_by_the_motor_check_within_half_a_second(motor_off):
    """The first fault after the injection is the motor check's MOTOR_FAILURE on motor1, 0.5 s or less after
    the motor stopped (before the tilt limit's 0.3 s persistence could even start on the flip)."""
    _, s = motor_off
    first = s["vehicles"][0]["first_fault"]
    assert (first["fault_id"], first["detector"], first["source"]) == ("MOTOR_FAILURE", "motor", "motor1")
    assert INJECT_S < first["t_s"] <= INJECT_S + DETECTION_BUDGET_S


def test_the_summary_reports_detector_latency_and_outcome_of_the_injection(motor_off):
    """faults_injected[0] names the detector, the latency (fault time - injection time) and the outcome."""
    _, s = motor_off
    (injected,) = s["faults_injected"]
    assert injected["detected_by"] == {"fault_id": "MOTOR_FAILURE", "detector": "motor", "source": "motor1"}
    assert injected["latency_s"] == pytest.approx(_motor_fault(s)["t_s"] - INJECT_S)
    assert 0.0 < injected["latency_s"] <= DETECTION_BUDGET_S
    assert injected["recovery"] == ["terminate"] and injected["outcome"] == "FLIGHT_TERMINATION"


def test_flight_termination_cuts_every_motor_for_the_rest_of_the_flight(motor_off):
    """From the tick after the detection on, all four motor commands in the record's actuator channel are 0,
    where during the cruise before the injection every motor was commanded more than 0.1."""
    record, s = motor_off
    t = record.times
    after = t > _motor_fault(s)["t_s"] + 1e-6
    assert after.sum() > 100                     # the record goes on for more than a second after it
    assert np.all(record["actuator"][after, 0, :] == 0.0)
    cruising = (t > 10.0) & (t < INJECT_S)
    assert record["actuator"][cruising, 0, :].min() > 0.1      # the same channel carried the flight before


def test_the_terminated_quad_falls_to_the_ground_in_safe_mode(motor_off):
    """Termination means the vehicle falls: it hits the ground (a crash, faster than a free fall from its
    cruise height allows a landing), the machine sits in SAFE_MODE with the motors cut, disarmed on the
    ground."""
    record, s = motor_off
    v = s["vehicles"][0]
    assert v["states"][-2:] == ["EMERGENCY", "SAFE_MODE"] and v["final_state"] == "SAFE_MODE"
    assert v["crashes"] and v["crashes"][0]["t_s"] > _motor_fault(s)["t_s"]
    assert v["touchdown_speed_mps"] > 5.0
    assert not v["airborne_at_end"]


def test_a_scenario_policy_naming_emergency_ends_in_safe_mode_with_the_motors_running(motor_off_emergency):
    """With a [[recovery]] row detector = "motor" -> emergency, the same detection leads to SAFE_MODE and no
    termination: the motors are not cut at the detection (the mixer still commands the three left)."""
    record, s = motor_off_emergency
    (injected,) = s["faults_injected"]
    assert injected["detected_by"]["detector"] == "motor"
    assert 0.0 < injected["latency_s"] <= DETECTION_BUDGET_S
    assert injected["recovery"] == ["emergency"] and injected["outcome"] == "SAFE_MODE"
    t = record.times
    just_after = (t > INJECT_S + injected["latency_s"]) & (t < INJECT_S + injected["latency_s"] + 0.2)
    assert record["actuator"][just_after, 0, :].max() > 0.5


def test_a_half_thrust_propeller_is_not_a_motor_failure_and_the_quad_flies_on():
    """motor:wrong:1@30 (half the thrust of motor 1 at the same rotor speed): the rpm matches the command, so
    the motor check raises nothing and no termination happens; the quad is flyable on it — every check of
    mission_6dof passes, all four waypoints, a soft landing, no fault."""
    _, s = _fly(SCENARIO, f"motor:wrong:1@{INJECT_S:g}")
    (injected,) = s["faults_injected"]
    v = s["vehicles"][0]
    assert injected["detected_by"] is None and injected["outcome"] == "IDLE"
    assert s["passed"], [c for c in s["checks"] if not c["passed"]]
    assert v["faults"] == [] and v["crashes"] == []
