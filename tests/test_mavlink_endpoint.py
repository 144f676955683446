"""Tests of fsw.mavlink: the PX4-compatible MAVLink endpoint, its mode table and geodesy.

A fake VehiclePort stands in for the flight software; a pymavlink client (system 245,
component 190, like MAVSDK) talks to the endpoint over loopback UDP on ephemeral
ports. Everything runs in one thread: the client sends, the endpoint polls, the
client reads with a timeout.
"""
from __future__ import annotations

import math
import random
import socket
import struct
import time
from dataclasses import replace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fsw import quaternion as quat
from fsw.mavlink import frames, modes
from fsw.mavlink.endpoint import KEEPALIVE_S, MavlinkEndpoint, VehicleSnapshot, thrust_attitude
from fsw.mavlink.geo import GeoOrigin, enu_to_lla, enu_to_ned, lla_to_enu
from fsw.params import ParamStore

ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)
STATES = tuple(modes.MODE_TABLE)


class FakeParams:
    """A ParamStore with some values fixed by the test (e.g. SYS_FAILURE_EN = 1)."""

    def __init__(self, extra: dict[str, float]) -> None:
        self._store = ParamStore()
        self._extra = dict(extra)

    def __getitem__(self, name: str) -> float:
        return self._extra[name] if name in self._extra else self._store[name]

    def set(self, name: str, value: float) -> None:
        if name in self._extra:
            self._extra[name] = float(value)
        else:
            self._store.set(name, value)

    def as_dict(self) -> dict[str, float]:
        return {**self._store.as_dict(), **self._extra}


class FakePort:
    """Records every call; answers commands from ``refusals``."""

    def __init__(self, params: Any = None) -> None:
        self.params = params if params is not None else ParamStore()
        self.snap = VehicleSnapshot(
            t_s=0.0, state="IDLE", armed=False, landed=True, pos_enu_m=(0.0, 0.0, 0.0),
            vel_enu_mps=(0.0, 0.0, 0.0), home_enu_m=(0.0, 0.0, 0.0), battery_v=16.2, battery_remaining=0.9,
            gps_fix_type=3, gps_sats=12, mission_seq=0, mission_count=0, mission_items_reached=(),
            sensors_healthy={"gps": True, "imu": True, "baro": True})
        self.commands: list[str] = []
        self.targets: list[Any] = []
        self.gcs_heartbeats = 0
        self.currents: list[int] = []
        self.refusals: dict[str, str] = {}
        self.missions: list[tuple] = []
        self.leg_speeds: list[tuple] = []
        self.end_actions: list[str] = []
        self.speeds: list[float] = []
        self.injections: list[tuple[int, int, int]] = []

    def snapshot(self) -> VehicleSnapshot:
        snap = self.snap
        self.snap = replace(snap, statustexts=())
        return snap

    def command(self, name: str, target_enu_m: Any = None) -> tuple[bool, str]:
        self.commands.append(name)
        self.targets.append(target_enu_m)
        if name in self.refusals:
            return False, self.refusals[name]
        return True, ""

    def set_mission(self, waypoints_enu_m: tuple, leg_speeds_mps: tuple = (), end_action: str = "rtl") -> None:
        self.missions.append(waypoints_enu_m)
        self.leg_speeds.append(leg_speeds_mps)
        self.end_actions.append(end_action)

    def set_speed(self, speed_mps: float) -> tuple[bool, str]:
        self.speeds.append(speed_mps)
        return True, ""

    def inject_failure(self, unit: int, type: int, instance: int) -> tuple[int, str]:
        self.injections.append((unit, type, instance))
        return 0, "injected"

    def gcs_heartbeat(self) -> None:
        self.gcs_heartbeats += 1

    def set_current(self, waypoint: int) -> None:
        self.currents.append(waypoint)


