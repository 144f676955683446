"""Manual control (PX4's POSCTL, main mode 3, and ALTCTL, main mode 2): the edge's MANUAL_CONTROL decoding, the
stick laws, and the flight software in the loop with a pymavlink ground station in simulated time.

The decoding tests feed MANUAL_CONTROL messages built by pymavlink to :class:`fsw.mavlink.manual.ManualInput` on a
stand-in link; the law tests call :func:`fsw.guidance.manual.manual_velocity` on a latch. The in-loop tests fly
mission_single (operator script dropped) through :class:`harness.Flight` with :class:`gcs.Gcs` on this module's
own ports, 19241 (the ground station) and 19281 (the vehicle), used by no other test file.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hil_tests"))

from fsw.guidance.manual import manual_velocity  # noqa: E402
from fsw.interface import ManualSticks  # noqa: E402
from fsw.mavlink.manual import ManualInput  # noqa: E402
from fsw.mode.manual import ALTCTL, POSCTL, ManualLatch, expo_deadzone  # noqa: E402
from fsw.params import ParamError, ParamStore  # noqa: E402
from gcs import Gcs  # noqa: E402
from harness import Flight  # noqa: E402
from simhost.fleet import MavlinkOptions  # noqa: E402

ORIGIN = (47.397742, 8.545594, 488.0)
GCS_PORT, VEHICLE_PORT = 19241, 19281
TICK_S = 0.01
ACCEPTED, DENIED = 0, 2
MAV = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
NORTH = math.pi / 2          # ENU heading of a vehicle facing north


# ---- the edge -------------------------------------------------------------------------------------------
class _Port:
    def __init__(self) -> None:
        self.sticks: list[ManualSticks] = []

    def manual_control(self, sticks: ManualSticks) -> None:
        self.sticks.append(sticks)


class _Link:
    def __init__(self) -> None:
        self.port = _Port()
        self.now_s = 0.0
        self.system_id = 1
        self.sent: list[tuple[int, str]] = []

    def text(self, severity: int, text: str) -> None:
        self.sent.append((severity, text))


def _feed(x: int, y: int, z: int, r: int, target: int = 1) -> _Link:
    link = _Link()
    ManualInput(link).handlers()["MANUAL_CONTROL"](MAV.manual_control_encode(target, x, y, z, r, 0))
    return link


def test_manual_control_decodes_px4s_convention():
    """MAVSDK's set_manual_control_input(x, y, z, r) sends each times 1000, z in 0..1000: PX4 reads x as the
    pitch stick, y roll, r yaw (each /1000) and z/1000·2 − 1 as throttle, so z 500 is the centre, 1000 full up
    and 0 full down; INT16_MAX centres an axis."""
    link = _feed(1000, -500, 500, 250)
    assert link.port.sticks == [ManualSticks(pitch=1.0, roll=-0.5, throttle=0.0, yaw=0.25)]
    assert _feed(0, 0, 1000, 0).port.sticks[0].throttle == 1.0
    assert _feed(0, 0, 0, 0).port.sticks[0].throttle == -1.0
    assert _feed(32767, 0, 32767, 0).port.sticks[0] == ManualSticks()


def test_manual_control_refuses_bad_axes_and_other_targets():
    """An axis beyond ±1000 or a throttle above 1000 changes nothing and says why in a WARNING STATUSTEXT; a
    message for another system is not this vehicle's and is dropped silently."""
    link = _feed(1500, 0, 500, 0)
    assert link.port.sticks == [] and link.sent == [(4, "MANUAL_CONTROL ignored: x = 1500 outside -1000..1000")]
    link = _feed(0, 0, 1200, 0)
    assert link.port.sticks == [] and "z = 1200 above 1000" in link.sent[0][1]
    link = _feed(0, 0, 500, 0, target=7)
    assert link.port.sticks == [] and link.sent == []


# ---- the laws -------------------------------------------------------------------------------------------
def _latch(mode: str = POSCTL, heading: float = NORTH, **sticks) -> ManualLatch:
    latch = ManualLatch()
    latch.receive(0.0, ManualSticks(**sticks))
    latch.engage(mode, heading)
    return latch


