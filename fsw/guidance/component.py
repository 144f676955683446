"""Guidance: the ``guidance`` member of rg_50hz, the set-point of the current flight phase.

Interface: :class:`Guidance` ``(params, nav, phase, hold, home, mission, machine_events, out)``.

- ``run(t_s)``: from the :class:`~fsw.ports.NavPort` solution and the phase's directive
  (:func:`fsw.fsm.behavior_for`): TAKEOFF climbs over its anchor to home + MIS_TAKEOFF_ALT
  (raising TAKEOFF_ALT_REACHED); a mission phase holds at the hold point if the
  :class:`~fsw.mode.hold.HoldLatch` is latched, else flies the mission
  (:class:`~fsw.guidance.mission_flight.MissionFlight`); RETURN_TO_HOME climbs to home +
  RTL_RETURN_ALT and flies home, or to the rally point RTL_TYPE chose (``rally``, a
  :class:`~fsw.guidance.rally.RallyStore`), raising HOME_REACHED; LAND descends at MPC_LAND_SPEED over its
  anchor (after a return: its destination). Writes the :class:`~fsw.ports.GuidancePort` (ENU m/s); nothing
  before the estimate is initialised.
- ``anchor``: the :class:`PhaseAnchor`, where TAKEOFF and LAND hold x, y (ENU m);
  ``on_transition(record)`` re-takes it when the machine enters TAKEOFF or LAND.
- Offboard (:class:`~fsw.mode.offboard.OffboardLatch`, when given and active in TAKEOFF, CRUISE or
  WAYPOINT_TRACK): the latest offboard set-point is the velocity set-point
  (:func:`fsw.guidance.offboard.offboard_velocity`) in place of the phase's; in TAKEOFF, once the vehicle
  is FD_ALT_MIN + OFFBOARD_AIRBORNE_MARGIN_M above home, TAKEOFF_ALT_REACHED ("airborne in offboard") moves the
  machine on to CRUISE, so that a hold after offboard holds where it is rather than finishing a takeoff climb.
- Manual control (:class:`~fsw.mode.manual.ManualLatch`, when given and engaged in those phases): the sticks'
  velocity set-point (:func:`fsw.guidance.manual.manual_velocity`, PX4's POSCTL / ALTCTL), with the same
  airborne rule in TAKEOFF.
- Orbit and follow-me (:class:`~fsw.guidance.guided.GuidedSources`, when given and one is active in its phases):
  their law's set-point in place of the phase's, handed on from TAKEOFF once airborne as for offboard.
- ``reconfigure(params)``: the phases' altitudes and speeds (:class:`~fsw.fsm.PhaseConfig`)
  take effect at once; the phase laws read their gains from the table at every use.
"""
from __future__ import annotations

import numpy as np

from fsw.fsm import Event, GuidanceDirective, PhaseConfig, State, behavior_for
from fsw.fsm.machine import TransitionRecord
from fsw.guidance.guided import GuidedSources
from fsw.guidance.mission_flight import MissionFlight
from fsw.guidance.manual import manual_velocity
from fsw.guidance.offboard import offboard_velocity
from fsw.guidance.phase import PhaseGuidance
from fsw.guidance.rally import RallyStore
from fsw.mode.hold import HoldLatch
from fsw.mode.home import Home
from fsw.mode.manual import MANUAL_PHASES, ManualLatch
from fsw.mode.offboard import OFFBOARD_PHASES, OffboardLatch
from fsw.params import ParamStore
from fsw.ports import GuidancePort, MachineEvents, NavPort, PhasePort

# Above home + FD_ALT_MIN by this much an offboard takeoff counts as airborne (TAKEOFF -> CRUISE): CRUISE's
# minimum-altitude limit (FDIR) then does not catch a vehicle still climbing through it.
OFFBOARD_AIRBORNE_MARGIN_M = 0.5


class PhaseAnchor:
    """Where TAKEOFF and LAND hold x, y (ENU m): home for a landing after RTL, the last waypoint for
    a mission that ends in a landing, else where the phase began (taken at guidance's first step)."""

    def __init__(self, home: Home, mission: MissionFlight, rally: RallyStore | None = None) -> None:
        self.home = home
        self.mission = mission
        self.rally = rally
        self.point_m: np.ndarray | None = None

    def at(self, pos: np.ndarray) -> np.ndarray:
        if self.point_m is None:
            self.point_m = pos.copy()
        return self.point_m

    def clear(self) -> None:
        self.point_m = None

    def on_transition(self, rec: TransitionRecord) -> None:
        if rec.dst in (State.TAKEOFF, State.LAND) and rec.src is not rec.dst:
            self.point_m = None
            if rec.dst is State.LAND and rec.src is State.RETURN_TO_HOME and self.home.position_m is not None:
                home = self.home.position_m
                self.point_m = (self.rally.destination(home) if self.rally is not None else home).copy()
            elif rec.dst is State.LAND and self.mission.lands_at_mission_end:
                self.point_m = self.mission.last_waypoint_m   # on the point, not short of it


