"""Lockstep over the CAN bus: the flight software flown through the ICD's frames, SYNC and ACK."""
import json

import pytest

from harness import golden_summary, summary_without_wall_clock as _summary
from simhost.cli import main


def test_mission_over_the_bus_flies_like_the_direct_one(tmp_path):
    """mission_single over virtual CAN buses passes its checks through the same flight phases, at the same ticks,
    as in memory (the values differ only by the ICD's resolution). The bus flight is the golden one
    (mission_single_seed1_bus, flown bit for bit by test_golden_bus)."""
    direct = tmp_path / "direct.json"
    assert main(["run", "scenarios/mission_single.toml", "--quiet", "--json", str(direct)]) == 0
    d, bus = _summary(direct), golden_summary("mission_single_seed1_bus")
    transitions = lambda s: [(e["t_s"], e["data"]["dst"]) for e in s["events"] if e["kind"] == "transition"]
    assert transitions(bus) == transitions(d)
    assert bus["passed"] and bus["vehicles"][0]["states"][-1] == "IDLE" and bus["vehicles"][0]["faults"] == []


def test_kinematic_plant_is_refused_on_the_bus(capsys):
    """corridor2d's ideal velocity loop steps its velocity in one tick (beyond the ICD's ±16 g): refused, exit 2."""
    assert main(["run", "scenarios/corridor2d.toml", "--quiet", "--bus", "virtual"]) == 2
    assert "--bus virtual" in capsys.readouterr().err


def test_kinematic_plant_is_refused_across_processes(capsys):
    """corridor2d with --fsw-process is refused the same way (exit 2, naming --fsw-process), not a traceback."""
    assert main(["run", "scenarios/corridor2d.toml", "--quiet", "--fsw-process"]) == 2
    assert "--fsw-process" in capsys.readouterr().err


def test_candump_of_a_run_has_every_sync_and_ack(tmp_path):
    """`fsil run --bus virtual --candump` logs the simulator's side of the bus: one SYNC sent and one ACK
    received per tick flown, timestamps in simulated seconds on a 10 ms grid, readable by python-can."""
    import can

    from fsw.icd.codec import Icd

    log, summary = tmp_path / "run.log", tmp_path / "s.json"
    assert main(["run", "scenarios/mission_single.toml", "--quiet", "--bus", "virtual", "--candump", str(log),
                 "--json", str(summary)]) == 0
    ticks = round(json.loads(summary.read_text())["sim_time_s"] / 0.01)
    icd = Icd.load()
    sync_id, ack_id = icd.message("SYNC").frame_id, icd.message("ACK").frame_id
    frames = list(can.LogReader(str(log)))
    syncs = [f for f in frames if f.arbitration_id == sync_id]
    acks = [f for f in frames if f.arbitration_id == ack_id]
    assert len(syncs) == len(acks) == ticks
    assert all(not f.is_rx for f in syncs) and all(f.is_rx for f in acks)
    assert all(abs(f.timestamp * 100 - round(f.timestamp * 100)) < 1e-6 for f in syncs)
    assert {f.channel for f in frames} == {"vcan0"}


def test_a_rigs_own_socketcand_server_by_configuration_alone(tmp_path):
    """`--fsw-process --can socketcand:127.0.0.1:PORT:rig{N}` flies over a socketcand server the rig
    already runs (a SocketcandHub standing in for the daemon, serving channel rig0) instead of a
    private hub: every frame of the flight crosses that server (its counters: more than one SYNC, one
    ACK and one IMU frame per tick), and the summary equals the in-process --bus virtual one (the golden mission_single_seed1_bus)."""
    from simhost.can.socketcand_hub import SocketcandHub

    daemon = SocketcandHub("127.0.0.1", 0, ["rig0"])
    port = daemon.start()
    rig = tmp_path / "rig.json"
    try:
        assert main(["run", "scenarios/mission_single.toml", "--quiet", "--fsw-process", "--json", str(rig),
                     "--can", f"socketcand:127.0.0.1:{port}:rig{{N}}"]) == 0
        frames = daemon.stats().frames_received
    finally:
        daemon.stop()
    ticks = round(json.loads(rig.read_text())["sim_time_s"] / 0.01)
    assert frames > 3 * ticks
    assert _summary(rig) == golden_summary("mission_single_seed1_bus")


@pytest.mark.parametrize("args, reason", [
    (["--fsw-process", "--can", "virtual:v{N}"], "virtual buses live in one process"),
    (["--fsw-process", "--can", "socketcan:vcan0"], "need a bus each: put {N}"),
    (["--fsw-process", "--can", "socketcand:10.0.0.7:29536:vcan{N}"], "not a loopback"),
    (["--fsw-process", "--can", "socketcand:127.0.0.1:vcan{N}"], "socketcand:HOST:PORT:CHANNEL"),
    (["--fsw-process", "--can", "pcan:PCAN_USBBUS{N}"], "expected virtual:CHANNEL"),
    (["--can", "socketcan:vcan{N}"], "add --fsw-process"),
])
def test_bad_rig_buses_are_refused_before_anything_starts(args, reason, capsys):
    """debris3d (7 vehicles) with a --can that cannot give each flight computer its own bus across
    processes, or without --fsw-process: exit 2 with the reason."""
    assert main(["run", "scenarios/debris3d.toml", "--quiet", *args]) == 2
    assert reason in capsys.readouterr().err
