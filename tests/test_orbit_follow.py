"""Orbit (PX4's DO_ORBIT, POSCTL.ORBIT 3.1) and follow-me (FOLLOW_TARGET, AUTO.FOLLOW_TARGET 4.8): the plan's
refusals and defaults, the laws in a closed loop, the edge's decoding, the commander's switch-in and target loss;
and the flight software in the loop with a pymavlink ground station in simulated time.

The closed-loop law tests fly the law on a first-order velocity loop (time constant 0.2 s, the point mass's LQR)
integrated at guidance's 50 Hz. The in-loop test flies mission_single (operator script dropped) through
:class:`harness.Flight` with :class:`gcs.Gcs` on this module's own ports, 19041 (the ground station) and 19081
(the vehicle), used by no other test file.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hil_tests"))

from fsw.fsm import State  # noqa: E402
from fsw.guidance.follow import follow_command  # noqa: E402
from fsw.guidance.orbit import orbit_command  # noqa: E402
from fsw.interface import FollowTargetFix, FswEvent, OrbitRequest  # noqa: E402
from fsw.mavlink.geo import GeoOrigin, enu_to_lla  # noqa: E402
from fsw.mavlink.guided import INT32_MAX, INT32_MIN, decode_orbit  # noqa: E402
from fsw.mode.follow import FollowLatch, follow_offset  # noqa: E402
from fsw.mode.guided import GuidedCommands  # noqa: E402
from fsw.mode.hold import HoldLatch  # noqa: E402
from fsw.mode.offboard import OffboardLatch  # noqa: E402
from fsw.mode.orbit import OrbitLatch, OrbitSetting, plan_orbit  # noqa: E402
from fsw.params import ParamStore  # noqa: E402

ORIGIN = (47.397742, 8.545594, 488.0)
GCS_PORT, VEHICLE_PORT = 19041, 19081
DT_S, TAU_S = 0.02, 0.2
P = ParamStore()
HERE = np.array([0.0, 0.0, 10.0])


def _plan(**request) -> OrbitSetting | str:
    return plan_orbit(OrbitRequest(**request), None, HERE, 0.3, 0.0, P)


def _fly_orbit(setting: OrbitSetting, start: np.ndarray, duration_s: float = 40.0):
    """The law on a first-order velocity loop: the positions, velocities and headings of the last 10 s."""
    pos, vel, out = start.astype(float).copy(), np.zeros(3), []
    for k in range(int(duration_s / DT_S)):
        cmd = orbit_command(setting, pos, P)
        vel += (cmd.v_cmd - vel) * DT_S / TAU_S
        pos += vel * DT_S
        if k * DT_S >= duration_s - 10.0:
            out.append((pos.copy(), vel.copy(), cmd.heading_rad))
    return out


# ---- the plan -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("request_, reason", [
    ({"radius_m": 0.5}, "radius 0.5 m outside 1 .. 1000 m (MC_ORBIT_RAD_MAX)"),
    ({"radius_m": -1500.0}, "radius 1500 m outside 1 .. 1000 m (MC_ORBIT_RAD_MAX)"),
    ({"radius_m": math.inf}, "the radius is not finite"),
    ({"velocity_mps": math.inf}, "the velocity is not finite"),
    ({"velocity_mps": -2.0}, "velocity -2 m/s outside 0 .. 10 m/s"),
    ({"velocity_mps": 11.0}, "velocity 11 m/s outside 0 .. 10 m/s"),
    ({"yaw_behaviour": 5}, "yaw behaviour 5 is not an ORBIT_YAW_BEHAVIOUR"),
    ({"centre_up_m": 1.0}, "orbit altitude 1.0 m above home is below FD_ALT_MIN 2 m"),
])
def test_bad_orbit_parameters_are_refused_with_the_reason(request_, reason):
    """Radii outside PX4's 1 m .. MC_ORBIT_RAD_MAX, infinite values, a negative or beyond-10 m/s speed, a yaw
    behaviour outside ORBIT_YAW_BEHAVIOUR and a centre below home + FD_ALT_MIN are refused, each named."""
    plan = _plan(**request_)
    assert isinstance(plan, str) and plan.startswith(reason), plan


def test_nan_parameters_take_px4s_defaults_and_the_radius_sign_is_the_direction():
    """All NaN: PX4's default orbit (1 m, 1 m/s clockwise about where the vehicle is, MC_ORBIT_YAW_MOD 0); a
    negative radius flies counter-clockwise; a speed whose v²/r reaches 2 m/s² is slowed to √(2·r) (PX4's
    _sanitizeParams); a second request keeps what it leaves NaN."""
    default = _plan()
    assert (default.radius_m, default.velocity_mps, default.yaw_behaviour) == (1.0, 1.0, 0)
    assert np.array_equal(default.centre_m, HERE) and default.initial_heading_rad == 0.3
    ccw = _plan(radius_m=-10.0, velocity_mps=3.0)
    assert ccw.radius_m == 10.0 and ccw.velocity_mps == -3.0 and not ccw.clockwise
    slowed = _plan(radius_m=5.0, velocity_mps=4.0)
    assert slowed.slowed_from_mps == 4.0 and slowed.velocity_mps == pytest.approx(math.sqrt(10.0), rel=1e-5)
    kept = plan_orbit(OrbitRequest(velocity_mps=2.0), ccw, np.zeros(3), 0.0, 0.0, P)
    assert kept.radius_m == 10.0 and kept.velocity_mps == -2.0 and np.array_equal(kept.centre_m, HERE)


# ---- the law --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("radius_m", [8.0, -8.0])
def test_the_law_holds_the_radius_and_the_tangential_speed_in_the_direction_of_the_sign(radius_m):
    """From 20 m off, the approach reaches the circle; over the last 10 s of a 40 s flight the radius is held
    within 0.1 m, the speed within 0.05 m/s of 2 m/s, the altitude at the centre's, and the vehicle turns
    clockwise seen from above (negative angular rate about ENU up) for a positive radius, counter-clockwise for
    a negative one."""
    setting = _plan(radius_m=radius_m, velocity_mps=2.0, centre_xy_m=(20.0, 0.0), centre_up_m=12.0)
    track = _fly_orbit(setting, np.array([0.0, 0.0, 10.0]))
    radii = [math.hypot(p[0] - 20.0, p[1]) for p, _, _ in track]
    assert max(abs(r - 8.0) for r in radii) < 0.1
    assert all(abs(np.hypot(v[0], v[1]) - 2.0) < 0.05 for _, v, _ in track)
    assert all(abs(p[2] - 12.0) < 0.05 for p, _, _ in track)
    omega = [((p[0] - 20.0) * v[1] - p[1] * v[0]) / 64.0 for p, v, _ in track]   # rad/s about up
    assert all(np.sign(w) == -np.sign(radius_m) and abs(abs(w) - 0.25) < 0.01 for w in omega)


@pytest.mark.parametrize("yaw", [0, 1, 2, 3, 4])
def test_the_heading_follows_the_yaw_behaviour(yaw):
    """On the circle: 0 faces the centre, 1 and 4 (no RC sticks here) keep the heading the orbit was commanded
    with (0.3 rad), 2 leaves it uncontrolled (None), 3 faces along the velocity (the tangent)."""
    setting = _plan(radius_m=6.0, velocity_mps=2.0, yaw_behaviour=yaw, centre_xy_m=(0.0, 0.0))
    for pos, vel, heading in _fly_orbit(setting, np.array([6.0, 0.0, 10.0]), 20.0)[::50]:
        if yaw == 2:
            assert heading is None
            continue
        expected = {0: math.atan2(-pos[1], -pos[0]), 1: 0.3, 4: 0.3, 3: math.atan2(vel[1], vel[0])}[yaw]
        assert abs(math.remainder(heading - expected, 2 * math.pi)) < (0.05 if yaw != 3 else 0.1)


# ---- the edge -------------------------------------------------------------------------------------------
def test_do_orbit_decodes_to_enu_with_nan_and_unused_coordinates_as_not_given():
    """x/y in degE7 become the ENU centre, z (AMSL whatever the frame, as PX4) its height above home; NaN,
    INT32_MAX and MAVSDK's INT32_MIN (round(NaN·1e7)) leave the centre to the flight software; a latitude out
    of range and an infinite altitude are refused; param4 (orbits) is ignored."""
    origin = GeoOrigin(*ORIGIN)
    lat, lon, _ = enu_to_lla(origin, 30.0, -20.0, 0.0)
    req = decode_orbit((-12.0, 3.0, 3.0, 5.0, lat * 1e7, lon * 1e7, 508.0), origin)
    assert req.radius_m == -12.0 and req.velocity_mps == 3.0 and req.yaw_behaviour == 3
    assert req.centre_xy_m == pytest.approx((30.0, -20.0), abs=0.01)
    assert req.centre_up_m == pytest.approx(20.0, abs=0.01)
    for unused in (math.nan, INT32_MAX, INT32_MIN):
        blank = decode_orbit((math.nan,) * 4 + (unused, unused, math.nan), origin)
        assert blank == OrbitRequest()
    assert "out of range" in decode_orbit((5.0, 1.0, 0.0, 0.0, 95e7, 0.0, 500.0), origin)
    assert "not finite" in decode_orbit((5.0, 1.0, 0.0, 0.0, math.nan, math.nan, math.inf), origin)


# ---- follow-me ------------------------------------------------------------------------------------------
def test_the_follow_offset_is_clockwise_from_the_targets_course():
    """FLW_TGT_FA 180 is behind the course, 90 to its right, 0 in front, at FLW_TGT_DST (8 m)."""
    north = np.array([0.0, 1.0])
    p = ParamStore()
    for angle, expected in ((180.0, (0.0, -8.0)), (90.0, (8.0, 0.0)), (0.0, (0.0, 8.0)), (-90.0, (-8.0, 0.0))):
        p.set("FLW_TGT_FA", angle)
        assert follow_offset(north, p) == pytest.approx(expected, abs=1e-9)


def test_the_follow_law_flies_behind_a_moving_target_at_the_height_and_faces_it():
    """A target walking north at 1.5 m/s, fixes at 1 Hz: after 30 s the vehicle is within 0.5 m of FLW_TGT_DST
    behind it, at FLW_TGT_HT above home within 0.1 m, moving at the target's speed, and heading toward it."""
    latch = FollowLatch()
    latch.engage(0.0, np.array([0.0, -3.0, 5.0]))
    pos, vel = np.array([0.0, -3.0, 5.0]), np.zeros(3)
    for k in range(int(30.0 / DT_S)):
        t = k * DT_S
        if k % 50 == 0:
            latch.receive(t, FollowTargetFix((0.0, 1.5 * t, 0.0), (0.0, 1.5, 0.0)), P)
        v_cmd, yaw = follow_command(latch, t, pos, 0.0, P)
        vel += (v_cmd - vel) * DT_S / TAU_S
        pos += vel * DT_S
    target = np.array([0.0, 1.5 * 30.0])
    assert np.linalg.norm(pos[:2] - (target - (0.0, 8.0))) < 0.5
    assert abs(pos[2] - 8.0) < 0.1 and abs(vel[1] - 1.5) < 0.1
    assert abs(math.remainder(yaw - math.pi / 2, 2 * math.pi)) < 0.05