def test_stick_deadzone_and_expo_are_px4s():
    """PX4's expo_deadzone: inside MPC_HOLD_DZ (0.1) the stick is centred; full stick is exactly 1; between, the
    deadzone is removed and the expo curve (1 − e)·x + e·x³ applied (e 0.6: a half stick gives 0.296)."""
    assert expo_deadzone(0.09, 0.6, 0.1) == 0.0 and expo_deadzone(-0.1, 0.6, 0.1) == 0.0
    assert expo_deadzone(1.0, 0.6, 0.1) == 1.0 and expo_deadzone(-1.0, 0.6, 0.1) == -1.0
    x = (0.5 - 0.1) / 0.9
    assert expo_deadzone(0.5, 0.6, 0.1) == pytest.approx(0.4 * x + 0.6 * x ** 3)


def test_full_stick_is_mpc_vel_manual_along_the_heading_and_climb_limits():
    """Facing north in POSCTL: full pitch forward commands MPC_VEL_MANUAL (10 m/s) north, full roll right 10 m/s
    east, both together 10 m/s (the stick vector's norm is limited to 1); full throttle climbs at
    MPC_Z_VEL_MAX_UP (3 m/s) and zero throttle descends at MPC_Z_VEL_MAX_DN (1.5 m/s); facing east, forward is
    east."""
    p = ParamStore()
    here, still = np.array([0.0, 0.0, 10.0]), np.zeros(3)
    assert manual_velocity(_latch(pitch=1.0), here, still, p) == pytest.approx((0.0, 10.0, 0.0))
    assert manual_velocity(_latch(roll=1.0), here, still, p) == pytest.approx((10.0, 0.0, 0.0))
    both = manual_velocity(_latch(pitch=1.0, roll=1.0), here, still, p)
    assert np.linalg.norm(both[:2]) == pytest.approx(p["MPC_VEL_MANUAL"])
    assert manual_velocity(_latch(throttle=1.0), here, still, p)[2] == pytest.approx(p["MPC_Z_VEL_MAX_UP"])
    assert manual_velocity(_latch(throttle=-1.0), here, still, p)[2] == pytest.approx(-p["MPC_Z_VEL_MAX_DN"])
    assert manual_velocity(_latch(heading=0.0, pitch=1.0), here, still, p) == pytest.approx((10.0, 0.0, 0.0))


def test_sticks_in_the_deadzone_brake_then_hold_position_and_altitude():
    """Sticks within MPC_HOLD_DZ while the vehicle still moves at 2 m/s: zero velocity (brake), no lock yet;
    once slower than 0.3 m/s the position and altitude of that moment are locked, and a vehicle 1 m east and
    0.5 m below them is pulled back at MPC_XY_P and MPC_Z_P. In ALTCTL no horizontal position is held."""
    p = ParamStore()
    latch = _latch(pitch=0.05, roll=-0.05, throttle=0.08)
    moving = manual_velocity(latch, np.array([0.0, 0.0, 10.0]), np.array([2.0, 0.0, 0.0]), p)
    assert moving == pytest.approx((0.0, 0.0, 0.0)) and latch.hold_m[0] is None
    manual_velocity(latch, np.array([0.5, 0.0, 10.0]), np.array([0.1, 0.0, 0.0]), p)
    assert latch.hold_m == [0.5, 0.0, 10.0]
    pulled = manual_velocity(latch, np.array([1.5, 0.0, 9.5]), np.zeros(3), p)
    assert pulled == pytest.approx((-p["MPC_XY_P"] * 1.0, 0.0, p["MPC_Z_P"] * 0.5))
    alt = _latch(ALTCTL, throttle=0.0)
    manual_velocity(alt, np.array([0.5, 0.0, 10.0]), np.zeros(3), p)
    assert manual_velocity(alt, np.array([3.0, 0.0, 10.0]), np.zeros(3), p) == pytest.approx((0.0, 0.0, 0.0))


