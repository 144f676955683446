"""The rerun recording of a run, read back with rerun's own reader (rerun.chunk.RrdReader): what it holds is
what the flight record and the JSON summary say. One flight per plant: mission_single with GPS lost at 26.5 s
(point mass) and 8 s of mission_6dof (rigid body); no viewer is started, nothing leaves the machine."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from simhost.case import Case
from simhost.cli import main
from simhost.rrd_inspect import read_recording
from simhost.runner import fly_case
from simhost.sinks.rerun_sink import ENTITY_TREE, RerunTarget, line_strip_arrow_type
from simhost.sinks.summary import build_summary

ROOT = Path(__file__).resolve().parents[1]
GPS_LOST = "gps:off:0@26.5"


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """mission_single with every GPS off at 26.5 s: its record, summary and recording."""
    path = tmp_path_factory.mktemp("rerun") / "mission_single.rrd"
    record = fly_case(Case.of(ROOT / "scenarios/mission_single.toml", faults=[GPS_LOST]), rerun=path)
    return record, build_summary(record), path


@pytest.fixture(scope="module")
def quad(tmp_path_factory):
    """The first 8 s of mission_6dof (take-off and climb): record and recording."""
    path = tmp_path_factory.mktemp("rerun") / "mission_6dof.rrd"
    record = fly_case(Case.of(ROOT / "scenarios/mission_6dof.toml", duration_s=8.0), rerun=path)
    return record, path


def _table(path: Path):
    from rerun.chunk import RrdReader
    return RrdReader(str(path)).store().stream().collect().reader(index="sim_time").to_arrow_table()


def _column_at(table, column: str, times_s: np.ndarray) -> np.ndarray:
    """The values of ``column`` at the rows of ``times_s`` (s) in the sim_time index."""
    import pyarrow as pa
    t_ns = np.asarray(table.column("sim_time").cast(pa.int64()).to_pylist())
    rows = [int(np.flatnonzero(t_ns == round(t * 1e9))[0]) for t in times_s]
    values = table.column(column).to_pylist()
    return np.array([values[r][0] for r in rows], dtype=float)


def _expected_entities(record) -> set[str]:
    """The documented tree (docs/rerun.md) for this record's scenario and plant."""
    sc, n = record.scenario, len(record.vehicle_ids)
    paths = {"/world/waypoints", "/world/waypoints/path", "/world/home", "/world/wind"}
    paths |= {"/world/obstacles"} if sc.obstacles else set()
    paths |= {"/world/corridor"} if sc.corridor is not None else set()
    paths |= {"/world/formation/edges"} if n >= 2 else set()
    paths |= {"/plots/nis/threshold"} if record.nis_channels else set()
    paths |= {"/plots/formation_error/rms"} if n >= 3 else set()
    for v in record.vehicle_ids:
        each = [p.replace("{v}", str(v)) for group in ENTITY_TREE.values() for p in group if "{v}" in p]
        skip = {f"/world/v{v}/slot", f"/plots/formation_error/v{v}"} if n < 3 else set()
        skip |= {f"/plots/rig/can_load/v{v}", f"/nis/v{v}/CHANNEL", f"/plots/nis/v{v}/CHANNEL"}
        skip |= {f"/rig/mavlink/v{v}"} if not record.events_of("ack", "fsw", v) else set()
        skip |= {f"/events/v{v}/injected"} if not any(s["vehicle"] == v for s in record.faults_injected) else set()
        paths |= set(each) - skip
        paths |= {f"/plots/nis/v{v}/{c.replace(':', '_')}" for c in record.nis_channels
                  if not np.all(np.isnan(record["nis_ratio:" + c][:, record.vehicle_ids.index(v)]))}
    return paths


def test_flight_phase_changes_match_the_summary(single):
    """Every flight-phase change in the recording's event log, and its sim_time, is the summary's."""
    _, summary, path = single
    logged = [(e["t_s"], m.group(1)) for e in read_recording(path)["events"]
              if e["entity"] == "/events/v0" and (m := re.fullmatch(r"v0 \S+ -> (\S+)", e["text"]))]
    expected = [(e["t_s"], e["data"]["dst"]) for e in summary["events"]
                if e["kind"] == "transition" and e["source"] == "fsw" and e["data"]["src"] != e["data"]["dst"]]
    assert logged == expected
    assert [state for _, state in logged] == summary["vehicles"][0]["states"][1:]
    assert ("SAFE_MODE" in [s for _, s in logged]) and summary["vehicles"][0]["safe_mode_t_s"] in [t for t, _ in logged]


def test_positions_at_sample_times_are_the_records(single):
    """/world/v0/position and the pose's translation at sampled ticks are the record's true position."""
    record, _, path = single
    table = _table(path)
    ticks = np.array([0, 500, 2650, 3000, record.n - 1])
    times = record.times[ticks]
    for column in ("/world/v0/position:Points3D:positions", "/world/v0/body:Transform3D:translation"):
        got = np.array([table.column(column).to_pylist()[int(np.flatnonzero(
            np.asarray(table.column("sim_time").cast("int64").to_pylist()) == round(t * 1e9))[0])][0] for t in times])
        np.testing.assert_allclose(got, record["pos_m"][ticks, 0], rtol=1e-6, atol=1e-4)   # float32 in the file
    battery = _column_at(table, "/plots/battery/v0:Scalars:scalars", times)
    np.testing.assert_allclose(battery, record["battery_remaining"][ticks, 0])


