"""The flight software as components with ports (issue 8, redesign 1): the wiring, the rooms' rules, and
the one path every recovery action takes into the flight-phase machine."""
from __future__ import annotations

import ast
from pathlib import Path

from fsw.fdir.fault import Fault
from fsw.fdir.kalman import KalmanDetector
from fsw.fdir.recovery import SensorHealth
from fsw.fsm import Event
from fsw.interface import FswInputs, VehicleConfig
from fsw.launch import launch

FSW = Path(__file__).resolve().parent.parent / "fsw"
# The component modules and the wiring (fsw/computer.py and the executive belong to another room).
COMPONENT_MODULES = ("topology.py", "ports.py", "param_watch.py", "ingest/component.py", "estimation/component.py",
                     "fdir/component.py", "fdir/limit_values.py", "mode/commander.py", "mode/hold.py",
                     "mode/home.py", "control/component.py", "guidance/component.py",
                     "guidance/mission_flight.py", "formation/radio_out.py", "telemetry/component.py")


def software():
    return launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),)))


def _tree(module: str) -> ast.Module:
    return ast.parse((FSW / module).read_text(encoding="utf-8"))


def test_the_rate_groups_run_the_members_in_the_documented_order():
    """rg_100hz ingest, navigate, thrust_check (the point mass's), fdir, mode, actuate; rg_50hz guidance,
    radio_out; rg_10hz watchdog; rg_1hz none (its cycles still stroke the watchdog), as the topology's docstring
    lists them."""
    members = {g.name: [name for name, _ in g.members] for g in software().driver.groups}
    assert members == {"rg_100hz": ["ingest", "navigate", "thrust_check", "fdir", "mode", "actuate"],
                       "rg_50hz": ["guidance", "radio_out"], "rg_10hz": ["watchdog"], "rg_1hz": []}


def test_the_empty_1hz_group_keeps_its_cycles_and_the_dead_code_is_gone():
    """Dead code (defect 6): the 1 Hz housekeep member filled a rate_group_telemetry nothing read; it is
    gone and rg_1hz completes its one cycle a second all the same. KalmanDetector.reset and
    SensorHealth.restore, never called, are gone too."""
    sw = software()
    for k in range(200):
        sw.tick(FswInputs(k / 100))
    assert {r["name"]: r["cycles"] for r in sw.rate_group_report()}["rg_1hz"] == 2
    assert not hasattr(sw, "rate_group_telemetry")
    assert not hasattr(KalmanDetector, "reset") and not hasattr(SensorHealth, "restore")


def test_no_component_reaches_into_another_objects_private_members():
    """A component uses only its own private members (self._x); another object's are never read or written."""
    offenders = []
    for module in COMPONENT_MODULES:
        for node in ast.walk(_tree(module)):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                owner = node.value
                if not (isinstance(owner, ast.Name) and owner.id in ("self", "cls")):
                    offenders.append(f"{module}:{node.lineno} .{node.attr}")
    assert offenders == []


def test_only_the_commander_hands_the_flight_phase_machine_an_event():
    """One path into the machine: no module of fsw but fsw/mode/commander.py calls ``machine.handle``."""
    callers = set()
    for path in FSW.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "handle"
                    and isinstance(node.func.value, ast.Attribute) and node.func.value.attr in ("machine", "fsm")):
                callers.add(str(path.relative_to(FSW)))
    assert callers == {"mode/commander.py"}


def test_home_is_written_in_one_place():
    """Only fsw/mode/home.py assigns a home position."""
    writers = set()
    for path in FSW.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
                node, (ast.AnnAssign, ast.AugAssign)) else []
            for target in targets:
                if isinstance(target, ast.Attribute) and target.attr in ("position_m", "home_m"):
                    writers.add(str(path.relative_to(FSW)))
    assert writers == {"mode/home.py"}


def test_the_10hz_watchdog_reaches_the_machine_while_the_100hz_group_that_runs_mode_is_hung():
    """Why EMERGENCY is handed to the machine at once: with rg_100hz hung, ``mode`` never runs, yet the
    10 Hz watchdog's fault takes the machine to EMERGENCY in the tick it is found (t = 0.1 s)."""
    sw = software()
    sw.tick(FswInputs(0.0))
    sw.hang_rate_group(100, True)
    states = {}
    for k in range(1, 11):
        out = sw.tick(FswInputs(k / 100))
        states[k] = out.telemetry.state
    assert states[9] == "IDLE" and states[10] == "EMERGENCY"
    fault = next(e for e in out.events if e.kind == "fault")
    assert fault.data["detector"] == "watchdog" and fault.data["source"] == "rg_100hz"


def test_an_rtl_recovery_is_queued_for_mode_in_the_same_tick():
    """RTL and LAND recovery actions wait for ``mode``: queued by the recovery dispatch, handed to the
    machine by the commander's next step (here on the ground, where the row for RTL is a stay)."""
    sw = software()
    sw.tick(FswInputs(0.0))
    sw.recovery.handle(0.01, sw.fdir.report(Fault("LIMIT_BAT_LOW", "limit", "battery1", 0.01, "test")))
    assert [e for e, _ in sw.machine_events.pending] == [Event.RTL]
    out = sw.tick(FswInputs(0.01))
    assert sw.machine_events.pending == []
    rtl = [e for e in out.events if e.kind == "transition" and e.data["event"] == "RTL"]
    assert rtl and "LIMIT_BAT_LOW" in rtl[0].data["reason"] and rtl[0].data["dst"] == "IDLE"