class Guidance:
    """The 50 Hz phase guidance of one vehicle; see the module docstring."""

    def __init__(self, params: ParamStore, nav: NavPort, phase: PhasePort, hold: HoldLatch, home: Home,
                 mission: MissionFlight, machine_events: MachineEvents, out: GuidancePort,
                 offboard: OffboardLatch | None = None, manual: ManualLatch | None = None,
                 guided: GuidedSources | None = None, rally: RallyStore | None = None) -> None:
        self.params = params
        self.manual = manual
        self.rally = rally
        self.offboard = offboard
        self.guided = guided
        self.nav = nav
        self.phase = phase
        self.hold = hold
        self.home = home
        self.mission = mission
        self.machine_events = machine_events
        self.out = out
        self.phase_guidance = PhaseGuidance(params)
        self.phases = PhaseConfig.from_params(params)
        self.anchor = PhaseAnchor(home, mission, rally)

    def reconfigure(self, params: ParamStore) -> None:
        self.phases = PhaseConfig.from_params(params)

    def on_transition(self, rec: TransitionRecord) -> None:
        self.anchor.on_transition(rec)

    def _hand_on_when_airborne(self, pos, reason: str) -> None:
        """A set-point source flying TAKEOFF hands the machine on to CRUISE once airborne."""
        airborne_m = self.home.or_here(pos)[2] + self.params["FD_ALT_MIN"] + OFFBOARD_AIRBORNE_MARGIN_M
        if self.phase.state is State.TAKEOFF and pos[2] >= airborne_m:
            self.machine_events.raise_once(Event.TAKEOFF_ALT_REACHED, reason)

    def run(self, t_s: float) -> None:
        sol = self.nav.solution
        if sol is None or not sol.initialised:
            return
        pos = sol.pos_m
        directive = behavior_for(self.phase.state).guidance
        zero = np.zeros(3)
        v_des, v_cons, neighbors = zero, zero, self.out.neighbors
        ob, mc = self.offboard, self.manual
        on_sticks = mc is not None and mc.active and self.phase.state in MANUAL_PHASES
        offboard = ob is not None and ob.active and ob.setpoint is not None and self.phase.state in OFFBOARD_PHASES
        if on_sticks or offboard:
            self.anchor.clear()
            v_des = (manual_velocity(mc, pos, sol.vel_mps, self.params) if on_sticks
                     else offboard_velocity(ob.setpoint, pos, sol.vel_mps, self.params))
            self._hand_on_when_airborne(pos, "airborne on the sticks" if on_sticks else "airborne in offboard")
        elif self.guided is not None and self.guided.flies(self.phase.state):
            self.anchor.clear()
            v_des = self.guided.velocity(t_s, self.phase.state, pos, self.home.or_here(pos)[2], self.params)
            self._hand_on_when_airborne(pos, "airborne in orbit or follow-me")
        elif directive is GuidanceDirective.VERTICAL_CLIMB:
            anchor = self.anchor.at(pos)
            v_des, reached = self.phase_guidance.climb(pos, anchor, self.home.or_here(pos)[2]
                                                       + self.phases.takeoff_alt_m)
            if reached:
                self.machine_events.raise_once(Event.TAKEOFF_ALT_REACHED, "takeoff altitude reached")
        elif directive is GuidanceDirective.FLY_MISSION and self.hold.holding:
            if self.hold.point_m is None:
                self.hold.point_m = pos.copy()
            v_des, _ = self.phase_guidance.climb(pos, self.hold.point_m, float(self.hold.point_m[2]))
            v_des = v_des + self.mission.repulsion(pos)
        elif directive is GuidanceDirective.FLY_MISSION:
            self.anchor.clear()
            v_des, v_cons, neighbors = self.mission.fly(t_s, pos, sol.vel_mps)
        elif directive is GuidanceDirective.RETURN_HOME:
            self.anchor.clear()
            home = self.home.or_here(pos)
            goal = self.rally.destination(home) if self.rally is not None else home
            v_des, reached = self.phase_guidance.return_home(pos, goal, home[2] + self.phases.rtl_return_alt_m)
            v_des = v_des + self.mission.repulsion(pos)
            if reached:
                reason = "over home" if goal is home else "over the rally point"
                self.machine_events.raise_once(Event.HOME_REACHED, reason)
        elif directive is GuidanceDirective.VERTICAL_DESCENT:
            v_des = self.phase_guidance.descend(pos, self.anchor.at(pos), self.phases.land_speed_mps)
        else:
            self.anchor.clear()
        out = self.out
        out.v_des, out.v_cons, out.v_cmd = v_des, v_cons, v_des + v_cons
        out.wp_index, out.neighbors = self.mission.wp_index(t_s), neighbors
