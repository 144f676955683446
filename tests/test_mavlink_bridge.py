"""The MAVLink bridge between the endpoint and the flight software's tick (fsw/mavlink/bridge.py)."""
from __future__ import annotations

import socket
import time
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fsw.interface import ActuatorCmd, CommandAck, FailureAnswer, FswEvent, FswOutputs, Telemetry
from fsw.mavlink.bridge import MavlinkBridge
from fsw.params import ParamStore

ORIGIN = (47.397742, 8.545594, 488.0)


def _telemetry(state: str = "IDLE", primary: str | None = None) -> Telemetry:
    z = np.zeros(3)
    return Telemetry(state, False, True, z, z, z, z, z, 0, False, 0, 0.9, primary, 0.0, home_m=z, battery_v=16.0,
                     gps_fix_type=3, gps_satellites=10, sensors_healthy=(("imu", True), ("baro", True), ("gps", True)))


def _outputs(tm: Telemetry, events=(), acks=()) -> FswOutputs:
    return FswOutputs(ActuatorCmd("thrust", np.zeros(3)), None, tm, tuple(events), tuple(acks))


class Station:
    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.mav.robust_parsing = True
        self.to: tuple[str, int] | None = None

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.to)

    def read(self, seconds: float) -> list:
        return [msg for _, msg in self.read_timed(seconds)]

    def read_timed(self, seconds: float) -> list:
        """(wall arrival s, message) pairs for ``seconds`` of wall time."""
        out, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data = self.sock.recv(65535)
            except socket.timeout:
                continue
            now = time.monotonic()
            out += [(now, msg) for msg in self.mav.parse_buffer(data) or []]
        return out


@pytest.fixture
def rig():
    station = Station()
    bridge = MavlinkBridge(0, ParamStore(), ORIGIN, gcs_port=station.port, bind_port=0)
    station.to = ("127.0.0.1", bridge.endpoint.bound_port)
    yield station, bridge
    bridge.close()
    station.sock.close()


@pytest.mark.realtime   # wall-clock gaps: run alone (see the Makefile)
def test_keepalive_heartbeats_flow_while_no_tick_runs(rig):
    """With the simulation stalled (no tick for 1.6 s of wall time) the keepalive thread still sends a
    HEARTBEAT at least every 0.7 s, so a ground station's 3 s link-lost timeout cannot fire."""
    station, bridge = rig
    bridge.after_tick(0.0, _outputs(_telemetry()))
    station.read(0.05)
    start = time.monotonic()
    bridge.start_keepalive()
    arrivals = [start] + [t for t, m in station.read_timed(1.6) if m.get_type() == "HEARTBEAT"]
    gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
    # KEEPALIVE_S 0.5 checked every KEEPALIVE_PERIOD_S 0.2: a gap of at most 0.7 s, plus 0.2 s of slack
    # for the host (this VM was measured freezing every process for up to 0.17 s)
    assert len(gaps) >= 2 and max(gaps) < 0.7 + 0.2, gaps


def test_a_command_is_acked_after_the_tick_that_decides_it(rig):
    """RTL arrives before a tick: no ack yet; the tick's CommandAck (refused) becomes COMMAND_ACK DENIED
    with the reason in a STATUSTEXT."""
    station, bridge = rig
    station.send(station.mav.command_long_encode(1, 1, 20, 0, 0, 0, 0, 0, 0, 0, 0))
    time.sleep(0.05)
    commands, heartbeats = bridge.before_tick(0.0)
    assert [c.name for c in commands] == ["rtl"] and heartbeats == 0
    assert not [m for m in station.read(0.1) if m.get_type() == "COMMAND_ACK"]
    bridge.after_tick(0.0, _outputs(_telemetry(), acks=[CommandAck(commands[0].seq, "rtl", False, "on the ground")]))
    msgs = station.read(0.2)
    (ack,) = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert (ack.command, ack.result) == (20, mavlink2.MAV_RESULT_DENIED)
    assert any("on the ground" in m.text for m in msgs if m.get_type() == "STATUSTEXT")


