"""Flight phase -> PX4 custom mode, MAV_STATE and landed state, as one table (data).

Interface:
- :data:`MODE_TABLE`: state name -> :class:`ModeRow` (main, sub, mav_state, airborne landed state).
- :func:`custom_mode` (main, sub) -> int: PX4 packing ``(main << 16) | (sub << 24)``.
- :func:`landed_state` (state, landed) -> MAV_LANDED_STATE.
- :data:`SET_MODE_COMMANDS`: (main, sub) from DO_SET_MODE -> port command name.

Choices (documented because PX4 has no exact equivalent):
- IDLE, PRE_ARM, ARMED -> AUTO.LOITER (4.3), what PX4 reports on the ground waiting for a takeoff
  or mission start (measured on PX4 SITL 1.18: MAVSDK shows HOLD, MAVProxy "LOITER"). Only the armed
  bit tells them apart.
- CRUISE (transit to the mission) and WAYPOINT_TRACK -> AUTO.MISSION (4.4).
- Offboard (``VehicleSnapshot.offboard``) in TAKEOFF, CRUISE or WAYPOINT_TRACK -> OFFBOARD (6.0,
  :data:`OFFBOARD_ROW`): the set-point source, not the phase, is what PX4's mode names.
- Manual control (``VehicleSnapshot.manual``) in those phases -> POSCTL (3.0) or ALTCTL (2.0)
  (:data:`MANUAL_ROWS`), with PX4's base_mode for them (:data:`BASE_MODE_MANUAL`).
- An orbit (``VehicleSnapshot.orbit``) -> POSCTL.ORBIT (3.1, :data:`ORBIT_ROW`) with PX4's base_mode for it
  (:data:`BASE_MODE_ORBIT`: MANUAL_INPUT | STABILIZE | GUIDED, no AUTO); follow-me -> AUTO.FOLLOW_TARGET (4.8,
  :data:`FOLLOW_ROW`). DO_SET_MODE 3/1 (PX4 accepts it: an orbit with its defaults) and 4/8 switch to them.
- EMERGENCY and SAFE_MODE -> AUTO.LAND (4.6), what the vehicle does in them; the
  difference shows in system_status: EMERGENCY -> MAV_STATE_EMERGENCY (6),
  SAFE_MODE -> MAV_STATE_CRITICAL (5).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

# PX4 main modes and AUTO sub modes (px4_custom_mode.h).
PX4_MAIN_AUTO = 4
PX4_SUB_READY, PX4_SUB_TAKEOFF, PX4_SUB_LOITER = 1, 2, 3
PX4_SUB_MISSION, PX4_SUB_RTL, PX4_SUB_LAND = 4, 5, 6
PX4_MAIN_OFFBOARD = 6
PX4_MAIN_ALTCTL, PX4_MAIN_POSCTL = 2, 3
PX4_SUB_POSCTL_ORBIT = 1
PX4_SUB_FOLLOW_TARGET = 8

# MAV_STATE
MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY = 3, 4, 5, 6

# MAV_LANDED_STATE
LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


@dataclass(frozen=True, slots=True)
class ModeRow:
    """How one flight phase shows on MAVLink: PX4 main/sub mode, MAV_STATE, and the
    MAV_LANDED_STATE reported while the vehicle is not landed."""

    main: int
    sub: int
    mav_state: int
    airborne_landed_state: int


_A = PX4_MAIN_AUTO
MODE_TABLE: Mapping[str, ModeRow] = MappingProxyType({
    "IDLE":           ModeRow(_A, PX4_SUB_LOITER, MAV_STATE_STANDBY, LANDED_IN_AIR),
    "PRE_ARM":        ModeRow(_A, PX4_SUB_LOITER, MAV_STATE_STANDBY, LANDED_IN_AIR),
    "ARMED":          ModeRow(_A, PX4_SUB_LOITER, MAV_STATE_ACTIVE, LANDED_IN_AIR),
    "TAKEOFF":        ModeRow(_A, PX4_SUB_TAKEOFF, MAV_STATE_ACTIVE, LANDED_TAKEOFF),
    "CRUISE":         ModeRow(_A, PX4_SUB_MISSION, MAV_STATE_ACTIVE, LANDED_IN_AIR),
    "WAYPOINT_TRACK": ModeRow(_A, PX4_SUB_MISSION, MAV_STATE_ACTIVE, LANDED_IN_AIR),
    "RETURN_TO_HOME": ModeRow(_A, PX4_SUB_RTL, MAV_STATE_ACTIVE, LANDED_IN_AIR),
    "LAND":           ModeRow(_A, PX4_SUB_LAND, MAV_STATE_ACTIVE, LANDED_LANDING),
    "EMERGENCY":      ModeRow(_A, PX4_SUB_LAND, MAV_STATE_EMERGENCY, LANDED_LANDING),
    "SAFE_MODE":      ModeRow(_A, PX4_SUB_LAND, MAV_STATE_CRITICAL, LANDED_LANDING),
})

# A hold (pause in place, or a reposition) shows as AUTO.LOITER while the phase is one a hold pauses.
HOLD_ROW = ModeRow(_A, PX4_SUB_LOITER, MAV_STATE_ACTIVE, LANDED_IN_AIR)
HOLD_SHOWN_IN = frozenset({"CRUISE", "WAYPOINT_TRACK"})
# Offboard control shows as OFFBOARD (main mode 6) in every phase it flies.
OFFBOARD_ROW = ModeRow(PX4_MAIN_OFFBOARD, 0, MAV_STATE_ACTIVE, LANDED_IN_AIR)
OFFBOARD_SHOWN_IN = frozenset({"TAKEOFF", "CRUISE", "WAYPOINT_TRACK"})
# The sticks (PX4's POSCTL and ALTCTL) show in the same phases.
MANUAL_ROWS: Mapping[str, ModeRow] = MappingProxyType({
    "posctl": ModeRow(PX4_MAIN_POSCTL, 0, MAV_STATE_ACTIVE, LANDED_IN_AIR),
    "altctl": ModeRow(PX4_MAIN_ALTCTL, 0, MAV_STATE_ACTIVE, LANDED_IN_AIR),
})
# An orbit and follow-me show as PX4's modes in every phase they fly.
ORBIT_ROW = ModeRow(PX4_MAIN_POSCTL, PX4_SUB_POSCTL_ORBIT, MAV_STATE_ACTIVE, LANDED_IN_AIR)
FOLLOW_ROW = ModeRow(_A, PX4_SUB_FOLLOW_TARGET, MAV_STATE_ACTIVE, LANDED_IN_AIR)
GUIDED_SHOWN_IN = OFFBOARD_SHOWN_IN

# DO_SET_MODE param2/param3 -> VehiclePort command.
SET_MODE_COMMANDS: Mapping[tuple[int, int], str] = MappingProxyType({
    (_A, PX4_SUB_TAKEOFF): "takeoff",
    (_A, PX4_SUB_LOITER): "hold",
    (_A, PX4_SUB_MISSION): "mission_start",
    (_A, PX4_SUB_RTL): "rtl",
    (_A, PX4_SUB_LAND): "land",
    (PX4_MAIN_OFFBOARD, 0): "offboard",
    (PX4_MAIN_POSCTL, 0): "posctl",
    (PX4_MAIN_ALTCTL, 0): "altctl",
    (PX4_MAIN_POSCTL, PX4_SUB_POSCTL_ORBIT): "orbit",
    (_A, PX4_SUB_FOLLOW_TARGET): "follow",
})


# HEARTBEAT base_mode as PX4 sets it in its auto modes and OFFBOARD (every mode here): CUSTOM_MODE_ENABLED | AUTO_ENABLED
# | GUIDED_ENABLED | STABILIZE_ENABLED = 29; SAFETY_ARMED (128) is added while armed.
BASE_MODE_AUTO = 1 | 4 | 8 | 16
# PX4's base_mode in its manual modes (mavlink_main.cpp get_mavlink_mode_and_state): CUSTOM_MODE_ENABLED |
# MANUAL_INPUT_ENABLED | STABILIZE_ENABLED, and GUIDED_ENABLED in POSCTL: 89 POSCTL, 81 ALTCTL.
BASE_MODE_MANUAL: Mapping[str, int] = MappingProxyType({"posctl": 1 | 64 | 16 | 8, "altctl": 1 | 64 | 16})
# PX4's in NAVIGATION_STATE_ORBIT (commander/ModeUtil get_px4_custom_mode): CUSTOM_MODE_ENABLED | MANUAL_INPUT_ENABLED
# | STABILIZE_ENABLED | GUIDED_ENABLED = 89.
BASE_MODE_ORBIT = 1 | 64 | 16 | 8


def custom_mode(main: int, sub: int) -> int:
    """PX4's HEARTBEAT custom_mode: main mode in byte 2, sub mode in byte 3."""
    return (main << 16) | (sub << 24)


def landed_state(state: str, landed: bool) -> int:
    """MAV_LANDED_STATE: on the ground when landed (except while TAKEOFF climbs out),
    otherwise the phase's airborne value."""
    row = MODE_TABLE[state]
    if landed and row.airborne_landed_state != LANDED_TAKEOFF:
        return LANDED_ON_GROUND
    return row.airborne_landed_state