class _Nav:
    class _Sol:
        initialised, healthy = True, True
        pos_m = np.array([0.0, 0.0, 6.0])
    solution = _Sol()


class _Events:
    def __init__(self) -> None:
        self.events: list[FswEvent] = []

    def add(self, ev: FswEvent) -> None:
        self.events.append(ev)


def _guided() -> tuple[GuidedCommands, HoldLatch, _Events]:
    hold, events = HoldLatch(), _Events()
    return GuidedCommands(ParamStore(), OrbitLatch(), FollowLatch(), hold, OffboardLatch(), _Nav(), None, events,
                          lambda: 0.0), hold, events


def test_orbit_and_follow_switch_in_only_in_flight_and_release_each_other():
    """Both are refused on the ground (ARMED) with the phase named; an orbit in CRUISE releases the hold; a
    follow-me then releases the orbit, and an orbit the follow-me."""
    guided, hold, _ = _guided()
    ok, why = guided.orbit(0.0, State.ARMED, OrbitRequest(radius_m=5.0))
    assert not ok and "not ARMED" in why
    assert not guided.follow(0.0, State.ARMED)[0]
    hold.start()
    assert guided.orbit(1.0, State.CRUISE, OrbitRequest(radius_m=5.0))[0] and not hold.holding
    assert guided.follow(2.0, State.CRUISE) == (True, "follow-me: holding until a FOLLOW_TARGET arrives")
    assert guided.follow_latch.active and not guided.orbit_latch.active
    assert guided.orbit(3.0, State.CRUISE, None)[0] and not guided.follow_latch.active


