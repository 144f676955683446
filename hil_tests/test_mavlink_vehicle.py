"""The flight software's MAVLink endpoint in the loop, spoken to with pymavlink in simulated time.

The vehicle is mission_single with its operator script dropped (it waits on the ground, as under
``fsil serve``); the ground station is :class:`gcs.Gcs` (system 245/190 like MAVSDK). Every test
asserts what a PX4 ground station would rely on, through the real flight software and plant.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fsw.mavlink.geo import GeoOrigin, enu_to_lla
from gcs import Gcs
from harness import Flight
from simhost.fleet import MavlinkOptions

ORIGIN = (47.397742, 8.545594, 488.0)
GCS_PORT, VEHICLE_PORT = 17540, 17580
AUTO, LOITER, MISSION, RTL = 4, 3, 4, 5
ACCEPTED, DENIED, UNSUPPORTED = 0, 2, 3


def _flight(**kwargs) -> Flight:
    return Flight("scenarios/mission_single.toml", operator=False,
                  mavlink=MavlinkOptions(ORIGIN, gcs_port_base=GCS_PORT, bind_port_base=VEHICLE_PORT), **kwargs)


@pytest.fixture
def link():
    flight = _flight()
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    yield flight, gcs
    gcs.close()
    flight.close()


def _lla(e: float, n: float) -> tuple[float, float]:
    lat, lon, _ = enu_to_lla(GeoOrigin(*ORIGIN), e, n, 0.0)
    return lat, lon


def _airborne(flight: Flight, gcs: Gcs) -> None:
    """Armed and held at MIS_TAKEOFF_ALT (5 m in mission_single) after a takeoff command."""
    gcs.await_message("HOME_POSITION", within_s=3)
    assert gcs.command(400, 1).result == ACCEPTED
    flight.await_state("ARMED", within_s=1)
    assert gcs.command(22, *([math.nan] * 7)).result == ACCEPTED
    flight.await_state("CRUISE", within_s=15)


def test_every_command_is_acked_and_unknown_ones_unsupported(link):
    """On the real vehicle each command gets one COMMAND_ACK; arm is ACCEPTED after the flight
    software's tick, RTL on the ground DENIED with the machine's reason, and ids the vehicle does
    not implement (DO_SET_SERVO 183, a made-up 31010) UNSUPPORTED."""
    flight, gcs = link
    gcs.await_message("HEARTBEAT", within_s=2)
    assert gcs.command(183, 1, 1500).result == UNSUPPORTED
    assert gcs.command(31010).result == UNSUPPORTED
    assert gcs.command(20).result == DENIED                       # RTL on the ground
    assert any("on the ground" in t for t in gcs.texts())
    assert gcs.command(512, 148).result == ACCEPTED                # REQUEST_MESSAGE AUTOPILOT_VERSION
    version = gcs.await_message("AUTOPILOT_VERSION", within_s=0.5)
    assert version.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    gcs.await_message("HOME_POSITION", within_s=3)                # a GPS-aided fix: armable
    assert gcs.command(400, 1).result == ACCEPTED
    assert gcs.take("COMMAND_ACK") is None                         # exactly one ack each


def test_takeoff_holds_at_mis_takeoff_alt_and_hold_shows_as_loiter(link):
    """A takeoff with every parameter NaN climbs to MIS_TAKEOFF_ALT and holds there (PX4: AUTO.LOITER);
    the heartbeat says armed, custom mode 4.3, and the vehicle stays within 1 m of 5 m for 10 s."""
    flight, gcs = link
    _airborne(flight, gcs)
    flight.await_time(flight.t_s + 10.0)
    hb = gcs.await_message("HEARTBEAT", within_s=1, fresh=True)
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert ((hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24) == (AUTO, LOITER)
    z = flight.runner.plant.pos[0, 2]
    assert abs(z - 5.0) < 1.0, z


def test_a_parameter_change_takes_effect_at_once(link):
    """PARAM_SET MIS_TAKEOFF_ALT = 3 is echoed in PARAM_VALUE and the next takeoff climbs to 3 m, not 5."""
    flight, gcs = link
    gcs.send(gcs.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 3.0, 9))
    value = gcs.await_message("PARAM_VALUE", within_s=0.5)
    assert (value.param_id, value.param_value) == ("MIS_TAKEOFF_ALT", 3.0)
    _airborne(flight, gcs)
    flight.await_time(flight.t_s + 8.0)
    assert abs(flight.runner.plant.pos[0, 2] - 3.0) < 0.8


def test_an_out_of_range_parameter_is_rejected(link):
    """PARAM_SET MIS_TAKEOFF_ALT = 500 (max 80) answers PARAM_VALUE with the unchanged 5 m and a
    STATUSTEXT naming the range."""
    flight, gcs = link
    gcs.send(gcs.mav.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 500.0, 9))
    value = gcs.await_message("PARAM_VALUE", within_s=0.5)
    assert value.param_value == 5.0
    assert any("outside" in t for t in gcs.texts())
    assert flight.runner.vehicles[0].params["MIS_TAKEOFF_ALT"] == 5.0


def test_the_launch_mission_downloads_as_waypoints(link):
    """Before any upload, a download gives the scenario's 4 waypoints (mission_single) at their ENU
    positions: (20, 0, 8) m is 20 m east of the origin at 8 m relative altitude, to 1 cm."""
    flight, gcs = link
    items = gcs.download()
    assert len(items) == 4 and all(m.command == 16 and m.frame == 6 for m in items)
    lat, lon, _ = enu_to_lla(GeoOrigin(*ORIGIN), 20.0, 0.0, 0.0)
    assert abs(items[0].x - lat * 1e7) <= 1 and abs(items[0].y - lon * 1e7) <= 1 and items[0].z == 8.0


def test_a_bad_mission_item_is_refused_and_the_previous_mission_kept(link):
    """A 2-item upload is accepted; a second upload whose item 1 has latitude 95° ends in MISSION_ACK
    INVALID_PARAM5 and the download still gives the first mission; an unsupported frame
    (MAV_FRAME_BODY_FRD 12) is refused UNSUPPORTED_FRAME."""
    flight, gcs = link
    (lat0, lon0), (lat1, lon1) = _lla(10.0, 0.0), _lla(10.0, 10.0)
    good = [gcs.waypoint(0, lat0, lon0, 8.0), gcs.waypoint(1, lat1, lon1, 8.0)]
    assert gcs.upload(good).type == mavlink2.MAV_MISSION_ACCEPTED
    bad = [gcs.waypoint(0, lat0, lon0, 8.0), gcs.waypoint(1, 95.0, lon1, 8.0)]
    assert gcs.upload(bad).type == mavlink2.MAV_MISSION_INVALID_PARAM5_X
    frame = [gcs.waypoint(0, lat0, lon0, 8.0, frame=12)]
    assert gcs.upload(frame).type == mavlink2.MAV_MISSION_UNSUPPORTED_FRAME
    kept = gcs.download()
    assert [(m.x, m.y) for m in kept] == [(g.x, g.y) for g in good]
    assert flight.runner.vehicles[0].mission.waypoints.shape == (2, 3)


def test_garbage_and_truncated_datagrams_are_ignored(link):
    """Random bytes, a truncated packet and a packet with a bad CRC change nothing: the vehicle keeps
    heartbeating and still answers a command."""
    flight, gcs = link
    packet = gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(gcs.mav)
    corrupted = packet[:-1] + bytes([packet[-1] ^ 0xFF])
    for data in (b"\x00\xff garbage \xfd\x09", packet[: len(packet) // 2], corrupted, bytes(range(256))):
        gcs.send_raw(data)
    flight.await_time(flight.t_s + 0.5)
    assert flight.state() == "IDLE"                      # the corrupted arm was not taken
    gcs.inbox.clear()
    gcs.await_message("HEARTBEAT", within_s=1)
    assert gcs.command(400, 1).result == ACCEPTED


def test_mission_upload_start_progress_and_reached(link):
    """An uploaded 2-waypoint mission, started with DO_SET_MODE 4/4, reports MISSION_ITEM_REACHED for
    both items and MISSION_CURRENT mission_state COMPLETE (5). Ending without NAV_RTL, the vehicle then
    holds at the last waypoint as PX4 loiters: AUTO.LOITER (4.3) in its HEARTBEAT, within 1 m of the
    waypoint 5 s later; RTL then brings it home."""
    flight, gcs = link
    (lat0, lon0), (lat1, lon1) = _lla(8.0, 0.0), _lla(8.0, 8.0)
    assert gcs.upload([gcs.waypoint(0, lat0, lon0, 6.0), gcs.waypoint(1, lat1, lon1, 6.0)]).type == 0
    _airborne(flight, gcs)
    assert gcs.set_mode(AUTO, MISSION).result == ACCEPTED
    gcs.await_message("MISSION_ITEM_REACHED", within_s=30, where=lambda m: m.seq == 1)
    gcs.await_message("MISSION_CURRENT", within_s=2, where=lambda m: m.mission_state == 5)
    flight.await_time(flight.t_s + 5.0)
    gcs.inbox.clear()
    heartbeat = gcs.await_message("HEARTBEAT", within_s=2)
    assert (heartbeat.custom_mode >> 16 & 0xFF, heartbeat.custom_mode >> 24) == (AUTO, LOITER)
    assert flight.state() == "WAYPOINT_TRACK"
    assert math.dist(flight.runner.record["pos_m"][-1, 0], (8.0, 8.0, 6.0)) < 1.0
    assert gcs.command(20).result == ACCEPTED
    flight.await_state("RETURN_TO_HOME", within_s=1)


@pytest.mark.parametrize("last, then", [(20, "RETURN_TO_HOME"), (21, "LAND")])
def test_a_mission_ending_in_rtl_or_land_does_so_by_itself(link, last, then):
    """[wp0, wp1, NAV_RTL] returns home once wp1 is reached, and [wp0, wp1, NAV_LAND at wp1] lands there
    (touching down within 1.5 m of wp1), with no command from the ground station."""
    flight, gcs = link
    (lat0, lon0), (lat1, lon1) = _lla(8.0, 0.0), _lla(8.0, 8.0)
    end = gcs.waypoint(2, lat1, lon1, 6.0, command=last) if last == 21 else \
        gcs.mav.mission_item_int_encode(1, 1, 2, 2, 20, 0, 1, 0, 0, 0, 0, 0, 0, math.nan, 0)
    assert gcs.upload([gcs.waypoint(0, lat0, lon0, 6.0), gcs.waypoint(1, lat1, lon1, 6.0), end]).type == 0
    _airborne(flight, gcs)
    assert gcs.set_mode(AUTO, MISSION).result == ACCEPTED
    flight.await_state(then, within_s=30)
    if then == "LAND":
        flight.await_event("touchdown", within_s=30)
        assert math.dist(flight.runner.record["pos_m"][-1, 0, :2], (8.0, 8.0)) < 1.5


def test_gcs_link_loss_returns_home_per_nav_dll_act():
    """With COM_DL_LOSS_T = 3 s and NAV_DLL_ACT = 2, a GCS whose heartbeats stop while the vehicle
    holds in the air sends it RETURN_TO_HOME 3-4 s later, with a STATUSTEXT naming the fault."""
    flight = _flight(params={"COM_DL_LOSS_T": 3.0, "NAV_DLL_ACT": 2})
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    try:
        _airborne(flight, gcs)
        flight.await_time(flight.t_s + 5.0)
        assert flight.state() == "CRUISE"                 # holding while the GCS is heard
        gcs.heartbeat_period_s = None
        silent_from = gcs.next_heartbeat_s - 1.0
        t_rth = flight.await_state("RETURN_TO_HOME", within_s=6)
        assert 3.0 <= t_rth - silent_from <= 4.2
        assert any("gcs" in t for t in gcs.texts())
    finally:
        gcs.close()
        flight.close()


def test_failure_injection_is_denied_unless_enabled_then_gps_off_ends_in_safe_mode():
    """INJECT_FAILURE GPS OFF (all instances) is DENIED with SYS_FAILURE_EN = 0; after PARAM_SET
    SYS_FAILURE_EN = 1 it is ACCEPTED in flight, the vehicle enters SAFE_MODE with a STATUSTEXT
    saying so, descends, lands and disarms (heartbeat armed bit clear)."""
    flight = _flight()
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    try:
        _airborne(flight, gcs)
        assert gcs.command(420, 4, 1, 0).result == DENIED
        gcs.send(gcs.mav.param_set_encode(1, 1, b"SYS_FAILURE_EN", 1.0, 9))
        gcs.await_message("PARAM_VALUE", within_s=0.5, where=lambda m: m.param_id == "SYS_FAILURE_EN")
        assert gcs.command(420, 4, 1, 0).result == ACCEPTED
        flight.await_state("SAFE_MODE", within_s=3)
        gcs.await_message("STATUSTEXT", within_s=1, where=lambda m: m.text.startswith("Failsafe activated"))
        gcs.await_message("EXTENDED_SYS_STATE", within_s=30, where=lambda m: m.landed_state == 1, fresh=True)
        gcs.await_message("HEARTBEAT", within_s=5, where=lambda m: not m.base_mode & 128, fresh=True)
        assert flight.runner.plant.pos[0, 2] < 0.05
    finally:
        gcs.close()
        flight.close()


def test_a_failure_the_host_cannot_carry_out_is_acked_unsupported_with_its_reason(link):
    """With SYS_FAILURE_EN = 1, on the point mass: INJECT_FAILURE SYSTEM_MOTOR OFF (101, 1, 1) is acked
    UNSUPPORTED with a STATUSTEXT giving simhost's reason (the point mass has no motors), and so is
    SENSOR_AIRSPEED OFF (8, 1, 0), a unit simhost does not simulate; nothing is injected and the vehicle
    stays healthy on the ground. GPS OFF (4, 1, 1), which it can carry out, is ACCEPTED."""
    flight, gcs = link
    gcs.await_message("HOME_POSITION", within_s=3)
    gcs.send(gcs.mav.param_set_encode(1, 1, b"SYS_FAILURE_EN", 1.0, 9))
    gcs.await_message("PARAM_VALUE", within_s=0.5, where=lambda m: m.param_id == "SYS_FAILURE_EN")
    gcs.texts()
    assert gcs.command(420, 101, 1, 1).result == UNSUPPORTED
    flight.await_time(flight.t_s + 0.05)
    text = "".join(gcs.texts())          # one STATUSTEXT in 50-character chunks
    assert text.startswith("Failure injection unsupported: SYSTEM_MOTOR OFF (instance 1)") and "no motors" in text
    assert gcs.command(420, 8, 1, 0).result == UNSUPPORTED
    flight.await_time(flight.t_s + 0.05)
    text = "".join(gcs.texts())
    assert text.startswith("Failure injection unsupported: SENSOR_AIRSPEED OFF") and "not simulated" in text
    assert flight.record.faults_injected == [] and flight.faults() == []
    assert gcs.command(420, 4, 1, 1).result == ACCEPTED
    assert [f["unit"] for f in flight.record.faults_injected] == ["gps"]


def test_reposition_flies_to_the_point_and_holds(link):
    """DO_REPOSITION (COMMAND_INT, degE7, altitude AMSL) to 10 m east, 6 m north, 7 m above the origin: the
    vehicle arrives within 1 m and stays there, reported as AUTO.LOITER."""
    flight, gcs = link
    _airborne(flight, gcs)
    lat, lon, alt = enu_to_lla(GeoOrigin(*ORIGIN), 10.0, 6.0, 7.0)
    gcs.send(gcs.mav.command_int_encode(1, 1, 5, 192, 0, 0, -1, 0, 0, math.nan,
                                        round(lat * 1e7), round(lon * 1e7), alt))
    assert gcs.await_message("COMMAND_ACK", within_s=1, where=lambda m: m.command == 192).result == ACCEPTED
    flight.await_time(flight.t_s + 15.0)
    errors = []
    for _ in range(5):
        flight.await_time(flight.t_s + 1.0)
        errors.append(float(((flight.runner.plant.pos[0] - (10.0, 6.0, 7.0)) ** 2).sum() ** 0.5))
    assert max(errors) < 1.0, errors
    hb = gcs.await_message("HEARTBEAT", within_s=1, fresh=True)
    assert ((hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24) == (AUTO, LOITER)


def test_rtl_while_returning_is_acked_as_done(link):
    """A second RTL during the return is ACCEPTED (its goal already holds), as PX4 answers, not DENIED."""
    flight, gcs = link
    _airborne(flight, gcs)
    lat, lon, alt = enu_to_lla(GeoOrigin(*ORIGIN), 15.0, 0.0, 6.0)
    assert gcs.command(192, -1, 0, 0, math.nan, lat, lon, alt).result == ACCEPTED   # COMMAND_LONG: degrees
    flight.await_time(flight.t_s + 8.0)
    assert gcs.command(20).result == ACCEPTED
    flight.await_state("RETURN_TO_HOME", within_s=1)
    assert gcs.command(20).result == ACCEPTED
    assert flight.state() == "RETURN_TO_HOME"


def test_mission_start_without_a_mission_is_denied_with_the_reason(link):
    """After MISSION_CLEAR_ALL (the scenario's mission was loaded at launch), DO_SET_MODE 4/4 in a hold is
    DENIED, a STATUSTEXT says there is no mission, and the hold goes on."""
    flight, gcs = link
    _airborne(flight, gcs)
    gcs.send(gcs.mav.mission_clear_all_encode(1, 1, 0))
    assert gcs.await_message("MISSION_ACK", within_s=1).type == mavlink2.MAV_MISSION_ACCEPTED
    assert gcs.set_mode(AUTO, MISSION).result == DENIED
    assert any("no mission" in t for t in gcs.texts())
    assert flight.runner.vehicles[0].holding


def test_a_gcs_gone_while_disarmed_on_the_ground_raises_nothing():
    """A ground station that heartbeats for 3 s and leaves while the vehicle is disarmed on the ground
    raises no fault (PX4 acts on link loss only when armed), so the next ground station can arm it."""
    flight = _flight(params={"COM_DL_LOSS_T": 3.0})
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    try:
        flight.await_time(3.0)
        gcs.heartbeat_period_s = None
        flight.await_time(15.0)
        assert flight.faults() == []
        gcs.heartbeat_period_s = 1.0
        assert gcs.command(400, 1).result == ACCEPTED
    finally:
        gcs.close()
        flight.close()


def test_set_current_skips_to_a_later_waypoint(link):
    """MISSION_SET_CURRENT 2 on the launch mission (4 waypoints) while holding, then mission start: the
    vehicle flies waypoint 2 first (MISSION_CURRENT seq 2 once taken), never reports waypoints 0 and 1
    reached, and reaches 2 and 3."""
    flight, gcs = link
    _airborne(flight, gcs)
    gcs.send(gcs.mav.mission_set_current_encode(1, 1, 2))
    gcs.await_message("MISSION_CURRENT", within_s=1, where=lambda m: m.seq == 2)
    assert gcs.set_mode(AUTO, MISSION).result == ACCEPTED
    gcs.await_message("MISSION_ITEM_REACHED", within_s=40, where=lambda m: m.seq == 3)
    assert flight.runner.telemetry[0].waypoints_reached == (2, 3)
    assert gcs.take("MISSION_ITEM_REACHED", lambda m: m.seq in (0, 1)) is None


def _ground_speeds_by_leg(flight: Flight) -> dict[int, float]:
    """The true horizontal ground speed (m/s) flown toward each waypoint, from the flight record: the
    median over the middle third of the leg's time, clear of the turn before and the arrival after."""
    rec = flight.runner.record
    speed = np.hypot(rec["vel_mps"][:, 0, 0], rec["vel_mps"][:, 0, 1])
    leg = rec["fsw_wp_index"][:, 0]
    flying = np.isin(rec["fsw_state"][:, 0], [rec.state_names.index(s) for s in ("CRUISE", "WAYPOINT_TRACK")])
    out = {}
    for k in np.unique(leg[flying]):
        ticks = np.flatnonzero(flying & (leg == k))
        third = len(ticks) // 3
        out[int(k)] = float(np.median(speed[ticks[third:len(ticks) - third]]))
    return out


def test_mission_speed_items_set_each_legs_cruise_speed(link):
    """A mission of [wp0, DO_CHANGE_SPEED 6 m/s, wp1, DO_CHANGE_SPEED -2, wp2], as MAVSDK writes speed_m_s:
    the leg to wp0 is flown at MPC_XY_CRUISE (3 m/s), the leg to wp1 at 6 m/s, the leg to wp2 at
    3 m/s again (each within 0.5 m/s: the wind's gusts, σ 2 m/s, are fought off by the velocity loop), and
    every waypoint is reached."""
    flight, gcs = link
    (lat0, lon0), (lat1, lon1), (lat2, lon2) = _lla(30.0, 0.0), _lla(30.0, 40.0), _lla(0.0, 40.0)
    speed = lambda seq, v: gcs.mav.mission_item_int_encode(1, 1, seq, 2, 178, 0, 1, 1, v, -1, 0, 0, 0, math.nan, 0)
    items = [gcs.waypoint(0, lat0, lon0, 8.0), speed(1, 6.0), gcs.waypoint(2, lat1, lon1, 8.0), speed(3, -2.0),
             gcs.waypoint(4, lat2, lon2, 8.0)]
    assert gcs.upload(items).type == 0
    _airborne(flight, gcs)
    assert gcs.set_mode(AUTO, MISSION).result == ACCEPTED
    gcs.await_message("MISSION_ITEM_REACHED", within_s=60, where=lambda m: m.seq == 4)
    fastest = _ground_speeds_by_leg(flight)
    assert fastest[0] == pytest.approx(3.0, abs=0.5)
    assert fastest[1] == pytest.approx(6.0, abs=0.5)
    assert fastest[2] == pytest.approx(3.0, abs=0.5)
    assert flight.runner.telemetry[0].waypoints_reached == (0, 1, 2)


def test_change_speed_command_speeds_up_the_mission_in_flight(link):
    """COMMAND_LONG DO_CHANGE_SPEED (ground speed 5 m/s, as MAVSDK's set_current_speed), sent as the vehicle
    reaches the launch mission's first waypoint, is ACCEPTED after the next tick: the first leg was flown
    at MPC_XY_CRUISE (3 m/s), the second at 5 m/s (each within 0.5). Speed 0 is DENIED with the reason
    in a STATUSTEXT and changes nothing."""
    flight, gcs = link
    _airborne(flight, gcs)
    assert gcs.set_mode(AUTO, MISSION).result == ACCEPTED
    gcs.await_message("MISSION_ITEM_REACHED", within_s=30, where=lambda m: m.seq == 0)
    assert gcs.command(178, 1, 5.0, -1).result == ACCEPTED
    assert gcs.command(178, 1, 0.0, -1).result == DENIED
    assert any("Speed change refused" in t for t in gcs.texts())
    gcs.await_message("MISSION_ITEM_REACHED", within_s=30, where=lambda m: m.seq == 1)
    speeds = _ground_speeds_by_leg(flight)
    assert speeds[0] == pytest.approx(3.0, abs=0.5)
    assert speeds[1] == pytest.approx(5.0, abs=0.5)