def test_yaw_stick_turns_the_heading_at_mpc_man_y_max():
    """Full yaw stick right (clockwise) for 1 s at 100 Hz turns the heading 150° (MPC_MAN_Y_MAX) clockwise:
    from north (ENU 90°) to ENU −60°; forward then points there."""
    p = ParamStore()
    latch = _latch(yaw=1.0)
    for _ in range(100):
        latch.advance_heading(TICK_S, p)
    assert math.degrees(latch.heading_rad) == pytest.approx(90.0 - 150.0)
    latch.receive(1.0, ManualSticks(pitch=1.0))
    v = manual_velocity(latch, np.zeros(3), np.zeros(3), p)
    assert math.degrees(math.atan2(v[1], v[0])) == pytest.approx(-60.0)


def test_rc_loss_parameters_are_px4s():
    """COM_RC_LOSS_T 0.5 s and NAV_RCL_ACT 2 (Return) by default, PX4's; NAV_RCL_ACT takes 1 Hold, 2 Return,
    3 Land, 5 Terminate and refuses 6 Disarm and 4 (no such action); COM_OBL_RC_ACT now takes PX4's pilot
    modes 0-2 (default 0, Position) and still refuses 7 Disarm."""
    p = ParamStore()
    assert (p["COM_RC_LOSS_T"], p["NAV_RCL_ACT"], p["COM_OBL_RC_ACT"]) == (0.5, 2, 0)
    for value in (1, 3, 5, 2):
        p.set("NAV_RCL_ACT", value)
    for value in (4, 6, 0):
        with pytest.raises(ParamError):
            p.set("NAV_RCL_ACT", value)
    for value in (1, 2, 0):
        p.set("COM_OBL_RC_ACT", value)
    with pytest.raises(ParamError):
        p.set("COM_OBL_RC_ACT", 7)
    assert p["NAV_RCL_ACT"] == 2


# ---- in the loop ----------------------------------------------------------------------------------------
class _Sticks:
    """A ground station's stick stream at 20 Hz of simulated time while ``on``; ``last_sent_s``."""

    def __init__(self, flight: Flight, gcs: Gcs) -> None:
        self.flight, self.gcs = flight, gcs
        self.xyzr = (0, 0, 500, 0)
        self.on = False
        self.last_sent_s: float | None = None
        flight.on_step.append(self._tick)

    def _tick(self) -> None:
        t = self.flight.t_s
        if self.on and (self.last_sent_s is None or t - self.last_sent_s >= 0.05 - 1e-9):
            self.gcs.send(MAV.manual_control_encode(1, *self.xyzr, 0))
            self.last_sent_s = t


def _mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24


def _pos(flight: Flight) -> np.ndarray:
    return np.asarray(flight.runner.telemetry[0].nav_pos_m, float)


def _vel(flight: Flight) -> np.ndarray:
    return np.asarray(flight.runner.telemetry[0].nav_vel_mps, float)


@pytest.mark.campaign
def test_the_6dof_quad_turns_and_flies_on_the_sticks():
    """The 6-DOF quad (mission_6dof) in POSCTL: full yaw stick right for 1 s turns its estimated heading clockwise
    by 120-150° (MPC_MAN_Y_MAX 150°/s, the expo's and the attitude loop's lag below it); full pitch then flies
    along the new heading (within 10°) at 0.8 MPC_VEL_MANUAL or more; centred sticks hold within 0.5 m; in ALTCTL
    full roll flies right of the heading. (Before the module's flight: it binds the same ports.)"""
    from fsw import quaternion as quat
    flight = Flight("scenarios/mission_6dof.toml", operator=False,
                    mavlink=MavlinkOptions(ORIGIN, gcs_port_base=GCS_PORT, bind_port_base=VEHICLE_PORT))
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    sticks = _Sticks(flight, gcs)
    try:
        heading = lambda: quat.to_euler_enu(flight.runner.telemetry[0].attitude_q)[2]
        gcs.await_message("HOME_POSITION", within_s=5)
        assert gcs.command(400, 1).result == ACCEPTED and gcs.command(22, *[math.nan] * 7).result == ACCEPTED
        flight.await_until("at the takeoff altitude", lambda: True if flight.state() == "CRUISE" else None, 15.0)
        sticks.on = True
        flight.await_time(flight.t_s + 0.2)
        assert gcs.set_mode(3, 0).result == ACCEPTED
        start = heading()
        sticks.xyzr = (0, 0, 500, 1000)
        flight.await_time(flight.t_s + 1.0)
        turned = math.degrees(math.remainder(start - heading(), 2 * math.pi))
        assert 120.0 < turned < 150.0
        sticks.xyzr = (1000, 0, 500, 0)
        flight.await_time(flight.t_s + 3.0)
        v = _vel(flight)
        assert np.hypot(v[0], v[1]) > 0.8 * ParamStore()["MPC_VEL_MANUAL"]
        assert abs(math.degrees(math.remainder(math.atan2(v[1], v[0]) - heading(), 2 * math.pi))) < 10.0
        sticks.xyzr = (0, 0, 500, 0)
        flight.await_until("stopped", lambda: True if np.linalg.norm(_vel(flight)) < 0.2 else None, 8.0)
        flight.await_time(flight.t_s + 1.0)
        held = _pos(flight)
        flight.await_time(flight.t_s + 3.0)
        assert np.linalg.norm(_pos(flight) - held) < 0.5
        assert gcs.set_mode(2, 0).result == ACCEPTED
        sticks.xyzr = (0, 1000, 500, 0)
        flight.await_time(flight.t_s + 3.0)
        v = _vel(flight)
        right = heading() - math.pi / 2
        assert abs(math.degrees(math.remainder(math.atan2(v[1], v[0]) - right, 2 * math.pi))) < 10.0
        assert flight.runner.telemetry[0].manual_mode == ALTCTL and flight.state() == "CRUISE"
    finally:
        gcs.close()
        flight.close()


