"""`fsil run --fault` and `[[faults]]`: faults are injected as asked, and bad ones are refused with exit 2."""
import json

import pytest

from simhost.cli import main


@pytest.mark.parametrize("spec, reason", [
    ("battery:stuck@3", "battery supports off, wrong, sag, ok"),
    ("task:hang@30", "rate"),
    ("lidar:off@3", "unit"),
    ("gps:off:1", "@"),
    ("v7/gps:off:1@20", "does not exist"),
])
def test_bad_fault_specs_exit_2_with_the_reason(spec, reason, capsys):
    """An unknown unit, an unsupported combination, a missing time or vehicle: exit 2, nothing flown."""
    assert main(["run", "scenarios/mission_single.toml", "--quiet", "--fault", spec]) == 2
    err = capsys.readouterr().err
    assert spec.split("@")[0] in err and reason in err


def test_bad_faults_table_names_file_key_and_reason(tmp_path, capsys):
    """A [[faults]] entry with an unknown type is refused: file, faults[0].type, reason."""
    bad = tmp_path / "bad.toml"
    bad.write_text(open("scenarios/mission_single.toml").read()
                   + '\n[[faults]]\nunit = "gps"\ntype = "melted"\nat_s = 3.0\n')
    assert main(["run", str(bad), "--quiet"]) == 2
    assert f"{bad}: faults[0].type:" in capsys.readouterr().err


def test_injected_faults_are_in_the_summary(tmp_path):
    """Two --fault options and one [[faults]] table all reach faults_injected and the event log."""
    scenario = tmp_path / "s.toml"
    scenario.write_text(open("scenarios/mission_single.toml").read()
                        + '\n[[faults]]\nunit = "baro"\ntype = "slow"\nat_s = 40.0\nduration_s = 2.0\n')
    out = tmp_path / "s.json"
    code = main(["run", str(scenario), "--quiet", "--json", str(out),
                 "--fault", "gps:off:1@20", "--fault", "accel:stuck:2@25+1"])
    summary = json.loads(out.read_text())
    assert code == 1  # a fault was latched, so the scenario's "no fault" check fails
    injected = {(f["unit"], f["type"], f["instance"]) for f in summary["faults_injected"]}
    assert injected == {("gps", "off", 1), ("accel", "stuck", 2), ("baro", "slow", 0)}
    starts = [e for e in summary["events"] if e["kind"] == "fault_injection" and e["detail"] == "start"]
    assert len(starts) == 3
