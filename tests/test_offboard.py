"""Offboard control (PX4 main mode 6): the edge's decoding, the latch and the law, and the flight software in the
loop with a pymavlink ground station in simulated time.

The decoding tests feed SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT and SET_ATTITUDE_TARGET messages built by
pymavlink to :class:`fsw.mavlink.offboard.OffboardInput` on a stand-in link. The in-loop tests fly
mission_single (operator script dropped) through :class:`harness.Flight` with :class:`gcs.Gcs`, on ports of
this module's own, 18740 (the ground station) and 18780 (the vehicle), used by no other test file, so it may
run beside any of them.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hil_tests"))

from fsw.guidance.offboard import offboard_velocity  # noqa: E402
from fsw.interface import OffboardSetpoint  # noqa: E402
from fsw.mavlink.geo import GeoOrigin, enu_to_lla  # noqa: E402
from fsw.mavlink.offboard import OffboardInput  # noqa: E402
from fsw.mode.offboard import OffboardLatch  # noqa: E402
from fsw.params import ParamError, ParamStore  # noqa: E402
from gcs import Gcs  # noqa: E402
from harness import Flight  # noqa: E402
from simhost.fleet import MavlinkOptions  # noqa: E402

ORIGIN = (47.397742, 8.545594, 488.0)
GCS_PORT, VEHICLE_PORT = 18740, 18780
TICK_S = 0.01
ACCEPTED, DENIED = 0, 2
LOCAL_NED, BODY_NED, LOCAL_OFFSET_NED = 1, 8, 7
# MAVSDK's masks (offboard_impl.cpp): position + yaw, velocity + yaw, body velocity + yaw rate
POS_YAW = 8 | 16 | 32 | 64 | 128 | 256 | 2048
VEL_YAW = 1 | 2 | 4 | 64 | 128 | 256 | 2048
VEL_YAWRATE = 1 | 2 | 4 | 64 | 128 | 256 | 1024
MAV = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)


# ---- the edge: decoding ---------------------------------------------------------------------------------
class _Port:
    def __init__(self, attitude_control: bool = False) -> None:
        self.attitude_control = attitude_control
        self.setpoints: list[OffboardSetpoint] = []

    def offboard_setpoint(self, sp: OffboardSetpoint) -> None:
        self.setpoints.append(sp)


class _Link:
    """What OffboardInput uses of a Link: the port, the time, STATUSTEXTs, the origin and the parameters."""

    def __init__(self, attitude_control: bool = False) -> None:
        self.port = _Port(attitude_control)
        self.now_s = 0.0
        self.origin = GeoOrigin(*ORIGIN)
        self.sent: list[tuple[int, str]] = []
        self.params = ParamStore()

    def text(self, severity: int, text: str) -> None:
        self.sent.append((severity, text))

    def param(self, name: str, default: float) -> float:
        return self.params[name]


def _local(frame: int, mask: int, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, ax=0.0, ay=0.0, az=0.0,
           yaw=0.0, yaw_rate=0.0):
    return MAV.set_position_target_local_ned_encode(0, 1, 1, frame, mask, x, y, z, vx, vy, vz, ax, ay, az, yaw,
                                                    yaw_rate)


def _feed(msg, attitude_control: bool = False) -> tuple[list[OffboardSetpoint], list[str]]:
    link = _Link(attitude_control)
    decoder = OffboardInput(link)
    decoder.handlers()[msg.get_type()](msg)
    return link.port.setpoints, [t for _, t in link.sent]


def test_type_mask_keeps_what_it_does_not_ignore_in_enu():
    """MAVSDK's position mask gives a position (NED 3 N, 4 E, 6 up -> ENU (4, 3, 6)) and a yaw (90° from north,
    clockwise -> 0 rad, east) and nothing else; its velocity mask only a velocity; x alone ignored leaves ENU y
    unset; the body mask a forward-left-up vector and a yaw rate turning right (-0.5 rad/s ENU)."""
    (sp,), _ = _feed(_local(LOCAL_NED, POS_YAW, x=3.0, y=4.0, z=-6.0, vx=9.0, yaw=math.pi / 2))
    assert sp.frame == "local" and sp.pos_m == (4.0, 3.0, 6.0) and sp.vel_mps is None and sp.acc_mps2 is None
    assert sp.yaw_rad == pytest.approx(0.0) and sp.yaw_rate_rps is None
    (sp,), _ = _feed(_local(LOCAL_NED, VEL_YAW, x=5.0, vx=1.0, vy=-2.0, vz=0.5))
    assert sp.pos_m is None and sp.vel_mps == (-2.0, 1.0, -0.5) and sp.yaw_rad == pytest.approx(math.pi / 2)
    (sp,), _ = _feed(_local(LOCAL_NED, 1 | 8 | 16 | 32 | 64 | 128 | 256 | 1024 | 2048, x=1.0, y=2.0, z=-3.0))
    assert sp.pos_m == (2.0, None, 3.0)
    (sp,), _ = _feed(_local(BODY_NED, VEL_YAWRATE, vx=2.0, vy=1.0, vz=-0.5, yaw_rate=0.5))
    assert sp.frame == "body" and sp.vel_mps == (2.0, -1.0, 0.5) and sp.yaw_rad is None
    assert sp.yaw_rate_rps == pytest.approx(-0.5)
    (sp,), _ = _feed(_local(LOCAL_NED, 1 | 2 | 4 | 8 | 16 | 32 | 1024 | 2048, ax=1.0, ay=0.0, az=0.0))
    assert sp.acc_mps2 == (0.0, 1.0, 0.0) and sp.pos_m is None and sp.vel_mps is None


def test_global_int_targets_become_enu_points():
    """SET_POSITION_TARGET_GLOBAL_INT 20 m north and 10 m east of home, 7 m above it (relative frame 6) and the
    same point AMSL (frame 5) both land within 1 cm of ENU (10, 20, 7)."""
    lat, lon, _ = enu_to_lla(GeoOrigin(*ORIGIN), 10.0, 20.0, 0.0)
    for frame, alt in ((6, 7.0), (5, ORIGIN[2] + 7.0)):
        msg = MAV.set_position_target_global_int_encode(0, 1, 1, frame, POS_YAW, round(lat * 1e7), round(lon * 1e7),
                                                        alt, 0, 0, 0, 0, 0, 0, 0.0, 0.0)
        (sp,), texts = _feed(msg)
        assert texts == [] and np.allclose(sp.pos_m, (10.0, 20.0, 7.0), atol=0.01)


def test_bad_input_is_ignored_with_a_statustext_naming_why():
    """NaN in a used field, an unknown frame, the force bit, a speed beyond 50 m/s, a mask ignoring everything and
    a thrust above 1 are each dropped (no set-point) with a STATUSTEXT naming the message and the reason; NaN in
    an ignored field is fine; the same mistake repeated within a simulated second is reported once."""
    cases = [(_local(LOCAL_NED, POS_YAW, x=math.nan), "position x is not finite"),
             (_local(12, POS_YAW), "coordinate_frame 12"),
             (_local(LOCAL_NED, VEL_YAW | 512), "force"),
             (_local(LOCAL_NED, VEL_YAW, vx=80.0), "beyond"),
             (_local(LOCAL_NED, 0xFFF & ~512), "nothing to fly"),
             (MAV.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 1.5), "thrust 1.5")]
    for msg, why in cases:
        setpoints, texts = _feed(msg, attitude_control=True)
        assert setpoints == [] and len(texts) == 1 and why in texts[0] and msg.get_type() in texts[0], texts
    (sp,), texts = _feed(_local(LOCAL_NED, VEL_YAW, x=math.nan, vx=1.0))
    assert texts == [] and sp.vel_mps == (0.0, 1.0, 0.0)
    link = _Link()
    decoder = OffboardInput(link)
    for k in range(25):         # a 20 Hz stream of the same mistake for 1.25 s: two reports
        link.now_s = k * 0.05
        decoder.handlers()["SET_POSITION_TARGET_LOCAL_NED"](_local(3, POS_YAW))
    assert len(link.sent) == 2 and link.port.setpoints == []


def test_attitude_target_is_refused_on_the_point_mass_and_converted_on_the_quad():
    """SET_ATTITUDE_TARGET (MAVSDK's mask 7: attitude and thrust) on the point mass: ignored, the STATUSTEXT says
    it has no attitude; on the quad a 10° roll right (NED/FRD) is the ENU/FLU attitude rolled 10° about the
    forward axis, thrust kept; a tilt beyond MPC_TILTMAX_AIR is refused."""
    half = math.radians(10.0) / 2
    q_ned = [math.cos(half), math.sin(half), 0.0, 0.0]      # roll 10° right, facing north
    msg = MAV.set_attitude_target_encode(0, 1, 1, 7, q_ned, 0, 0, 0, 0.55)
    setpoints, texts = _feed(msg, attitude_control=False)
    assert setpoints == [] and "point mass" in texts[0]
    (sp,), texts = _feed(msg, attitude_control=True)
    assert texts == [] and sp.thrust == pytest.approx(0.55)
    w, x, y, z = sp.attitude_q
    body_up_enu = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
    # facing north, rolled right: the thrust axis leans east by 10°
    assert body_up_enu == pytest.approx((math.sin(math.radians(10.0)), 0.0, math.cos(math.radians(10.0))), abs=1e-6)
    steep = [math.cos(math.radians(30.0)), math.sin(math.radians(30.0)), 0.0, 0.0]   # 60° roll
    setpoints, texts = _feed(MAV.set_attitude_target_encode(0, 1, 1, 7, steep, 0, 0, 0, 0.5), True)
    assert setpoints == [] and "MPC_TILTMAX_AIR" in texts[0]


# ---- the latch and the law ------------------------------------------------------------------------------
def test_body_frame_vectors_turn_with_the_heading_on_arrival():
    """A body velocity forward 2 m/s, left 1 m/s: facing north (ENU heading π/2) it is ENU (-1, 2, 0); facing
    east (0) it is (2, 1, 0). A body offset position 3 m forward of (10, 0, 5) facing east is (13, 0, 5); a local
    offset adds to where the vehicle is."""
    for heading, expect in ((math.pi / 2, (-1.0, 2.0, 0.0)), (0.0, (2.0, 1.0, 0.0))):
        latch = OffboardLatch()
        latch.receive(1.0, OffboardSetpoint(frame="body", vel_mps=(2.0, 1.0, 0.0)), None, heading)
        assert latch.setpoint.frame == "local" and latch.setpoint.vel_mps == pytest.approx(expect)
        assert latch.last_rx_s == 1.0
    latch = OffboardLatch()
    latch.receive(0.0, OffboardSetpoint(frame="body_offset", pos_m=(3.0, 0.0, 0.0)), np.array([10.0, 0.0, 5.0]), 0.0)
    assert latch.setpoint.pos_m == pytest.approx((13.0, 0.0, 5.0))
    latch.receive(0.0, OffboardSetpoint(frame="local_offset", pos_m=(0.0, None, -1.0)), np.array([1.0, 2.0, 5.0]), 0.0)
    assert latch.setpoint.pos_m == (1.0, None, 4.0)


def test_availability_is_a_set_point_within_com_of_loss_t_and_loss_is_silence_beyond_it():
    """PX4's OffboardChecks: available while the latest set-point is at most COM_OF_LOSS_T old; an engaged
    latch is lost one tick after that, not before."""
    latch = OffboardLatch()
    assert not latch.available(0.0, 1.0)
    latch.receive(2.0, OffboardSetpoint(vel_mps=(0.0, 0.0, 0.0)), None, 0.0)
    assert latch.available(3.0, 1.0) and not latch.available(3.0 + TICK_S, 1.0)
    latch.engage(0.0)
    assert not latch.lost(3.0, 1.0) and latch.lost(3.0 + TICK_S, 1.0)


def test_the_law_combines_position_velocity_and_acceleration_per_axis():
    """Position only: MPC_XY_P / MPC_Z_P times the error; a velocity adds as feed-forward; an axis with nothing
    commanded is held at zero; an acceleration alone leads the current velocity by a / K_p; the horizontal
    part is limited to MPC_XY_VEL_MAX."""
    p = ParamStore()
    kxy, kz = p["MPC_XY_P"], p["MPC_Z_P"]
    pos, vel = np.array([0.0, 0.0, 5.0]), np.array([0.5, 0.0, 0.0])
    v = offboard_velocity(OffboardSetpoint(pos_m=(2.0, None, 6.0), vel_mps=(None, 1.0, None)), pos, vel, p)
    assert v == pytest.approx((kxy * 2.0, 1.0, kz * 1.0))
    v = offboard_velocity(OffboardSetpoint(acc_mps2=(1.0, None, None)), pos, vel, p)
    assert v == pytest.approx((0.5 + 1.0 / kxy, 0.0, 0.0))
    v = offboard_velocity(OffboardSetpoint(vel_mps=(30.0, 40.0, 0.0)), pos, vel, p)
    assert np.hypot(v[0], v[1]) == pytest.approx(p["MPC_XY_VEL_MAX"])


def test_com_obl_rc_act_accepts_only_the_actions_flown_here():
    """COM_OBL_RC_ACT takes PX4's 0 Position, 1 Altitude, 2 Manual (the sticks, tests/test_manual_control.py),
    3 Return, 4 Land, 5 Hold, 6 Terminate, PX4's default 0; 7 Disarm is refused by the table and the value
    stays."""
    p = ParamStore()
    assert p["COM_OBL_RC_ACT"] == 0
    for value in (0, 1, 2, 3, 4, 6, 5):
        p.set("COM_OBL_RC_ACT", value)
    for value in (7, -1):
        with pytest.raises(ParamError):
            p.set("COM_OBL_RC_ACT", value)
    assert p["COM_OBL_RC_ACT"] == 5


# ---- in the loop ----------------------------------------------------------------------------------------
class _Stream:
    """A ground station's offboard stream: ``message()`` builds the next set-point; sent every 0.05 s of
    simulated time (MAVSDK's 20 Hz) while ``on``; ``last_sent_s`` is when the latest went."""

    def __init__(self, flight: Flight, gcs: Gcs) -> None:
        self.flight, self.gcs = flight, gcs
        self.message = None
        self.on = False
        self.last_sent_s: float | None = None
        flight.on_step.append(self._tick)

    def _tick(self) -> None:
        t = self.flight.t_s
        if self.on and self.message is not None and (self.last_sent_s is None or t - self.last_sent_s >= 0.05 - 1e-9):
            self.gcs.send(self.message())
            self.last_sent_s = t


def _mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24


def _pos(flight: Flight) -> np.ndarray:
    return np.asarray(flight.runner.telemetry[0].nav_pos_m, float)


def _vel(flight: Flight) -> np.ndarray:
    return np.asarray(flight.runner.telemetry[0].nav_vel_mps, float)


@pytest.fixture
def loop(request):
    params = getattr(request, "param", None)
    flight = Flight("scenarios/mission_single.toml", operator=False, params=params,
                    mavlink=MavlinkOptions(ORIGIN, gcs_port_base=GCS_PORT, bind_port_base=VEHICLE_PORT))
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    stream = _Stream(flight, gcs)
    yield flight, gcs, stream
    gcs.close()
    flight.close()


def _armed(flight: Flight, gcs: Gcs) -> None:
    gcs.await_message("HOME_POSITION", within_s=3)
    assert gcs.command(400, 1).result == ACCEPTED
    flight.await_state("ARMED", within_s=1)


def test_offboard_switch_in_flight_and_loss_failsafe(loop):
    """Armed on the ground: DO_SET_MODE 6 is DENIED with PX4's "Switching to Offboard is currently not available"
    while no set-point streams, and SET_ATTITUDE_TARGET is refused on the point mass. With position set-points
    streaming it is ACCEPTED; HEARTBEAT shows main mode 6; the vehicle climbs to 6 m (within 0.3 m), then a
    BODY_NED forward velocity facing east (the last yaw set-point) flies east at 1 m/s (±0.15). The stream
    stops: the loss failsafe fires after more than COM_OF_LOSS_T and within COM_OF_LOSS_T + one tick of the
    last set-point's arrival, says "Failsafe activated", and holds (AUTO.LOITER) where the vehicle was."""
    flight, gcs, stream = loop
    _armed(flight, gcs)
    ack = gcs.set_mode(6, 0)
    assert ack.result == DENIED and flight.state() == "ARMED"
    texts = gcs.texts()
    # PX4's words fill the first STATUSTEXT (50 characters a message); fsil's reason follows in the next
    assert any(t.startswith("Switching to Offboard is currently not available") for t in texts), texts
    assert "no offboard set-point in the last 1 s (COM_OF_LOSS_T)" in "".join(texts)
    gcs.send(MAV.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5))
    first = gcs.await_message("STATUSTEXT", within_s=0.1, where=lambda m: m.text.startswith("SET_ATTITUDE_TARGET"))
    assert "point mass" in first.text + "".join(gcs.texts()) and flight.state() == "ARMED"

    stream.message = lambda: _local(LOCAL_NED, POS_YAW, z=-6.0, yaw=math.pi / 2)     # 6 m up, facing east
    stream.on = True
    flight.await_time(flight.t_s + 0.2)
    assert gcs.set_mode(6, 0).result == ACCEPTED
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (6, 0), fresh=True)
    flight.await_until("6 m up", lambda: True if np.linalg.norm(_pos(flight) - (0, 0, 6)) < 0.3 else None, 15.0)
    assert flight.state() == "CRUISE"       # TAKEOFF handed on once airborne

    stream.message = lambda: _local(BODY_NED, VEL_YAWRATE, vx=1.0)
    flight.await_until("east at 1 m/s", lambda: True if np.linalg.norm(_vel(flight) - (1, 0, 0)) < 0.15 else None, 6.0)
    flight.await_time(flight.t_s + 1.0)
    assert np.linalg.norm(_vel(flight) - (1.0, 0.0, 0.0)) < 0.15

    stream.on = False
    sent_s = stream.last_sent_s
    loss = flight.await_event("offboard_loss", within_s=2.0)
    received_s = sent_s      # flight.t_s is the next tick's time: the vehicle read it on that tick
    loss_t = ParamStore()["COM_OF_LOSS_T"]       # PX4's default, 1 s
    assert loss_t < loss.t_s - received_s <= loss_t + TICK_S + 1e-9
    assert loss.data["action"] == "Hold" and loss_t < loss.data["silence_s"] <= loss_t + TICK_S + 1e-9
    gcs.await_message("STATUSTEXT", within_s=0.5, where=lambda m: m.text.startswith("Failsafe activated"))
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (4, 3), fresh=True)
    held = _pos(flight)
    flight.await_time(flight.t_s + 3.0)
    assert flight.state() == "CRUISE" and flight.runner.telemetry[0].holding
    assert np.linalg.norm(_pos(flight) - held) < 1.0