@pytest.fixture(scope="module")
def flown():
    """One flight for the in-loop tests, in order: armed and taken off by MAVLink to MIS_TAKEOFF_ALT."""
    flight = Flight("scenarios/mission_single.toml", operator=False,
                    mavlink=MavlinkOptions(ORIGIN, gcs_port_base=GCS_PORT, bind_port_base=VEHICLE_PORT))
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    sticks = _Sticks(flight, gcs)
    gcs.await_message("HOME_POSITION", within_s=3)
    assert gcs.command(400, 1).result == ACCEPTED
    assert gcs.command(22, *[math.nan] * 7).result == ACCEPTED
    flight.await_until("at the takeoff altitude", lambda: True if flight.state() == "CRUISE" else None, 10.0)
    yield flight, gcs, sticks
    gcs.close()
    flight.close()


def test_posctl_needs_the_sticks_then_flies_them(flown):
    """Without sticks DO_SET_MODE 3 is DENIED with PX4's "Switching to Position is currently not available". With
    sticks streaming it is ACCEPTED: HEARTBEAT main mode 3 with PX4's POSCTL base_mode (89 + armed); full pitch
    forward flies north at MPC_VEL_MANUAL (±0.5 m/s); centred sticks brake and then hold the position within
    0.5 m for 3 s."""
    flight, gcs, sticks = flown
    gcs.texts()
    assert gcs.set_mode(3, 0).result == DENIED
    assert any(t.startswith("Switching to Position is currently not available") for t in gcs.texts())
    sticks.on = True
    flight.await_time(flight.t_s + 0.2)
    assert gcs.set_mode(3, 0).result == ACCEPTED
    hb = gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (3, 0), fresh=True)
    assert hb.base_mode == 89 | 128
    sticks.xyzr = (1000, 0, 500, 0)
    flight.await_time(flight.t_s + 3.0)
    assert np.linalg.norm(_vel(flight) - (0.0, ParamStore()["MPC_VEL_MANUAL"], 0.0)) < 0.5
    sticks.xyzr = (0, 0, 500, 0)
    flight.await_until("stopped", lambda: True if np.linalg.norm(_vel(flight)) < 0.2 else None, 5.0)
    flight.await_time(flight.t_s + 1.0)
    held = _pos(flight)
    flight.await_time(flight.t_s + 3.0)
    assert np.linalg.norm(_pos(flight) - held) < 0.5 and flight.state() == "CRUISE"


