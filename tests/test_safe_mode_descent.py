"""SAFE_MODE's descent (computed in the actuate member) keeps the known obstacles' repulsion.

Found by hil_tests/test_swarm_faults.py (issue 8): with v1's GPS drifting or garbage, or an
accelerometer bias, in debris3d, v1 entered SAFE_MODE right above obstacle 3 and descended
vertically onto it (its estimate was within 0.7 m of the truth: no estimator could have helped).
"""
from __future__ import annotations

import numpy as np

from fsw.interface import SphereObstacle, VehicleConfig
from fsw.launch import launch

OBSTACLE = SphereObstacle((33.6, 2.6, 11.2), 1.5)


def actuate(obstacles=(OBSTACLE,), guidance="apf3d"):
    cfg = VehicleConfig(vehicle_id=1, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),), obstacles=obstacles,
                        guidance=guidance)
    return launch(cfg).actuate


def test_far_from_every_obstacle_the_descent_is_vertical_at_fs_desc_speed():
    """Beyond APF_RHO0 of every obstacle the set-point is exactly (0, 0, -FS_DESC_SPEED)."""
    act = actuate()
    v = act.safe_descent_velocity(np.array([0.0, 0.0, 10.0]))
    assert v.tolist() == [0.0, 0.0, -act.safe_descent_speed_mps]
    assert actuate(obstacles=()).safe_descent_velocity(np.array([33.6, 2.6, 13.0])).tolist() == \
        [0.0, 0.0, -act.safe_descent_speed_mps]


def test_above_an_obstacle_the_descent_is_pushed_off_it_and_stops_descending_into_it():
    """1 m beside the axis and 1.7 m above the surface of an obstacle (where v1 entered SAFE_MODE
    in debris3d), the set-point moves away from the obstacle horizontally and no longer descends
    at FS_DESC_SPEED: the repulsion of fsw.guidance.apf at APF_ETA, APF_RHO0, APF_CLIP is added."""
    act = actuate()
    pos = np.array([33.4, 3.6, 14.4])
    v = act.safe_descent_velocity(pos)
    away = pos[:2] - np.array(OBSTACLE.center_m[:2])
    assert float(np.dot(v[:2], away)) > 0.0, v
    assert v[2] > -act.safe_descent_speed_mps, v
