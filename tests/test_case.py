"""One Case (simhost.case): a scenario with its seed, faults, parameter overrides, operator choice and
duration, built in one place from the command line's texts or the harness's keyword arguments."""
from __future__ import annotations

import dataclasses
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from simhost.case import Case, CaseError
from simhost.faults.spec import FaultSpecError, parse_fault
from simhost.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
MISSION = str(ROOT / "scenarios" / "mission_single.toml")
DEBRIS = str(ROOT / "scenarios" / "debris3d.toml")


def test_cli_case_lays_params_over_the_scenarios_and_keeps_the_file_untouched():
    """--param values are laid over the scenario's [fsw.params] as floats; the base stays as loaded."""
    case = Case.from_cli("run", MISSION, param_texts=["FD_WDG_MISSES=30", " EKF_IMU_TOUT = 0.5 "])
    base = load_scenario(MISSION)
    assert case.params == {"FD_WDG_MISSES": 30.0, "EKF_IMU_TOUT": 0.5}
    assert case.scenario.params == {**base.params, "FD_WDG_MISSES": 30.0, "EKF_IMU_TOUT": 0.5}
    assert case.base.params == base.params
    assert case.seed == base.seed


def test_a_case_without_overrides_flies_its_scenario_as_loaded():
    """No --param, no duration, operator on: the scenario flown is the base itself."""
    case = Case.from_cli("run", MISSION)
    assert case.scenario is case.base


@pytest.mark.parametrize("text, reason", [
    ("FD_WDG_MISSES", "expected NAME=VALUE"),
    ("=3", "expected NAME=VALUE"),
    ("NO_SUCH_PARAM=1", "unknown parameter 'NO_SUCH_PARAM'"),
    ("FD_WDG_MISSES=2.5", "not a whole number"),
    ("FD_WDG_MISSES=1000", "outside [1, 100]"),
])
def test_a_bad_param_text_is_refused_with_the_clis_message(text, reason):
    """The message names the command, the text and the reason, as fsil prints it."""
    with pytest.raises(CaseError) as caught:
        Case.from_cli("serve", MISSION, param_texts=["FD_WDG_MISSES=30", text])
    assert str(caught.value).startswith(f"fsil serve: --param {text}: ") and reason in str(caught.value)


@pytest.mark.parametrize("seed", [-1, 2**32])
def test_a_seed_outside_32_bits_is_refused(seed):
    """--seed must be in [0, 2^32); so must a seed given any other way."""
    with pytest.raises(CaseError, match=rf"^fsil run: --seed {seed} is outside \[0, 2\^32\)$"):
        Case.from_cli("run", MISSION, seed=seed)
    with pytest.raises(CaseError, match="outside"):
        Case.of(MISSION, seed=seed)


def test_cli_faults_are_parsed_and_checked_against_the_vehicles():
    """A malformed spec and a spec for a vehicle the scenario lacks are refused as the CLI refuses them."""
    with pytest.raises(FaultSpecError, match="missing '@T'"):
        Case.from_cli("run", MISSION, fault_texts=["gps:off:0"])
    with pytest.raises(FaultSpecError, match=r"vehicle v1 does not exist: this run has v0..v0"):
        Case.from_cli("run", MISSION, fault_texts=["gps:off:0@20", "v1/gps:off:0@20"])
    case = Case.from_cli("run", DEBRIS, fault_texts=["v6/gps:off:0@20"], seed=7)
    assert case.extra_faults == (parse_fault("v6/gps:off:0@20"),) and case.seed == 7


def test_faults_are_the_scenarios_then_the_extra_ones():
    """Case.faults is the runner's order: [[faults]] of the file, then the command line's."""
    text = open(MISSION).read() + '\n[[faults]]\nunit = "gps"\ntype = "off"\ninstance = 1\nat_s = 5.0\n'
    scenario = parse_scenario(text, "with_fault.toml")
    case = Case.of(scenario, faults=["task:hang:50@30"])
    assert case.faults == (parse_fault("gps:off:1@5"), parse_fault("task:hang:50@30"))
    assert case.scenario.faults == scenario.faults          # the runner adds extra_faults itself