def test_manual_control_orbit_and_follow_me_end_one_another(flown):
    """From POSCTL, DO_SET_MODE 3/1 (PX4's default orbit) is ACCEPTED and ends manual control: HEARTBEAT
    POSCTL.ORBIT 3.1 with base_mode 89 + armed; 4/8 then ends the orbit (AUTO.FOLLOW_TARGET 4.8, base_mode 29 +
    armed); 3/0 ends follow-me and the sticks fly again (POSCTL 3.0, 89 + armed), still in CRUISE."""
    flight, gcs, sticks = flown
    tm = lambda: flight.runner.telemetry[0]
    assert tm().manual_mode == POSCTL
    assert gcs.set_mode(3, 1).result == ACCEPTED
    hb = gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (3, 1), fresh=True)
    assert hb.base_mode == 89 | 128 and tm().manual_mode == "" and tm().orbit is not None
    assert gcs.set_mode(4, 8).result == ACCEPTED
    hb = gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (4, 8), fresh=True)
    assert hb.base_mode == 29 | 128 and tm().follow and tm().orbit is None and tm().manual_mode == ""
    assert gcs.set_mode(3, 0).result == ACCEPTED
    hb = gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (3, 0), fresh=True)
    assert hb.base_mode == 89 | 128 and tm().manual_mode == POSCTL and not tm().follow and tm().orbit is None
    assert flight.state() == "CRUISE"


def test_offboard_loss_with_sticks_streaming_hands_over_to_position_control(flown):
    """COM_OBL_RC_ACT's default 0 (Position), PX4's: in offboard (which ends POSCTL) with the sticks still
    streaming, the set-points stop; past COM_OF_LOSS_T the vehicle says "Failsafe activated: Position" and flies
    the sticks in POSCTL (HEARTBEAT main mode 3), not a hold."""
    flight, gcs, sticks = flown
    hold_here = 0b0000_1101_1111_1000      # position only (LOCAL_NED), 6 m up over home
    offboard = lambda: MAV.set_position_target_local_ned_encode(0, 1, 1, 1, hold_here, 0.0, 0.0, -6.0, 0, 0, 0,
                                                                 0, 0, 0, 0, 0)
    for _ in range(4):
        gcs.send(offboard())
        flight.await_time(flight.t_s + 0.05)
    assert gcs.set_mode(6, 0).result == ACCEPTED
    assert flight.runner.telemetry[0].offboard and flight.runner.telemetry[0].manual_mode == ""
    loss = flight.await_event("offboard_loss", within_s=2.0)
    assert loss.data["action"] == "Position"
    gcs.await_message("STATUSTEXT", within_s=0.5, where=lambda m: m.text.startswith("Failsafe activated: Position"))
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (3, 0), fresh=True)
    assert flight.runner.telemetry[0].manual_mode == POSCTL and flight.state() == "CRUISE"


def test_altctl_climbs_on_the_throttle_and_rc_loss_returns(flown):
    """DO_SET_MODE 2 switches to ALTCTL (main mode 2, base_mode 81 + armed); full throttle climbs at
    MPC_Z_VEL_MAX_UP (±0.3 m/s). The sticks stop: after more than COM_RC_LOSS_T and within COM_RC_LOSS_T + one
    tick of the last one's arrival the vehicle says PX4's "Failsafe activated" and NAV_RCL_ACT (Return) takes
    it to RETURN_TO_HOME (AUTO.RTL 4.5), manual control over."""
    flight, gcs, sticks = flown
    assert gcs.set_mode(2, 0).result == ACCEPTED
    hb = gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (2, 0), fresh=True)
    assert hb.base_mode == 81 | 128
    sticks.xyzr = (0, 0, 1000, 0)
    flight.await_time(flight.t_s + 2.0)
    assert _vel(flight)[2] == pytest.approx(ParamStore()["MPC_Z_VEL_MAX_UP"], abs=0.3)
    sticks.xyzr = (0, 0, 500, 0)
    flight.await_time(flight.t_s + 1.0)
    sticks.on = False
    loss = flight.await_event("manual_loss", within_s=2.0)
    loss_t = ParamStore()["COM_RC_LOSS_T"]
    assert loss_t < loss.t_s - sticks.last_sent_s <= loss_t + TICK_S + 1e-9
    assert loss.data["action"] == "Return"
    gcs.await_message("STATUSTEXT", within_s=0.5, where=lambda m: m.text.startswith("Failsafe activated"))
    flight.await_state("RETURN_TO_HOME", within_s=0.1)
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (4, 5), fresh=True)
    assert flight.runner.telemetry[0].manual_mode == ""
