"""The manual latch: a pilot's sticks (MANUAL_CONTROL) fly the vehicle in PX4's POSCTL (main mode 3) or ALTCTL
(main mode 2). PX4's references: src/modules/commander (mode requirements: both modes need manual control
input, POSCTL a local position, ALTCTL an altitude; the RC-loss failsafe, COM_RC_LOSS_T -> NAV_RCL_ACT) and
src/modules/flight_mode_manager/tasks/ManualPosition, ManualAltitude (what the sticks command; the laws are
:mod:`fsw.guidance.manual`).

Manual control is a set-point source inside the flight-phase machine, as offboard is
(:mod:`fsw.mode.offboard`): it flies only in :data:`MANUAL_PHASES` (TAKEOFF, CRUISE, WAYPOINT_TRACK), a switch
from ARMED hands the machine a TAKEOFF with its guards, and every transition into another phase (RETURN_TO_HOME,
LAND, EMERGENCY, SAFE_MODE, IDLE) ends it, so FDIR, the fences and SAFE_MODE rule as in every other phase. A
``hold``, a ``mission_start`` or a switch to offboard, an orbit or follow-me ends it too; a switch to a manual
mode ends those.

Interface: :class:`ManualLatch`:

- ``receive(t_s, sticks)``: one :class:`~fsw.interface.ManualSticks` of the stream; ``last_rx_s`` when the
  latest arrived (simulated s), ``sticks`` the latest;
- ``available(t_s, loss_s)``: sticks arrived within ``loss_s`` (COM_RC_LOSS_T): PX4's
  ``manual_control_signal_lost`` is False;
- ``engage(mode, heading_rad)`` with mode :data:`POSCTL` or :data:`ALTCTL`; ``release()``; ``mode`` ("" when
  not flying the sticks), ``active``; ``lost(t_s, loss_s)``: active and the latest sticks are older than
  ``loss_s``;
- ``heading_rad`` (ENU): the heading the sticks' forward points along: taken at the engage, turned by the yaw
  stick (``advance_heading(dt_s, params)``: yaw rate = the yaw stick through MPC_HOLD_DZ and MPC_YAW_EXPO,
  times MPC_MAN_Y_MAX; clockwise stick turns the heading clockwise, ENU negative); ``yaw_rate_rps`` (ENU);
- ``hold_m``: the position lock of the laws (ENU m, None per axis while the sticks move the vehicle);
- ``on_transition(record)``: ends manual control outside :data:`MANUAL_PHASES`.

Parameters (:data:`PARAMS`, PX4's names, defaults and ranges): COM_RC_LOSS_T and NAV_RCL_ACT (1 Hold, 2 Return,
3 Land, 5 Terminate; PX4's 6 Disarm is refused, it would disarm in the air), MPC_VEL_MANUAL, MPC_Z_VEL_MAX_UP,
MPC_Z_VEL_MAX_DN, MPC_MAN_Y_MAX, MPC_HOLD_DZ and the stick expos MPC_XY_MAN_EXPO, MPC_Z_MAN_EXPO, MPC_YAW_EXPO.
RC loss acts only while a manual mode flies (PX4 with COM_RCL_EXCEPT excepting mission, hold and offboard):
a script that stops its sticks after leaving POSCTL is not failsafed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from fsw.fsm.machine import TransitionRecord
from fsw.interface import ManualSticks
from fsw.mode.offboard import OFFBOARD_ENTRY, OFFBOARD_PHASES
from fsw.paramdef import ParamDef

MANUAL_PHASES = OFFBOARD_PHASES
MANUAL_ENTRY = OFFBOARD_ENTRY          # ARMED starts a takeoff on the sticks (the machine's TAKEOFF row)
POSCTL, ALTCTL = "posctl", "altctl"
MODE_NAMES = {POSCTL: "Position", ALTCTL: "Altitude"}   # PX4's words ("Switching to Position ...")

# NAV_RCL_ACT values carried out here -> PX4's name for them
RCL_HOLD, RCL_RETURN, RCL_LAND, RCL_TERMINATE = 1, 2, 3, 5
RCL_ACTIONS = {RCL_HOLD: "Hold", RCL_RETURN: "Return", RCL_LAND: "Land", RCL_TERMINATE: "Terminate"}

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("COM_RC_LOSS_T", 0.5, "s", 0.0, 35.0,
             "Manual control (MANUAL_CONTROL) silence after which it is lost: no switch to POSCTL/ALTCTL, and "
             "in those modes NAV_RCL_ACT"),
    ParamDef("NAV_RCL_ACT", RCL_RETURN, "-", RCL_HOLD, RCL_TERMINATE,
             "Action on manual control loss in POSCTL or ALTCTL (PX4's values): 1 Hold, 2 Return, 3 Land, "
             "5 Terminate; 6 (disarm) is not supported", integer=True, values=tuple(RCL_ACTIONS)),
    ParamDef("MPC_VEL_MANUAL", 10.0, "m/s", 3.0, 20.0,
             "Horizontal velocity at full stick in POSCTL (and ALTCTL: the point mass's tilt equivalent)"),
    ParamDef("MPC_Z_VEL_MAX_UP", 3.0, "m/s", 0.5, 8.0, "Climb rate at full throttle stick (POSCTL, ALTCTL)"),
    ParamDef("MPC_Z_VEL_MAX_DN", 1.5, "m/s", 0.5, 4.0, "Descent rate at zero throttle stick (POSCTL, ALTCTL)"),
    ParamDef("MPC_MAN_Y_MAX", 150.0, "deg/s", 0.0, 400.0, "Yaw rate at full yaw stick (POSCTL, ALTCTL)"),
    ParamDef("MPC_HOLD_DZ", 0.1, "-", 0.0, 1.0,
             "Stick deadzone (fraction of full stick): inside it an axis is centred and the position or "
             "altitude is held"),
    ParamDef("MPC_XY_MAN_EXPO", 0.6, "-", 0.0, 1.0, "Horizontal stick expo (0 linear, 1 cubic)"),
    ParamDef("MPC_Z_MAN_EXPO", 0.6, "-", 0.0, 1.0, "Throttle stick expo (0 linear, 1 cubic)"),
    ParamDef("MPC_YAW_EXPO", 0.6, "-", 0.0, 1.0, "Yaw stick expo (0 linear, 1 cubic)"),
)


def expo_deadzone(value: float, expo: float, deadzone: float) -> float:
    """PX4's math::expo_deadzone: the stick (-1..1) with the deadzone removed and rescaled to reach ±1 at full
    stick, then the expo curve (1 - e)·x + e·x³."""
    x = max(-1.0, min(1.0, value))
    if abs(x) <= deadzone or deadzone >= 1.0:
        return 0.0
    x = (x - math.copysign(deadzone, x)) / (1.0 - deadzone)
    return (1.0 - expo) * x + expo * x ** 3


@dataclass
class ManualLatch:
    """The stick stream and whether it flies the vehicle; see the module docstring."""

    mode: str = ""
    sticks: ManualSticks | None = None
    last_rx_s: float | None = None
    heading_rad: float = math.pi / 2      # ENU; north until an engage takes the vehicle's
    yaw_rate_rps: float = 0.0             # ENU, + counter-clockwise
    hold_m: list = field(default_factory=lambda: [None, None, None])
    received: int = 0

    @property
    def active(self) -> bool:
        return bool(self.mode)

    def receive(self, t_s: float, sticks: ManualSticks) -> None:
        self.sticks = sticks
        self.last_rx_s = t_s
        self.received += 1

    def available(self, t_s: float, loss_s: float) -> bool:
        return self.last_rx_s is not None and t_s - self.last_rx_s <= loss_s

    def lost(self, t_s: float, loss_s: float) -> bool:
        return self.active and not self.available(t_s, loss_s)

    def engage(self, mode: str, heading_rad: float) -> None:
        if mode not in MODE_NAMES:
            raise ValueError(f"manual mode {mode!r} is not one of {tuple(MODE_NAMES)}")
        if not self.active:
            self.heading_rad = heading_rad
            self.hold_m = [None, None, None]
        if mode == ALTCTL:
            self.hold_m[0] = self.hold_m[1] = None     # ALTCTL holds no horizontal position
        self.mode = mode

    def release(self) -> None:
        self.mode = ""
        self.yaw_rate_rps = 0.0
        self.hold_m = [None, None, None]

    def advance_heading(self, dt_s: float, params) -> None:
        """Turn the heading by the yaw stick over ``dt_s`` (clockwise stick: ENU heading decreases)."""
        if not self.active or self.sticks is None:
            self.yaw_rate_rps = 0.0
            return
        stick = expo_deadzone(self.sticks.yaw, params["MPC_YAW_EXPO"], params["MPC_HOLD_DZ"])
        self.yaw_rate_rps = -stick * math.radians(params["MPC_MAN_Y_MAX"])
        self.heading_rad = math.remainder(self.heading_rad + self.yaw_rate_rps * dt_s, 2.0 * math.pi)

    def on_transition(self, record: TransitionRecord) -> None:
        if record.dst not in MANUAL_PHASES:
            self.release()


def loss_cause(silence_s: float, loss_s: float) -> str:
    return f"manual control lost ({silence_s:.2f} s > COM_RC_LOSS_T {loss_s:g} s)"