class Client:
    """A MAVSDK-like ground station on loopback."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.endpoint_addr: tuple[str, int] | None = None

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def send(self, msg: Any) -> None:
        self.send_raw(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        assert self.endpoint_addr is not None
        self.sock.sendto(data, self.endpoint_addr)

    def drain(self) -> list[Any]:
        """Every message waiting, bounded. Loopback sendto has already queued every datagram the
        endpoint sent, so a short timeout only guards against a slow scheduler."""
        messages: list[Any] = []
        self.sock.settimeout(0.02)
        for _ in range(2000):
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                break
            parser = mavlink2.MAVLink(None)
            messages.extend(parser.parse_buffer(data) or [])
        return messages


@pytest.fixture
def rig():
    client = Client()
    port = FakePort()
    endpoint = MavlinkEndpoint(0, port, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m,
                               gcs_port=client.port, bind_port=0)
    client.endpoint_addr = ("127.0.0.1", endpoint.bound_port)
    yield client, port, endpoint
    endpoint.close()
    client.sock.close()


def exchange(client: Client, endpoint: MavlinkEndpoint, *msgs: Any, t_s: float = 0.0) -> list[Any]:
    for msg in msgs:
        client.send(msg)
    endpoint.poll(t_s)
    return client.drain()


def of_type(messages: list[Any], kind: str) -> list[Any]:
    return [m for m in messages if m.get_type() == kind]


def command(client: Client, cmd: int, *params: float) -> Any:
    p = list(params) + [0.0] * (7 - len(params))
    return client.mav.command_long_encode(1, 1, cmd, 0, *p)


def acks(messages: list[Any]) -> list[Any]:
    return of_type(messages, "COMMAND_ACK")


# ---- geodesy and modes ------------------------------------------------------------------------
def test_geo_round_trip_within_1mm_over_5km():
    """ENU -> LLA -> ENU returns the point within 1 mm anywhere in a ±5 km box (and ±500 m up)."""
    worst_m = 0.0
    for e in (-5000.0, -1234.5, 0.0, 2500.0, 5000.0):
        for n in (-5000.0, -10.0, 0.0, 3333.3, 5000.0):
            for u in (-500.0, 0.0, 120.0, 500.0):
                back = lla_to_enu(ORIGIN, *enu_to_lla(ORIGIN, e, n, u))
                worst_m = max(worst_m, math.dist(back, (e, n, u)))
    assert worst_m < 1e-3


def test_geo_north_offset_matches_meridian_arc():
    """1 km north of the origin is 1 km / (M + h) in latitude (M: the WGS-84 meridian radius of
    curvature, h: the origin's height)."""
    lat = math.radians(ORIGIN.lat_deg)
    a, e2 = 6378137.0, 0.00669437999014
    meridian_m = a * (1 - e2) / (1 - e2 * math.sin(lat) ** 2) ** 1.5 + ORIGIN.alt_m
    lat_deg, lon_deg, _ = enu_to_lla(ORIGIN, 0.0, 1000.0, 0.0)
    assert math.radians(lat_deg - ORIGIN.lat_deg) * meridian_m == pytest.approx(1000.0, abs=0.01)
    assert lon_deg == pytest.approx(ORIGIN.lon_deg, abs=1e-12)


def test_enu_to_ned_swaps_and_negates():
    """ENU (e, n, u) is NED (n, e, -u)."""
    assert enu_to_ned((1.0, 2.0, 3.0)) == (2.0, 1.0, -3.0)


def test_mode_table_covers_every_state_and_packs_px4_custom_mode():
    """Every flight phase has a row, and custom_mode puts main in byte 2, sub in byte 3."""
    assert set(STATES) == {"IDLE", "PRE_ARM", "ARMED", "TAKEOFF", "CRUISE", "WAYPOINT_TRACK",
                           "RETURN_TO_HOME", "LAND", "EMERGENCY", "SAFE_MODE"}
    assert modes.custom_mode(4, 4) == 0x04040000


# ---- streams ----------------------------------------------------------------------------------
EXPECTED_MODE = {"IDLE": (4, 3), "PRE_ARM": (4, 3), "ARMED": (4, 3), "TAKEOFF": (4, 2), "CRUISE": (4, 4),
                 "WAYPOINT_TRACK": (4, 4), "RETURN_TO_HOME": (4, 5), "LAND": (4, 6), "EMERGENCY": (4, 6),
                 "SAFE_MODE": (4, 6)}


def test_heartbeat_fields_and_custom_mode_for_each_state(rig):
    """HEARTBEAT is PX4 quadrotor from sysid 1 comp 1, base_mode PX4's 29 in its auto modes (custom mode,
    auto, guided, stabilize) plus 128 when armed, on the ground AUTO.LOITER as PX4 (4.3), and the table's
    custom mode and system status for every phase."""
    client, port, endpoint = rig
    for i, state in enumerate(STATES):
        armed = state not in ("IDLE", "PRE_ARM")
        port.snap = replace(port.snap, state=state, armed=armed)
        endpoint.update(10.0 * i)
        (hb,) = of_type(client.drain(), "HEARTBEAT")
        main, sub = EXPECTED_MODE[state]
        assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
        assert (hb.type, hb.autopilot) == (mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4)
        assert hb.base_mode == 29 | (128 if armed else 0)
        assert hb.custom_mode == (main << 16) | (sub << 24)
        expected_status = {"EMERGENCY": 6, "SAFE_MODE": 5}.get(state, 4 if armed else 3)
        assert hb.system_status == expected_status


def _message_counts_over_2_s(client, endpoint) -> dict[str, int]:
    """How many of each message type 2 s of 100 Hz endpoint updates send (drained every 0.2 s)."""
    counts: dict[str, int] = {}
    for k in range(200):
        endpoint.update(k * 0.01)
        if k % 20 == 19:
            for m in client.drain():
                counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    return counts


# PX4 SITL 1.18's streams on the MAVSDK link, measured (shared reference "Real PX4, measured here"), Hz.
PX4_STREAM_HZ = {"ATTITUDE": 100, "HIGHRES_IMU": 50, "ATTITUDE_QUATERNION": 50, "GLOBAL_POSITION_INT": 50,
                 "LOCAL_POSITION_NED": 30, "ODOMETRY": 30, "GPS_RAW_INT": 8, "SYS_STATUS": 5,
                 "ESTIMATOR_STATUS": 1, "SYSTEM_TIME": 1, "MISSION_CURRENT": 1, "HOME_POSITION": 0.5, "VFR_HUD": 10,
                 "SERVO_OUTPUT_RAW": 10, "POSITION_TARGET_LOCAL_NED": 10, "ATTITUDE_TARGET": 10, "ALTITUDE": 10,
                 "EXTENDED_SYS_STATE": 5, "SCALED_PRESSURE": 1, "HEARTBEAT": 1, "BATTERY_STATUS": 0.5}
FSIL_ONLY_HZ = {"ACTUATOR_OUTPUT_STATUS": 10}   # MAVSDK's actuator_output_status() reads it; PX4 streams none
QUAD_ONLY = {"SERVO_OUTPUT_RAW", "ATTITUDE_TARGET"}
OFF_BY_DEFAULT = {"SCALED_IMU", "RAW_IMU"}      # PX4 has these streams, off on its MAVSDK link


def _flying(snap: VehicleSnapshot) -> VehicleSnapshot:
    """A vehicle in flight with every quantity the streams report: its IMU, baro and GPS frames, the
    estimate's variances and the guidance's velocity set-point."""
    return replace(snap, state="WAYPOINT_TRACK", armed=True, landed=False, pos_enu_m=(10.0, 20.0, 15.0),
                   vel_enu_mps=(1.0, 2.0, -0.5), imu_accel_mps2=(0.1, -0.2, 9.8), imu_gyro_rps=(0.01, 0.02, -0.03),
                   baro_alt_m=15.2, gps_accuracy=(0.5, 0.8, 0.1), nav_pos_var_m2=(0.04, 0.09, 0.16),
                   nav_vel_var_m2ps2=(0.01, 0.01, 0.02), v_cmd_enu_mps=(1.0, 2.0, 0.0), thrust_enu_n=(0.5, 0.2, 11.8),
                   nis_ratios=(("gps1:pos", 0.2), ("gps1:vel", 0.3), ("baro1", 0.1)))


def test_every_stream_goes_at_px4s_rate(rig):
    """Over 2 s of 100 Hz updates of a point mass in flight, each message goes at PX4's measured rate (rate ·
    2 s of them), HOME_POSITION once, ATTITUDE_QUATERNION (its implied attitude) at 50 Hz and
    ACTUATOR_OUTPUT_STATUS at 10 Hz; the quad-only messages and those PX4 keeps off by default not at all."""
    client, port, endpoint = rig
    port.snap = _flying(port.snap)
    counts = _message_counts_over_2_s(client, endpoint)
    expected = {name: round(2 * hz) for name, hz in {**PX4_STREAM_HZ, **FSIL_ONLY_HZ}.items() if name not in QUAD_ONLY}
    assert {name: counts.get(name, 0) for name in expected} == expected
    assert not (QUAD_ONLY | OFF_BY_DEFAULT) & set(counts)


def test_position_sys_status_and_landed_state_content(rig):
    """A vehicle 100 m east, 20 m up, flying north at 2 m/s: position in WGS-84, relative altitude
    20 m, NED velocity in cm/s; SYS_STATUS GPS bit present and healthy; landed_state 2 in air."""
    client, port, endpoint = rig
    port.snap = replace(port.snap, state="WAYPOINT_TRACK", armed=True, landed=False,
                        pos_enu_m=(100.0, 0.0, 20.0), vel_enu_mps=(0.0, 2.0, 0.0))
    endpoint.update(0.0)
    msgs = client.drain()
    (gpi,) = of_type(msgs, "GLOBAL_POSITION_INT")
    lat, lon, alt = enu_to_lla(ORIGIN, 100.0, 0.0, 20.0)
    assert (gpi.lat, gpi.lon, gpi.alt) == (round(lat * 1e7), round(lon * 1e7), round(alt * 1000))
    assert gpi.relative_alt == pytest.approx(20000, abs=2) and (gpi.vx, gpi.vy, gpi.vz) == (200, 0, 0)
    (sys_status,) = of_type(msgs, "SYS_STATUS")
    assert sys_status.onboard_control_sensors_present & 0x20 and sys_status.onboard_control_sensors_health & 0x20
    assert sys_status.voltage_battery == 16200 and sys_status.battery_remaining == 90
    assert of_type(msgs, "EXTENDED_SYS_STATE")[0].landed_state == 2


def test_unhealthy_gps_clears_its_health_bit(rig):
    """With the GPS unhealthy, SYS_STATUS keeps it present but not healthy."""
    client, port, endpoint = rig
    port.snap = replace(port.snap, sensors_healthy={"gps": False, "imu": True, "baro": True})
    endpoint.update(0.0)
    (sys_status,) = of_type(client.drain(), "SYS_STATUS")
    assert sys_status.onboard_control_sensors_present & 0x20
    assert not sys_status.onboard_control_sensors_health & 0x20


def test_statustexts_from_the_snapshot_are_sent_once(rig):
    """Each new status text in the snapshot goes out once as STATUSTEXT with its severity."""
    client, port, endpoint = rig
    port.snap = replace(port.snap, statustexts=((4, "Battery low"),))
    endpoint.update(0.0)
    endpoint.update(0.01)
    texts = of_type(client.drain(), "STATUSTEXT")
    assert [(t.severity, t.text) for t in texts] == [(4, "Battery low")]


# ---- commands ---------------------------------------------------------------------------------
def test_every_command_is_acked_once_to_the_sender_and_unknown_ones_unsupported(rig):
    """Each command gets exactly one COMMAND_ACK addressed to 245/190; unknown ids get UNSUPPORTED."""
    client, _port, endpoint = rig
    cases = [(400, (1,)), (22, (math.nan,) * 7), (21, ()), (20, ()), (176, (129, 4, 4)), (512, (148,)),
             (520, (1,)), (511, (245, 1e6)), (420, (4, 1, 0)), (192, (math.nan,) * 7), (31010, ()), (183, ())]
    for cmd, params in cases:
        msgs = exchange(client, endpoint, command(client, cmd, *params))
        (ack,) = acks(msgs)
        assert ack.command == cmd and (ack.target_system, ack.target_component) == (245, 190)
        if cmd in (31010, 183):
            assert ack.result == mavlink2.MAV_RESULT_UNSUPPORTED


def test_reposition_as_command_int_becomes_a_goto_in_enu(rig):
    """DO_REPOSITION as COMMAND_INT (MAVSDK goto_location: degE7, altitude AMSL) reaches the port as
    goto to the ENU point: 100 m north and 20 m above an origin at 488 m AMSL is (0, 100, 20) to 1 mm."""
    client, port, endpoint = rig
    lat_deg, lon_deg, alt_m = enu_to_lla(ORIGIN, 0.0, 100.0, 20.0)
    msg = client.mav.command_int_encode(1, 1, 5, 192, 0, 0, -1, 0, 0, math.nan,
                                        round(lat_deg * 1e7), round(lon_deg * 1e7), alt_m)
    (ack,) = acks(exchange(client, endpoint, msg))
    assert (ack.command, ack.result) == (192, mavlink2.MAV_RESULT_ACCEPTED)
    assert port.commands[-1] == "goto"
    assert port.targets[-1] == pytest.approx((0.0, 100.0, 20.0), abs=0.01)   # degE7 is 1.1 cm


def test_reposition_with_nan_position_keeps_the_current_one(rig):
    """DO_REPOSITION as COMMAND_LONG with NaN latitude/longitude and altitude climbs in place: the goto
    target is the vehicle's own position (it is at the origin) at the new altitude."""
    client, port, endpoint = rig
    exchange(client, endpoint, command(client, 192, -1, 0, 0, math.nan, math.nan, math.nan, ORIGIN.alt_m + 7.0))
    assert port.commands[-1] == "goto"
    assert port.targets[-1] == pytest.approx((0.0, 0.0, 7.0), abs=1e-6)


def test_a_deferred_command_is_acked_when_the_port_resolves_it(rig):
    """A port that answers with a ticket gets no ack until resolve(); then exactly one, DENIED with
    the reason in a STATUSTEXT when refused."""
    client, port, endpoint = rig
    port.command = lambda name, target=None: 41          # type: ignore[method-assign]
    assert acks(exchange(client, endpoint, command(client, 20))) == []
    endpoint.resolve(41, False, "on the ground")
    msgs = client.drain()
    (ack,) = acks(msgs)
    assert (ack.command, ack.result) == (20, mavlink2.MAV_RESULT_DENIED)
    assert any("on the ground" in t.text for t in of_type(msgs, "STATUSTEXT"))
    endpoint.resolve(41, True, "")                      # a second resolve of one ticket sends nothing
    assert acks(client.drain()) == []


def test_gcs_heartbeats_reach_the_port_and_vehicle_heartbeats_do_not(rig):
    """A HEARTBEAT of type GCS counts as the ground station's; another vehicle's does not."""
    client, port, endpoint = rig
    exchange(client, endpoint, client.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, 8, 0, 0, 0))
    exchange(client, endpoint, client.mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, 12, 0, 0, 0))
    assert port.gcs_heartbeats == 1


