"""Parameters of the flight phases (what :mod:`fsw.fsm.phases` asks guidance to do).

PX4's names where PX4 has the concept; FS_DESC_SPEED is this project's SAFE_MODE descent rate
(PX4 descends a failsafe at MPC_LAND_SPEED; we keep the two separate so SAFE_MODE, flying on a
degraded estimate, can be tuned without touching the nominal landing).
"""
from __future__ import annotations

from fsw.paramdef import ParamDef

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("MIS_TAKEOFF_ALT", 5.0, "m", 0.5, 80.0,
             "TAKEOFF climbs vertically to this height above the takeoff point"),
    ParamDef("RTL_RETURN_ALT", 15.0, "m", 2.0, 150.0,
             "RETURN_TO_HOME climbs to at least this height above home before flying home"),
    ParamDef("RTL_TYPE", 0, "-", 0, 3,
             "Return destination (PX4): 0 closest of home and the rally points, 1 closest rally point "
             "(home if none), 3 as 0 (no mission landing pattern here)", integer=True, values=(0, 1, 3)),
    ParamDef("MPC_LAND_SPEED", 0.7, "m/s", 0.1, 1.0,
             "LAND descent speed; at most 1 m/s so touchdown does not damage the vehicle"),
    ParamDef("FS_DESC_SPEED", 0.8, "m/s", 0.1, 1.0,
             "SAFE_MODE controlled-descent speed on the best remaining estimate"),
)
