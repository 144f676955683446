"""A vehicle that leaves the formation says so on the radio, and the others stop flying formation on it.

Issue 8: in debris3d a follower that entered SAFE_MODE (GPS lost, a 10 Hz or 1 Hz rate-group hang)
kept broadcasting its position, and the others' consensus pulled them after it as it stopped and
descended, until two of them collided. Now its :class:`~fsw.interface.NeighborMsg` says
``in_formation=False``; a receiver drops it from the consensus graph and steers clear of it.
"""
from __future__ import annotations

import io
import pickle
from types import SimpleNamespace

import numpy as np
import pytest

from fsw.formation.consensus import consensus_velocity
from fsw.formation.neighbors import NeighborTable
from fsw.formation.radio_out import RadioOut
from fsw.fsm import State
from fsw.guidance.mission_flight import FORMATION_STATES, MissionFlight
from fsw.interface import NeighborMsg, VehicleConfig
from fsw.mode.hold import HoldLatch
from fsw.params import ParamStore
from fsw.ports import EventLog, MachineEvents, NavPort, PhasePort, RadioPort
from fsw.rig import RigTick, read_message, write_message

WEDGE = ((0, (0.0, 0.0, 0.0)), (1, (-1.5, 0.0, 1.5)), (2, (-1.5, 0.0, -1.5)), (4, (-3.0, 0.0, 1.0)))
T_S = 10.0


def follower(vehicle_id: int = 4, state: State = State.WAYPOINT_TRACK) -> MissionFlight:
    """A debris3d-like follower (no obstacles) in ``state``, its radio heard up to 0.5 s."""
    config = VehicleConfig(vehicle_id=vehicle_id, leader_id=0, waypoints_m=((100.0, 0.0, 10.0),),
                           formation_offsets_m=WEDGE)
    return MissionFlight(config, ParamStore(), PhasePort(state), HoldLatch(), NeighborTable(vehicle_id, 0.5),
                         MachineEvents(), EventLog())


def msg(sender: int, pos, in_formation: bool = True, vel=(3.0, 0.0, 0.0)) -> NeighborMsg:
    return NeighborMsg(sender, T_S, tuple(pos), tuple(vel), 0, in_formation)


# Level flight east: formation x = east, z = x × up = south. v4's slot is 3 m behind the leader and
# 1 m south; v1 (slot 1.5 m behind, 1.5 m south) has stopped 4 m behind its slot and 0.8 m lower.
LEADER = (20.0, 0.0, 10.0)
V1_STOPPED = (14.5, -1.5, 9.2)
V2_IN_SLOT = (18.5, 1.5, 10.0)
V4_POS = np.array([17.0, -1.0, 10.0])


def flown(mission: MissionFlight, v1_in_formation: bool):
    mission.neighbors.ingest((msg(0, LEADER), msg(1, V1_STOPPED, v1_in_formation), msg(2, V2_IN_SLOT)))
    return mission.fly(T_S, V4_POS, np.array([3.0, 0.0, 0.0]))


def test_the_new_field_defaults_to_in_formation():
    """A NeighborMsg built with the five fields it had says the sender flies the formation."""
    assert NeighborMsg(3, 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 2).in_formation is True


@pytest.mark.parametrize("state", list(State))
def test_a_vehicle_flies_the_formation_only_in_its_formation_phases(state):
    """TAKEOFF, CRUISE and WAYPOINT_TRACK fly the formation slot; every other phase does not."""
    expected = state in (State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK)
    assert (state in FORMATION_STATES) is expected
    assert follower(state=state).in_formation(T_S) is expected


def test_a_holding_vehicle_is_out_of_the_formation():
    """A hold pauses the vehicle in place, off its moving slot."""
    mission = follower()
    mission.hold.start()
    assert mission.in_formation(T_S) is False


