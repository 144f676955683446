"""The waypoint sequencer's cruise speed follows MAVLink's DO_CHANGE_SPEED rule: a change takes effect
where the mission passes it and lasts until the next one; 0 means back to the default."""
import math

import numpy as np

from fsw.guidance.mission import WaypointSequencer

NAN = math.nan
DEFAULT = 3.0
MAX = 12.0          # MPC_XY_VEL_MAX
SQUARE = np.array([[10.0, 0.0, 5.0], [10.0, 10.0, 5.0], [0.0, 10.0, 5.0], [0.0, 0.0, 5.0]])


def _flown_speeds(seq: WaypointSequencer) -> list[float]:
    """The cruise speed on each leg as the sequencer passes every waypoint in turn."""
    speeds = []
    while not seq.complete:
        speeds.append(seq.cruise_speed(DEFAULT, MAX))
        assert seq.update(seq.target.copy())
    return speeds


def test_without_speed_changes_every_leg_is_flown_at_the_default():
    """No leg speeds: every leg at the caller's MPC_XY_CRUISE."""
    seq = WaypointSequencer(SQUARE, acceptance_m=1.0)
    assert _flown_speeds(seq) == [DEFAULT] * 4


def test_a_change_lasts_until_the_next_and_zero_goes_back_to_the_default():
    """Changes to 6 on leg 1 and back (0) on leg 3: legs fly 3, 6, 6, 3; a change on leg 0 applies from
    the start."""
    seq = WaypointSequencer(SQUARE, acceptance_m=1.0)
    seq.load(SQUARE, (NAN, 6.0, NAN, 0.0))
    assert _flown_speeds(seq) == [3.0, 6.0, 6.0, 3.0]
    seq.load(SQUARE, (2.0, NAN, NAN, NAN))
    assert _flown_speeds(seq) == [2.0] * 4


def test_a_jump_takes_the_last_change_before_the_target():
    """MISSION_SET_CURRENT to waypoint 2 of (5 on leg 1): flown at 5, as if the mission had passed the
    change; to waypoint 0 of the same mission: the default."""
    seq = WaypointSequencer(SQUARE, acceptance_m=1.0)
    seq.load(SQUARE, (NAN, 5.0, NAN, NAN))
    seq.jump(2)
    assert seq.cruise_speed(DEFAULT, MAX) == 5.0
    seq.jump(0)
    assert seq.cruise_speed(DEFAULT, MAX) == DEFAULT


def test_a_commanded_speed_holds_until_the_mission_changes_it():
    """set_speed(8) on leg 0 of (NAN, NAN, 4, NAN): legs fly 8, 8, 4, 4; a new mission starts at the default."""
    seq = WaypointSequencer(SQUARE, acceptance_m=1.0)
    seq.load(SQUARE, (NAN, NAN, 4.0, NAN))
    seq.set_speed(8.0)
    assert _flown_speeds(seq) == [8.0, 8.0, 4.0, 4.0]
    seq.load(SQUARE)
    assert seq.cruise_speed(DEFAULT, MAX) == DEFAULT


def test_no_speed_exceeds_the_limit():
    """A mission change to 18 m/s and a default of 15 are both flown at MPC_XY_VEL_MAX (12)."""
    seq = WaypointSequencer(SQUARE, acceptance_m=1.0)
    seq.load(SQUARE, (18.0, NAN, NAN, NAN))
    assert seq.cruise_speed(DEFAULT, MAX) == MAX
    seq.load(SQUARE)
    assert seq.cruise_speed(15.0, MAX) == MAX


def test_a_jump_replaces_a_commanded_speed_with_the_missions():
    """set_speed(8), then MISSION_SET_CURRENT: the speed is the one the mission sets by the target (the
    default here, the mission having none), as if the mission had been flown there."""
    seq = WaypointSequencer(SQUARE, acceptance_m=1.0)
    seq.set_speed(8.0)
    seq.jump(2)
    assert seq.cruise_speed(DEFAULT, MAX) == DEFAULT
