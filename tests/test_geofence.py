"""Geofence and rally points (issue 12 item 5): the fence geometry, the FENCE and RALLY mission types at the
MAVLink edge, GF_ACTION's rows in the recovery policy, the return's choice of a rally point (RTL_TYPE), and a
breach in offboard flight in the loop.

The protocol tests drive :class:`fsw.mavlink.endpoint.MavlinkEndpoint` with pymavlink-encoded messages over
loopback on ephemeral ports (test_mavlink_endpoint's FakePort and Client). The in-loop tests fly
mission_single (operator script dropped) through :class:`harness.Flight` with :class:`gcs.Gcs` on this
module's own ports, 19141 (the ground station) and 19181 (the vehicle).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "hil_tests"))

from fsw.fdir.fault import Fault  # noqa: E402
from fsw.fdir.geofence import GeofenceStore, fence_violation_m, signed_distance_m, zone_error  # noqa: E402
from fsw.fdir.recovery import ActionKind, RecoveryConfig, default_policy  # noqa: E402
from fsw.guidance.rally import choose_destination  # noqa: E402
from fsw.interface import FenceZone  # noqa: E402
from fsw.mavlink.endpoint import MavlinkEndpoint  # noqa: E402
from fsw.mavlink.geo import enu_to_lla  # noqa: E402
from fsw.params import ParamError, ParamStore  # noqa: E402
from gcs import Gcs  # noqa: E402
from harness import Flight  # noqa: E402
from simhost.fleet import MavlinkOptions  # noqa: E402
from test_mavlink_endpoint import ORIGIN, Client, FakePort, exchange, of_type  # noqa: E402

M = mavlink2
FENCE, RALLY, ALL = 1, 2, 255
GCS_PORT, VEHICLE_PORT = 19141, 19181
SQUARE = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0))


def poly(vertices, inclusion=True) -> FenceZone:
    return FenceZone("polygon", inclusion, vertices_m=tuple(vertices))


def circle(x, y, r, inclusion=True) -> FenceZone:
    return FenceZone("circle", inclusion, center_m=(x, y), radius_m=r)


# ---- geometry --------------------------------------------------------------------------------------------
def test_polygon_signed_distance_inside_outside_and_on_the_edge():
    """A 10 m square: its centre is 5 m inside (−5), a point 5 m east of it 5 m outside (+5), a point on an edge
    or a vertex 0 (counted inside: no breach), a point diagonal off a corner √2 m outside. A concave L-shape
    puts the point in its notch outside (+), and a point in its foot inside (−)."""
    sq = poly(SQUARE)
    assert signed_distance_m(sq, (5.0, 5.0)) == pytest.approx(-5.0)
    assert signed_distance_m(sq, (15.0, 5.0)) == pytest.approx(5.0)
    assert signed_distance_m(sq, (10.0, 5.0)) == pytest.approx(0.0)
    assert signed_distance_m(sq, (10.0, 10.0)) == pytest.approx(0.0)
    assert signed_distance_m(sq, (11.0, 11.0)) == pytest.approx(math.sqrt(2.0))
    assert fence_violation_m((sq,), (10.0, 5.0)) <= 0.0
    ell = poly(((0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)))
    assert signed_distance_m(ell, (7.0, 7.0)) == pytest.approx(3.0)     # in the notch: 3 m from (7, 4)
    assert signed_distance_m(ell, (8.0, 2.0)) == pytest.approx(-2.0)


def test_px4_rule_union_of_inclusions_minus_exclusions():
    """PX4's rule: with inclusion zones the point must be in one of them; inside any exclusion it breaks the
    fence. Two disjoint inclusion squares: inside either is no breach, the gap between them is; an exclusion
    circle of 2 m in the first square breaks it at its centre by 2 m; an exclusion alone (no inclusion) allows
    everywhere else; an empty fence is None (nothing checked)."""
    right = poly(tuple((x + 20.0, y) for x, y in SQUARE))
    zones = (poly(SQUARE), right, circle(5.0, 5.0, 2.0, inclusion=False))
    assert fence_violation_m(zones, (2.0, 2.0)) < 0.0 and fence_violation_m(zones, (25.0, 5.0)) < 0.0
    assert fence_violation_m(zones, (15.0, 5.0)) == pytest.approx(5.0)
    assert fence_violation_m(zones, (5.0, 5.0)) == pytest.approx(2.0)
    assert fence_violation_m((circle(0, 0, 3, inclusion=False),), (100.0, 0.0)) == pytest.approx(-97.0)
    assert fence_violation_m((circle(0, 0, 3),), (4.0, 0.0)) == pytest.approx(1.0)
    assert fence_violation_m((), (1e6, 0.0)) is None


@pytest.mark.parametrize("zone, why", [
    (poly(((0, 0), (1, 0))), "3 to 255 vertices"),
    (poly(((0, 0), (1, 1), (2, 2))), "no area"),
    (poly(((0, 0), (10, 10), (10, 0), (0, 10))), "cross"),          # a bow tie
    (poly(((0, 0), (math.nan, 0), (0, 1))), "not finite"),
    (circle(0, 0, 0.0), "not positive"),
    (FenceZone("ellipse", True), "unknown fence shape"),
])
def test_a_bad_zone_refuses_the_whole_fence_and_keeps_the_old_one(zone, why):
    """Too few vertices, no area, crossing edges, a NaN vertex, a zero radius or an unknown shape is named by
    zone_error, and the store refuses a fence containing it, keeping the fence it had."""
    assert why in zone_error(zone)
    store = GeofenceStore()
    assert store.load((poly(SQUARE),))[0]
    accepted, reason = store.load((circle(0, 0, 50), zone))
    assert not accepted and "zone 1" in reason and store.zones == (poly(SQUARE),)


# ---- the recovery policy: GF_ACTION ----------------------------------------------------------------------
@pytest.mark.parametrize("gf_action, step", [(0, ActionKind.NONE), (1, ActionKind.NONE), (2, ActionKind.HOLD),
                                             (3, ActionKind.RTL), (4, ActionKind.TERMINATE), (5, ActionKind.LAND)])
def test_gf_action_selects_the_answer_to_every_fence(gf_action, step):
    """PX4's GF_ACTION values give the default policy's answer to the three fences (the uploaded zones,
    GF_MAX_HOR_DIST, GF_MAX_VER_DIST): 0 none, 1 warning (no action), 2 hold, 3 return, 4 terminate, 5 land;
    the speed limit keeps its return whatever GF_ACTION says."""
    policy = default_policy(RecoveryConfig(gf_action=gf_action))
    for fault_id in ("LIMIT_FENCE", "LIMIT_GEOFENCE", "LIMIT_ALT_MAX"):
        assert policy.rule_for(Fault(fault_id, "limit", "fence", 1.0, "")).escalation == (step,)
    assert policy.rule_for(Fault("LIMIT_SPEED", "limit", "nav", 1.0, "")).escalation == (ActionKind.RTL,)


def test_gf_action_and_rtl_type_in_the_parameter_table():
    """GF_ACTION is declared 0..5 (fsil's default 3, return), RTL_TYPE takes 0, 1 and 3 only (PX4's mission-path
    types 2 and 4 are refused), GF_FENCE_MARGIN is in metres; a refused value leaves the old one."""
    p = ParamStore()
    assert p["GF_ACTION"] == 3 and p["RTL_TYPE"] == 0 and p["GF_FENCE_MARGIN"] == 0.0
    for value in (0, 1, 2, 4, 5):
        p.set("GF_ACTION", value)
    with pytest.raises(ParamError):
        p.set("GF_ACTION", 6)
    for value in (1, 3, 0):
        p.set("RTL_TYPE", value)
    for value in (2, 4):
        with pytest.raises(ParamError):
            p.set("RTL_TYPE", value)
    assert p["GF_ACTION"] == 5 and p["RTL_TYPE"] == 0


# ---- the rally choice ------------------------------------------------------------------------------------
def test_rtl_type_chooses_the_return_destination_as_px4():
    """RTL_TYPE 0: home unless a rally point is closer by more than 2 m (PX4's MIN_DIST_THRESHOLD); a rally point
    within 10 m of home is never a destination; RTL_TYPE 1: the closest rally point even when home is closer,
    home when there is none; RTL_TYPE 3 chooses as 0."""
    home, rally = (0.0, 0.0, 0.0), ((40.0, 0.0, 10.0), (0.0, 30.0, 10.0), (5.0, 5.0, 10.0))
    assert choose_destination((35.0, 0.0, 10.0), home, rally, 0) == 0
    assert choose_destination((0.0, 20.0, 10.0), home, rally, 0) == 1      # 10 m to the rally point, 20 to home
    assert choose_destination((0.0, 14.0, 10.0), home, rally, 0) is None    # 16 m vs 14 m: home
    assert choose_destination((0.0, 15.5, 10.0), home, rally, 0) is None    # 14.5 vs 15.5: within 2 m, home
    assert choose_destination((5.0, 5.0, 10.0), home, rally, 0) is None     # the point 7 m from home is skipped
    assert choose_destination((1.0, 1.0, 10.0), home, rally, 1) == 1        # type 1: the closest rally point
    assert choose_destination((1.0, 1.0, 10.0), home, (), 1) is None
    assert choose_destination((0.0, 20.0, 10.0), home, rally, 3) == 1


# ---- the protocol at the edge ----------------------------------------------------------------------------
class FencePort(FakePort):
    """The endpoint tests' port, recording the geofences and rally points it is handed."""

    def __init__(self) -> None:
        super().__init__()
        self.fences: list[tuple] = []
        self.rallies: list[tuple] = []

    def set_geofence(self, zones: tuple) -> None:
        self.fences.append(zones)

    def set_rally(self, points: tuple) -> None:
        self.rallies.append(points)


class FastClient(Client):
    """test_mavlink_endpoint's ground station, reading what loopback has already queued without waiting
    20 ms a call (this module's transfers make dozens of exchanges)."""

    def drain(self) -> list:
        messages: list = []
        self.sock.settimeout(0.002)
        for _ in range(2000):
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                break
            messages.extend(mavlink2.MAVLink(None).parse_buffer(data) or [])
        return messages


@pytest.fixture
def rig():
    client, port = FastClient(), FencePort()
    endpoint = MavlinkEndpoint(0, port, ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m, gcs_port=client.port,
                               bind_port=0)
    client.endpoint_addr = ("127.0.0.1", endpoint.bound_port)
    yield client, port, endpoint
    endpoint.close()
    client.sock.close()


def item(client: Client, seq: int, command: int, east: float, north: float, param1: float = 0.0,
         mission_type: int = FENCE, frame: int = 5, z: float = 0.0):
    lat, lon, _ = enu_to_lla(ORIGIN, east, north, 0.0)
    return client.mav.mission_item_int_encode(1, 1, seq, frame, command, 0, 1, param1, 0, 0, 0, round(lat * 1e7),
                                              round(lon * 1e7), z, mission_type)


def upload(client: Client, endpoint: MavlinkEndpoint, items: list, mission_type: int) -> list:
    """The upload handshake for ``mission_type``, answering each MISSION_REQUEST_INT; every message received."""
    received = exchange(client, endpoint, client.mav.mission_count_encode(1, 1, len(items), mission_type))
    for _ in range(len(items) + 1):
        requests = of_type(received, "MISSION_REQUEST_INT")
        if not requests:
            break
        assert all(r.mission_type == mission_type for r in requests)
        received = exchange(client, endpoint, items[requests[-1].seq])
    return received


def download(client: Client, endpoint: MavlinkEndpoint, mission_type: int) -> list:
    (count,) = of_type(exchange(client, endpoint, client.mav.mission_request_list_encode(1, 1, mission_type)),
                       "MISSION_COUNT")
    assert count.mission_type == mission_type
    got = []
    for seq in range(count.count):
        got += of_type(exchange(client, endpoint, client.mav.mission_request_int_encode(1, 1, seq, mission_type)),
                       "MISSION_ITEM_INT")
    return got


def fence_items(client: Client) -> list:
    """An inclusion square of 20 m about home (MAVSDK's layout: each vertex carries the count), an exclusion
    circle of 3 m at (5, 5) and a return point."""
    square = [(-10, -10), (10, -10), (10, 10), (-10, 10)]
    items = [item(client, i, 5001, e, n, 4) for i, (e, n) in enumerate(square)]
    return items + [item(client, 4, 5004, 5, 5, 3.0), item(client, 5, 5000, 0, 0)]


def test_fence_upload_reaches_the_port_in_enu_and_downloads_as_sent(rig):
    """A fence of an inclusion square, an exclusion circle and a return point: every MISSION_REQUEST_INT and the
    MISSION_ACK (ACCEPTED) carry mission_type FENCE; the port gets two zones in ENU within 1 cm (the return
    point is kept, not a zone, as in PX4); neither the mission nor the rally points are touched; the download
    gives back the six items, mission_type FENCE, with their commands and vertex counts."""
    client, port, endpoint = rig
    (ack,) = of_type(upload(client, endpoint, fence_items(client), FENCE), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, FENCE)
    ((square, ring),) = port.fences
    assert square.shape == "polygon" and square.inclusion and not ring.inclusion and ring.shape == "circle"
    assert np.allclose(square.vertices_m, [(-10, -10), (10, -10), (10, 10), (-10, 10)], atol=0.01)
    assert np.allclose(ring.center_m, (5, 5), atol=0.01) and ring.radius_m == 3.0
    assert port.missions == [] and port.rallies == []
    got = download(client, endpoint, FENCE)
    assert [m.command for m in got] == [5001] * 4 + [5004, 5000] and {m.mission_type for m in got} == {FENCE}
    assert [m.param1 for m in got[:4]] == [4.0] * 4 and got[4].param1 == 3.0
    assert len(download(client, endpoint, 0)) == 0 and len(download(client, endpoint, RALLY)) == 0


def test_rally_upload_clear_and_clear_all_keep_each_type_apart(rig):
    """Two rally points (GLOBAL_RELATIVE_ALT, 10 m) reach the port in ENU within 1 cm and download as
    mission_type RALLY; clearing RALLY clears only them (the fence stays); MISSION_CLEAR_ALL with
    MAV_MISSION_TYPE_ALL clears the mission, the fence and the rally points, each acked with its type."""
    client, port, endpoint = rig
    upload(client, endpoint, fence_items(client), FENCE)
    rally = [item(client, 0, 5100, 30, 0, mission_type=RALLY, frame=6, z=10.0),
             item(client, 1, 5100, 0, -25, mission_type=RALLY, frame=6, z=10.0)]
    (ack,) = of_type(upload(client, endpoint, rally, RALLY), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, RALLY)
    assert np.allclose(port.rallies[-1], [(30, 0, 10), (0, -25, 10)], atol=0.01)
    assert len(download(client, endpoint, RALLY)) == 2 and len(port.fences) == 1
    (ack,) = of_type(exchange(client, endpoint, client.mav.mission_clear_all_encode(1, 1, RALLY)), "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (M.MAV_MISSION_ACCEPTED, RALLY)
    assert port.rallies[-1] == () and len(port.fences) == 1 and len(download(client, endpoint, FENCE)) == 6
    (ack,) = of_type(exchange(client, endpoint, client.mav.mission_clear_all_encode(1, 1, ALL)), "MISSION_ACK")
    assert ack.mission_type == ALL and port.fences[-1] == () and port.missions[-1] == ()
    assert all(len(download(client, endpoint, t)) == 0 for t in (0, FENCE, RALLY))


def _bad_fences(client: Client) -> dict[str, tuple[list, int, str]]:
    good = fence_items(client)
    tri = [item(client, i, 5001, e, n, 3) for i, (e, n) in enumerate([(0, 0), (10, 0), (0, 10)])]
    return {
        "two vertices": ([item(client, 0, 5001, 0, 0, 2), item(client, 1, 5001, 1, 0, 2)],
                         M.MAV_MISSION_INVALID_PARAM1, "vertex count 2"),
        "count mismatch": (tri[:2] + [item(client, 2, 5002, 0, 10, 3)], M.MAV_MISSION_INVALID_PARAM1,
                           "polygon of 3 vertices"),
        "zero radius": ([item(client, 0, 5003, 0, 0, 0.0)], M.MAV_MISSION_INVALID_PARAM1, "radius 0"),
        "frame": ([item(client, 0, 5003, 0, 0, 5.0, frame=1)], M.MAV_MISSION_UNSUPPORTED_FRAME, "frame 1"),
        "waypoint": ([item(client, 0, 16, 0, 0)], M.MAV_MISSION_UNSUPPORTED, "not a fence item"),
        "bow tie": ([item(client, i, 5001, e, n, 4) for i, (e, n) in enumerate([(0, 0), (10, 10), (10, 0), (0, 10)])],
                    M.MAV_MISSION_ERROR, "edges cross"),
        "latitude": ([good[0], client.mav.mission_item_int_encode(1, 1, 1, 5, 5003, 0, 1, 5.0, 0, 0, 0,
                                                                  950_000_000, 0, 0, FENCE)],
                     M.MAV_MISSION_INVALID_PARAM5_X, "latitude"),
        "rally item in a fence upload": ([item(client, 0, 5003, 0, 0, 5.0, mission_type=RALLY)], M.MAV_MISSION_ERROR,
                                         "mission_type 2"),
    }


@pytest.mark.parametrize("case", ["two vertices", "count mismatch", "zero radius", "frame", "waypoint", "bow tie",
                                  "latitude", "rally item in a fence upload"])
def test_a_bad_fence_item_is_refused_with_its_code_and_changes_nothing(rig, case):
    """After a good fence, an upload with a bad item ends with that MAV_MISSION_RESULT (mission_type FENCE) and a
    STATUSTEXT naming why; the port is not handed a fence again and the download is still the good one."""
    client, port, endpoint = rig
    upload(client, endpoint, fence_items(client), FENCE)
    items, code, why = _bad_fences(client)[case]
    msgs = upload(client, endpoint, items, FENCE)
    (ack,) = of_type(msgs, "MISSION_ACK")
    assert (ack.type, ack.mission_type) == (code, FENCE)
    text = "".join(m.text for m in of_type(msgs, "STATUSTEXT"))     # chunked past 50 characters
    assert why in text, text
    assert len(port.fences) == 1 and len(download(client, endpoint, FENCE)) == 6


def test_a_bad_rally_item_is_refused_and_changes_nothing(rig):
    """A NAV_WAYPOINT in a rally upload is UNSUPPORTED, a rally point with NaN altitude INVALID_PARAM7, each with a
    STATUSTEXT, mission_type RALLY in the ack; the rally points uploaded before stay."""
    client, port, endpoint = rig
    upload(client, endpoint, [item(client, 0, 5100, 30, 0, mission_type=RALLY, frame=6, z=10.0)], RALLY)
    for bad, code in ((item(client, 0, 16, 30, 0, mission_type=RALLY), M.MAV_MISSION_UNSUPPORTED),
                      (item(client, 0, 5100, 30, 0, mission_type=RALLY, z=math.nan), M.MAV_MISSION_INVALID_PARAM7)):
        msgs = upload(client, endpoint, [bad], RALLY)
        (ack,) = of_type(msgs, "MISSION_ACK")
        assert (ack.type, ack.mission_type) == (code, RALLY) and of_type(msgs, "STATUSTEXT")
    assert len(port.rallies) == 1 and len(download(client, endpoint, RALLY)) == 1


# ---- in the loop: a breach in offboard flight triggers GF_ACTION -----------------------------------------
LOCAL_NED = 1
POS_YAW = 8 | 16 | 32 | 64 | 128 | 256 | 2048
VEL_YAW = 1 | 2 | 4 | 64 | 128 | 256 | 2048
OUTCOMES = {0: ("CRUISE", (6, 0), None), 2: ("CRUISE", (4, 3), "hold"), 5: ("LAND", (4, 6), "land"),
            4: ("SAFE_MODE", (4, 6), "terminate")}


def _mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, hb.custom_mode >> 24


@pytest.fixture
def loop(request):
    flight = Flight("scenarios/mission_single.toml", operator=False, params=request.param,
                    mavlink=MavlinkOptions((ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m), gcs_port_base=GCS_PORT,
                                           bind_port_base=VEHICLE_PORT))
    gcs = Gcs(flight, GCS_PORT, VEHICLE_PORT)
    yield flight, gcs
    gcs.close()
    flight.close()


def _upload_typed(gcs: Gcs, items: list, mission_type: int):
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), mission_type))
    while True:
        reply = gcs.await_message(("MISSION_REQUEST_INT", "MISSION_ACK"), 2.0)
        if reply.get_type() == "MISSION_ACK":
            return reply
        gcs.send(items[reply.seq])


