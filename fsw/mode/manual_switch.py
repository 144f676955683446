"""The commander's manual-control decisions: the switch into POSCTL / ALTCTL, the RC-loss failsafe, and the
offboard-loss actions that hand the vehicle to the sticks (PX4: src/modules/commander, ModeManagement and
the failsafe framework, failsafe/failsafe.cpp; COM_RC_LOSS_T, NAV_RCL_ACT, COM_OBL_RC_ACT).

Interface: :class:`ManualSwitch` ``(commander, hand, heading)``, used only by :class:`~fsw.mode.commander.Commander`
(the one caller of the flight-phase machine; it hands events through ``hand``, the commander's own entry, and
its ``recover``; ``heading()`` is the commander's heading):

- ``switch(t_s, state, mode) -> (accepted, reason)``: DO_SET_MODE 3 (POSCTL) or 2 (ALTCTL). Refused unless
  sticks arrived within COM_RC_LOSS_T (PX4 refuses a manual mode without manual control input; MAVSDK's
  ``start_position_control`` refuses it too, InputNotSet, before it sends anything), the estimate is healthy
  (POSCTL needs a local position, ALTCTL an altitude: one estimate here) and the phase is ARMED (a takeoff on
  the sticks, the TAKEOFF row's guards), TAKEOFF, CRUISE or WAYPOINT_TRACK. Accepted, it releases the hold,
  offboard, the orbit and follow-me and engages the :class:`~fsw.mode.manual.ManualLatch` at the current heading.
- ``check_loss(t_s)``, before the machine's TICK: an engaged manual mode whose latest sticks are older than
  COM_RC_LOSS_T is lost; the latch is released and NAV_RCL_ACT carried out (1 Hold, 2 RTL, 3 LAND, 5 flight
  termination), with a ``manual_loss`` event (the STATUSTEXT "Failsafe activated: <action>, manual control
  lost (...)"), on the first 100 Hz tick past COM_RC_LOSS_T: within COM_RC_LOSS_T + one tick.
- ``offboard_fallback(t_s, action) -> (name, cause suffix)``: COM_OBL_RC_ACT 0 Position, 1 Altitude, 2 Manual
  when sticks are available: 0 engages POSCTL, 1 and 2 ALTCTL (fsil has no stabilised mode: the point mass
  has no attitude to stabilise, so ALTCTL, the closest mode that flies, stands for PX4's Manual); without
  sticks PX4's failsafe framework moves on to the next action that can run, which is Hold here (the pilot
  modes need manual control; Hold needs only the position estimate). Returns the action flown.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from fsw.fdir.recovery import ActionKind
from fsw.fsm import Event, State
from fsw.fsm.machine import TransitionRecord
from fsw.interface import FswEvent
from fsw.mode.hold import HOLDABLE
from fsw.mode.manual import (ALTCTL, MANUAL_ENTRY, MANUAL_PHASES, MODE_NAMES, POSCTL, RCL_ACTIONS, RCL_LAND,
                             RCL_RETURN, RCL_TERMINATE, loss_cause)

if TYPE_CHECKING:
    from fsw.mode.commander import Commander

# COM_OBL_RC_ACT's pilot modes -> the manual mode flown (when sticks are available)
OBL_PILOT_MODES = {0: (POSCTL, "Position"), 1: (ALTCTL, "Altitude"), 2: (ALTCTL, "Manual")}


class ManualSwitch:
    """Manual control's switch-in and failsafes, for the commander; see the module docstring."""

    def __init__(self, commander: Commander, hand: Callable[..., TransitionRecord],
                 heading: Callable[[], float]) -> None:
        self.c = commander
        self.hand = hand            # the commander's one entry into the machine: hand(event, t_s, reason)
        self.heading = heading      # the commander's heading (ENU rad)

    @property
    def latch(self):
        return self.c.manual

    def switch(self, t_s: float, state: State, mode: str) -> tuple[bool, str]:
        loss_s = self.c.params["COM_RC_LOSS_T"]
        if state not in MANUAL_ENTRY:
            return False, (f"rejected: {MODE_NAMES[mode]} flies from ARMED, TAKEOFF, CRUISE or WAYPOINT_TRACK, "
                           f"not {state.name}")
        if not self.latch.available(t_s, loss_s):
            return False, f"rejected: no manual control input in the last {loss_s:g} s (COM_RC_LOSS_T)"
        sol = self.c.nav.solution
        if sol is None or not sol.initialised or not sol.healthy:
            return False, "rejected: no valid local position estimate"
        if self.latch.mode == mode and state in MANUAL_PHASES:
            return True, f"already {MODE_NAMES[mode]}"
        if state is State.ARMED:       # a takeoff on the sticks: the machine's row and guards
            record = self.hand(Event.TAKEOFF, t_s, f"command {mode}")
            if not record.accepted:
                return False, record.reason
        self.c.hold.release()
        self.c.offboard.release()
        self.c.guided.release()         # orbit and follow-me: the four pilots are mutually exclusive
        self.latch.engage(mode, self.heading())
        return True, f"{MODE_NAMES[mode]} control on the sticks"

    def check_loss(self, t_s: float) -> None:
        loss_s = self.c.params["COM_RC_LOSS_T"]
        if not self.latch.lost(t_s, loss_s):
            return
        self.latch.release()
        action = int(self.c.params["NAV_RCL_ACT"])
        silence_s = t_s - (self.latch.last_rx_s or 0.0)
        cause = loss_cause(silence_s, loss_s)
        self.c.events.add(FswEvent(t_s, "manual_loss", cause, {
            "action": RCL_ACTIONS.get(action, "Hold"), "silence_s": silence_s, "cause": cause}))
        if action == RCL_RETURN:
            self.hand(Event.RTL, t_s, cause)
        elif action == RCL_LAND:
            self.hand(Event.LAND, t_s, cause)
        elif action == RCL_TERMINATE:
            self.c.recover(t_s, ActionKind.TERMINATE, cause)
        elif self.c.machine.state in HOLDABLE:      # RCL_HOLD (the table refuses any other value)
            self.c.hold.start()

    def offboard_fallback(self, t_s: float, action: int) -> str:
        """Carry out a pilot-mode COM_OBL_RC_ACT (0-2); returns the action's name as flown."""
        mode, name = OBL_PILOT_MODES[action]
        if self.latch.available(t_s, self.c.params["COM_RC_LOSS_T"]) and self.c.machine.state in MANUAL_PHASES:
            self.latch.engage(mode, self.heading())
            return name
        if self.c.machine.state in HOLDABLE:
            self.c.hold.start()
        return "Hold"