def test_any_transition_out_of_the_flying_phases_ends_both():
    """RETURN_TO_HOME, LAND, EMERGENCY, SAFE_MODE and IDLE end an orbit and a follow-me (FDIR and the machine rule);
    CRUISE -> WAYPOINT_TRACK does not."""
    from fsw.fsm import Event
    from fsw.fsm.machine import TransitionRecord
    for dst, ends in ((State.WAYPOINT_TRACK, False), (State.RETURN_TO_HOME, True), (State.LAND, True),
                      (State.EMERGENCY, True), (State.SAFE_MODE, True), (State.IDLE, True)):
        orbit, follow = OrbitLatch(), FollowLatch()
        orbit.engage(_plan(radius_m=5.0))
        follow.engage(0.0, HERE)
        record = TransitionRecord(1.0, State.CRUISE, Event.TICK, dst, (), "", True)
        orbit.on_transition(record)
        follow.on_transition(record)
        assert orbit.active is not ends and follow.active is not ends and (orbit.status() is None) is ends


def test_target_loss_after_three_seconds_ends_in_a_hold_with_an_event():
    """No FOLLOW_TARGET for more than PX4's 3 s (from the switch-in, then from the latest fix): follow-me ends,
    the vehicle holds, and a follow_target_lost event names the silence."""
    guided, hold, events = _guided()
    guided.follow(10.0, State.CRUISE)
    guided.check_loss(12.9, State.CRUISE)
    guided.target(12.9, FollowTargetFix((5.0, 5.0, 0.0)))
    guided.check_loss(15.9, State.CRUISE)
    assert guided.follow_latch.active and not events.events
    guided.check_loss(15.91, State.CRUISE)
    assert not guided.follow_latch.active and hold.holding
    (lost,) = events.events
    assert lost.kind == "follow_target_lost" and 3.0 < lost.data["silence_s"] <= 3.02