def _circle_item(gcs: Gcs, radius_m: float):
    return gcs.mav.mission_item_int_encode(1, 1, 0, 5, 5003, 0, 1, radius_m, 0, 0, 0, round(ORIGIN.lat_deg * 1e7),
                                           round(ORIGIN.lon_deg * 1e7), 0.0, FENCE)


def _pos(flight: Flight) -> np.ndarray:
    return np.asarray(flight.runner.telemetry[0].nav_pos_m, float)


@pytest.mark.parametrize("loop", [pytest.param({"GF_ACTION": a}, id=f"GF_ACTION={a}",
                                              marks=[] if a == 2 else [pytest.mark.campaign]) for a in OUTCOMES],
                         indirect=True)
def test_a_breach_in_offboard_flight_triggers_gf_action(loop):
    """An inclusion circle of 5 m about home uploaded over MAVLink (mission_type FENCE, ACCEPTED); offboard flight
    at 3 m, then north at 3 m/s (make test flies GF_ACTION 2, the campaign tier the others): LIMIT_FENCE
    ("Geofence violation") is raised once the estimate is beyond the circle for FD_LIM_TTRI, and GF_ACTION's answer follows though the set-points keep streaming: 0 none (still
    OFFBOARD), 2 hold (AUTO.LOITER, offboard ended, the vehicle stops within 5 m), 5 land (AUTO.LAND), 4
    terminate (SAFE_MODE, motors cut)."""
    radius_m = 5.0
    flight, gcs = loop
    state, mode, step = OUTCOMES[int(flight.case.params["GF_ACTION"])]
    gcs.await_message("HOME_POSITION", within_s=3)
    assert _upload_typed(gcs, [_circle_item(gcs, radius_m)], FENCE).type == M.MAV_MISSION_ACCEPTED
    target = [gcs.mav.set_position_target_local_ned_encode(0, 1, 1, LOCAL_NED, POS_YAW, 0, 0, -3.0, 0, 0, 0, 0, 0, 0,
                                                           0, 0)]
    flight.on_step.append(lambda: gcs.send(target[0]) if round(flight.t_s * 100) % 5 == 0 else None)
    assert gcs.command(400, 1).result == 0
    flight.await_time(flight.t_s + 0.2)
    assert gcs.set_mode(6, 0).result == 0
    flight.await_until("3 m up", lambda: True if _pos(flight)[2] > 2.8 else None, 15.0)
    target[0] = gcs.mav.set_position_target_local_ned_encode(0, 1, 1, LOCAL_NED, VEL_YAW, 0, 0, 0, 3.0, 0, 0, 0, 0, 0,
                                                             0, 0)
    fault = flight.assert_fault(fault_id="LIMIT_FENCE", within_s=8.0)
    assert "Geofence violation" in fault["reason"] and np.hypot(*_pos(flight)[:2]) > radius_m
    gcs.await_message("STATUSTEXT", within_s=0.5, where=lambda m: "Geofence violation" in m.text)
    flight.await_time(flight.t_s + 0.5)
    assert flight.state() == state
    gcs.await_message("HEARTBEAT", within_s=1.5, where=lambda m: _mode(m) == mode, fresh=True)
    recoveries = [e for e in flight.record.events_of("recovery", "fsw", 0) if e.data.get("fault_id") == "LIMIT_FENCE"]
    assert [e.data["action"] for e in recoveries] == [step or "none"]
    assert flight.runner.telemetry[0].offboard == (step is None)
    if step == "hold":
        held = _pos(flight)
        flight.await_time(flight.t_s + 2.0)
        assert np.linalg.norm(_pos(flight) - held) < 0.5 and np.hypot(*held[:2]) < radius_m + 5.0
