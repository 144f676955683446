"""The offboard latch: an external set-point stream flies the vehicle (PX4's OFFBOARD, main mode 6).

Offboard is a set-point source inside the flight-phase machine, not a phase of its own: like the hold
latch it is active only in the airborne mission phases (:data:`OFFBOARD_PHASES`: TAKEOFF, CRUISE,
WAYPOINT_TRACK) and feeds guidance's velocity set-point (and, on the 6-DOF quad, QuadActuate's heading
and attitude set-points). Every transition into another phase (RETURN_TO_HOME, LAND, EMERGENCY,
SAFE_MODE, IDLE) ends it, so FDIR, the fences and SAFE_MODE rule as in every other phase.

Interface: :class:`OffboardLatch`:

- ``receive(t_s, setpoint, pos_m, heading_rad)``: one set-point of the stream (:class:`~fsw.interface.
  OffboardSetpoint`), turned into the local ENU frame on arrival (PX4 rotates a BODY_NED set-point by
  the heading it has when the message arrives): a body vector is rotated by ``heading_rad`` (ENU), an
  offset position added to ``pos_m``. ``last_rx_s`` is when the latest arrived (simulated s).
- ``available(t_s, loss_s)``: a set-point arrived within ``loss_s`` (COM_OF_LOSS_T): PX4's
  ``offboard_control_signal_lost`` is False (commander's OffboardChecks).
- ``engage(t_s, heading_rad)`` / ``release()``; ``active``; ``setpoint`` (the latest, local frame);
  ``lost(t_s, loss_s)``: active and the latest set-point is older than ``loss_s``.
- ``heading_rad``: the heading the set-points steer (ENU): taken at the engage, then each yaw set-point's,
  and integrated from a yaw rate by ``advance_heading(dt_s)`` (the point mass has no heading of its own:
  this is the heading its body-frame set-points turn with).
- ``on_transition(record)``: ends offboard outside :data:`OFFBOARD_PHASES`.

Parameters (:data:`PARAMS`): COM_OF_LOSS_T (s) and COM_OBL_RC_ACT, PX4's offboard-loss action, with PX4's
values and default: 0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold, 6 Terminate. 0-2 hand the
vehicle to the pilot's sticks (MANUAL_CONTROL; :mod:`fsw.mode.manual_switch`: 0 POSCTL, 1 and 2 ALTCTL) when
they stream, else it holds, as PX4's failsafe falls back to the next action that can run. PX4's 7 Disarm
would disarm in the air and is outside the table's range (0..6).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fsw import quaternion as quat
from fsw.fsm import State
from fsw.fsm.machine import TransitionRecord
from fsw.interface import OffboardSetpoint
from fsw.paramdef import ParamDef

OFFBOARD_PHASES = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})
# Where a switch to offboard is decided: ARMED starts a takeoff (the machine's TAKEOFF row, its guards)
# that the set-points fly; the airborne mission phases hand over at once.
OFFBOARD_ENTRY = OFFBOARD_PHASES | {State.ARMED}

# COM_OBL_RC_ACT values this flight software carries out -> what happens
OBL_POSITION, OBL_ALTITUDE, OBL_MANUAL = 0, 1, 2       # the pilot modes (fsw.mode.manual_switch)
OBL_RETURN, OBL_LAND, OBL_HOLD, OBL_TERMINATE = 3, 4, 5, 6
OBL_ACTIONS = {OBL_RETURN: "Return", OBL_LAND: "Land", OBL_HOLD: "Hold", OBL_TERMINATE: "Terminate"}

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("COM_OF_LOSS_T", 1.0, "s", 0.1, 60.0,
             "Offboard set-point silence after which offboard is lost (and no longer available to switch in)"),
    ParamDef("COM_OBL_RC_ACT", OBL_POSITION, "-", OBL_POSITION, OBL_TERMINATE,
             "Action on offboard loss (PX4's values): 0 Position, 1 Altitude, 2 Manual (the sticks if they "
             "stream, else Hold), 3 Return, 4 Land, 5 Hold, 6 Terminate; 7 (disarm) is not supported", integer=True),
)


def rotate_heading(vec: tuple, heading_rad: float) -> tuple:
    """A heading-frame vector (x forward, y left, z up; any axis None) into ENU at heading ψ (ENU)."""
    x, y, z = vec
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    if x is None or y is None:       # a horizontal body vector needs both components
        return None, None, z
    return c * x - s * y, s * x + c * y, z


@dataclass
class OffboardLatch:
    """The offboard stream and whether it flies the vehicle; see the module docstring."""

    active: bool = False
    setpoint: OffboardSetpoint | None = None
    last_rx_s: float | None = None
    heading_rad: float = math.pi / 2      # ENU; north until an engage takes the vehicle's
    received: int = 0

    def receive(self, t_s: float, sp: OffboardSetpoint, pos_m: np.ndarray | None, heading_rad: float) -> None:
        body = sp.frame in ("body", "body_offset")
        if not self.active:
            self.heading_rad = heading_rad
        turn = self.heading_rad if body else 0.0
        vel = rotate_heading(sp.vel_mps, turn) if sp.vel_mps is not None and body else sp.vel_mps
        acc = rotate_heading(sp.acc_mps2, turn) if sp.acc_mps2 is not None and body else sp.acc_mps2
        pos = sp.pos_m
        if pos is not None and sp.frame == "body_offset":
            pos = rotate_heading(pos, turn)
        if pos is not None and sp.frame in ("local_offset", "body_offset"):
            if pos_m is None:
                return                      # an offset from nowhere: nothing to fly to
            pos = tuple(None if p is None else float(here) + p for p, here in zip(pos, pos_m))
        self.setpoint = replace(sp, frame="local", pos_m=pos, vel_mps=vel, acc_mps2=acc)
        if sp.yaw_rad is not None:
            self.heading_rad = sp.yaw_rad
        elif sp.attitude_q is not None:     # an attitude set-point steers the heading it names
            self.heading_rad = quat.to_euler_enu(sp.attitude_q)[2]
        self.last_rx_s = t_s
        self.received += 1

    def available(self, t_s: float, loss_s: float) -> bool:
        return self.last_rx_s is not None and t_s - self.last_rx_s <= loss_s

    def lost(self, t_s: float, loss_s: float) -> bool:
        return self.active and not self.available(t_s, loss_s)

    def engage(self, heading_rad: float) -> None:
        self.active = True
        if self.setpoint is None or self.setpoint.yaw_rad is None:
            self.heading_rad = heading_rad

    def release(self) -> None:
        self.active = False

    def advance_heading(self, dt_s: float) -> None:
        """Turn the steered heading by the yaw-rate set-point over ``dt_s`` (when no yaw is set)."""
        sp = self.setpoint
        if self.active and sp is not None and sp.yaw_rad is None and sp.yaw_rate_rps is not None:
            self.heading_rad = math.remainder(self.heading_rad + sp.yaw_rate_rps * dt_s, 2.0 * math.pi)

    def on_transition(self, record: TransitionRecord) -> None:
        if record.dst not in OFFBOARD_PHASES:
            self.active = False