def test_long_status_texts_go_out_in_chunks(rig):
    """A 120-byte text goes out as 3 STATUSTEXT chunks with one id and chunk_seq 0, 1, 2, which
    concatenate back to the text."""
    client, port, endpoint = rig
    text = "".join(chr(ord("a") + i % 26) for i in range(120))
    port.snap = replace(port.snap, statustexts=((4, text),))
    endpoint.update(0.0)
    chunks = of_type(client.drain(), "STATUSTEXT")
    assert [c.chunk_seq for c in chunks] == [0, 1, 2] and len({c.id for c in chunks}) == 1 and chunks[0].id != 0
    assert "".join(c.text for c in chunks) == text


def test_keepalive_sends_a_heartbeat_only_when_one_is_overdue(rig):
    """keepalive(wall_s) sends a HEARTBEAT after KEEPALIVE_S of wall time without one, and not before."""
    client, port, endpoint = rig
    endpoint.update(0.0)                 # streams include a heartbeat now
    client.drain()
    now = time.monotonic()
    assert endpoint.keepalive(now) is False
    assert endpoint.keepalive(now + KEEPALIVE_S + 0.01) is True
    assert len(of_type(client.drain(), "HEARTBEAT")) == 1


def test_arm_goes_to_the_port_and_a_refusal_comes_back_denied_with_reason(rig):
    """Arm reaches port.command('arm'); the port's refusal becomes DENIED plus a STATUSTEXT reason."""
    client, port, endpoint = rig
    (ack,) = acks(exchange(client, endpoint, command(client, 400, 1)))
    assert port.commands == ["arm"] and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    port.refusals["arm"] = "GPS not healthy"
    msgs = exchange(client, endpoint, command(client, 400, 1))
    assert acks(msgs)[0].result == mavlink2.MAV_RESULT_DENIED
    assert any("GPS not healthy" in t.text for t in of_type(msgs, "STATUSTEXT"))
    exchange(client, endpoint, command(client, 400, 0))
    assert port.commands[-1] == "disarm"


def test_set_mode_maps_px4_modes_to_port_commands(rig):
    """DO_SET_MODE 4/4, 4/5, 4/3, 4/6 become mission_start, rtl, hold, land; a mode fsil does not fly (5 ACRO)
    is UNSUPPORTED (6 OFFBOARD is tests/test_offboard.py's)."""
    client, port, endpoint = rig
    for sub in (4, 5, 3, 6):
        exchange(client, endpoint, command(client, 176, 129, 4, sub))
    assert port.commands == ["mission_start", "rtl", "hold", "land"]
    (ack,) = acks(exchange(client, endpoint, command(client, 176, 129, 5, 0)))
    assert ack.result == mavlink2.MAV_RESULT_UNSUPPORTED and len(port.commands) == 4


def test_request_autopilot_version_advertises_mission_int(rig):
    """REQUEST_MESSAGE 148 is acked and answered with AUTOPILOT_VERSION whose capabilities include
    MISSION_INT, PARAM_FLOAT, COMMAND_INT and MAVLINK2."""
    client, _port, endpoint = rig
    msgs = exchange(client, endpoint, command(client, 512, 148))
    assert acks(msgs)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    (version,) = of_type(msgs, "AUTOPILOT_VERSION")
    assert version.capabilities & 0x4 and version.capabilities & 0x2
    assert version.capabilities & 0x8 and version.capabilities & 0x2000


def test_request_home_position_answers_and_set_interval_changes_rate(rig):
    """REQUEST_MESSAGE 242 sends HOME_POSITION at the origin; SET_MESSAGE_INTERVAL 245 at 1 Hz makes
    EXTENDED_SYS_STATE 1 Hz; an unknown message id is UNSUPPORTED."""
    client, _port, endpoint = rig
    msgs = exchange(client, endpoint, command(client, 512, 242))
    (home,) = of_type(msgs, "HOME_POSITION")
    assert (home.latitude, home.longitude) == (round(ORIGIN.lat_deg * 1e7), round(ORIGIN.lon_deg * 1e7))
    assert acks(exchange(client, endpoint, command(client, 511, 245, 1e6)))[0].result == 0
    assert acks(exchange(client, endpoint, command(client, 511, 9999, 1e6)))[0].result == 3
    count = 0
    for k in range(200):
        endpoint.update(k * 0.01)
        if k % 50 == 49:
            count += len(of_type(client.drain(), "EXTENDED_SYS_STATE"))
    assert count == 2


def test_inject_failure_denied_when_sys_failure_en_is_zero(rig):
    """INJECT_FAILURE is DENIED (port untouched) without SYS_FAILURE_EN; with it at 1 the port's result is acked."""
    client, port, endpoint = rig
    (ack,) = acks(exchange(client, endpoint, command(client, 420, 4, 1, 0)))
    assert ack.result == mavlink2.MAV_RESULT_DENIED and port.injections == []
    enabled = FakePort(FakeParams({"SYS_FAILURE_EN": 1.0}))
    endpoint2 = MavlinkEndpoint(0, enabled, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m,
                                gcs_port=client.port, bind_port=0)
    try:
        client.endpoint_addr = ("127.0.0.1", endpoint2.bound_port)
        (ack,) = acks(exchange(client, endpoint2, command(client, 420, 4, 1, 0)))
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and enabled.injections == [(4, 1, 0)]
    finally:
        endpoint2.close()


# ---- missions ---------------------------------------------------------------------------------
WAYPOINTS_ENU = ((0.0, 0.0, 10.0), (120.0, 40.0, 15.0), (-300.0, 800.0, 20.0), (2500.0, -1800.0, 30.0))


def mission_item(client: Client, seq: int, enu: tuple[float, float, float], command: int = 16, frame: int = 5,
                 x: int | None = None) -> Any:
    lat, lon, alt = enu_to_lla(ORIGIN, *enu)
    return client.mav.mission_item_int_encode(1, 1, seq, frame, command, int(seq == 0), 1, 0, 0, 0, math.nan,
                                              round(lat * 1e7) if x is None else x, round(lon * 1e7), alt, 0)


def upload(client: Client, endpoint: MavlinkEndpoint, items: list[Any]) -> list[Any]:
    """Run the upload handshake, answering each MISSION_REQUEST_INT; returns every message received."""
    received = exchange(client, endpoint, client.mav.mission_count_encode(1, 1, len(items), 0))
    for _ in range(len(items) + 1):
        requests = of_type(received, "MISSION_REQUEST_INT")
        if not requests:
            break
        received = exchange(client, endpoint, items[requests[-1].seq])
    return received


def test_mission_upload_arrives_in_enu_within_1cm(rig):
    """4 waypoints uploaded as MISSION_ITEM_INT reach port.set_mission in ENU within 1 cm, ACK ACCEPTED."""
    client, port, endpoint = rig
    msgs = upload(client, endpoint, [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)])
    (ack,) = of_type(msgs, "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED and (ack.target_system, ack.target_component) == (245, 190)
    (mission,) = port.missions
    assert len(mission) == 4
    assert all(math.dist(got, want) < 0.01 for got, want in zip(mission, WAYPOINTS_ENU))


def test_relative_altitude_frame_is_height_above_home(rig):
    """A GLOBAL_RELATIVE_ALT_INT item at the origin with z = 25 m arrives 25 m up."""
    client, port, endpoint = rig
    item = client.mav.mission_item_int_encode(1, 1, 0, 6, 16, 1, 1, 0, 0, 0, 0, round(ORIGIN.lat_deg * 1e7),
                                              round(ORIGIN.lon_deg * 1e7), 25.0, 0)
    upload(client, endpoint, [item])
    assert port.missions[0][0][2] == pytest.approx(25.0, abs=0.01)


@pytest.mark.parametrize("bad, error", [
    ({"x": 950_000_000}, mavlink2.MAV_MISSION_INVALID_PARAM5_X),
    ({"frame": 1}, mavlink2.MAV_MISSION_UNSUPPORTED_FRAME),
    ({"command": 17}, mavlink2.MAV_MISSION_UNSUPPORTED),
])
def test_bad_item_ends_upload_with_error_and_keeps_previous_mission(rig, bad, error):
    """A bad latitude, frame or command ends the upload with that MISSION_ACK error; the previous
    mission is neither replaced at the port nor in the download."""
    client, port, endpoint = rig
    upload(client, endpoint, [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)])
    items = [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU[:2])]
    items.append(mission_item(client, 2, WAYPOINTS_ENU[2], **bad))
    msgs = upload(client, endpoint, items)
    (ack,) = of_type(msgs, "MISSION_ACK")
    assert ack.type == error
    assert len(port.missions) == 1 and len(endpoint.mission_items) == 4