LOSS_ACTIONS = {3: ("Return", "RETURN_TO_HOME", (4, 5)), 4: ("Land", "LAND", (4, 6)),
                6: ("Terminate", "SAFE_MODE", (4, 6))}


@pytest.mark.parametrize("loop", [{"COM_OBL_RC_ACT": a, "COM_OF_LOSS_T": 0.5} for a in LOSS_ACTIONS], indirect=True,
                         ids=[name for name, _, _ in LOSS_ACTIONS.values()])
def test_offboard_loss_carries_out_com_obl_rc_act(loop):
    """With COM_OF_LOSS_T = 0.5 s, losing the stream in flight carries out COM_OBL_RC_ACT more than 0.5 s and
    within 0.5 s + one tick after the last set-point arrived: 3 Return -> RETURN_TO_HOME (AUTO.RTL 4.5), 4 Land
    -> LAND (AUTO.LAND 4.6), 6 Terminate -> motors cut, SAFE_MODE (AUTO.LAND 4.6)."""
    flight, gcs, stream = loop
    action, state, mode = LOSS_ACTIONS[int(flight.case.params["COM_OBL_RC_ACT"])]
    _armed(flight, gcs)
    stream.message = lambda: _local(LOCAL_NED, POS_YAW, x=6.0, z=-5.0)     # away from home: a return has a way
    stream.on = True
    flight.await_time(flight.t_s + 0.2)
    assert gcs.set_mode(6, 0).result == ACCEPTED
    flight.await_until("6 m north, 5 m up", lambda: True if np.linalg.norm(_pos(flight) - (0, 6, 5)) < 0.3 else None,
                       15.0)
    stream.on = False
    loss = flight.await_event("offboard_loss", within_s=1.0)
    assert loss.data["action"] == action and 0.5 < loss.t_s - stream.last_sent_s <= 0.5 + TICK_S + 1e-9
    flight.await_state(state, within_s=0.1)
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == mode, fresh=True)
    assert not flight.runner.telemetry[0].offboard


