"""The catalogue's later effects (battery sag, the gcs and radio links, wind gust and turbulence), their
refusals, and the expected outcomes (simhost.faults.expectations) against the policy and a real flight."""
from __future__ import annotations

import numpy as np
import pytest

from fsw.interface import BatterySample, SensorFrames
from fsw.recovery_policy import default_rule_specs, first_rule, plan_steps
from simhost.case import Case
from simhost.faults import CATALOG, FaultInjector, FaultSpec, FaultSpecError, Px4Unsupported, from_px4, parse_fault
from simhost.faults.expectations import expected_outcome
from simhost.faults.px4 import Px4FailureType, Px4FailureUnit
from simhost.metrics import fault_responses
from simhost.runner import LockstepRunner, fly_case

SINGLE = "scenarios/mission_single.toml"
SIXDOF = "scenarios/mission_6dof.toml"


def battery_at(t_s: float, k: int) -> SensorFrames:
    return SensorFrames(imu=(), gps=(), baro=(), battery=(BatterySample(1, t_s, k, 15.6, 10.0, 0.8),))


def test_battery_sag_lowers_only_the_terminal_voltage_while_active():
    """battery:sag@1+1 takes its 2.4 V default off the voltage from 1 s to 2 s; current and charge untouched."""
    inj = FaultInjector(0, [parse_fault("battery:sag@1+1")], seed=1)
    volts = {}
    for k, t in enumerate((0.5, 1.0, 1.5, 2.0)):
        (frame,) = inj.filter(t, battery_at(t, k)).battery
        volts[t] = frame.voltage_v
        assert frame.current_a == 10.0 and frame.remaining == 0.8
    assert volts == {0.5: 15.6, 1.0: pytest.approx(13.2), 1.5: pytest.approx(13.2), 2.0: 15.6}


def test_link_faults_cut_their_link_until_cleared():
    """gcs:off@1 then gcs:ok@3: the gcs link is down in [1, 3) and up again; the radio link is untouched."""
    inj = FaultInjector(0, [parse_fault("gcs:off@1"), parse_fault("gcs:ok@3")], seed=1)
    assert [inj.link_up(t, "gcs") for t in (0.5, 1.0, 2.9, 3.0)] == [True, False, False, True]
    assert inj.link_up(2.0, "radio") and not inj.has_link_fault("radio")


def test_intermittent_radio_drops_about_half_the_time_in_bursts():
    """radio:intermittent@0: drop and pass bursts of 0.2-1 s; over 100 s about half the ticks are down."""
    inj = FaultInjector(0, [parse_fault("radio:intermittent@0")], seed=3)
    up = np.array([inj.link_up(k * 0.01, "radio") for k in range(10000)])
    assert not up[0] and 0.35 < up.mean() < 0.65
    edges = np.flatnonzero(np.diff(up.astype(int)))
    assert np.diff(edges).min() >= 19            # no burst shorter than 0.2 s (ticks of 0.01 s)


def test_wind_gust_adds_its_step_and_turbulence_its_sigma():
    """wind:gust@1+2 adds 5 m/s east in [1, 3); wind:turbulence@0 with σ 2 m/s realises σ ≈ 2 per axis."""
    gust = FaultInjector(0, [parse_fault("wind:gust@1+2")], seed=1)
    assert [gust.wind(t) for t in (0.5, 1.0, 2.99, 3.0)] == [(0, 0, 0), (5.0, 0, 0), (5.0, 0, 0), (0, 0, 0)]
    assert FaultInjector(0, [], seed=1).wind(1.0) is None       # no wind fault: the plant's wind untouched
    turb = FaultInjector(0, [parse_fault("wind:turbulence@0")], seed=1)
    draws = np.array([turb.wind(k * 0.01) for k in range(200000)])
    assert np.allclose(draws.std(axis=0), 2.0, rtol=0.15)


def test_refusals_name_the_reason_on_every_way_in():
    """gcs:stuck (CLI), a wind magnitude out of range, and PX4's MAVLINK_SIGNAL STUCK over INJECT_FAILURE."""
    with pytest.raises(FaultSpecError, match="gcs supports off, intermittent, ok"):
        parse_fault("gcs:stuck@3")
    with pytest.raises(FaultSpecError, match=r"wind:gust magnitude .* in \(0, 50\]"):
        FaultSpec(0, "wind", "gust", 0, 3.0, None, 80.0)
    refused = from_px4(Px4FailureUnit.SYSTEM_MAVLINK_SIGNAL, Px4FailureType.STUCK, 0, 1.0)
    assert isinstance(refused, Px4Unsupported) and "gcs supports off, intermittent, ok" in refused.reason
    accepted = from_px4(Px4FailureUnit.SYSTEM_MAVLINK_SIGNAL, Px4FailureType.OFF, 0, 1.0)
    assert accepted == parse_fault("gcs:off@1")