def test_the_flw_parameters_mavsdk_writes_are_declared_with_px4s_ranges():
    """MAVSDK's follow_me.set_config writes FLW_TGT_HT, _DST, _FA, _RS, _ALT_M (INT32) and _MAX_VEL: each is in
    the table with PX4's default and range (FLW_TGT_HT at least 8 m, FLW_TGT_FA -180..180)."""
    from fsw.params import PARAM_TABLE
    expected = {"FLW_TGT_HT": (8.0, 8.0), "FLW_TGT_DST": (8.0, 1.0), "FLW_TGT_FA": (180.0, -180.0),
                "FLW_TGT_RS": (0.1, 0.0), "FLW_TGT_ALT_M": (0, 0), "FLW_TGT_MAX_VEL": (5.0, 0.0)}
    for name, (default, low) in expected.items():
        spec = PARAM_TABLE[name]
        assert (spec.default, spec.min) == (default, low) and spec.description
    assert PARAM_TABLE["FLW_TGT_ALT_M"].integer and PARAM_TABLE["FLW_TGT_FA"].max == 180.0


# ---- in the loop ----------------------------------------------------------------------------------------
def _mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24


@pytest.fixture(scope="module")
def loop():
    from gcs import Gcs
    from harness import Flight
    from simhost.fleet import MavlinkOptions
    flight = Flight("scenarios/mission_single.toml", operator=False,
                    mavlink=MavlinkOptions(ORIGIN, gcs_port_base=GCS_PORT, bind_port_base=VEHICLE_PORT))
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    yield flight, gcs
    gcs.close()
    flight.close()


def _orbit_int(gcs, radius, velocity, yaw, east, north, up_m):
    lat, lon, alt = enu_to_lla(GeoOrigin(*ORIGIN), east, north, up_m)
    gcs.send(gcs.mav.command_int_encode(1, 1, 6, 34, 0, 0, radius, velocity, yaw, math.nan, round(lat * 1e7),
                                        round(lon * 1e7), alt))
    return gcs.await_message("COMMAND_ACK", 1.0, lambda m: m.command == 34)


