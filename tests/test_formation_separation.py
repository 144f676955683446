"""The formation members' repulsion (FORM_SEP_DIST, FORM_SEP_LEAD; fsw.guidance.mission_flight).

A follower keeps clear of a formation member whose closest approach within FORM_SEP_LEAD seconds comes inside
FORM_SEP_DIST (centre to centre): a point repulsion with the obstacles' APF_ETA and APF_CLIP. Off (0) by default,
so the point-mass scenarios fly as before; debris3d_6dof flies 1.2 m and 0.4 s.
"""
from __future__ import annotations

import numpy as np
import pytest

from fsw.formation.neighbors import NeighborTable
from fsw.fsm import State
from fsw.guidance import apf
from fsw.guidance.mission_flight import MissionFlight
from fsw.interface import NeighborMsg, VehicleConfig
from fsw.mode.hold import HoldLatch
from fsw.params import ParamStore
from fsw.ports import EventLog, MachineEvents, PhasePort

WEDGE = ((0, (0.0, 0.0, 0.0)), (1, (-1.5, 0.0, 1.5)), (2, (-1.5, 0.0, -1.5)), (4, (-3.0, 0.0, 1.0)))
T_S = 10.0
LEADER = (20.0, 0.0, 10.0)
V4_POS = np.array([17.0, -1.0, 10.0])      # v4 in its slot: 3 m behind the leader, 1 m south (flying east)
CRUISE = np.array([3.0, 0.0, 0.0])


def mission(vehicle_id: int = 4, sep_m: float = 1.2, lead_s: float = 0.4) -> MissionFlight:
    params = ParamStore({"FORM_SEP_DIST": sep_m, "FORM_SEP_LEAD": lead_s})
    config = VehicleConfig(vehicle_id=vehicle_id, leader_id=0, waypoints_m=((100.0, 0.0, 10.0),),
                           formation_offsets_m=WEDGE)
    return MissionFlight(config, params, PhasePort(State.WAYPOINT_TRACK), HoldLatch(),
                         NeighborTable(vehicle_id, 0.5), MachineEvents(), EventLog())


def v_des(m: MissionFlight, member_pos, member_vel=(3.0, 0.0, 0.0), pos=V4_POS, vel=CRUISE) -> np.ndarray:
    """The follower's v_des (ENU m/s) with the leader in place and v1 at ``member_pos``."""
    m.neighbors.ingest((NeighborMsg(0, T_S, LEADER, (3.0, 0.0, 0.0), 0, True),
                        NeighborMsg(1, T_S, tuple(member_pos), tuple(member_vel), 0, True)))
    return m.fly(T_S, np.asarray(pos, float), np.asarray(vel, float))[0]


FAR = (17.0, -5.0, 10.0)                    # v1 4 m south of v4, flying alongside: beyond any reach


def test_the_member_repulsion_is_off_by_default():
    """With the table's defaults a member 0.7 m away changes nothing: the point mass flies as before."""
    assert ParamStore()["FORM_SEP_DIST"] == 0.0
    close = (17.0, -1.7, 10.0)
    np.testing.assert_array_equal(v_des(mission(sep_m=0.0), close), v_des(mission(sep_m=0.0), FAR))


def test_a_member_inside_the_distance_pushes_the_follower_straight_away():
    """v1 0.7 m due south, flying alongside: the push is the APF point repulsion η·(1/ρ − 1/ρ0)/ρ² (m/s),
    pointing north, away from it, and nothing else changes."""
    push = v_des(mission(), (17.0, -1.7, 10.0)) - v_des(mission(), FAR)
    p = ParamStore()
    expected = p["APF_ETA"] * (1 / 0.7 - 1 / 1.2) / 0.7 ** 2
    expected = min(expected, p["APF_CLIP"])
    np.testing.assert_allclose(push, [0.0, expected, 0.0], atol=1e-9)


def test_a_member_beyond_the_distance_and_not_closing_is_ignored():
    """v1 1.3 m away (beyond 1.2 m) at the same velocity: no push."""
    np.testing.assert_allclose(v_des(mission(), (17.0, -2.3, 10.0)) - v_des(mission(), FAR), 0.0, atol=1e-12)


def test_the_look_ahead_acts_on_the_closest_approach():
    """v1 2 m behind v4 closing at 3 m/s: now 2 m apart (no push without look-ahead), but in 0.4 s only 0.8 m, so
    the repulsion of 0.8 m acts now, pushing v4 forward (away from the closing member)."""
    behind = (15.0, -1.0, 10.0)
    fast = (6.0, 0.0, 0.0)
    without = v_des(mission(lead_s=0.0), behind, fast) - v_des(mission(lead_s=0.0), FAR)
    np.testing.assert_allclose(without, 0.0, atol=1e-12)
    push = v_des(mission(), behind, fast) - v_des(mission(), FAR)
    expected = apf.sphere_repulsion(np.zeros(3), np.array([[-0.8, 0.0, 0.0]]), np.zeros(1),
                                    ParamStore()["APF_ETA"], 1.2, ParamStore()["APF_CLIP"])
    np.testing.assert_allclose(push, expected, atol=1e-9)
    assert push[0] > 0.0


def test_the_look_ahead_stops_at_the_closest_approach():
    """A member passing alongside: the closest approach (0.5 m abeam, 1 s ahead at 2 m/s of closing) lies beyond
    a look-ahead of 0.4 s, so the push is the one of the relative position 0.4 s ahead (1.2 m behind, 0.5 m
    south); with a 2 s look-ahead, the abeam 0.5 m's."""
    behind = (15.0, -1.5, 10.0)
    fast = (5.0, 0.0, 0.0)
    ahead_04 = apf.sphere_repulsion(np.zeros(3), np.array([[-1.2, -0.5, 0.0]]), np.zeros(1), 30.0, 1.4, 8.0)
    abeam = apf.sphere_repulsion(np.zeros(3), np.array([[0.0, -0.5, 0.0]]), np.zeros(1), 30.0, 1.4, 8.0)
    assert ParamStore()["APF_ETA"] == 30.0 and ParamStore()["APF_CLIP"] == 8.0
    short = v_des(mission(sep_m=1.4), behind, fast) - v_des(mission(sep_m=1.4), FAR)
    long = v_des(mission(sep_m=1.4, lead_s=2.0), behind, fast) - v_des(mission(sep_m=1.4, lead_s=2.0), FAR)
    np.testing.assert_allclose(short, ahead_04, atol=1e-9)
    np.testing.assert_allclose(long, abeam, atol=1e-9)


@pytest.mark.parametrize("member_pos", [(21.0, 0.0, 10.0), (19.5, 0.0, 10.0)])
def test_the_leader_does_not_yield(member_pos):
    """The leader is the formation's root: a member close to it does not push it (its followers keep clear)."""
    leader_pos = np.array(LEADER)
    m_on, m_off = mission(vehicle_id=0), mission(vehicle_id=0, sep_m=0.0)
    for m in (m_on, m_off):
        m.neighbors.ingest((NeighborMsg(1, T_S, member_pos, (3.0, 0.0, 0.0), 0, True),))
    np.testing.assert_array_equal(m_on.fly(T_S, leader_pos, CRUISE)[0], m_off.fly(T_S, leader_pos, CRUISE)[0])