def test_gcs_faults_are_refused_on_flight_software_processes():
    """simhost's ground station reaches in-process flight software only: --fsw-process refuses gcs faults."""
    case = Case.of(SINGLE, faults=["gcs:off@3"])
    with pytest.raises(FaultSpecError, match="without --fsw-process"):
        LockstepRunner(case.scenario, seed=case.seed, extra_faults=case.extra_faults, fsw_process=True)


def test_expected_recovery_is_the_published_policy_evaluated():
    """gps:off:0 on mission_single: gps1 fails over to gps2, gps2 then isolates GPS and declares EMERGENCY —
    the published rows and plan_steps, so SAFE_MODE; motor:off:1 on mission_6dof terminates."""
    gps = expected_outcome(parse_fault("gps:off@30"), Case.of(SINGLE))
    rule = first_rule(default_rule_specs(), "heartbeat", "HB_TIMEOUT", "gps1")
    assert gps["recovery"] == ["failover"] and rule.escalation == ("failover", "isolate", "emergency")
    assert gps["final_state"] == "SAFE_MODE" and gps["detector"] == "heartbeat"
    motor = expected_outcome(parse_fault("motor:off:1@30"), Case.of(SIXDOF))
    assert motor["recovery"] == ["terminate"] and motor["final_state"] == "FLIGHT_TERMINATION"
    assert motor["detector"] == "motor" and motor["latency_max_s"] < 0.2
    assert plan_steps(("failover", "rtl"), "battery1", _OneOf("battery1")) == (("rtl", None),)


def test_a_hung_mode_group_is_expected_to_stay_in_emergency():
    """The machine's own group hung for good (task:hang:100): WDG_MISSED, EMERGENCY, and the machine — stepped
    only by `mode`, hung in that group — cannot pass on to SAFE_MODE; a 50 Hz hang, or a 100 Hz hang that ends,
    reaches SAFE_MODE (the machine's next step)."""
    case = Case.of(SINGLE)
    hung = expected_outcome(parse_fault("task:hang:100@30"), case)
    assert hung["detector"] == "watchdog" and hung["recovery"] == ["emergency"]
    assert hung["final_state"] == "EMERGENCY"
    assert expected_outcome(parse_fault("task:hang:100@30+2"), case)["final_state"] == "SAFE_MODE"
    assert expected_outcome(parse_fault("task:hang:50@30"), case)["final_state"] == "SAFE_MODE"


class _OneOf:
    """A health view with one healthy instance in use and no alternate."""

    def __init__(self, instance: str) -> None:
        self.instance = instance

    def is_healthy(self, instance: str) -> bool:
        return instance == self.instance

    def active(self, kind: str) -> str | None:
        return self.instance

    def alternate(self, kind: str, excluding: str) -> str | None:
        return None


def test_every_registration_has_an_expectation():
    """expected_outcome answers every (unit, type) of the catalogue on both missions (motors on the 6-DOF only), and
    refuses, with its reason, garbage on the actuator command (no CRC there)."""
    for case in (Case.of(SINGLE), Case.of(SIXDOF)):
        for r in CATALOG.registrations():
            if CATALOG.unit(r.unit).plant_refusal(case.scenario.plant) is not None:
                continue
            instance = {"task": ":50", "can": ":1" if r.type == "garbage" else ""}.get(r.unit, "")
            spec = parse_fault(f"{r.unit}:{r.type}{instance}@30")
            out = expected_outcome(spec, case)
            assert out["final_state"] in ("IDLE", "SAFE_MODE", "FLIGHT_TERMINATION", "EMERGENCY")
            assert (out["detector"] is None) == (out["fault_ids"] == [] and out["recovery"] == [])
        for direction in (0, 2):       # ACT_CMD carries no CRC: a corrupted command has no derivable outcome
            with pytest.raises(ValueError, match="ACT_CMD carries no end-to-end check"):
                expected_outcome(parse_fault(f"can:garbage:{direction}@30"), case)


@pytest.mark.parametrize("fault", ["battery:sag@20", "gcs:off@20"])
def test_a_flight_ends_as_expected(fault):
    """mission_single flown with a sag (limit, RTL) and a lost ground station (heartbeat after COM_DL_LOSS_T,
    NAV_DLL_ACT's RTL): detector, fault id, latency bound, recovery prefix and final phase all hold."""
    case = Case.of(SINGLE, faults=[fault])
    expected = expected_outcome(case.extra_faults[0], case)
    (row,) = fault_responses(fly_case(case))
    assert row["detected_by"]["detector"] == expected["detector"]
    assert row["detected_by"]["fault_id"] in expected["fault_ids"]
    assert row["latency_s"] <= expected["latency_max_s"]
    assert row["recovery"][:len(expected["recovery"])] == expected["recovery"] == ["rtl"]
    assert row["outcome"] == expected["final_state"] == "IDLE"
