"""PX4's MAV_CMD_INJECT_FAILURE numbering: MAVLink's FAILURE_UNIT and FAILURE_TYPE enums.

Which units simhost simulates and which types it carries out is the registry's business
(:mod:`simhost.faults.catalog`); :func:`simhost.faults.spec.from_px4` maps the ids.
"""
from __future__ import annotations

from enum import IntEnum


class Px4FailureUnit(IntEnum):
    """MAVLink FAILURE_UNIT (MAV_CMD_INJECT_FAILURE param1)."""

    SENSOR_GYRO = 0
    SENSOR_ACCEL = 1
    SENSOR_MAG = 2
    SENSOR_BARO = 3
    SENSOR_GPS = 4
    SENSOR_OPTICAL_FLOW = 5
    SENSOR_VIO = 6
    SENSOR_DISTANCE_SENSOR = 7
    SENSOR_AIRSPEED = 8
    SYSTEM_BATTERY = 100
    SYSTEM_MOTOR = 101
    SYSTEM_SERVO = 102
    SYSTEM_AVOIDANCE = 103
    SYSTEM_RC_SIGNAL = 104
    SYSTEM_MAVLINK_SIGNAL = 105


class Px4FailureType(IntEnum):
    """MAVLink FAILURE_TYPE (MAV_CMD_INJECT_FAILURE param2); the names are our types."""

    OK = 0
    OFF = 1
    STUCK = 2
    GARBAGE = 3
    WRONG = 4
    SLOW = 5
    DELAYED = 6
    INTERMITTENT = 7