def test_stalled_upload_times_out_in_simulated_time(rig):
    """An upload whose items stop coming ends with MISSION_ACK ERROR after 5 s of simulated time,
    and the previous mission stays."""
    client, port, endpoint = rig
    upload(client, endpoint, [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)])
    exchange(client, endpoint, client.mav.mission_count_encode(1, 1, 2, 0), t_s=10.0)
    endpoint.poll(14.9)
    assert of_type(client.drain(), "MISSION_ACK") == []
    endpoint.poll(15.1)
    (ack,) = of_type(client.drain(), "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_ERROR and len(port.missions) == 1


def test_download_returns_what_was_uploaded(rig):
    """MISSION_REQUEST_LIST gives the count, and each MISSION_REQUEST_INT the uploaded item unchanged."""
    client, port, endpoint = rig
    sent = [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)]
    sent.insert(2, client.mav.mission_item_int_encode(1, 1, 2, 2, 178, 0, 1, 1, 5.0, -1, 0, 0, 0, 0.0, 0))
    sent = [replace_seq(m, i) for i, m in enumerate(sent)]
    upload(client, endpoint, sent)
    (count,) = of_type(exchange(client, endpoint, client.mav.mission_request_list_encode(1, 1, 0)), "MISSION_COUNT")
    assert count.count == 5
    for i, want in enumerate(sent):
        (got,) = of_type(exchange(client, endpoint, client.mav.mission_request_int_encode(1, 1, i, 0)),
                         "MISSION_ITEM_INT")
        assert (got.seq, got.command, got.frame, got.x, got.y) == (want.seq, want.command, want.frame, want.x, want.y)
        assert got.z == pytest.approx(want.z, abs=1e-3)
    assert len(port.missions[0]) == 4      # the DO_CHANGE_SPEED is not a waypoint


def speed_item(client: Client, seq: int, speed_mps: float, speed_type: float = 1.0) -> Any:
    """A DO_CHANGE_SPEED mission item as MAVSDK writes one (frame MISSION, ground speed, no throttle)."""
    return client.mav.mission_item_int_encode(1, 1, seq, 2, 178, 0, 1, speed_type, speed_mps, -1, 0, 0, 0,
                                              math.nan, 0)


def test_mission_speed_changes_reach_the_port_per_leg(rig):
    """[speed 5, wp0, wp1, speed -2 (default), speed 14, wp2, speed -1 (none), wp3, speed 9]: the legs
    change to 5, -, 14 (the later item of a pair wins; the flight software limits it to MPC_XY_VEL_MAX),
    - m/s; the last change, after the last waypoint, changes nothing. A mission with no change gives ()."""
    client, port, endpoint = rig
    wp = [mission_item(client, 0, p) for p in WAYPOINTS_ENU]
    items = [speed_item(client, 0, 5.0), wp[0], wp[1], speed_item(client, 0, -2.0), speed_item(client, 0, 14.0),
             wp[2], speed_item(client, 0, -1.0), wp[3], speed_item(client, 0, 9.0)]
    (ack,) = of_type(upload(client, endpoint, [replace_seq(m, i) for i, m in enumerate(items)]), "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED
    legs = port.leg_speeds[-1]
    assert legs[0] == 5.0 and math.isnan(legs[1]) and legs[2] == 14.0 and math.isnan(legs[3])
    upload(client, endpoint, [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)])
    assert port.leg_speeds[-1] == ()


@pytest.mark.parametrize("tail, action", [
    ([], "hold"),                    # PX4 loiters at the end of a mission
    ([20], "rtl"),                   # ... unless it ends in NAV_RTL
    ([21], "land"),                  # ... or NAV_LAND
    ([178, 20], "rtl"),              # a DO item between changes nothing
    ([20, 16], "hold"),              # an RTL before the last waypoint is not the mission's end
])
def test_the_missions_end_is_read_from_the_items_after_its_last_waypoint(rig, tail, action):
    """Two waypoints followed by the commands shown (NAV_RTL 20, NAV_LAND 21, DO_CHANGE_SPEED 178,
    NAV_WAYPOINT 16) reach the port with the end action shown."""
    client, port, endpoint = rig
    items = [mission_item(client, 0, WAYPOINTS_ENU[0]), mission_item(client, 1, WAYPOINTS_ENU[1])]
    for command in tail:
        if command == 16:
            items.append(mission_item(client, 0, WAYPOINTS_ENU[2]))
        elif command == 178:
            items.append(speed_item(client, 0, 4.0))
        elif command == 21:          # as MAVSDK writes VehicleAction.LAND: at the item's position
            items.append(mission_item(client, 0, WAYPOINTS_ENU[1], command=21))
        else:
            items.append(client.mav.mission_item_int_encode(1, 1, 0, 2, command, 0, 1, 0, 0, 0, math.nan, 0, 0,
                                                            math.nan, 0))
    (ack,) = of_type(upload(client, endpoint, [replace_seq(m, i) for i, m in enumerate(items)]), "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED
    assert port.end_actions[-1] == action


@pytest.mark.parametrize("speed_type, speed, error", [
    (7.0, 5.0, mavlink2.MAV_MISSION_INVALID_PARAM1),
    (math.nan, 5.0, mavlink2.MAV_MISSION_INVALID_PARAM1),
    (1.0, 0.0, mavlink2.MAV_MISSION_INVALID_PARAM2),
    (1.0, -3.0, mavlink2.MAV_MISSION_INVALID_PARAM2),
    (1.0, math.nan, mavlink2.MAV_MISSION_INVALID_PARAM2),
])
def test_a_bad_speed_item_ends_the_upload_and_keeps_the_mission(rig, speed_type, speed, error):
    """A DO_CHANGE_SPEED of an unknown speed type, or of no speed (0, NaN, a negative other than -1 and -2),
    is refused with the parameter's MISSION_ACK error; the previous mission stays."""
    client, port, endpoint = rig
    upload(client, endpoint, [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)])
    items = [mission_item(client, 0, WAYPOINTS_ENU[0]), speed_item(client, 1, speed, speed_type)]
    (ack,) = of_type(upload(client, endpoint, items), "MISSION_ACK")
    assert ack.type == error
    assert len(port.missions) == 1 and len(endpoint.mission_items) == 4


@pytest.mark.parametrize("params, result, asked", [
    ((1, 6.0, -1), mavlink2.MAV_RESULT_ACCEPTED, [6.0]),
    ((0, 6.0, -1), mavlink2.MAV_RESULT_ACCEPTED, [6.0]),        # airspeed: the same for a multicopter
    ((1, 35.0, -1), mavlink2.MAV_RESULT_ACCEPTED, [35.0]),      # the flight software limits it (MPC_XY_VEL_MAX)
    ((1, -2.0, -1), mavlink2.MAV_RESULT_ACCEPTED, [0.0]),       # back to MPC_XY_CRUISE
    ((1, -1.0, -1), mavlink2.MAV_RESULT_ACCEPTED, []),          # no change: nothing asked
    ((2, 1.0, -1), mavlink2.MAV_RESULT_UNSUPPORTED, []),        # climb speed: not adjustable
    ((1, 0.0, -1), mavlink2.MAV_RESULT_DENIED, []),
    ((1, math.nan, -1), mavlink2.MAV_RESULT_DENIED, []),
    ((9, 5.0, -1), mavlink2.MAV_RESULT_DENIED, []),
])
def test_change_speed_command_asks_the_port_for_the_cruise_speed(rig, params, result, asked):
    """COMMAND_LONG DO_CHANGE_SPEED (MAVSDK set_current_speed: ground speed, param2 m/s) is acked with
    the result shown and passes the port the speed shown (m/s; 0 = the default)."""
    client, port, endpoint = rig
    (ack,) = acks(exchange(client, endpoint, command(client, 178, *params)))
    assert (ack.command, ack.result) == (178, result)
    assert port.speeds == asked


def replace_seq(msg: Any, seq: int) -> Any:
    msg.seq = seq
    return msg


def test_legacy_mission_request_is_refused(rig):
    """A float MISSION_REQUEST gets MISSION_ACK UNSUPPORTED (only the INT protocol is spoken)."""
    client, _port, endpoint = rig
    (ack,) = of_type(exchange(client, endpoint, client.mav.mission_request_encode(1, 1, 0, 0)), "MISSION_ACK")
    assert ack.type == mavlink2.MAV_MISSION_UNSUPPORTED


def test_clear_all_empties_the_mission(rig):
    """MISSION_CLEAR_ALL is ACCEPTED and gives the port an empty mission."""
    client, port, endpoint = rig
    upload(client, endpoint, [mission_item(client, i, p) for i, p in enumerate(WAYPOINTS_ENU)])
    (ack,) = of_type(exchange(client, endpoint, client.mav.mission_clear_all_encode(1, 1, 0)), "MISSION_ACK")
    assert ack.type == 0 and port.missions[-1] == () and endpoint.mission_items == ()