def test_harness_keywords_build_the_same_case_as_the_cli():
    """Flight(...)'s keywords (fault texts or specs, a params dict) give the case the CLI builds."""
    harness = Case.of(MISSION, seed=3, faults=["gps:off:0@20", parse_fault("task:hang:50@30")],
                      params={"FD_WDG_MISSES": 30.0})
    cli = Case.from_cli("run", MISSION, seed=3, fault_texts=["gps:off:0@20", "task:hang:50@30"],
                        param_texts=["FD_WDG_MISSES=30"])
    assert harness.to_dict() == cli.to_dict()


def test_operator_off_drops_the_script_and_for_serve_keeps_it_only_on_autostart():
    """operator=False flies without the [[operator]] script; the serve case flies duration_s and the
    script only with [serve] autostart = true."""
    case = Case.of(MISSION)
    assert case.scenario.operator and not Case.of(MISSION, operator=False).scenario.operator
    served = case.for_serve(120.0)
    assert served.scenario.duration_s == 120.0 and served.scenario.operator == ()
    assert served.base is case.base and case.scenario.duration_s == case.base.duration_s
    autostart = parse_scenario(open(MISSION).read() + "\n[serve]\nautostart = true\n", "auto.toml")
    kept = Case.of(autostart).for_serve(60.0).scenario
    assert kept.operator == autostart.operator and kept.duration_s == 60.0


def test_a_case_is_plain_data_for_a_campaign():
    """Picklable (a campaign sends it to a worker) and its row description is JSON."""
    case = Case.from_cli("run", DEBRIS, seed=9, fault_texts=["v2/gps:off:0@20"], param_texts=["FD_WDG_MISSES=30"])
    copy = pickle.loads(pickle.dumps(case))
    assert copy.to_dict() == case.to_dict()
    row = json.loads(json.dumps(case.to_dict()))
    assert row["scenario"] == "debris3d" and row["seed"] == 9 and row["operator"] is True
    assert row["params"]["FD_WDG_MISSES"] == 30.0
    assert [f["spec"] for f in row["faults"]] == ["v2/gps:off:0@20"]
    assert row["duration_s"] == case.base.duration_s and row["recovery"] is None


def test_the_recovery_policy_is_the_scenarios():
    """A scenario's [[recovery]] rows are the case's policy, and its row lists them."""
    text = open(MISSION).read() + ('\n[[recovery]]\ndetector = "gps"\nescalation = ["failover", "land"]\n')
    case = Case.of(parse_scenario(text, "recovery.toml"))
    assert case.recovery == case.base.recovery and case.recovery is not None
    assert case.to_dict()["recovery"][0]["escalation"] == ["failover", "land"]


@pytest.mark.parametrize("autostart", [False, True])
def test_for_serve_flies_what_serve_flies_today(autostart):
    """for_serve(d).scenario is, field for field, fsil serve's own
    replace(scenario, duration_s=d, operator=scenario.operator if scenario.serve_autostart else ())."""
    text = open(MISSION).read() + ("\n[serve]\nautostart = true\n" if autostart else "")
    case = Case.from_cli("serve", parse_scenario(text, "serve.toml"), param_texts=["FD_WDG_MISSES=30"])
    today = dataclasses.replace(case.scenario, duration_s=300.0,
                                operator=case.scenario.operator if case.scenario.serve_autostart else ())
    served = case.for_serve(300.0).scenario
    for f in dataclasses.fields(today):
        a, b = getattr(served, f.name), getattr(today, f.name)
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, f.name


def test_a_case_may_shorten_the_mission_and_end_once_decided():
    """waypoints=3 flies the first three of debris3d's five waypoints and end_when_decided reaches the scenario;
    both appear in the row only when given (other campaigns' case ids stay as they were); a count outside
    1..5 is refused naming the scenario."""
    base = load_scenario("scenarios/debris3d.toml")
    short = Case(base, 1, waypoints=3, end_when_decided=True)
    assert len(short.scenario.waypoints_m) == 3 and short.scenario.end_when_decided
    assert (short.scenario.waypoints_m == base.waypoints_m[:3]).all()
    assert short.to_dict()["waypoints"] == 3 and short.to_dict()["end_when_decided"] is True
    plain = Case(base, 1).to_dict()
    assert "waypoints" not in plain and "end_when_decided" not in plain and not base.end_when_decided
    for bad in (0, 6):
        with pytest.raises(CaseError, match="debris3d.toml has 5"):
            Case(base, 1, waypoints=bad)