def test_orbit_then_follow_me_in_the_loop(loop):
    """Taken off (MAVLink takeoff, then its hold), a DO_ORBIT of radius 0.5 m is DENIED with the reason; one of
    5 m at 2 m/s about a point 5 m east is ACCEPTED: HEARTBEAT shows POSCTL.ORBIT (3.1) with PX4's base_mode 89
    (+128 armed), ORBIT_EXECUTION_STATUS streams the signed radius, the centre (degE7) and its altitude AMSL,
    the vehicle's own estimate stays within 0.3 m of the radius at 2 ± 0.3 m/s, and ATTITUDE's yaw faces the
    centre (yaw behaviour 0, the point mass's steered heading). A hold (4/3) ends it. DO_SET_MODE 4/8 then
    follows a target 14 m north that FOLLOW_TARGET reports at 1 Hz: AUTO.FOLLOW_TARGET (4.8), ORBIT_EXECUTION_STATUS
    stops, and the vehicle flies to FLW_TGT_DST behind it (on its side) at FLW_TGT_HT (8 m). The fixes stop:
    after 3 s "Follow target lost", and the vehicle holds (AUTO.LOITER 4.3)."""
    flight, gcs = loop
    gcs.await_message("HOME_POSITION", within_s=3)
    assert gcs.command(400, 1).result == 0 and gcs.command(22, *[math.nan] * 7).result == 0
    flight.await_until("takeoff hold", lambda: True if flight.state() == "CRUISE" else None, 10.0)
    home_up = 0.0
    denied = _orbit_int(gcs, 0.5, 2.0, 0, 5.0, 0.0, 6.0)
    assert denied.result == 2
    assert "radius 0.5 m outside 1 .. 1000 m" in "".join(gcs.texts())
    assert _orbit_int(gcs, 5.0, 2.0, 0, 5.0, 0.0, home_up + 6.0).result == 0
    hb = gcs.await_message("HEARTBEAT", 1.5, fresh=True)
    assert _mode(hb) == (3, 1) and hb.base_mode == 89 | 128
    status = gcs.await_message("ORBIT_EXECUTION_STATUS", 1.0, fresh=True)
    lat, lon, alt = enu_to_lla(GeoOrigin(*ORIGIN), 5.0, 0.0, 6.0)
    assert status.radius == 5.0 and status.frame == 0 and abs(status.x - lat * 1e7) <= 1
    assert abs(status.y - lon * 1e7) <= 1 and status.z == pytest.approx(alt, abs=0.01)
    start = flight.t_s
    flight.await_time(start + 4.0)
    for _ in range(10):
        flight.await_time(flight.t_s + 0.2)
        tm = flight.runner.telemetry[0]
        p, v = np.asarray(tm.nav_pos_m), np.asarray(tm.nav_vel_mps)
        assert abs(math.hypot(p[0] - 5.0, p[1]) - 5.0) < 0.3 and abs(math.hypot(v[0], v[1]) - 2.0) < 0.3
    att = gcs.await_message("ATTITUDE", 0.1, fresh=True)     # the point mass's steered heading: at the centre
    p = np.asarray(flight.runner.telemetry[0].nav_pos_m)
    to_centre_ned = math.atan2(5.0 - p[0], 0.0 - p[1])       # from north, clockwise
    assert abs(math.remainder(att.yaw - to_centre_ned, 2 * math.pi)) < 0.1

    assert gcs.set_mode(4, 3).result == 0       # a hold ends the orbit
    assert _mode(gcs.await_message("HEARTBEAT", 1.5, fresh=True)) == (4, 3)
    assert flight.runner.telemetry[0].orbit is None and flight.runner.telemetry[0].holding

    target = (0.0, 14.0, 0.0)
    lat, lon, alt = enu_to_lla(GeoOrigin(*ORIGIN), *target)
    state = {"on": True, "next_s": flight.t_s}

    def stream() -> None:
        if state["on"] and flight.t_s >= state["next_s"]:
            gcs.send(gcs.mav.follow_target_encode(0, 1, round(lat * 1e7), round(lon * 1e7), alt, [0, 0, 0],
                                                  [math.nan] * 3, [1, math.nan, math.nan, math.nan], [math.nan] * 3,
                                                  [math.nan] * 3, 0))
            state["next_s"] = flight.t_s + 1.0
    flight.on_step.append(stream)
    here = np.asarray(flight.runner.telemetry[0].nav_pos_m)
    assert gcs.set_mode(4, 8).result == 0
    assert _mode(gcs.await_message("HEARTBEAT", 1.5, fresh=True)) == (4, 8)
    course = (np.array(target[:2]) - here[:2]) / np.linalg.norm(np.array(target[:2]) - here[:2])
    goal = np.array(target[:2]) - 8.0 * course
    flight.await_until("behind the target", lambda: True if np.linalg.norm(
        np.asarray(flight.runner.telemetry[0].nav_pos_m)[:2] - goal) < 0.5 else None, 15.0)
    gcs.inbox.clear()
    flight.await_time(flight.t_s + 0.6)
    assert gcs.take("ORBIT_EXECUTION_STATUS") is None
    assert abs(flight.runner.telemetry[0].nav_pos_m[2] - 8.0) < 0.5

    state["on"] = False
    lost = flight.await_event("follow_target_lost", within_s=4.5)
    assert 3.0 < lost.data["silence_s"] <= 3.02
    gcs.await_message("STATUSTEXT", 0.5, lambda m: m.text.startswith("Follow target lost"))
    assert _mode(gcs.await_message("HEARTBEAT", 1.5, fresh=True)) == (4, 3)
    assert flight.runner.telemetry[0].holding and flight.state() == "CRUISE"
    flight.on_step.remove(stream)


