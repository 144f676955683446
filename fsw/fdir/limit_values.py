"""The limit values: what FDIR's limit checker watches, assembled in one place.

Interface: :class:`LimitValues` ``(nav, battery, land, phase, home, actuator, attitude=None, fence=None)``; ``values()`` is
the mapping :meth:`fsw.fdir.manager.FdirManager.check` takes, by the names of
:mod:`fsw.fdir.limits`, None (STALE) where a limit does not apply:

=====================  ==========================================================================
``battery_remaining``  the battery monitor's remaining charge (0..1), always
``alt_m``              altitude above home (m; home at the origin before one is set), in flight
``flight_alt_m``       the same altitude, but only in CRUISE and WAYPOINT_TRACK (the floor's phases)
``tilt_deg``           tilt of the commanded total thrust from vertical (deg), in flight, thrust control;
                       for the 6-DOF quad (an :class:`~fsw.ports.AttitudePort` given) the tilt of
                       the estimated body z axis from world up
``ground_speed_mps``   horizontal speed of the solution (m/s), in flight
``home_dist_m``        horizontal distance from home (m), in flight
``fence_violation_m``  how far the solution's position breaks the uploaded geofence (m; ``fence``, a
                       :class:`~fsw.fdir.geofence.GeofenceStore`), in flight; None when none is uploaded
=====================  ==========================================================================

In flight means: not landed and a phase that flies (:func:`fsw.fsm.behavior_for`); a vehicle on the
ground, or one dead-reckoning after a safe landing, is not flying off. Reads the
:class:`~fsw.ports.NavPort`, :class:`~fsw.ports.LandPort`, :class:`~fsw.ports.PhasePort`,
:class:`~fsw.ports.ActuatorPort` (the previous actuate step's command), home and the battery monitor.
"""
from __future__ import annotations

import math

import numpy as np

from fsw.fdir.geofence import GeofenceStore
from fsw.fsm import State, behavior_for
from fsw.mode.home import Home
from fsw.power.battery import BatteryMonitor
from fsw.ports import ActuatorPort, AttitudePort, LandPort, NavPort, PhasePort


class LimitValues:
    """The values the limit checker watches; see the module docstring."""

    def __init__(self, nav: NavPort, battery: BatteryMonitor, land: LandPort, phase: PhasePort, home: Home,
                 actuator: ActuatorPort, attitude: AttitudePort | None = None,
                 fence: GeofenceStore | None = None) -> None:
        self.nav = nav
        self.battery = battery
        self.land = land
        self.phase = phase
        self.home = home
        self.actuator = actuator
        self.attitude = attitude
        self.fence = fence

    def values(self) -> dict[str, float | None]:
        sol = self.nav.solution
        values: dict[str, float | None] = {"battery_remaining": self.battery.remaining}
        in_flight = not self.land.landed and behavior_for(self.phase.state).in_flight
        if sol is None or not sol.initialised or not in_flight:
            return values
        home = self.home.position_m if self.home.position_m is not None else np.zeros(3)
        alt = float(sol.pos_m[2] - home[2])
        cruising = self.phase.state in (State.CRUISE, State.WAYPOINT_TRACK)
        tilt = self._tilt_deg()
        values.update({
            "alt_m": alt,
            "flight_alt_m": alt if cruising else None,
            "tilt_deg": tilt,
            "ground_speed_mps": float(np.hypot(sol.vel_mps[0], sol.vel_mps[1])),
            "home_dist_m": float(np.hypot(*(sol.pos_m[:2] - home[:2]))),
        })
        if self.fence is not None and self.fence.zones:      # an empty fence adds nothing (STALE)
            values["fence_violation_m"] = self.fence.violation_m((float(sol.pos_m[0]), float(sol.pos_m[1])))
        return values

    def _tilt_deg(self) -> float | None:
        if self.attitude is not None:
            est = self.attitude.estimate
            if est is None:
                return None
            _, x, y, _ = est.q      # body z in ENU has z component 1 - 2(x² + y²)
            return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))
        cmd = self.actuator.cmd
        thrust = cmd.value if cmd.mode == "thrust" else None
        return (math.degrees(math.atan2(math.hypot(thrust[0], thrust[1]), thrust[2]))
                if thrust is not None and thrust[2] > 0 else None)