def _texts(station: Station, seconds: float = 0.2) -> list[tuple[int, str]]:
    """(severity, text) of every STATUSTEXT read, MAVLink 2 chunks (same ``id``) joined in order."""
    texts, chunks = [], {}
    for m in station.read(seconds):
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            texts.append((m.severity, m.text))
            continue
        chunks.setdefault(m.id, (m.severity, []))[1].append(m.text)
        if len(m.text) < 50:
            texts.append((m.severity, "".join(chunks.pop(m.id)[1])))
    return texts


def test_transitions_and_faults_become_status_texts(rig):
    """An accepted transition sends "STATE: reason"; a fault "Fault ID (source): reason" (CRITICAL); entering
    EMERGENCY or SAFE_MODE says PX4's "Failsafe activated" first (CRITICAL), SAFE_MODE naming the primary fault."""
    station, bridge = rig
    events = [
        FswEvent(1.0, "fault", "HB_TIMEOUT", {"fault_id": "HB_TIMEOUT", "source": "gps1", "reason": "gps1 silent"}),
        FswEvent(1.0, "transition", "EMERGENCY", {"src": "CRUISE", "dst": "EMERGENCY", "accepted": True,
                                                  "reason": "HB_TIMEOUT: gps1 silent"}),
        FswEvent(1.0, "transition", "SAFE_MODE", {"src": "EMERGENCY", "dst": "SAFE_MODE", "accepted": True,
                                                  "reason": "next event"}),
        FswEvent(1.0, "transition", "CRUISE", {"src": "CRUISE", "dst": "CRUISE", "accepted": False, "reason": "x"}),
    ]
    bridge.after_tick(1.0, _outputs(_telemetry("SAFE_MODE", "HB_TIMEOUT"), events))
    texts = _texts(station)
    assert (2, "Fault HB_TIMEOUT (gps1): gps1 silent") in texts
    assert (2, "Failsafe activated: EMERGENCY, HB_TIMEOUT: gps1 silent") in texts
    assert (2, "Failsafe activated: SAFE_MODE, HB_TIMEOUT, controlled descent") in texts
    assert len(texts) == 3


def test_landing_and_disarming_use_px4s_words(rig):
    """A touchdown event says "Landing detected"; the tick the vehicle goes from armed to disarmed on the
    ground says "Disarmed by landing" (both INFO, as PX4's commander)."""
    station, bridge = rig
    armed = replace(_telemetry("LAND"), armed=True, landed=False)
    bridge.after_tick(1.0, _outputs(armed))
    station.read(0.1)
    bridge.after_tick(1.01, _outputs(replace(armed, landed=True), [FswEvent(1.01, "touchdown", "")]))
    bridge.after_tick(1.02, _outputs(replace(_telemetry("IDLE"), armed=False, landed=True)))
    assert _texts(station) == [(6, "Landing detected"), (6, "Disarmed by landing")]


def test_a_mavlink_takeoff_says_it_holds_not_that_it_transits(rig):
    """TAKEOFF -> CRUISE while the vehicle holds (a MAVLink takeoff: it stays at the takeoff altitude) says
    so; the same transition on a mission says the phase's reason (the transit)."""
    station, bridge = rig
    done = FswEvent(5.0, "transition", "CRUISE", {"src": "TAKEOFF", "dst": "CRUISE", "accepted": True,
                                                  "reason": "MIS_TAKEOFF_ALT reached: transit to the mission"})
    bridge.after_tick(5.0, _outputs(replace(_telemetry("CRUISE"), holding=True), [done]))
    assert _texts(station) == [(6, "Takeoff complete: holding at the takeoff altitude")]
    bridge.after_tick(5.01, _outputs(_telemetry("CRUISE"), [done]))
    assert _texts(station) == [(6, "CRUISE: MIS_TAKEOFF_ALT reached: transit to the mission")]


def test_failure_requests_are_checked_against_mavlinks_enums(rig):
    """A defined FAILURE_UNIT/FAILURE_TYPE is queued for the simulator host once, with a ticket for its
    answer; an undefined unit is UNSUPPORTED at once and queues nothing."""
    _station, bridge = rig
    ticket = bridge.inject_failure(4, 1, 0)
    assert isinstance(ticket, int) and ticket > 0
    assert bridge.inject_failure(77, 1, 0)[0] == mavlink2.MAV_RESULT_UNSUPPORTED
    (request,) = bridge.take_failure_requests()
    assert (request.unit, request.type, request.instance, request.ticket) == (4, 1, 0, ticket)
    assert bridge.take_failure_requests() == ()