class _Port:
    def __init__(self) -> None:
        self.fixes: list[FollowTargetFix] = []

    def follow_target(self, fix: FollowTargetFix) -> None:
        self.fixes.append(fix)


class _Link:
    """What FollowTargetInput uses of a Link: the port, the time, STATUSTEXTs and the origin."""

    def __init__(self) -> None:
        self.port, self.now_s, self.origin, self.texts = _Port(), 0.0, GeoOrigin(*ORIGIN), []

    def text(self, severity: int, text: str) -> None:
        self.texts.append(text)


def test_follow_target_becomes_an_enu_fix_and_bad_ones_are_ignored_with_the_reason():
    """A FOLLOW_TARGET with the position bit (MAVSDK's est_capabilities 1) becomes an ENU fix about home, its NED
    velocity turned to ENU; NaN velocities leave it out; no position bit, or a latitude out of range, is
    ignored with a STATUSTEXT naming why, once per reason per simulated second."""
    from pymavlink.dialects.v20 import common as mavlink2
    from fsw.mavlink.guided import FollowTargetInput
    link = _Link()
    edge = FollowTargetInput(link)
    handle = edge.handlers()["FOLLOW_TARGET"]
    lat, lon, alt = enu_to_lla(link.origin, 3.0, 4.0, 2.0)

    def msg(caps, lat_e7, vel):
        return mavlink2.MAVLink_follow_target_message(0, caps, lat_e7, round(lon * 1e7), alt, vel, [math.nan] * 3,
                                                      [1, 0, 0, 0], [math.nan] * 3, [math.nan] * 3, 0)
    handle(msg(1, round(lat * 1e7), [1.0, 2.0, -0.5]))
    handle(msg(1, round(lat * 1e7), [math.nan] * 3))
    (fix, still) = link.port.fixes
    assert fix.pos_m == pytest.approx((3.0, 4.0, 2.0), abs=0.02) and fix.vel_mps == (2.0, 1.0, 0.5)
    assert still.vel_mps is None
    handle(msg(0, round(lat * 1e7), [0.0] * 3))
    handle(msg(0, round(lat * 1e7), [0.0] * 3))
    handle(msg(1, 95 * 10**7, [0.0] * 3))
    assert len(link.port.fixes) == 2 and edge.refused == 3
    assert link.texts == ["FOLLOW_TARGET ignored: no position (est_capabilities bit 0 clear)",
                          f"FOLLOW_TARGET ignored: lat {95 * 10**7} / lon {round(lon * 1e7)} out of range"]


def test_px4s_mode_numbers_for_orbit_and_follow_me():
    """POSCTL.ORBIT is main 3 sub 1 (custom_mode 0x01030000) with base_mode 89, AUTO.FOLLOW_TARGET main 4 sub 8;
    DO_SET_MODE 3/1 starts an orbit with PX4's defaults and 4/8 follow-me."""
    from fsw.mavlink import modes
    assert modes.custom_mode(modes.ORBIT_ROW.main, modes.ORBIT_ROW.sub) == (3 << 16) | (1 << 24)
    assert (modes.FOLLOW_ROW.main, modes.FOLLOW_ROW.sub) == (4, 8) and modes.BASE_MODE_ORBIT == 89
    assert modes.SET_MODE_COMMANDS[(3, 1)] == "orbit" and modes.SET_MODE_COMMANDS[(4, 8)] == "follow"
