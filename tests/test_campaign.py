"""Campaign files, their expansion and the expectation checks (simhost.campaign), without flying.

Loader errors name the file, the field and the reason; the matrix expands scenarios × times × vehicles ×
seeds × wind scales with nominal runs first and stable ids; expectations are judged on canned summaries
shaped as simhost.sinks.summary writes them; the JUnit file has one testcase per row.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from simhost.campaign import CampaignError, Expectation, ExpectationError, load_campaign
from simhost.campaign.results import write_junit
from simhost.cli import main

ROOT = Path(__file__).resolve().parents[1]
SINGLE = str(ROOT / "scenarios" / "mission_single.toml")
SIXDOF = str(ROOT / "scenarios" / "mission_6dof.toml")


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(text, encoding="utf-8")
    return path


GOOD = f"""
[campaign]
name = "t"
duration_s = 30.0
[matrix]
scenarios = ["{SINGLE}", "{SIXDOF}"]
seeds = {{first = 3, count = 2}}
wind_scale = [1.0, 2.0]
[nominal]
scenarios = ["{SINGLE}"]
seeds = [1]
[[faults]]
spec = "gps:off:0"
at_s = [10.0, 20.0]
expect = {{final_state = "SAFE_MODE", detector = "heartbeat"}}
[[faults]]
spec = "motor:wrong:2"
magnitude = 0.6
at_s = 15.0
scenarios = ["{SIXDOF}"]
seeds = [9]
wind_scale = [1.0]
expect = {{final_state = "IDLE"}}
"""


@pytest.mark.parametrize("body, field, reason", [
    ("[campaign]\nnme = 1\n[nominal]\n", "campaign.nme", "unknown key"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\n[[faults]]\nspec = "gps:off:0"\nexpect = {{}}\n', "faults[0].at_s",
     "is required"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\n[[faults]]\nspec = "gps:melt"\nat_s = 1\nexpect = {{}}\n',
     "faults[0].spec", "melt"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\n[[faults]]\nspec = "gps:off"\nat_s = 1\n', "faults[0].expect",
     "is required"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\n[[faults]]\nspec = "gps:off"\nat_s = 1\nexpect = {{detector = 3}}\n',
     "faults[0].expect.detector", "non-empty string"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\nseeds = [-1]\n[nominal]\n', "matrix.seeds", "outside"),
    ('[matrix]\nscenarios = ["nowhere.toml"]\n[nominal]\n', "matrix.scenarios[0]", "no such scenario file"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\n[[faults]]\nspec = "motor:off:1"\nat_s = 5\nexpect = {{}}\n',
     "faults[0]", "no motors"),
    (f'[matrix]\nscenarios = ["{SINGLE}"]\n[nominal]\n[[faults]]\nspec = "gps:off"\nat_s = [1, 1]\nexpect = {{}}\n',
     "faults[0]", "already in faults[0]"),
    ("[campaign]\nname = 'x'\n", "", "no cases"),
    ("[campaign\n", "", "not valid TOML"),
])
def test_bad_campaign_files_name_file_field_and_reason(tmp_path, body, field, reason):
    """Each bad field is refused with CampaignError 'FILE: FIELD: reason' before anything flies."""
    path = _write(tmp_path, body)
    with pytest.raises(CampaignError) as info:
        load_campaign(path)
    text = str(info.value)
    assert text.startswith(str(path)), text
    assert (f": {field}: " in text) if field else True, text
    assert reason in text, text


def test_bad_campaign_file_exits_2_with_the_message(tmp_path, capsys):
    """fsil campaign on a bad file prints 'error: FILE: FIELD: reason' and exits 2, flying nothing."""
    path = _write(tmp_path, f'[matrix]\nscenarios = ["{SINGLE}"]\nwind_scale = [-1]\n[nominal]\n')
    assert main(["campaign", str(path), "--db", str(tmp_path / "r.sqlite"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"error: {path}: matrix.wind_scale: " in err
    assert not (tmp_path / "r.sqlite").exists()


def test_expansion_is_the_matrix_nominal_first_with_stable_ids(tmp_path):
    """Nominal (1 scenario × 1 seed × 2 winds), then gps (2 scenarios × 2 times × 2 seeds × 2 winds), then
    the motor entry (1 × 1 × 1 × 1): 2 + 16 + 1 cases, each fault at its time, wind sigma scaled, ids stable."""
    path = _write(tmp_path, GOOD)
    campaign = load_campaign(path)
    cases = campaign.cases
    assert len(cases) == 2 + 16 + 1
    assert [c.row["entry"] for c in cases[:2]] == ["nominal", "nominal"]
    assert all(not c.case.extra_faults and c.expect.nominal for c in cases[:2])
    gps = cases[2:18]
    assert {(c.row["scenario"], c.case.extra_faults[0].t_start_s, c.case.seed, c.row["wind_scale"]) for c in gps} == {
        (s, t, seed, w) for s in ("mission_single", "mission_6dof") for t in (10.0, 20.0) for seed in (3, 4)
        for w in (1.0, 2.0)}
    windy = next(c for c in gps if c.row["wind_scale"] == 2.0)
    np.testing.assert_allclose(windy.case.scenario.wind.sigma_mps, 2.0 * np.asarray([2.0, 2.0, 2.0]))
    motor = cases[-1]
    assert motor.case.extra_faults[0].magnitude == 0.6 and motor.case.seed == 9
    assert all(c.case.scenario.duration_s == 30.0 for c in cases)
    assert all(c.timeout_s == pytest.approx(20.0 + 0.5 * 30.0) for c in cases)
    assert len({c.case_id for c in cases}) == len(cases) and len({c.name for c in cases}) == len(cases)
    assert [c.case_id for c in load_campaign(path).cases] == [c.case_id for c in cases]


def test_catalog_expectation_missing_is_an_error_for_that_entry_only(tmp_path, monkeypatch):
    """expect = "catalog" without the catalogue's module: that entry's cases carry the reason, the others
    keep their explicit expectation."""
    import sys
    monkeypatch.setitem(sys.modules, "simhost.faults.expectations", None)      # import fails
    path = _write(tmp_path, f'[matrix]\nscenarios = ["{SINGLE}"]\n[[faults]]\nspec = "gps:off"\nat_s = 5\n'
                            f'expect = "catalog"\n[[faults]]\nspec = "baro:off"\nat_s = 5\nexpect = {{}}\n')
    first, second = load_campaign(path).cases
    assert first.expect is None and 'faults[0].expect = "catalog"' in first.expect_error
    assert second.expect is not None and second.expect_error is None


def _summary(outcome="SAFE_MODE", detector="heartbeat", fault_id="HB_TIMEOUT", recovery=("failover",),
             latency=0.31, others=()):
    detected = None if detector is None else {"fault_id": fault_id, "detector": detector, "source": "gps1"}
    vehicles = [{"id": 0, "faults": [], "final_state": outcome, "states": [], "waypoints_reached": 2,
                 "waypoints_total": 4, "collisions": 0, "crashes": []}, *others]
    return {"faults_injected": [{"spec": "v0/gps:off:0@20", "vehicle": 0, "detected_by": detected,
                                 "latency_s": None if detector is None else latency, "recovery": list(recovery),
                                 "outcome": outcome}], "vehicles": vehicles}


def test_expectation_met_gives_no_failures():
    """A summary that does what the expectation says gives an empty list."""
    exp = Expectation.from_dict({"final_state": "SAFE_MODE", "detector": "heartbeat", "fault_ids": ["HB_TIMEOUT"],
                                 "recovery": ["failover"], "latency_max_s": 0.5})
    assert exp.failures(_summary()) == []


def test_expectation_failures_name_expected_and_actual():
    """Each unmet field is one sentence naming both: final state, detector, fault id, recovery, latency."""
    exp = Expectation.from_dict({"final_state": "IDLE", "detector": "kalman", "fault_ids": ["EKF_INNOV"],
                                 "recovery": ["failover", "isolate"], "latency_max_s": 0.1})
    failures = exp.failures(_summary())
    assert failures == [
        "final state: expected IDLE, got SAFE_MODE",
        "detector: expected kalman, got heartbeat (HB_TIMEOUT from gps1)",
        "fault id: expected one of EKF_INNOV, got HB_TIMEOUT",
        "recovery: expected ['failover', 'isolate'] first, got ['failover']",
        "latency: expected at most 0.1 s, got 0.31 s",
    ]


def test_expectation_undetected_and_nominal_and_others():
    """detector none: a detection fails it; nominal: any vehicle's fault fails it; others_complete: a
    second vehicle short of its waypoints or in SAFE_MODE fails it."""
    undetected = Expectation.from_dict({"detector": "none"})
    assert undetected.failures(_summary(detector=None)) == []
    assert undetected.failures(_summary())[0].startswith("detector: expected the fault to go undetected, got heartbeat")
    nominal = Expectation.from_dict({"nominal": True, "final_state": "IDLE"})
    quiet = {"faults_injected": [], "vehicles": [{"id": 0, "faults": [], "final_state": "IDLE"}]}
    assert nominal.failures(quiet) == []
    alarm = {"faults_injected": [], "vehicles": [{"id": 0, "final_state": "IDLE", "faults": [
        {"fault_id": "EKF_INNOV", "detector": "kalman", "source": "nav", "t_s": 12.5}]}]}
    assert nominal.failures(alarm) == ["nominal: expected no fault on vehicle 0, got 1 (first kalman EKF_INNOV "
                                       "from nav at 12.5 s)"]
    other = {"id": 1, "faults": [], "final_state": "SAFE_MODE", "states": ["CRUISE", "SAFE_MODE"],
             "waypoints_reached": 3, "waypoints_total": 4, "collisions": 0, "crashes": []}
    swarm = Expectation.from_dict({"others_complete": True})
    assert swarm.failures(_summary(others=[other])) == [
        "others complete: expected vehicle 1 to reach all 4 waypoints, got 3",
        "others complete: expected vehicle 1 never in SAFE_MODE, got it (final SAFE_MODE)"]


def test_expectation_refuses_bad_dicts():
    """Unknown keys, a nominal run with a detector, a negative latency bound: ExpectationError naming the field."""
    for data, field in [({"finalstate": "IDLE"}, "finalstate"), ({"nominal": True, "detector": "limit"}, "nominal"),
                        ({"latency_max_s": -1}, "latency_max_s"), ({"recovery": "failover"}, "recovery")]:
        with pytest.raises(ExpectationError) as info:
            Expectation.from_dict(data)
        assert info.value.field == field


def test_junit_one_testcase_per_row_with_failure_sentences(tmp_path):
    """PASS rows are bare testcases, FAIL rows carry their sentences in <failure>, TIMEOUT rows an <error>."""
    case = {"scenario": "mission_single"}
    rows = [{"name": "a", "case": case, "outcome": "PASS", "failures": [], "message": None, "wall_s": 1.0},
            {"name": "b", "case": case, "outcome": "FAIL", "failures": ["final state: expected IDLE, got SAFE_MODE",
                                                                       "latency: expected at most 0.1 s, got 0.3 s"],
             "message": None, "wall_s": 2.0},
            {"name": "c", "case": case, "outcome": "TIMEOUT", "failures": ["TIMEOUT: slow"], "message": "slow",
             "wall_s": 3.0}]
    suite = ET.parse(write_junit(rows, tmp_path / "j.xml", "t")).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("3", "1", "1")
    cases = suite.findall("testcase")
    assert [c.get("name") for c in cases] == ["a", "b", "c"]
    assert cases[0].find("failure") is None and cases[0].find("error") is None
    assert cases[1].find("failure").text.splitlines()[1] == "latency: expected at most 0.1 s, got 0.3 s"
    assert cases[2].find("error").get("type") == "TIMEOUT"


def test_the_shipped_campaigns_load():
    """campaigns/smoke.toml: 2 nominal and 7 faulted runs with explicit expectations; nominal.toml: 200 nominal."""
    smoke = load_campaign(ROOT / "campaigns" / "smoke.toml").cases
    assert sum(c.expect.nominal for c in smoke) == 2 and len(smoke) == 9
    assert all(c.expect is not None for c in smoke)
    nominal = load_campaign(ROOT / "campaigns" / "nominal.toml").cases
    assert len(nominal) == 200 and all(c.expect.nominal and not c.case.extra_faults for c in nominal)
    assert len({c.case.seed for c in nominal}) == 100


def test_others_complete_fails_on_a_collision_or_a_crash_of_another_vehicle():
    """others_complete, the swarm's acceptance ("the others complete the mission with no collision"): a vehicle
    other than the broken one that collided or crashed fails it, one sentence each; the broken vehicle's own
    collisions are its expectation's business, not this one's."""
    other = {"id": 2, "faults": [], "final_state": "RETURN_TO_HOME", "states": ["CRUISE", "RETURN_TO_HOME"],
             "waypoints_reached": 3, "waypoints_total": 3, "collisions": 2, "crashes": [{"t_s": 31.0}]}
    summary = _summary(others=[other])
    summary["vehicles"][0].update(collisions=5)          # the broken vehicle's own
    assert Expectation.from_dict({"others_complete": True}).failures(summary) == [
        "others complete: expected no collision of vehicle 2, got 2",
        "others complete: expected no crash of vehicle 2, got 1"]
    clean = {**other, "collisions": 0, "crashes": []}
    assert Expectation.from_dict({"others_complete": True}).failures(_summary(others=[clean])) == []


def test_the_swarm_and_can_campaigns_load():
    """campaigns/swarm.toml: vehicle 1 of debris3d, the mission cut to 3 waypoints and ended once every vehicle is
    decided, each run expecting the catalogue's outcome with others_complete; campaigns/can.toml: the bus faults
    over the virtual bus, three seeds each, every expectation derived (the catalogue gave one for each)."""
    swarm = load_campaign(ROOT / "campaigns" / "swarm.toml").cases
    assert len(swarm) >= 40 and all(c.expect is not None and c.expect.others_complete for c in swarm)
    assert {c.case.extra_faults[0].vehicle for c in swarm} == {1}
    assert {c.case.extra_faults[0].unit for c in swarm} == {"accel", "baro", "gps", "gyro", "battery", "gcs",
                                                            "radio", "task", "wind"}
    assert all(len(c.case.scenario.waypoints_m) == 3 and c.case.scenario.end_when_decided for c in swarm)
    assert all(c.row["waypoints"] == 3 and c.row["end_when_decided"] for c in swarm)
    radio = {c.case.extra_faults[0].type: c.expect.final_state for c in swarm if c.case.extra_faults[0].unit == "radio"}
    # bursts: the mission's end, returning home like the others; the radio lost: v1's formation link, home and landed
    assert radio == {"intermittent": "RETURN_TO_HOME", "off": "IDLE"}
    can = load_campaign(ROOT / "campaigns" / "can.toml")
    assert can.bus == "virtual" and all(c.expect is not None for c in can.cases)
    assert {c.case.seed for c in can.cases} == {1, 2, 3}