def test_reached_items_and_mission_current_on_advance(rig):
    """When the port reaches waypoint 0 and advances to 1: MISSION_ITEM_REACHED for item 0 and
    the DO item after it, and a MISSION_CURRENT naming item seq of waypoint 1."""
    client, port, endpoint = rig
    items = [mission_item(client, 0, WAYPOINTS_ENU[0]),
             client.mav.mission_item_int_encode(1, 1, 1, 2, 178, 0, 1, 1, 5.0, -1, 0, 0, 0, 0.0, 0),
             mission_item(client, 2, WAYPOINTS_ENU[1])]
    upload(client, endpoint, items)
    port.snap = replace(port.snap, state="WAYPOINT_TRACK", mission_count=2, mission_seq=0)
    endpoint.update(0.0)
    client.drain()
    port.snap = replace(port.snap, mission_seq=1, mission_items_reached=(0,))
    endpoint.update(0.01)
    msgs = client.drain()
    assert [m.seq for m in of_type(msgs, "MISSION_ITEM_REACHED")] == [0, 1]
    current = of_type(msgs, "MISSION_CURRENT")
    assert current and current[-1].seq == 2 and current[-1].total == 3 and current[-1].mission_state == 3


# ---- parameters -------------------------------------------------------------------------------
def test_param_set_in_range_changes_value(rig):
    """PARAM_SET MIS_TAKEOFF_ALT 12 changes it; the PARAM_VALUE answer and the change notification after
    it (as PX4 sends) both carry 12 as REAL32."""
    client, port, endpoint = rig
    msgs = exchange(client, endpoint, client.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 12.0, 9))
    answer, value = of_type(msgs, "PARAM_VALUE")
    assert (answer.param_id, answer.param_value) == ("MIS_TAKEOFF_ALT", 12.0)
    assert port.params["MIS_TAKEOFF_ALT"] == 12.0
    assert (value.param_id, value.param_value, value.param_type) == ("MIS_TAKEOFF_ALT", 12.0, 9)


def test_param_set_out_of_range_is_refused_and_value_stays(rig):
    """PARAM_SET outside the declared range leaves the value; the echo carries the unchanged value
    and a STATUSTEXT says why."""
    client, port, endpoint = rig
    before = port.params["MIS_TAKEOFF_ALT"]
    msgs = exchange(client, endpoint, client.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 1000.0, 9))
    assert port.params["MIS_TAKEOFF_ALT"] == before
    assert of_type(msgs, "PARAM_VALUE")[0].param_value == before
    assert any("MIS_TAKEOFF_ALT" in t.text for t in of_type(msgs, "STATUSTEXT"))


def _int_bits(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


def test_integer_params_travel_as_int32_bits(rig):
    """SYS_FAILURE_EN is an INT32 as in PX4: PARAM_VALUE has type 6 and the int's bits in the float
    field; a PARAM_SET of type INT32 with 1's bits sets 1 and echoes it the same way."""
    client, port, endpoint = rig
    msgs = exchange(client, endpoint, client.mav.param_request_read_encode(1, 1, b"SYS_FAILURE_EN", -1))
    (value,) = of_type(msgs, "PARAM_VALUE")
    assert (value.param_type, _int_bits(value.param_value)) == (6, 0)
    one = struct.unpack("<f", struct.pack("<i", 1))[0]
    msgs = exchange(client, endpoint, client.mav.param_set_encode(1, 1, b"SYS_FAILURE_EN", one, 6))
    value = of_type(msgs, "PARAM_VALUE")[-1]
    assert port.params["SYS_FAILURE_EN"] == 1.0 and (value.param_type, _int_bits(value.param_value)) == (6, 1)


def test_a_fractional_value_for_an_integer_param_is_refused(rig):
    """NAV_DLL_ACT = 2.5 (REAL32) is refused: an INT32 parameter takes whole values only."""
    client, port, endpoint = rig
    msgs = exchange(client, endpoint, client.mav.param_set_encode(1, 1, b"NAV_DLL_ACT", 2.5, 9))
    assert port.params["NAV_DLL_ACT"] == 2.0
    assert any("whole" in t.text for t in of_type(msgs, "STATUSTEXT"))


def test_param_list_and_read_by_name_and_index(rig):
    """PARAM_REQUEST_LIST sends every parameter once with the right count and distinct indices; a
    read by name and by index return the same value."""
    client, port, endpoint = rig
    values = of_type(exchange(client, endpoint, client.mav.param_request_list_encode(1, 1)), "PARAM_VALUE")
    n_params = len(port.params.as_dict())
    assert len(values) == n_params and {v.param_count for v in values} == {n_params}
    assert sorted(v.param_index for v in values) == list(range(n_params))
    assert {v.param_id for v in values} == set(port.params.as_dict())   # 16-character names included
    (by_name,) = of_type(exchange(client, endpoint, client.mav.param_request_read_encode(1, 1, b"NAV_ACC_RAD", -1)),
                         "PARAM_VALUE")
    (by_index,) = of_type(exchange(client, endpoint, client.mav.param_request_read_encode(
        1, 1, b"", by_name.param_index)), "PARAM_VALUE")
    assert by_index.param_id == "NAV_ACC_RAD" and by_index.param_value == port.params["NAV_ACC_RAD"]


# ---- robustness -------------------------------------------------------------------------------
def test_garbage_and_truncated_datagrams_are_ignored_and_counted(rig):
    """Random bytes, a truncated packet and a corrupted CRC are counted, not handled, and the next
    good command is still acked."""
    client, port, endpoint = rig
    good = command(client, 400, 1).pack(client.mav)
    corrupted = good[:-1] + bytes([good[-1] ^ 0xFF])
    for data in (b"\x00\x01garbage\xfd\xff" * 5, good[:10], corrupted, b""):
        client.send_raw(data)
    endpoint.poll(0.0)
    assert client.drain() == [] and port.commands == []
    assert endpoint.counters.truncated >= 1 and endpoint.counters.bad_data >= 2
    (ack,) = acks(exchange(client, endpoint, command(client, 400, 1)))
    assert ack.result == 0 and port.commands == ["arm"]


def test_messages_for_another_system_are_ignored(rig):
    """A command addressed to system 7 gets no ack and does not reach the port."""
    client, port, endpoint = rig
    msg = client.mav.command_long_encode(7, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    assert acks(exchange(client, endpoint, msg)) == [] and port.commands == []


def test_tap_sees_every_datagram_in_and_out(rig):
    """The tap is called with 'in' for each received and 'out' for each sent datagram."""
    client, _, _ = rig
    seen: list[tuple[str, float]] = []
    port = FakePort()
    endpoint = MavlinkEndpoint(0, port, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m, gcs_port=client.port,
                               bind_port=0, tap=lambda d, t, b: seen.append((d, t)))
    try:
        client.endpoint_addr = ("127.0.0.1", endpoint.bound_port)
        exchange(client, endpoint, command(client, 21), t_s=3.5)
        assert seen == [("in", 3.5), ("out", 3.5)]
        assert endpoint.counters.datagrams_in == 1 and endpoint.counters.datagrams_out == 1
    finally:
        endpoint.close()


def test_set_current_jumps_to_the_first_waypoint_at_or_after_the_item(rig):
    """MISSION_SET_CURRENT 1 on [waypoint, DO_CHANGE_SPEED, waypoint] asks the port for waypoint 1 (item 2,
    the first waypoint at or after item 1); item 9 does not exist: refused with a STATUSTEXT and the
    unchanged MISSION_CURRENT, and the port is not asked."""
    client, port, endpoint = rig
    items = [mission_item(client, 0, WAYPOINTS_ENU[0]),
             client.mav.mission_item_int_encode(1, 1, 1, 2, 178, 0, 1, 1, 5.0, -1, 0, 0, 0, 0.0, 0),
             mission_item(client, 2, WAYPOINTS_ENU[1])]
    upload(client, endpoint, items)
    exchange(client, endpoint, client.mav.mission_set_current_encode(1, 1, 1))
    assert port.currents == [1]
    msgs = exchange(client, endpoint, client.mav.mission_set_current_encode(1, 1, 9))
    assert port.currents == [1]
    assert any("no such waypoint" in t.text for t in of_type(msgs, "STATUSTEXT"))
    assert of_type(msgs, "MISSION_CURRENT")


def test_attitude_follows_the_thrust_direction():
    """The point-mass plant's attitude is its thrust's: straight up is level; tilted 30° toward the east
    rolls +30°; tilted 30° toward the north pitches −30° (nose down); no upward thrust reads level."""
    c, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    assert thrust_attitude((0.0, 0.0, 11.8)) == (0.0, 0.0)
    assert thrust_attitude((s30, 0.0, c)) == pytest.approx((math.radians(30), 0.0))
    assert thrust_attitude((0.0, s30, c)) == pytest.approx((0.0, -math.radians(30)))
    assert thrust_attitude((1.0, 0.0, 0.0)) == (0.0, 0.0) and thrust_attitude(None) == (0.0, 0.0)


def test_reposition_relative_altitude_frames_are_above_home_and_others_refused(rig):
    """DO_REPOSITION in GLOBAL_RELATIVE_ALT_INT (6) with z = 20 m goes to 20 m above home (the origin), not
    20 m AMSL; a local or body frame (MAV_FRAME_LOCAL_NED 1) is DENIED with a STATUSTEXT."""
    client, port, endpoint = rig
    lat_deg, lon_deg, _ = enu_to_lla(ORIGIN, 0.0, 100.0, 0.0)
    msg = client.mav.command_int_encode(1, 1, 6, 192, 0, 0, -1, 0, 0, math.nan,
                                        round(lat_deg * 1e7), round(lon_deg * 1e7), 20.0)
    (ack,) = acks(exchange(client, endpoint, msg))
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert port.targets[-1] == pytest.approx((0.0, 100.0, 20.0), abs=0.01)
    msgs = exchange(client, endpoint, client.mav.command_int_encode(1, 1, 1, 192, 0, 0, -1, 0, 0, math.nan, 0, 0, 5.0))
    assert acks(msgs)[0].result == mavlink2.MAV_RESULT_DENIED and len(port.targets) == 1
    assert any("frame 1" in t.text for t in of_type(msgs, "STATUSTEXT"))


def test_param_set_of_a_launch_only_parameter_says_it_applies_at_the_next_launch(rig):
    """Defect 2: a launch-only parameter (PX4's reboot_required; the estimator's EKF*_) is stored and
    answered as PX4 does: its PARAM_VALUE, then a STATUSTEXT saying it applies at the next launch. A live
    parameter's set gets no such text."""
    client, port, endpoint = rig
    msgs = exchange(client, endpoint, client.mav.param_set_encode(1, 1, b"EKF2_BARO_NOISE", 2.0, 9))
    assert [m.get_type() for m in msgs if m.get_type() in ("PARAM_VALUE", "STATUSTEXT")] == [
        "PARAM_VALUE", "PARAM_VALUE", "STATUSTEXT"]
    assert port.params["EKF2_BARO_NOISE"] == 2.0
    assert of_type(msgs, "STATUSTEXT")[0].text == "EKF2_BARO_NOISE: applies at the next launch"
    msgs = exchange(client, endpoint, client.mav.param_set_encode(1, 1, b"FD_LIM_TTRI", 2.0, 9))
    assert of_type(msgs, "STATUSTEXT") == [] and len(of_type(msgs, "PARAM_VALUE")) == 2


# ---- the 6-DOF vehicle: attitude, body rates, motor outputs -----------------------------------
DEG = math.pi / 180.0
EAST, NORTH, UP = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _ned_of_enu(v):
    return (v[1], v[0], -v[2])


def test_level_facing_east_in_enu_is_yaw_plus_90_in_ned():
    """The identity attitude in ENU/FLU has its nose east: in NED that is yaw +90° (from north, clockwise),
    level, and q_NED_FRD is 90° about down."""
    q = frames.quat_ned_frd(quat.IDENTITY)
    assert q == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)), abs=1e-15)
    assert frames.euler_zyx(q) == pytest.approx((0.0, 0.0, 90.0 * DEG), abs=1e-12)