def _inject_over_the_wire(station: Station, bridge: MavlinkBridge, unit: int, type_: int, instance: int):
    """SYS_FAILURE_EN = 1, the GCS's INJECT_FAILURE read by a tick; the request the bridge queued."""
    bridge.params.set("SYS_FAILURE_EN", 1)
    station.send(station.mav.command_long_encode(1, 1, mavlink2.MAV_CMD_INJECT_FAILURE, 0, unit, type_, instance,
                                                 0, 0, 0, 0))
    for _ in range(20):
        bridge.before_tick(0.0)
        requests = bridge.take_failure_requests()
        if requests:
            return requests[0]
        time.sleep(0.01)
    raise AssertionError("the INJECT_FAILURE did not arrive")


@pytest.mark.parametrize("accepted", [True, False])
def test_the_hosts_answer_acks_the_failure_injection(rig, accepted):
    """INJECT_FAILURE SYSTEM_MOTOR OFF (101, 1, 1) gets no ack until the host answers its ticket; then one
    COMMAND_ACK, ACCEPTED with "Failure injected: SYSTEM_MOTOR OFF (instance 1)", or UNSUPPORTED with the
    host's reason in a STATUSTEXT (the point mass has no motors). A second answer to the ticket sends nothing."""
    station, bridge = rig
    request = _inject_over_the_wire(station, bridge, 101, 1, 1)
    assert not [m for m in station.read(0.1) if m.get_type() == "COMMAND_ACK"]
    reason = "the point_mass plant has no motors"
    bridge.answer_failures((FailureAnswer(request.ticket, accepted, "" if accepted else reason),))
    got = station.read(0.2)
    (ack,) = [m for m in got if m.get_type() == "COMMAND_ACK"]
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert ack.command == mavlink2.MAV_CMD_INJECT_FAILURE
    if accepted:
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and "Failure injected: SYSTEM_MOTOR OFF (instance 1)" in texts
    else:
        assert ack.result == mavlink2.MAV_RESULT_UNSUPPORTED and any(reason in t for t in texts)
    bridge.answer_failures((FailureAnswer(request.ticket, True),))
    assert not [m for m in station.read(0.1) if m.get_type() == "COMMAND_ACK"]


def test_the_6dof_telemetry_reaches_the_wire_and_the_point_mass_sends_none_of_it(rig):
    """A tick of the 6-DOF vehicle (level, nose east, motors at 0.5) sends ATTITUDE yaw +90° in NED,
    ATTITUDE_QUATERNION and SERVO_OUTPUT_RAW at 1500 µs; a point-mass tick (no attitude, no motors) sends its
    implied ATTITUDE and ATTITUDE_QUATERNION, and no SERVO_OUTPUT_RAW."""
    station, bridge = rig
    quad = replace(_telemetry("CRUISE"), attitude_q=(1.0, 0.0, 0.0, 0.0), body_rates_rps=(0.0, 0.0, 0.0),
                   motor_outputs=(0.5, 0.5, 0.5, 0.5))
    bridge.after_tick(0.0, FswOutputs(ActuatorCmd("motors", np.full(4, 0.5)), None, quad, (), ()))
    msgs = station.read(0.2)
    (att,) = [m for m in msgs if m.get_type() == "ATTITUDE"]
    assert att.yaw == pytest.approx(np.pi / 2) and (att.roll, att.pitch) == pytest.approx((0.0, 0.0), abs=1e-7)
    assert [m.get_type() for m in msgs].count("ATTITUDE_QUATERNION") == 1
    (raw,) = [m for m in msgs if m.get_type() == "SERVO_OUTPUT_RAW"]
    assert (raw.servo1_raw, raw.servo4_raw) == (1500, 1500)

    station2 = Station()
    bridge2 = MavlinkBridge(1, ParamStore(), ORIGIN, gcs_port=station2.port, bind_port=0)
    try:
        bridge2.after_tick(0.0, _outputs(_telemetry("CRUISE")))
        kinds = [m.get_type() for m in station2.read(0.2)]
        assert "ATTITUDE" in kinds and "ATTITUDE_QUATERNION" in kinds
        assert "SERVO_OUTPUT_RAW" not in kinds
    finally:
        bridge2.close()
        station2.sock.close()