@pytest.mark.parametrize("loop", [{"GF_MAX_HOR_DIST": 8.0}], indirect=True)
def test_a_geofence_breach_in_offboard_ends_it_in_the_fence_recovery(loop):
    """Flown north at 3 m/s in offboard past GF_MAX_HOR_DIST = 8 m, the geofence limit (FDIR) fires and its
    recovery returns the vehicle home: RETURN_TO_HOME, offboard over, HEARTBEAT AUTO.RTL (4.5) although the
    set-points keep streaming."""
    flight, gcs, stream = loop
    _armed(flight, gcs)
    stream.message = lambda: _local(LOCAL_NED, POS_YAW, z=-5.0)
    stream.on = True
    flight.await_time(flight.t_s + 0.2)
    assert gcs.set_mode(6, 0).result == ACCEPTED
    flight.await_until("5 m up", lambda: True if _pos(flight)[2] > 4.7 else None, 15.0)
    stream.message = lambda: _local(LOCAL_NED, VEL_YAW, vx=3.0, vz=0.0)
    fault = flight.assert_fault(fault_id="LIMIT_GEOFENCE", within_s=10.0)
    assert fault["fault_id"] == "LIMIT_GEOFENCE"
    flight.await_state("RETURN_TO_HOME", within_s=1.0)
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == (4, 5), fresh=True)
    assert not flight.runner.telemetry[0].offboard and stream.on