def test_level_facing_north_is_yaw_0_and_west_is_yaw_minus_90():
    """Turned 90° left of east (ENU yaw +90°) the nose points north: NED yaw 0; turned 180° it points west:
    NED yaw −90°; turned 90° right (ENU −90°) it points south: NED yaw ±180°."""
    facing = lambda yaw_enu: frames.euler_zyx(frames.quat_ned_frd(quat.from_axis_angle(UP, yaw_enu)))[2]
    assert facing(90.0 * DEG) == pytest.approx(0.0, abs=1e-12)
    assert facing(180.0 * DEG) == pytest.approx(-90.0 * DEG)
    assert abs(facing(-90.0 * DEG)) == pytest.approx(180.0 * DEG)


def test_nose_up_in_flu_is_positive_pitch_in_frd():
    """Facing east with the nose raised 10° (body x has an upward component), MAVLink reads pitch +10°,
    roll 0, yaw +90°."""
    q = quat.from_axis_angle(NORTH, -10.0 * DEG)        # about ENU north, negative: x (east) tilts up
    assert quat.rotate(q, (1.0, 0.0, 0.0))[2] == pytest.approx(math.sin(10.0 * DEG))
    roll, pitch, yaw = frames.euler_zyx(frames.quat_ned_frd(q))
    assert (roll, pitch, yaw) == pytest.approx((0.0, 10.0 * DEG, 90.0 * DEG), abs=1e-12)


def test_right_wing_down_is_positive_roll():
    """Facing east with the right wing (body −y) 20° down, MAVLink reads roll +20°, pitch 0, yaw +90°."""
    q = quat.from_axis_angle(EAST, 20.0 * DEG)
    assert quat.rotate(q, (0.0, -1.0, 0.0))[2] == pytest.approx(-math.sin(20.0 * DEG))
    assert frames.euler_zyx(frames.quat_ned_frd(q)) == pytest.approx((20.0 * DEG, 0.0, 90.0 * DEG), abs=1e-12)


def test_yaw_rate_to_the_left_is_negative_yawspeed_and_nose_up_rate_positive_pitchspeed():
    """A yaw to the left (FLU +z, 0.5 rad/s) is −0.5 rad/s about FRD's down axis; a nose-up pitch rate
    (FLU −y, 0.3 rad/s) is +0.3 about FRD's right axis; the roll rate keeps its sign (right wing down both)."""
    assert frames.rates_frd((0.0, 0.0, 0.5)) == (0.0, -0.0, -0.5)
    assert frames.rates_frd((0.0, -0.3, 0.0))[1] == pytest.approx(0.3)
    assert frames.rates_frd((0.2, 0.0, 0.0))[0] == 0.2


def test_ned_frd_quaternion_rotates_frd_vectors_as_the_enu_flu_one_does():
    """For arbitrary attitudes, an FRD body vector rotated by q_NED_FRD equals the same physical vector taken
    FRD -> FLU, rotated by q_ENU_FLU and written in NED; and the Euler angles agree with
    fsw.quaternion.to_euler_ned (its independent derivation from the ENU/FLU angles)."""
    rng = random.Random(5)
    for _ in range(50):
        q_enu = quat.normalize(tuple(rng.gauss(0.0, 1.0) for _ in range(4)))
        q_ned = frames.quat_ned_frd(q_enu)
        assert q_ned[0] >= 0.0 and math.fsum(c * c for c in q_ned) == pytest.approx(1.0)
        v_frd = tuple(rng.uniform(-1.0, 1.0) for _ in range(3))
        v_flu = (v_frd[0], -v_frd[1], -v_frd[2])
        assert quat.rotate(q_ned, v_frd) == pytest.approx(_ned_of_enu(quat.rotate(q_enu, v_flu)), abs=1e-12)
        roll, pitch, yaw = frames.euler_zyx(q_ned)
        ref = quat.to_euler_ned(q_enu)
        assert (roll, pitch) == pytest.approx(ref[:2], abs=1e-9)
        assert math.cos(yaw - ref[2]) == pytest.approx(1.0, abs=1e-12)


def test_a_bad_quaternion_is_refused_by_name():
    """A NaN or zero quaternion cannot be converted: ValueError naming the quaternion."""
    for bad in ((math.nan, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)):
        with pytest.raises(ValueError, match="attitude quaternion"):
            frames.quat_ned_frd(bad)


QUAD_Q = quat.from_euler_enu(5.0 * DEG, -8.0 * DEG, 30.0 * DEG)     # right wing 5° down, nose 8° up, 60° NED


def _quad(snap: VehicleSnapshot, **kw) -> VehicleSnapshot:
    fields = dict(attitude_q=QUAD_Q, body_rates_rps=(0.1, -0.2, 0.3), motor_outputs=(0.0, 0.25, 0.5, 1.0))
    fields.update(kw)
    return replace(snap, **fields)


def test_attitude_of_the_6dof_vehicle_in_ned_frd(rig):
    """ATTITUDE carries the quaternion's angles and rates in NED/FRD: roll +5°, pitch +8° (nose up),
    yaw 60° (ENU 30° from east is 60° from north), rollspeed 0.1, pitchspeed +0.2, yawspeed −0.3 rad/s."""
    client, port, endpoint = rig
    port.snap = _quad(port.snap, thrust_enu_n=None)
    endpoint.update(0.0)
    (att,) = of_type(client.drain(), "ATTITUDE")
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((5.0 * DEG, 8.0 * DEG, 60.0 * DEG), abs=1e-6)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.1, 0.2, -0.3), abs=1e-7)


def test_attitude_quaternion_is_the_ned_frd_quaternion_with_frd_rates(rig):
    """ATTITUDE_QUATERNION carries q_NED_FRD (w first, w >= 0), whose angles are ATTITUDE's, the FRD rates,
    and the identity repr_offset_q."""
    client, port, endpoint = rig
    port.snap = _quad(port.snap)
    endpoint.update(0.0)
    msgs = client.drain()
    (aq,) = of_type(msgs, "ATTITUDE_QUATERNION")
    (att,) = of_type(msgs, "ATTITUDE")
    q = (aq.q1, aq.q2, aq.q3, aq.q4)
    assert q == pytest.approx(frames.quat_ned_frd(QUAD_Q), abs=1e-7) and aq.q1 >= 0.0
    assert frames.euler_zyx(quat.normalize(q)) == pytest.approx((att.roll, att.pitch, att.yaw), abs=1e-6)
    assert (aq.rollspeed, aq.pitchspeed, aq.yawspeed) == pytest.approx((0.1, 0.2, -0.3), abs=1e-7)
    assert list(aq.repr_offset_q) == [1.0, 0.0, 0.0, 0.0]


