"""The orbit latch: the vehicle circles a centre (PX4's orbit, POSCTL.ORBIT 3.1, entered by MAV_CMD_DO_ORBIT).

PX4 reference: src/modules/flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp (applyCommandParameters,
_sanitizeParams, activate) and flight_task_orbit_params.yaml (MC_ORBIT_RAD_MAX, MC_ORBIT_YAW_MOD).

Like the hold and offboard latches the orbit is a set-point source inside the flight-phase machine, not a phase:
it flies only in :data:`ORBIT_PHASES` (TAKEOFF, CRUISE, WAYPOINT_TRACK; in TAKEOFF guidance hands the machine
on to CRUISE once airborne, as for offboard), and every transition to another phase (RETURN_TO_HOME, LAND,
EMERGENCY, SAFE_MODE, IDLE) ends it, so FDIR and SAFE_MODE rule. A hold, a mission_start, offboard,
follow-me or a manual mode (POSCTL, ALTCTL) end it too (the commander).

Interface:
- :func:`plan_orbit` ``(request, current, pos_m, heading_rad, home_up_m, params) -> OrbitSetting | str``: the
  orbit a DO_ORBIT asks for, or why it is refused. PX4's rules: a request's field not given (NaN) keeps the
  current orbit's value, else PX4's default (radius RADIUS_MIN_M 1 m, 1 m/s clockwise, MC_ORBIT_YAW_MOD, the
  centre where the vehicle is, at its altitude); the radius's sign is the direction (positive clockwise seen
  from above); a speed whose centripetal acceleration v²/r reaches ACCEL_MAX_MPS2 (2 m/s²) is slowed to
  √(a·r), as PX4 does ("small radius and low speed is safer"). Refused (PX4 clips some of these silently;
  fsil names them): a radius or speed that is infinite, a radius outside 1 m .. MC_ORBIT_RAD_MAX, a speed
  negative (the radius's sign gives the direction) or beyond VELOCITY_MAX_MPS (10 m/s), a yaw behaviour outside
  0-4, a centre below home + FD_ALT_MIN. Param4 (orbits) is ignored, as PX4 ignores it: the orbit lasts until
  something else is commanded.
- :class:`OrbitSetting`: centre (ENU m), radius (m, > 0), velocity (m/s, signed: + clockwise), yaw behaviour,
  the heading when it was commanded (ENU rad), and ``slowed_from_mps`` (the asked speed when slowed).
- :class:`OrbitLatch`: ``engage(setting)``, ``release()``, ``active``, ``setting``, ``status()`` (an
  :class:`~fsw.interface.OrbitStatus` while active), ``heading_sp_rad`` / ``yaw_rate_rps`` (written by the
  guidance law: the heading set-point, None when uncontrolled), ``on_transition(record)``.

Units: SI, ENU metres about home, headings ENU (0 east, counter-clockwise).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fsw.fsm import State
from fsw.fsm.machine import TransitionRecord
from fsw.interface import OrbitRequest, OrbitStatus
from fsw.paramdef import ParamDef

ORBIT_PHASES = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})

# FlightTaskOrbit.hpp's constants
RADIUS_MIN_M = 1.0
VELOCITY_MAX_MPS = 10.0
ACCEL_MAX_MPS2 = 2.0
DEFAULT_VELOCITY_MPS = 1.0

# ORBIT_YAW_BEHAVIOUR
YAW_FRONT_TO_CENTRE, YAW_HOLD_INITIAL, YAW_UNCONTROLLED, YAW_FRONT_TANGENT, YAW_RC = 0, 1, 2, 3, 4
YAW_BEHAVIOURS = (YAW_FRONT_TO_CENTRE, YAW_HOLD_INITIAL, YAW_UNCONTROLLED, YAW_FRONT_TANGENT, YAW_RC)

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("MC_ORBIT_RAD_MAX", 1000.0, "m", 1.0, 10000.0, "Largest orbit radius DO_ORBIT may ask for (PX4)"),
    ParamDef("MC_ORBIT_YAW_MOD", YAW_FRONT_TO_CENTRE, "-", 0, 4,
             "Yaw behaviour of an orbit whose DO_ORBIT leaves param3 NaN (ORBIT_YAW_BEHAVIOUR): 0 front to the "
             "centre, 1 initial heading, 2 uncontrolled, 3 front tangent to the circle, 4 RC (no sticks: held)",
             integer=True),
)


@dataclass(frozen=True)
class OrbitSetting:
    """One orbit: ``centre_m`` (ENU m), ``radius_m`` (> 0), ``velocity_mps`` (signed, + clockwise seen from
    above), ``yaw_behaviour``, ``initial_heading_rad`` (ENU), ``slowed_from_mps`` (the asked speed, if slowed)."""

    centre_m: np.ndarray
    radius_m: float
    velocity_mps: float
    yaw_behaviour: int
    initial_heading_rad: float
    slowed_from_mps: float | None = None

    @property
    def clockwise(self) -> bool:
        return self.velocity_mps >= 0.0


def _refusal(req: OrbitRequest, params) -> str | None:
    r, v, yaw = req.radius_m, req.velocity_mps, req.yaw_behaviour
    if r is not None and not math.isfinite(r):
        return "the radius is not finite"
    if r is not None and not RADIUS_MIN_M <= abs(r) <= params["MC_ORBIT_RAD_MAX"]:
        return (f"radius {abs(r):g} m outside {RADIUS_MIN_M:g} .. {params['MC_ORBIT_RAD_MAX']:g} m "
                "(MC_ORBIT_RAD_MAX)")
    if v is not None and not math.isfinite(v):
        return "the velocity is not finite"
    if v is not None and not 0.0 <= v <= VELOCITY_MAX_MPS:
        return (f"velocity {v:g} m/s outside 0 .. {VELOCITY_MAX_MPS:g} m/s (the radius's sign gives the direction)")
    if yaw is not None and yaw not in YAW_BEHAVIOURS:
        return f"yaw behaviour {yaw} is not an ORBIT_YAW_BEHAVIOUR (0-4)"
    return None


def plan_orbit(req: OrbitRequest, current: OrbitSetting | None, pos_m: np.ndarray, heading_rad: float,
               home_up_m: float, params) -> OrbitSetting | str:
    """The orbit ``req`` asks for from ``current`` (None: not orbiting), or the reason it is refused."""
    why = _refusal(req, params)
    if why is not None:
        return why
    clockwise = current.clockwise if current is not None else True
    radius = current.radius_m if current is not None else RADIUS_MIN_M
    if req.radius_m is not None:
        clockwise, radius = req.radius_m > 0.0, abs(req.radius_m)
    speed = abs(current.velocity_mps) if current is not None else DEFAULT_VELOCITY_MPS
    speed = req.velocity_mps if req.velocity_mps is not None else speed
    slowed = None
    if speed * speed >= ACCEL_MAX_MPS2 * radius:        # PX4 slows down rather than widen the circle
        slowed, speed = speed, math.sqrt(ACCEL_MAX_MPS2 * radius) * (1.0 - 1e-6)
    centre = current.centre_m.copy() if current is not None else np.asarray(pos_m, float).copy()
    if req.centre_xy_m is not None:
        centre[:2] = req.centre_xy_m
    if req.centre_up_m is not None:
        centre[2] = req.centre_up_m
    floor_m = home_up_m + params["FD_ALT_MIN"]
    if centre[2] < floor_m:
        return (f"orbit altitude {centre[2] - home_up_m:.1f} m above home is below FD_ALT_MIN "
                f"{params['FD_ALT_MIN']:g} m")
    yaw = req.yaw_behaviour if req.yaw_behaviour is not None else (
        current.yaw_behaviour if current is not None else int(params["MC_ORBIT_YAW_MOD"]))
    return OrbitSetting(centre, radius, speed if clockwise else -speed, yaw, heading_rad, slowed)


def describe(setting: OrbitSetting) -> str:
    """The ack's reason: what the vehicle will fly."""
    c = setting.centre_m
    text = (f"orbit r {setting.radius_m:g} m {'clockwise' if setting.clockwise else 'counter-clockwise'} at "
            f"{abs(setting.velocity_mps):.3g} m/s about E {c[0]:.1f} N {c[1]:.1f} U {c[2]:.1f}, "
            f"yaw {setting.yaw_behaviour}")
    if setting.slowed_from_mps is not None:
        text += f" (slowed from {setting.slowed_from_mps:g} m/s: v²/r within {ACCEL_MAX_MPS2:g} m/s²)"
    return text


@dataclass
class OrbitLatch:
    """Whether the vehicle orbits, and what; see the module docstring."""

    active: bool = False
    setting: OrbitSetting | None = None
    heading_sp_rad: float | None = None     # written by the guidance law (ENU rad; None: uncontrolled)
    yaw_rate_rps: float = 0.0               # its feed-forward (ENU, + counter-clockwise)

    def engage(self, setting: OrbitSetting) -> None:
        self.active = True
        self.setting = setting
        self.heading_sp_rad, self.yaw_rate_rps = None, 0.0

    def release(self) -> None:
        self.active = False

    def status(self) -> OrbitStatus | None:
        s = self.setting
        if not self.active or s is None:
            return None
        return OrbitStatus(math.copysign(s.radius_m, s.velocity_mps), tuple(float(v) for v in s.centre_m),
                           s.yaw_behaviour)

    def on_transition(self, record: TransitionRecord) -> None:
        if record.dst not in ORBIT_PHASES:
            self.active = False