def test_radio_out_sends_whether_the_vehicle_flies_the_formation():
    """The 50 Hz frame carries in_formation as the mission reports it at the tick; without a source, True."""
    nav = NavPort()
    nav.solution = SimpleNamespace(initialised=True, pos_m=np.array([1.0, 2.0, 3.0]), vel_mps=np.zeros(3))
    phase, radio = PhasePort(State.SAFE_MODE), RadioPort()
    RadioOut(5, nav, lambda t_s: 2, radio, lambda t_s: phase.state in FORMATION_STATES).run(T_S)
    assert radio.tx == NeighborMsg(5, T_S, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), 2, False)
    RadioOut(5, nav, lambda t_s: 2, radio).run(T_S)
    assert radio.tx.in_formation is True


def test_consensus_drops_a_neighbour_that_left_the_formation():
    """v1 out of formation: v4's consensus velocity is the Laplacian row over the leader and v2 only
    (with v1 in it, v4 would be pulled back toward v1's stopped position)."""
    mission = follower()
    _, v_cons, n = flown(mission, v1_in_formation=False)
    R = mission.frame.R
    offsets = dict(WEDGE)
    expected = consensus_velocity(V4_POS, R @ np.asarray(offsets[4]), np.array([LEADER, V2_IN_SLOT]),
                                  np.array([offsets[0], offsets[2]]) @ R.T, ParamStore()["FORM_K_CONS"])
    assert n == 2
    np.testing.assert_allclose(v_cons, expected, atol=1e-12)
    _, v_cons_with_v1, n_with_v1 = flown(follower(), v1_in_formation=True)
    assert n_with_v1 == 3
    assert v_cons_with_v1[0] < v_cons[0] - 1.0      # v1 in the graph would hold v4 back by over 1 m/s


def test_a_neighbour_out_of_formation_is_steered_clear_of():
    """v1 out of formation, 2.6 m behind-below v4: v4's desired velocity gains a push away from v1's
    predicted position; the same v1 flying the formation adds none (the consensus keeps it apart)."""
    v_des_out, _, _ = flown(follower(), v1_in_formation=False)
    v_des_in, _, _ = flown(follower(), v1_in_formation=True)
    push = v_des_out - v_des_in
    away = V4_POS - np.asarray(V1_STOPPED)
    assert np.linalg.norm(push) > 0.1
    assert push @ away / (np.linalg.norm(push) * np.linalg.norm(away)) == pytest.approx(1.0, abs=1e-9)


def test_the_rig_link_carries_in_formation():
    """The radio frame crosses the rig pipe (``python -m fsw`` processes) with in_formation intact."""
    tick = RigTick(7, radio_rx=(msg(1, V1_STOPPED, in_formation=False), msg(2, V2_IN_SLOT)))
    stream = io.BytesIO()
    write_message(stream, tick)
    stream.seek(0)
    received = read_message(stream)
    assert received == tick
    assert [m.in_formation for m in received.radio_rx] == [False, True]
    assert pickle.loads(pickle.dumps(msg(1, V1_STOPPED, False))).in_formation is False


def test_a_leader_out_of_formation_is_no_slot_to_fly_but_still_gives_the_progress():
    """The leader in SAFE_MODE (in_formation False): a follower does not chase its slot (v_des is
    only the push away from it, no leader feed-forward) and still reports the leader's waypoint."""
    mission = follower()
    mission.neighbors.ingest((NeighborMsg(0, T_S, LEADER, (0.0, 0.0, -1.0), 2, False),))
    v_des, v_cons, n = mission.fly(T_S, V4_POS, np.array([3.0, 0.0, 0.0]))
    away = V4_POS - np.asarray(LEADER)
    assert n == 0 and not v_cons.any()
    assert v_des @ away / (np.linalg.norm(v_des) * np.linalg.norm(away)) == pytest.approx(1.0, abs=1e-9)
    assert mission.wp_index(T_S) == 2
    in_formation = follower()
    in_formation.neighbors.ingest((NeighborMsg(0, T_S, LEADER, (0.0, 0.0, -1.0), 2, True),))
    v_des_following, _, _ = in_formation.fly(T_S, V4_POS, np.array([3.0, 0.0, 0.0]))
    assert v_des_following[2] < -0.9            # following it, v4 would feed its descent forward