def test_motor_outputs_as_pwm_and_actuator_output_status(rig):
    """Motor commands (0, 0.25, 0.5, 1) go out as SERVO_OUTPUT_RAW port 0 at 1000 + 1000·u µs (1000, 1250,
    1500, 2000; channels 5-16 unused, 0) and ACTUATOR_OUTPUT_STATUS with those four values, 4 active."""
    client, port, endpoint = rig
    port.snap = replace(_quad(port.snap), t_s=12.5)
    endpoint.update(12.5)
    msgs = client.drain()
    (raw,) = of_type(msgs, "SERVO_OUTPUT_RAW")
    assert raw.port == 0 and raw.time_usec == 12_500_000
    assert [getattr(raw, f"servo{i}_raw") for i in range(1, 17)] == [1000, 1250, 1500, 2000] + [0] * 12
    (status,) = of_type(msgs, "ACTUATOR_OUTPUT_STATUS")
    assert status.active == 4 and status.time_usec == 12_500_000
    assert list(status.actuator[:4]) == [0.0, 0.25, 0.5, 1.0] and not any(status.actuator[4:])


def test_out_of_range_motor_commands_are_clamped_to_the_pwm_range(rig):
    """A command below 0 or above 1 (or NaN) cannot leave the 1000-2000 µs range."""
    client, port, endpoint = rig
    port.snap = _quad(port.snap, motor_outputs=(-0.5, 1.5, math.nan, 0.999))
    endpoint.update(0.0)
    (raw,) = of_type(client.drain(), "SERVO_OUTPUT_RAW")
    assert [raw.servo1_raw, raw.servo2_raw, raw.servo3_raw, raw.servo4_raw] == [1000, 2000, 1000, 1999]


def test_6dof_stream_rates_are_px4s(rig):
    """Over 2 s of 100 Hz updates of the 6-DOF vehicle in flight (with its attitude set-point and
    magnetometer), every message of PX4's table goes at PX4's rate, and ACTUATOR_OUTPUT_STATUS at 10 Hz."""
    client, port, endpoint = rig
    port.snap = _quad(_flying(port.snap), mag_gauss=(0.2, 0.0, -0.43), attitude_target_q=QUAD_Q,
                      body_rate_target_rps=(0.0, 0.0, 0.1), thrust_target=0.45)
    counts = _message_counts_over_2_s(client, endpoint)
    expected = {name: round(2 * hz) for name, hz in {**PX4_STREAM_HZ, **FSIL_ONLY_HZ}.items()}
    assert {name: counts.get(name, 0) for name in expected} == expected


def test_the_point_mass_sends_its_implied_attitude_and_no_motor_outputs(rig):
    """The point mass (no attitude_q, no motors): over 2 s ATTITUDE at PX4's 100 Hz and ATTITUDE_QUATERNION at
    50 Hz, both level (thrust straight up) with zero rates, ACTUATOR_OUTPUT_STATUS with no active output, and no
    SERVO_OUTPUT_RAW."""
    client, port, endpoint = rig
    port.snap = replace(port.snap, thrust_enu_n=(0.0, 0.0, 11.8))
    kinds: list[str] = []
    rates: set[tuple[float, float, float]] = set()
    quats: set[tuple] = set()
    active: set[int] = set()
    for k in range(200):
        endpoint.update(k * 0.01)
        if k % 20 == 19:
            msgs = client.drain()
            kinds += [m.get_type() for m in msgs]
            rates |= {(m.rollspeed, m.pitchspeed, m.yawspeed) for m in of_type(msgs, "ATTITUDE")}
            quats |= {(m.q1, m.q2, m.q3, m.q4, m.rollspeed, m.yawspeed)
                      for m in of_type(msgs, "ATTITUDE_QUATERNION")}
            active |= {m.active for m in of_type(msgs, "ACTUATOR_OUTPUT_STATUS")}
    assert "SERVO_OUTPUT_RAW" not in kinds
    assert kinds.count("ATTITUDE") == 200 and rates == {(0.0, 0.0, 0.0)}
    assert kinds.count("ATTITUDE_QUATERNION") == 100 and quats == {(1.0, 0.0, 0.0, 0.0, 0.0, 0.0)}
    assert kinds.count("ACTUATOR_OUTPUT_STATUS") == 20 and active == {0}


def test_an_unusable_attitude_estimate_sends_no_attitude(rig):
    """A NaN quaternion from the estimator is not put on the wire: no ATTITUDE, no ATTITUDE_QUATERNION
    (the motor outputs still go out)."""
    client, port, endpoint = rig
    port.snap = _quad(port.snap, attitude_q=(math.nan, 0.0, 0.0, 0.0))
    endpoint.update(0.0)
    kinds = [m.get_type() for m in client.drain()]
    assert "ATTITUDE" not in kinds and "ATTITUDE_QUATERNION" not in kinds and "SERVO_OUTPUT_RAW" in kinds


def test_set_message_interval_on_attitude_quaternion(rig):
    """SET_MESSAGE_INTERVAL 31 (ATTITUDE_QUATERNION) at 100 000 µs is ACCEPTED and makes it 10 Hz; −1 stops
    it; 0 restores PX4's 50 Hz. Each phase is 1 s of 100 Hz updates."""
    client, port, endpoint = rig
    port.snap = _quad(port.snap)

    def count(start_s: float) -> int:
        n = 0
        for k in range(100):
            endpoint.update(start_s + k * 0.01)
            if k % 20 == 19:
                n += len(of_type(client.drain(), "ATTITUDE_QUATERNION"))
        return n

    assert acks(exchange(client, endpoint, command(client, 511, 31, 100_000)))[0].result == 0
    assert count(0.0) == 10
    assert acks(exchange(client, endpoint, command(client, 511, 31, -1), t_s=1.0))[0].result == 0
    assert count(1.0) == 0
    assert acks(exchange(client, endpoint, command(client, 511, 31, 0), t_s=2.0))[0].result == 0
    assert count(2.0) == 50


def test_scaled_and_raw_imu_are_off_until_asked_for(rig):
    """SCALED_IMU (26) and RAW_IMU (27) are off by default, as PX4 on its MAVSDK link; SET_MESSAGE_INTERVAL at
    100 000 µs (MAVSDK's set_rate_scaled_imu / set_rate_raw_imu 10 Hz) makes them 10 Hz over 1 s, with the
    primary IMU's frame in body FRD and MAVLink's units: specific force (0.1, −0.2, 9.8) m/s² FLU is (10, 20,
    −999) mG, the gyro (0.01, 0.02, −0.03) rad/s FLU (10, −20, 30) mrad/s."""
    client, port, endpoint = rig
    port.snap = _flying(port.snap)
    endpoint.update(0.0)
    assert not {"SCALED_IMU", "RAW_IMU"} & {m.get_type() for m in client.drain()}
    for msg_id in (26, 27):
        assert acks(exchange(client, endpoint, command(client, 511, msg_id, 100_000), t_s=0.01))[0].result == 0
    for k in range(49):
        endpoint.update(0.015 + k * 0.01)
    client.drain()
    msgs = []
    for k in range(100):
        endpoint.update(0.505 + k * 0.01)    # 1 s, well after the change
        if k % 20 == 19:
            msgs += client.drain()
    scaled, raw = of_type(msgs, "SCALED_IMU"), of_type(msgs, "RAW_IMU")
    assert len(scaled) == 10 and len(raw) == 10
    assert (scaled[0].xacc, scaled[0].yacc, scaled[0].zacc) == (10, 20, -999)
    assert (raw[0].xgyro, raw[0].ygyro, raw[0].zgyro) == (10, -20, 30)


def test_the_point_mass_faces_its_velocity_and_tilts_relative_to_it(rig):
    """Flying east at 3 m/s and accelerating east (thrust tilted 10° east): yaw +90°, pitch −10° (nose down
    into the acceleration), roll 0, GLOBAL_POSITION_INT heading 9000 cdeg. Slowed below 0.5 m/s the heading
    stays; at rest from the start it is 0 (north), as before."""
    client, port, endpoint = rig
    endpoint.update(0.0)
    (att,) = of_type(client.drain(), "ATTITUDE")
    assert att.yaw == 0.0
    tilt = (math.sin(10.0 * DEG), 0.0, math.cos(10.0 * DEG))
    port.snap = replace(port.snap, vel_enu_mps=(3.0, 0.0, 0.0), thrust_enu_n=tilt)
    endpoint.update(1.0)
    msgs = client.drain()
    (att,) = of_type(msgs, "ATTITUDE")
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((0.0, -10.0 * DEG, 90.0 * DEG), abs=1e-6)
    assert of_type(msgs, "GLOBAL_POSITION_INT")[0].hdg == 9000
    port.snap = replace(port.snap, vel_enu_mps=(0.1, -0.2, 0.0), thrust_enu_n=(0.0, 0.0, 11.8))
    endpoint.update(2.0)
    (att,) = of_type(client.drain(), "ATTITUDE")
    assert att.yaw == pytest.approx(90.0 * DEG) and (att.roll, att.pitch) == (0.0, 0.0)


def test_the_6dof_heading_comes_from_its_attitude(rig):
    """GLOBAL_POSITION_INT's heading of the 6-DOF vehicle is its attitude's yaw (60° -> 6000 cdeg), whatever
    its velocity."""
    client, port, endpoint = rig
    port.snap = _quad(port.snap, vel_enu_mps=(-3.0, 0.0, 0.0))
    endpoint.update(0.0)
    assert of_type(client.drain(), "GLOBAL_POSITION_INT")[0].hdg == 6000


