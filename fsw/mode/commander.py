"""The commander: the ``mode`` member of rg_100hz, and the one path into the flight-phase machine.

Interface: :class:`Commander` ``(params, ports..., fdir, battery, hold, home, mission)``.

- ``run(t_s)`` (the mode member): decides the operator commands of the :class:`~fsw.ports.CommandQueue`
  in arrival order (hold, mission upload, set-current and set-speed here, the rest as machine
  events) and acks each on the :class:`~fsw.ports.AckPort`; then hands the machine the queued
  :class:`~fsw.ports.MachineEvents` in order, then a TICK; then logs the transitions.
- Offboard (:class:`~fsw.mode.offboard.OffboardLatch`): an ``offboard_setpoint`` command is one set-point
  of the stream, stored (in the local frame, rotated by the heading: the quad's estimate, the point
  mass's steered heading) and not acked; ``offboard`` switches to it as PX4's commander does: refused
  unless a set-point arrived within COM_OF_LOSS_T (PX4's OffboardChecks), the estimate is healthy and the
  phase is one offboard flies (ARMED hands the machine a TAKEOFF, with its guards); a ``hold`` or a
  ``mission_start`` ends it. Before the TICK, an active offboard whose latest set-point is older than
  COM_OF_LOSS_T is lost: the latch is released and COM_OBL_RC_ACT carried out (3 RTL and 4 LAND as
  machine events, 5 a hold where the vehicle is, 6 a flight termination through ``recover``), with an
  ``offboard_loss`` event, the tick the silence exceeds COM_OF_LOSS_T (so within COM_OF_LOSS_T + one tick);
  COM_OBL_RC_ACT 0-2 (PX4's pilot modes) fly the sticks when they stream, else hold
  (:meth:`~fsw.mode.manual_switch.ManualSwitch.offboard_fallback`).
- Manual control (:class:`~fsw.mode.manual.ManualLatch`, decided by :class:`~fsw.mode.manual_switch.ManualSwitch`):
  a ``manual_control`` command is one message of the stick stream, stored and not acked; ``posctl`` and
  ``altctl`` switch to PX4's POSCTL / ALTCTL (refused without sticks within COM_RC_LOSS_T); a ``hold``, a
  ``mission_start``, ``offboard``, an orbit or follow-me ends them; before the TICK, a manual mode whose sticks
  are older than COM_RC_LOSS_T is lost and NAV_RCL_ACT carried out (``manual_loss`` event).
- Orbit and follow-me (:class:`~fsw.mode.guided.GuidedCommands`: :mod:`fsw.mode.orbit`, :mod:`fsw.mode.follow`):
  ``orbit`` (DO_ORBIT) and ``follow`` (DO_SET_MODE 4/8) are decided there, ``follow_target`` fixes are a stream
  (stored, never acked), and before the TICK a follow-me without a fix for 3 s ends in a hold. A ``hold``, a
  ``mission_start``, ``offboard`` or a manual mode ends them. Offboard, orbit, follow-me and manual control
  are mutually exclusive: each one's switch-in releases the other three.
- Geofence and rally points (``set_geofence``, ``set_rally``): handed to the
  :class:`~fsw.fdir.geofence.GeofenceStore` and :class:`~fsw.guidance.rally.RallyStore` when given.
- ``recover(t_s, kind, cause)``: every recovery action that concerns the flight phase (RTL, LAND, HOLD,
  EMERGENCY, TERMINATE) enters the machine here and nowhere else; HOLD (GF_ACTION 2) holds where the
  vehicle is, ending offboard, orbit, follow-me and manual control, in a phase a hold pauses (elsewhere it
  changes nothing). TERMINATE sets the
  :class:`~fsw.mode.termination.TerminationLatch` (actuate cuts the motors from then on; event
  ``termination``) and is then handed over as EMERGENCY, so the machine ends in SAFE_MODE. RTL and LAND are queued and handed to
  the machine by the next ``run`` (the same tick when FDIR found the fault in rg_100hz, whose
  ``mode`` member runs after ``navigate`` and ``fdir``). EMERGENCY is handed to the machine at
  once, for two reasons: the 10 Hz watchdog exists to catch a hung rg_100hz group, and that is
  the group ``run`` belongs to, so a queued EMERGENCY would never reach the machine while the
  fault it answers lasts; and a latched fault must put the machine in EMERGENCY before any
  command of the same tick is decided (an ARM or TAKEOFF must not be accepted against the phase
  the fault just ended). The machine then leaves EMERGENCY for SAFE_MODE on its next event.
- ``state`` (also published on the :class:`~fsw.ports.PhasePort` after every event), ``machine``
  (its ``history``; read only: only this class hands it events), ``guards()``.
- ``transition_out``: the components told of each transition, in order, after it is logged as
  a ``transition`` event (home on arming, the hold latch, the rally store's return destination, guidance's
  phase anchor).

Guards: gps_lock (a GPS aiding the solution), ekf_healthy, battery_ok (remaining > BAT_LOW_THR),
prearm_checks_ok (no FDIR fault latched), landed, armed. Speeds are m/s, points ENU m.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from fsw.fdir.geofence import GeofenceStore
from fsw.fdir.manager import FdirManager
from fsw.fdir.recovery import ActionKind
from fsw.fsm import Event, FlightPhaseMachine, GuardInputs, State, motors_armed
from fsw.fsm.machine import TransitionRecord
from fsw.guidance.mission import BACK_TO_DEFAULT
from fsw.guidance.mission_flight import MissionFlight
from fsw.guidance.rally import RallyStore
from fsw.interface import Command, CommandAck, FswEvent
from fsw.mode.follow import FollowLatch
from fsw.mode.guided import GuidedCommands
from fsw.mode.hold import HOLDABLE, HoldLatch
from fsw.mode.manual import ALTCTL, POSCTL, ManualLatch
from fsw.mode.manual_switch import OBL_PILOT_MODES, ManualSwitch
from fsw.mode.offboard import (OBL_ACTIONS, OBL_LAND, OBL_RETURN, OBL_TERMINATE, OFFBOARD_ENTRY,
                               OFFBOARD_PHASES, OffboardLatch)
from fsw.mode.orbit import OrbitLatch
from fsw.mode.termination import TerminationLatch
from fsw.params import ParamStore
from fsw.power.battery import BatteryMonitor
from fsw.ports import AckPort, AttitudePort, CommandQueue, EventLog, LandPort, MachineEvents, NavPort, PhasePort

EVENT_OF_COMMAND = {"arm": Event.ARM, "disarm": Event.DISARM, "takeoff": Event.TAKEOFF,
                  "mission_start": Event.MISSION_START, "rtl": Event.RTL, "land": Event.LAND,
                  "reset": Event.OPERATOR_RESET}
# A command whose goal already holds is acknowledged as done (PX4 acks RTL while returning),
# although the machine's row for it is a "stay".
COMMAND_GOALS = {
    "arm": frozenset({State.PRE_ARM, State.ARMED, State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK,
                      State.RETURN_TO_HOME, State.LAND}),
    "disarm": frozenset({State.IDLE}), "takeoff": frozenset({State.TAKEOFF}),
    "rtl": frozenset({State.RETURN_TO_HOME}), "land": frozenset({State.LAND, State.SAFE_MODE}),
}
MISSION_END_ACTIONS = ("rtl", "land", "hold")    # what a mission does at its last waypoint (Command.end_action)
RECOVERY_EVENTS = {ActionKind.RTL: Event.RTL, ActionKind.LAND: Event.LAND}

TransitionObserver = Callable[[TransitionRecord], None]


class Commander:
    """Commands, the hold latch's commands, and the flight-phase machine; see the module docstring."""

    def __init__(self, params: ParamStore, commands: CommandQueue, machine_events: MachineEvents,
                 phase: PhasePort, nav: NavPort, land: LandPort, acks: AckPort, events: EventLog,
                 fdir: FdirManager, battery: BatteryMonitor, hold: HoldLatch, mission: MissionFlight,
                 termination: TerminationLatch | None = None, offboard: OffboardLatch | None = None,
                 attitude: AttitudePort | None = None, manual: ManualLatch | None = None,
                 orbit: OrbitLatch | None = None, follow: FollowLatch | None = None, home=None,
                 geofence: GeofenceStore | None = None, rally: RallyStore | None = None) -> None:
        self.params = params
        self.manual = manual if manual is not None else ManualLatch()
        self.manual_switch = ManualSwitch(self, self._hand, self._heading_rad)
        self.geofence = geofence
        self.rally = rally
        self.offboard = offboard if offboard is not None else OffboardLatch()
        self.attitude = attitude          # the quad's estimate: the heading body-frame set-points turn with
        self._last_run_s: float | None = None
        self.commands = commands
        self.machine_events = machine_events
        self.phase = phase
        self.nav = nav
        self.land = land
        self.acks = acks
        self.events = events
        self.fdir = fdir
        self.battery = battery
        self.hold = hold
        self.mission = mission
        self.termination = termination if termination is not None else TerminationLatch()
        self.machine = FlightPhaseMachine()
        self.phase.state = self.machine.state
        self.transition_out: Sequence[TransitionObserver] = ()
        self._history_seen = 0
        self._landing_at_home = False                     # LAND began at the end of a return home
        self.guided = GuidedCommands(params, orbit if orbit is not None else OrbitLatch(),
                                     follow if follow is not None else FollowLatch(), hold, self.offboard, nav,
                                     home, events, self._heading_rad, self.manual)

    @property
    def state(self) -> State:
        return self.machine.state

    # -- the mode member ------------------------------------------------------------------------
    def run(self, t_s: float) -> None:
        if self._last_run_s is not None:
            self.offboard.advance_heading(t_s - self._last_run_s)
            self.manual.advance_heading(t_s - self._last_run_s, self.params)
        self._last_run_s = t_s
        for cmd in self.commands.take():
            if cmd.name == "offboard_setpoint":     # a stream, not a command: stored, never acked
                self._offboard_setpoint(t_s, cmd)
                continue
            if cmd.name == "manual_control":        # the stick stream: stored, never acked
                if cmd.sticks is not None:
                    self.manual.receive(t_s, cmd.sticks)
                continue
            if cmd.name == "follow_target":         # a stream too
                self.guided.target(t_s, cmd.target)
                continue
            accepted, reason = self._command(t_s, cmd)
            self.acks.acks.append(CommandAck(cmd.seq, cmd.name, accepted, reason))
        for event, reason in self.machine_events.take():
            self._hand(event, t_s, reason)
        self._check_offboard_loss(t_s)
        self.manual_switch.check_loss(t_s)
        self.guided.check_loss(t_s, self.machine.state)
        self._hand(Event.TICK, t_s)
        self._log_transitions()

    def recover(self, t_s: float, kind: ActionKind, cause: str) -> None:
        """A recovery action for the flight phase (see the module docstring for its timing)."""
        if kind is ActionKind.TERMINATE and not self.termination.terminated:
            self.termination.terminate(t_s, cause)
            self.events.add(FswEvent(t_s, "termination", cause, {"cause": cause}))
        if kind is ActionKind.HOLD:
            if self.machine.state in HOLDABLE:
                self.offboard.release()
                self.manual.release()
                self.guided.release()
                self.hold.start()
            return
        if kind in (ActionKind.EMERGENCY, ActionKind.TERMINATE):
            self._hand(Event.FAULT, t_s, cause)
            self._log_transitions()
        else:
            self.machine_events.push(RECOVERY_EVENTS[kind], cause)

    def guards(self) -> GuardInputs:
        sol = self.nav.solution
        remaining = self.battery.remaining
        return GuardInputs(
            gps_lock=sol is not None and sol.gps is not None and any(a.startswith("gps") for a in sol.aiding),
            ekf_healthy=sol is not None and sol.healthy,
            battery_ok=remaining is not None and remaining > self.params["BAT_LOW_THR"],
            prearm_checks_ok=self.fdir.primary_fault is None,
            landed=self.land.landed,
            armed=motors_armed(self.machine.state, self.land.landed))

    def _hand(self, event: Event, t_s: float, reason: str = "") -> TransitionRecord:
        """The machine's only entry: one event, then the phase port is brought up to date."""
        record = self.machine.handle(event, t_s, self.guards(), reason)
        self.phase.state = self.machine.state
        return record

    def _log_transitions(self) -> None:
        for rec in self.machine.history[self._history_seen:]:
            self.events.add(FswEvent(rec.t_s, "transition", rec.dst.name, {
                "src": rec.src.name, "dst": rec.dst.name, "event": rec.event.name,
                "accepted": rec.accepted, "reason": rec.reason,
                "guards": {name: ok for name, ok in rec.guard_results}}))
            if rec.dst is State.LAND and rec.src is not State.LAND:
                self._landing_at_home = rec.src is State.RETURN_TO_HOME
            for observer in self.transition_out:
                observer(rec)
        self._history_seen = len(self.machine.history)

    # -- commands -------------------------------------------------------------------------------
    def _command(self, t_s: float, cmd: Command) -> tuple[bool, str]:
        """One operator command: (accepted, reason). Hold and the mission upload are handled
        here; the rest are events of the flight-phase machine."""
        state = self.machine.state
        if cmd.name == "set_mission":
            return self._set_mission(cmd.waypoints_m, cmd.leg_speeds_mps, cmd.end_action)
        if cmd.name == "set_geofence" and self.geofence is not None:
            return self.geofence.load(cmd.fence)
        if cmd.name == "set_rally" and self.rally is not None:
            return self.rally.load(cmd.waypoints_m)
        if cmd.name == "set_current":
            count = self.mission.waypoint_count
            if not 0 <= cmd.index < count:
                return False, f"rejected: no waypoint {cmd.index} in a mission of {count}"
            self.mission.jump(cmd.index)
            return True, f"current waypoint {cmd.index}"
        if cmd.name == "set_speed":
            return self._set_speed(cmd.speed_mps)
        if cmd.name == "hold":
            return self._hold(state, cmd)
        if cmd.name == "offboard":
            return self._offboard(t_s, state)
        if cmd.name in (POSCTL, ALTCTL):
            return self.manual_switch.switch(t_s, state, cmd.name)
        if cmd.name == "orbit":
            return self.guided.orbit(t_s, state, cmd.orbit)
        if cmd.name == "follow":
            return self.guided.follow(t_s, state)
        if cmd.name == "mission_start" and self.mission.waypoint_count == 0:
            return False, "rejected: no mission loaded"
        pilot = self.offboard.active or self.guided.active or self.manual.active
        if cmd.name == "mission_start" and pilot and state in HOLDABLE:
            what = ("offboard" if self.offboard.active else "manual control" if self.manual.active
                    else "orbit" if self.guided.orbit_latch.active else "follow-me")
            self.offboard.release()
            self.manual.release()
            self.guided.release()
            self.hold.release()
            return True, f"mission resumed after {what}"
        if cmd.name == "mission_start" and self.hold.holding and state in HOLDABLE:
            self.hold.release()
            return True, "mission resumed"
        event = EVENT_OF_COMMAND.get(cmd.name)
        if event is None:   # bad input is refused and changes nothing
            return False, f"unknown command {cmd.name!r}"
        record = self._hand(event, t_s, f"command {cmd.name}")
        if record.accepted and cmd.name == "takeoff":
            self.hold.start()       # as PX4: take off, then hold at MIS_TAKEOFF_ALT
        if record.accepted and cmd.name == "mission_start":
            self.hold.release()
        if not record.accepted and state in COMMAND_GOALS.get(cmd.name, ()):
            return True, f"already {state.name}"
        if not record.accepted and cmd.name == "rtl" and state is State.LAND and self._landing_at_home:
            return True, "already landing at home after the return"
        return record.accepted, record.reason

    def _hold(self, state: State, cmd: Command) -> tuple[bool, str]:
        if state not in HOLDABLE:
            return False, f"rejected: hold pauses TAKEOFF, CRUISE or WAYPOINT_TRACK, not {state.name}"
        target = np.asarray(cmd.waypoints_m[0], dtype=float) if cmd.waypoints_m else None
        if target is not None and (target.shape != (3,) or not np.all(np.isfinite(target))):
            return False, "rejected: the hold point is not a finite ENU point"
        self.hold.start()
        self.offboard.release()
        self.manual.release()
        self.guided.release()
        climbing = state is State.TAKEOFF     # the climb finishes first; the hold begins at its top
        if target is not None:      # a reposition: fly to the point and hold there
            self.hold.point_m = target
            return True, "flying to the hold point" + (" after the takeoff climb" if climbing else "")
        return True, "holding at MIS_TAKEOFF_ALT once the climb ends" if climbing else "holding position"

    # -- offboard -------------------------------------------------------------------------------
    def _heading_rad(self) -> float:
        """The heading (ENU rad) body-frame set-points turn with: the quad's estimate, else the steered one."""
        est = self.attitude.estimate if self.attitude is not None else None
        return float(est.euler_enu[2]) if est is not None else self.offboard.heading_rad

    def _offboard_setpoint(self, t_s: float, cmd: Command) -> None:
        sp = cmd.setpoint
        if sp is None or (sp.attitude_q is not None and self.attitude is None):
            return      # the point mass has no attitude to set (the edge refuses it with a reason)
        sol = self.nav.solution
        self.offboard.receive(t_s, sp, sol.pos_m if sol is not None and sol.initialised else None,
                              self._heading_rad())

    def _offboard(self, t_s: float, state: State) -> tuple[bool, str]:
        """PX4's switch into OFFBOARD: a fresh set-point, a usable estimate, a phase offboard may fly."""
        loss_s = self.params["COM_OF_LOSS_T"]
        if state not in OFFBOARD_ENTRY:
            return False, f"rejected: offboard flies from ARMED, TAKEOFF, CRUISE or WAYPOINT_TRACK, not {state.name}"
        if not self.offboard.available(t_s, loss_s):
            return False, f"rejected: no offboard set-point in the last {loss_s:g} s (COM_OF_LOSS_T)"
        sol = self.nav.solution
        if sol is None or not sol.initialised or not sol.healthy:
            return False, "rejected: no valid local position estimate"
        if self.offboard.active and state in OFFBOARD_PHASES:
            return True, "already offboard"
        if state is State.ARMED:       # a takeoff under offboard control: the machine's row and guards
            record = self._hand(Event.TAKEOFF, t_s, "command offboard")
            if not record.accepted:
                return False, record.reason
        self.hold.release()
        self.manual.release()
        self.guided.release()
        self.offboard.engage(self._heading_rad())
        return True, "offboard control"

    def _check_offboard_loss(self, t_s: float) -> None:
        loss_s = self.params["COM_OF_LOSS_T"]
        if not self.offboard.lost(t_s, loss_s):
            return
        self.offboard.release()
        action = int(self.params["COM_OBL_RC_ACT"])
        silence_s = t_s - (self.offboard.last_rx_s or 0.0)
        cause = f"offboard set-points lost ({silence_s:.2f} s > COM_OF_LOSS_T {loss_s:g} s)"
        flown = (self.manual_switch.offboard_fallback(t_s, action) if action in OBL_PILOT_MODES
                 else OBL_ACTIONS.get(action, "Hold"))
        self.events.add(FswEvent(t_s, "offboard_loss", cause, {
            "action": flown, "silence_s": silence_s, "cause": cause}))
        if action == OBL_RETURN:
            self._hand(Event.RTL, t_s, cause)
        elif action == OBL_LAND:
            self._hand(Event.LAND, t_s, cause)
        elif action == OBL_TERMINATE:
            self.recover(t_s, ActionKind.TERMINATE, cause)
        elif action not in OBL_PILOT_MODES:       # OBL_HOLD (the table refuses any other value)
            if self.machine.state in HOLDABLE:
                self.hold.start()

    def _set_mission(self, waypoints_m: tuple, leg_speeds_mps: tuple = (),
                     end_action: str = "rtl") -> tuple[bool, str]:
        """Replace the mission; it starts again from its first waypoint. An empty mission while
        flying one holds the vehicle where it is, so that it does not count as complete."""
        points = np.asarray(waypoints_m, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(points)):
            return False, "rejected: a waypoint is not finite"
        if leg_speeds_mps and len(leg_speeds_mps) != points.shape[0]:
            return False, f"rejected: {len(leg_speeds_mps)} leg speeds for {points.shape[0]} waypoints"
        if not all(math.isnan(v) or _speed_ok(v) for v in leg_speeds_mps):
            return False, "rejected: a leg speed is neither positive nor 0 (back to MPC_XY_CRUISE)"
        if end_action not in MISSION_END_ACTIONS:
            return False, f"rejected: mission end {end_action!r} is not one of {MISSION_END_ACTIONS}"
        self.mission.load(points, tuple(float(v) for v in leg_speeds_mps), end_action)
        if points.shape[0] == 0 and self.machine.state in HOLDABLE:
            self.hold.start()
        return True, f"mission of {points.shape[0]} waypoints loaded"

    def _set_speed(self, speed_mps: float) -> tuple[bool, str]:
        if not self.mission.flies_own_mission:
            return False, "rejected: a follower flies at its leader's speed"
        if not _speed_ok(speed_mps):
            return False, f"rejected: {speed_mps:g} m/s is neither positive nor 0 (back to MPC_XY_CRUISE)"
        if speed_mps == BACK_TO_DEFAULT:
            self.mission.set_speed(None)
            return True, "cruise speed back to MPC_XY_CRUISE"
        self.mission.set_speed(float(speed_mps))
        limit = self.params["MPC_XY_VEL_MAX"]
        return True, f"cruise speed {min(speed_mps, limit):g} m/s" + (
            f" (asked {speed_mps:g}: MPC_XY_VEL_MAX)" if speed_mps > limit else "")


def _speed_ok(speed_mps: float) -> bool:
    """A speed to fly (m/s, finite and positive) or BACK_TO_DEFAULT; MPC_XY_VEL_MAX limits it in flight."""
    return speed_mps == BACK_TO_DEFAULT or 0.0 < speed_mps < math.inf
