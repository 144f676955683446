"""The commander's decisions for the orbit and follow-me latches (PX4's commander: DO_ORBIT and DO_SET_MODE 4/8
switch in when the vehicle flies with a valid local position; the flight task then takes the set-points).

Interface: :class:`GuidedCommands` ``(params, orbit, follow, hold, offboard, nav, home, events, heading, manual)``,
called by :class:`~fsw.mode.commander.Commander` only (``heading()`` is the commander's heading: the quad's estimate,
else the steered one):

- ``orbit(t_s, state, request) -> (accepted, reason)``: refused outside TAKEOFF, CRUISE and WAYPOINT_TRACK,
  without a valid estimate, or for the reasons of :func:`fsw.mode.orbit.plan_orbit`; accepted, it releases the
  hold, offboard, manual control and follow-me and engages the orbit (a new DO_ORBIT while orbiting changes it:
  NaN fields keep their value);
- ``follow(t_s, state) -> (accepted, reason)``: the same phases and estimate; releases the hold, offboard, manual
  control and the orbit; "already following" when it follows;
- ``target(t_s, fix)``: one FOLLOW_TARGET fix (a stream: never acked);
- ``check_loss(t_s, state)``: before the TICK, a follow-me without a fix for TARGET_TIMEOUT_S ends in a hold, with
  a ``follow_target_lost`` event (the edge's STATUSTEXT);
- ``release()``: ends both (a hold, a mission_start, offboard, a manual mode).
"""
from __future__ import annotations

from collections.abc import Callable

from fsw.fsm import State
from fsw.interface import FollowTargetFix, FswEvent, OrbitRequest
from fsw.mode.follow import FOLLOW_PHASES, TARGET_TIMEOUT_S, FollowLatch
from fsw.mode.hold import HOLDABLE, HoldLatch
from fsw.mode.manual import ManualLatch
from fsw.mode.offboard import OffboardLatch
from fsw.mode.orbit import ORBIT_PHASES, OrbitLatch, describe, plan_orbit


class GuidedCommands:
    """Orbit and follow-me switch-in, target fixes and target loss; see the module docstring."""

    def __init__(self, params, orbit: OrbitLatch, follow: FollowLatch, hold: HoldLatch, offboard: OffboardLatch,
                 nav, home, events, heading: Callable[[], float], manual: ManualLatch | None = None) -> None:
        self.params = params
        self.manual = manual if manual is not None else ManualLatch()
        self.orbit_latch = orbit
        self.follow_latch = follow
        self.hold = hold
        self.offboard = offboard
        self.nav = nav
        self.home = home
        self.events = events
        self.heading = heading

    def _position(self):
        sol = self.nav.solution
        if sol is None or not sol.initialised or not sol.healthy:
            return None
        return sol.pos_m

    def orbit(self, t_s: float, state: State, request: OrbitRequest | None) -> tuple[bool, str]:
        if state not in ORBIT_PHASES:
            return False, f"rejected: an orbit flies in TAKEOFF, CRUISE or WAYPOINT_TRACK, not {state.name}"
        pos = self._position()
        if pos is None:
            return False, "rejected: no valid local position estimate"
        current = self.orbit_latch.setting if self.orbit_latch.active else None
        home_up_m = self.home.or_here(pos)[2] if self.home is not None else 0.0
        plan = plan_orbit(request or OrbitRequest(), current, pos, self.heading(), home_up_m, self.params)
        if isinstance(plan, str):
            return False, f"rejected: {plan}"
        self.hold.release()
        self.offboard.release()
        self.manual.release()
        self.follow_latch.release()
        self.orbit_latch.engage(plan)
        self.events.add(FswEvent(t_s, "orbit", describe(plan), {
            "radius_m": plan.radius_m, "velocity_mps": plan.velocity_mps, "yaw_behaviour": plan.yaw_behaviour,
            "centre_m": [float(v) for v in plan.centre_m]}))
        return True, describe(plan)

    def follow(self, t_s: float, state: State) -> tuple[bool, str]:
        if state not in FOLLOW_PHASES:
            return False, f"rejected: follow-me flies in TAKEOFF, CRUISE or WAYPOINT_TRACK, not {state.name}"
        pos = self._position()
        if pos is None:
            return False, "rejected: no valid local position estimate"
        if self.follow_latch.active:
            return True, "already following"
        self.hold.release()
        self.offboard.release()
        self.manual.release()
        self.orbit_latch.release()
        self.follow_latch.engage(t_s, pos)
        return True, "following the target" if self.follow_latch.target_pos_m is not None else \
            "follow-me: holding until a FOLLOW_TARGET arrives"

    def target(self, t_s: float, fix: FollowTargetFix | None) -> None:
        if fix is not None:
            self.follow_latch.receive(t_s, fix, self.params)

    def check_loss(self, t_s: float, state: State) -> None:
        latch = self.follow_latch
        if not latch.lost(t_s):
            return
        silence = latch.silence_s(t_s)
        latch.release()
        cause = f"no FOLLOW_TARGET for {silence:.2f} s (> {TARGET_TIMEOUT_S:g} s)"
        self.events.add(FswEvent(t_s, "follow_target_lost", cause, {"silence_s": silence, "cause": cause}))
        if state in HOLDABLE:
            self.hold.start()

    def release(self) -> None:
        self.orbit_latch.release()
        self.follow_latch.release()

    @property
    def active(self) -> bool:
        return self.orbit_latch.active or self.follow_latch.active