def test_request_message_of_a_6dof_message_is_denied_for_the_point_mass(rig):
    """REQUEST_MESSAGE 36 (SERVO_OUTPUT_RAW) or 83 (ATTITUDE_TARGET) of a point mass is DENIED and sends
    nothing; 31 (ATTITUDE_QUATERNION, its implied attitude) is ACCEPTED, and so are all of them of the 6-DOF
    vehicle, the message following."""
    client, port, endpoint = rig
    msgs = exchange(client, endpoint, command(client, 512, 31))
    assert acks(msgs)[0].result == mavlink2.MAV_RESULT_ACCEPTED and len(of_type(msgs, "ATTITUDE_QUATERNION")) == 1
    for msg_id in (36, 83):
        msgs = exchange(client, endpoint, command(client, 512, msg_id))
        assert acks(msgs)[0].result == mavlink2.MAV_RESULT_DENIED and len(msgs) == 1
    port.snap = _quad(port.snap)
    msgs = exchange(client, endpoint, command(client, 512, 31))
    assert acks(msgs)[0].result == mavlink2.MAV_RESULT_ACCEPTED and len(of_type(msgs, "ATTITUDE_QUATERNION")) == 1


# ---- the rest of PX4's streams: content ------------------------------------------------------------
def _one(client: Client, endpoint: MavlinkEndpoint, kind: str, t_s: float = 0.0) -> Any:
    endpoint.update(t_s)
    (msg,) = of_type(client.drain(), kind)
    return msg


def test_local_position_and_odometry_are_the_estimate_in_ned(rig):
    """LOCAL_POSITION_NED is the estimate in NED (ENU (10, 20, 15) m is N 20, E 10, D −15; ENU velocity (1, 2,
    −0.5) is NED (2, 1, 0.5)); ODOMETRY gives the same pose in LOCAL_NED, the velocity in the body (FRD, child
    frame) and the position and velocity variances on their covariances' diagonals (x north, y east, z down)."""
    client, port, endpoint = rig
    port.snap = _flying(port.snap)
    lp = _one(client, endpoint, "LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz) == pytest.approx((20.0, 10.0, -15.0, 2.0, 1.0, 0.5))
    od = _one(client, endpoint, "ODOMETRY", 1.0)
    assert (od.frame_id, od.child_frame_id) == (mavlink2.MAV_FRAME_LOCAL_NED, mavlink2.MAV_FRAME_BODY_FRD)
    assert (od.x, od.y, od.z) == pytest.approx((20.0, 10.0, -15.0))
    speed = math.sqrt(od.vx ** 2 + od.vy ** 2 + od.vz ** 2)
    assert speed == pytest.approx(math.sqrt(1 + 4 + 0.25), rel=1e-6)      # a rotation keeps the length
    assert (od.pose_covariance[0], od.pose_covariance[6], od.pose_covariance[11]) == pytest.approx((0.09, 0.04, 0.16))
    assert (od.velocity_covariance[0], od.velocity_covariance[11]) == pytest.approx((0.01, 0.02))


def test_highres_imu_is_the_raw_frame_in_frd_with_isa_pressure(rig):
    """HIGHRES_IMU: the primary IMU's specific force and rates turned FLU -> FRD (y and z negated: at rest
    level the accelerometer reads −g on z), the magnetometer's field likewise (the quad), and the baro's 15.2 m
    above the 488 m origin as ISA pressure (954.24 hPa at 503.2 m: the ISA table has 954.61 at 500 m and
    −0.113 hPa/m there) and temperature (11.7 °C); fields_updated
    says which were filled; without a magnetometer its bits are clear."""
    client, port, endpoint = rig
    port.snap = _flying(port.snap)
    imu = _one(client, endpoint, "HIGHRES_IMU")
    assert (imu.xacc, imu.yacc, imu.zacc) == pytest.approx((0.1, 0.2, -9.8))
    assert (imu.xgyro, imu.ygyro, imu.zgyro) == pytest.approx((0.01, -0.02, 0.03))
    assert imu.pressure_alt == pytest.approx(503.2) and imu.abs_pressure == pytest.approx(954.24, abs=0.02)
    assert imu.temperature == pytest.approx(15.0 - 6.5 * 0.5032, abs=1e-3)
    assert imu.fields_updated == 0x3F | 0x1A00
    port.snap = replace(port.snap, mag_gauss=(0.2, 0.01, -0.43))
    imu = _one(client, endpoint, "HIGHRES_IMU", 1.0)
    assert (imu.xmag, imu.ymag, imu.zmag) == pytest.approx((0.2, -0.01, 0.43)) and imu.fields_updated == 0x1BFF


def test_pressure_altitude_and_hud(rig):
    """SCALED_PRESSURE is the same ISA pressure (hPa) and temperature (c°C); ALTITUDE has the baro's AMSL
    altitude as monotonic, the estimate's AMSL, local and relative altitude and its height as the ground
    clearance; VFR_HUD the ground speed (as airspeed too), the heading, the AMSL altitude and the climb rate."""
    client, port, endpoint = rig
    port.snap = _flying(port.snap)
    endpoint.update(0.0)
    msgs = client.drain()
    (sp,) = of_type(msgs, "SCALED_PRESSURE")
    assert sp.press_abs == pytest.approx(954.24, abs=0.02) and sp.temperature == round(100 * (15.0 - 6.5 * 0.5032))
    (alt,) = of_type(msgs, "ALTITUDE")
    assert (alt.altitude_monotonic, alt.altitude_amsl, alt.altitude_local, alt.altitude_relative,
            alt.bottom_clearance) == pytest.approx((503.2, 503.0, 15.0, 15.0, 15.0))
    (hud,) = of_type(msgs, "VFR_HUD")
    assert hud.groundspeed == pytest.approx(math.sqrt(5.0)) and hud.airspeed == hud.groundspeed
    assert hud.alt == pytest.approx(503.0) and hud.climb == pytest.approx(-0.5)
    assert hud.heading == round(math.degrees(math.atan2(1.0, 2.0))) and 0 < hud.throttle <= 100


def test_estimator_status_and_gps_accuracies(rig):
    """ESTIMATOR_STATUS: the solution's flags, the largest windowed NIS ratio per kind as PX4's test ratios
    (velocity 0.3, horizontal position 0.2, vertical position from the baro 0.1) and the 1-σ accuracies
    (√(0.04 + 0.09) horizontal, √0.16 vertical); GPS_RAW_INT the fix's 1-σ accuracies in mm and mm/s."""
    client, port, endpoint = rig
    port.snap = _flying(port.snap)
    endpoint.update(0.0)
    msgs = client.drain()
    (es,) = of_type(msgs, "ESTIMATOR_STATUS")
    assert es.flags & 0x3F == 0x3F and not es.flags & 0x8000
    assert (es.vel_ratio, es.pos_horiz_ratio, es.pos_vert_ratio) == pytest.approx((0.3, 0.2, 0.1))
    assert (es.pos_horiz_accuracy, es.pos_vert_accuracy) == pytest.approx((math.sqrt(0.13), 0.4))
    (gps,) = of_type(msgs, "GPS_RAW_INT")
    assert (gps.h_acc, gps.v_acc, gps.vel_acc) == (500, 800, 100)


def test_position_and_attitude_targets(rig):
    """POSITION_TARGET_LOCAL_NED: the guidance's velocity set-point in NED with the type_mask saying only the
    velocity counts; ATTITUDE_TARGET (the quad): the attitude set-point in NED/FRD, its rate set-point in FRD
    and the collective thrust."""
    client, port, endpoint = rig
    port.snap = _quad(_flying(port.snap), attitude_target_q=QUAD_Q, body_rate_target_rps=(0.0, 0.1, 0.2),
                      thrust_target=0.45)
    endpoint.update(0.0)
    msgs = client.drain()
    (pt,) = of_type(msgs, "POSITION_TARGET_LOCAL_NED")
    assert (pt.vx, pt.vy, pt.vz) == pytest.approx((2.0, 1.0, 0.0)) and pt.coordinate_frame == 1
    assert pt.type_mask == 0b1101_1100_0111
    (at,) = of_type(msgs, "ATTITUDE_TARGET")
    assert tuple(at.q) == pytest.approx(frames.quat_ned_frd(QUAD_Q), abs=1e-6)
    assert (at.body_roll_rate, at.body_pitch_rate, at.body_yaw_rate) == pytest.approx((0.0, -0.1, -0.2))
    assert at.thrust == pytest.approx(0.45)


def test_timesync_requests_are_answered_with_the_simulated_time(rig):
    """A TIMESYNC request (tc1 0, ts1 the sender's time) is answered with tc1 = the endpoint's simulated time in
    ns and ts1 echoed; an answer (tc1 non-zero) is not answered; SYSTEM_TIME has the boot time and no UTC."""
    client, port, endpoint = rig
    msgs = exchange(client, endpoint, client.mav.timesync_encode(0, 123_456_789), t_s=2.5)
    (ts,) = of_type(msgs, "TIMESYNC")
    assert (ts.tc1, ts.ts1) == (2_500_000_000, 123_456_789)
    assert not of_type(exchange(client, endpoint, client.mav.timesync_encode(5, 6), t_s=2.6), "TIMESYNC")
    port.snap = replace(port.snap, t_s=3.0)
    st = _one(client, endpoint, "SYSTEM_TIME", 3.0)
    assert (st.time_unix_usec, st.time_boot_ms) == (0, 3000)