def test_every_injected_fault_is_annotated_at_its_time(single):
    """Each injected fault is in the vehicle's injected-fault log at its start time, at WARN."""
    record, summary, path = single
    events = read_recording(path)["events"]
    assert summary["faults_injected"]
    for spec in summary["faults_injected"]:
        hits = [e for e in events if e["entity"] == f"/events/v{spec['vehicle']}/injected"
                and spec["spec"] in e["text"] and e["t_s"] == pytest.approx(spec["t_start_s"])]
        assert hits and hits[0]["level"] == "WARN"
    first = summary["vehicles"][0]["first_fault"]
    assert any(e["level"] == "ERROR" and first["fault_id"] in e["text"] and e["t_s"] == pytest.approx(first["t_s"])
               for e in events)


def test_point_mass_entity_tree_is_the_documented_one(single):
    """mission_single's recording holds exactly the documented entities of a lone point mass, on the
    sim_time and tick timelines only (no wall clock in a lockstep run)."""
    record, _, path = single
    report = read_recording(path)
    assert set(report["entities"]) == _expected_entities(record)
    assert set(report["timelines"]) == {"sim_time", "tick"}
    assert report["timelines"]["sim_time"]["last"] == pytest.approx(record.times[-1])


def test_six_dof_entity_tree_and_attitude(quad):
    """mission_6dof's recording holds the documented tree; its pose is the plant's attitude quaternion and
    its actuator series the four motor commands."""
    record, path = quad
    assert set(read_recording(path)["entities"]) == _expected_entities(record)
    table = _table(path)
    ticks = np.array([0, 300, 700])
    rows = np.asarray(table.column("sim_time").cast("int64").to_pylist())
    quat = table.column("/world/v0/body:Transform3D:quaternion").to_pylist()
    motors = table.column("/plots/actuator/v0:Scalars:scalars").to_pylist()
    for k in ticks:
        r = int(np.flatnonzero(rows == round(record.times[k] * 1e9))[0])
        w, x, y, z = record["attitude_q"][k, 0]
        np.testing.assert_allclose(quat[r][0], [x, y, z, w], atol=1e-6)
        np.testing.assert_allclose(motors[r], record["actuator"][k, 0])
    assert len(motors[int(np.flatnonzero(rows == round(record.times[700] * 1e9))[0])]) == 4


def test_documentation_lists_every_entity():
    """docs/rerun.md names every entity path of the tree the sink writes."""
    doc = (ROOT / "docs/rerun.md").read_text(encoding="utf-8")
    for group in ENTITY_TREE.values():
        for entity in group:
            assert f"`{entity}`" in doc, entity


def test_fsil_inspect_prints_fault_safe_mode_and_touchdown_in_order(single, capsys):
    """`fsil inspect` on the recording prints the injected fault, the FDIR fault, SAFE_MODE and the
    touchdown, in that order, at the summary's times."""
    _, summary, path = single
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "sim_time" in out and "/world/v0/body" in out
    lines = out.splitlines()

    def first(pattern: str) -> tuple[int, float]:
        k = next(i for i, line in enumerate(lines) if re.search(pattern, line))
        return k, float(lines[k].split()[0])

    injected, fault, safe, touchdown = (first(r"INJECTED .*gps:off"), first(r"FAULT HB_TIMEOUT"),
                                        first(r"-> SAFE_MODE"), first(r"fsw: TOUCHDOWN"))
    assert injected[0] < fault[0] < safe[0] < touchdown[0]
    v = summary["vehicles"][0]
    assert injected[1] == pytest.approx(26.5)
    assert fault[1] == pytest.approx(v["first_fault"]["t_s"], abs=0.005)
    assert safe[1] == pytest.approx(v["safe_mode_t_s"], abs=0.005)
    fsw_touchdown = next(e["t_s"] for e in summary["events"] if e["kind"] == "touchdown" and e["source"] == "fsw")
    assert touchdown[1] == pytest.approx(fsw_touchdown, abs=0.005)


def test_fsil_inspect_json_and_bad_input(single, tmp_path, capsys):
    """--json gives the same report as JSON; a file that is not a recording is refused (exit 2, named)."""
    import json
    _, _, path = single
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["events"] == read_recording(path)["events"]
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not a recording")
    assert main(["inspect", str(junk)]) == 2
    assert str(junk) in capsys.readouterr().err


def test_the_trail_strips_have_reruns_own_arrow_type():
    """The trail's line strips, built as one arrow array (fast), carry the type rerun's own LineStrip3D
    conversion gives, so the viewer reads them as line strips."""
    import pyarrow as pa
    import rerun as rr

    ours = line_strip_arrow_type(pa)
    theirs = rr.components.LineStrip3DBatch([[[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]]).as_arrow_array().type
    assert ours == theirs


def test_rerun_targets_parse_and_refuse():
    """--rerun takes PATH.rrd, spawn, connect and connect=URL; anything else is refused with the reason."""
    assert RerunTarget.parse("runs/a.rrd") == RerunTarget("file", path="runs/a.rrd")
    assert RerunTarget.parse("spawn").kind == "spawn"
    assert RerunTarget.parse("connect").url.startswith("rerun+http://127.0.0.1:")
    assert RerunTarget.parse("connect=rerun+http://127.0.0.1:9999/proxy").url.endswith(":9999/proxy")
    for bad in ("a.txt", "connect=http://x", "spawnit"):
        with pytest.raises(ValueError, match="expected|must start"):
            RerunTarget.parse(bad)


def test_rerun_is_not_imported_unless_asked_for():
    """The CLI, the runner and the sink module load without rerun; fsil run without --rerun builds no sink."""
    code = ("import sys; import simhost.cli as c, simhost.runner, simhost.sinks.rerun_sink, simhost.rrd_inspect; "
            "assert c._rerun_sinks('run', None, False) == []; assert 'rerun' not in sys.modules, 'rerun imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
