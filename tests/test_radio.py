"""The inter-vehicle radio: who hears whom, for any set of transmitters."""
from __future__ import annotations

import numpy as np
import pytest

from fsw.interface import NeighborMsg
from simhost.radio import RadioLink

POS = np.array([[0.0, 0.0, 10.0], [3.0, 0.0, 10.0], [6.0, 0.0, 10.0], [100.0, 0.0, 10.0]])


def msg(sender: int) -> NeighborMsg:
    return NeighborMsg(sender, 1.0, tuple(POS[sender]), (0.0, 0.0, 0.0), 2)


def test_a_silent_vehicle_is_simply_not_heard():
    """Defect 1 (issue 8): with vehicle 1 silent (its 50 Hz rate group hung), the others' frames
    still reach every vehicle in range, each frame to the right receivers, and nothing crashes.
    Before the fix ``deliver`` indexed the list of frames sent by vehicle and raised IndexError."""
    three = RadioLink(3, range_m=7.0)           # all in range of one another, as debris3d's wedge
    assert three.deliver([msg(0), msg(2)], POS[:3]) == [(msg(2),), (msg(0), msg(2)), (msg(0),)]
    radio = RadioLink(4, range_m=5.0)
    assert radio.deliver([msg(0), msg(2), msg(3)], POS) == [(), (msg(0), msg(2)), (), ()]


def test_frames_may_be_given_by_sender_index():
    """A mapping sender index -> frame gives the same deliveries as the frames themselves."""
    radio = RadioLink(4, range_m=7.0)
    assert radio.deliver({2: msg(2), 0: msg(0)}, POS) == radio.deliver([msg(0), msg(2)], POS) == \
        [(msg(2),), (msg(0), msg(2)), (msg(0),), ()]


def test_when_every_vehicle_transmits_each_hears_the_others_in_range_in_sender_order():
    """All four transmitting: vehicle i gets the frames of the linked j, in j order (the adjacency's rows)."""
    radio = RadioLink(4, range_m=5.0)
    rx = radio.deliver([msg(j) for j in range(4)], POS)
    adjacency = RadioLink.adjacency(POS, 5.0)
    assert rx == [tuple(msg(j) for j in range(4) if adjacency[i, j]) for i in range(4)]
    assert rx == [(msg(1),), (msg(0), msg(2)), (msg(1),), ()]


def test_no_frames_deliver_nothing_to_everyone():
    """No vehicle transmitted: every vehicle receives nothing (one empty tuple per vehicle)."""
    assert RadioLink(4, 5.0).deliver([], POS) == [(), (), (), ()]


def test_a_sender_outside_the_link_or_twice_is_refused():
    """A frame from a vehicle the link does not have, or two from one vehicle on one tick, is a harness bug."""
    radio = RadioLink(4, 5.0)
    with pytest.raises(ValueError, match="vehicles 0..3"):
        radio.deliver([msg(0), NeighborMsg(7, 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0)], POS)
    with pytest.raises(ValueError, match="two radio frames"):
        radio.deliver([msg(1), msg(1)], POS)
