"""The 6-DOF quad over the CAN bus: its four motor commands (ACT_CMD mode 2), magnetometer (MAG1) and ESC
telemetry (ESC1-4_STATUS) cross the ICD, and a flight over virtual CAN in this process equals the same flight
across processes bit for bit. It needs the flight software's 6-DOF chain (it answers the quad with motor
commands; without it the flight software answers a thrust vector and the world stops the run at tick 0)."""
from pathlib import Path

import can

from harness import summary_without_wall_clock as _summary
from fsw.icd.codec import Icd
from simhost.cli import main

ROOT = Path(__file__).resolve().parents[1]
FLIGHT_S = 3.0


def _short_6dof(tmp_path: Path) -> Path:
    """mission_6dof cut to its first 3 s (armed, spinning up on the ground and lifting off)."""
    text = (ROOT / "scenarios" / "mission_6dof.toml").read_text(encoding="utf-8")
    assert "duration_s = 120.0" in text
    path = tmp_path / "mission_6dof_3s.toml"
    path.write_text(text.replace("duration_s = 120.0", f"duration_s = {FLIGHT_S}"), encoding="utf-8")
    return path


def test_a_rigid_body_flight_is_the_same_over_virtual_can_and_across_processes(tmp_path):
    """mission_6dof's first 3 s flown with --bus virtual and with --fsw-process give the same summary (every
    figure and event, wall-clock fields aside; the quad has armed and is taking off), and the virtual run's candump carries the quad's frames: one
    ACT_CMD per tick, each in mode 2 (motors), MAG1 and each ESC at 50 Hz (150 frames each)."""
    scenario = _short_6dof(tmp_path)
    virtual, process, log = tmp_path / "virtual.json", tmp_path / "process.json", tmp_path / "run.log"
    code_virtual = main(["run", str(scenario), "--quiet", "--bus", "virtual", "--json", str(virtual),
                         "--candump", str(log)])
    code_process = main(["run", str(scenario), "--quiet", "--fsw-process", "--json", str(process)])
    # Exit 1: flown to the end, but a 3 s cut of the mission cannot meet its checks (waypoints, landing).
    assert code_virtual == code_process == 1
    summary = _summary(virtual)
    assert summary == _summary(process)
    assert summary["sim_time_s"] == FLIGHT_S and "TAKEOFF" in summary["vehicles"][0]["states"]
    icd = Icd.load()
    frames = list(can.LogReader(str(log)))
    ids = [f.arbitration_id for f in frames]
    act = [f for f in frames if f.arbitration_id == icd.message("ACT_CMD").frame_id]
    ticks = round(FLIGHT_S / icd.tick_s)
    assert len(act) == ticks and all((f.data[0] >> 4) == 2 for f in act)
    assert ids.count(icd.message("MAG1").frame_id) == ticks // 2
    assert all(ids.count(icd.message(f"ESC{k}_STATUS").frame_id) == ticks // 2 for k in range(1, 5))
