"""The hold latch: the vehicle pauses in place (PX4's AUTO.LOITER) while flying a mission phase.

Interface:

- :class:`HoldLatch` ``holding`` (bool) and ``point_m`` (ENU m, or None: guidance takes the
  point where it first holds). ``start()`` latches a hold at a point still to be taken;
  ``release()`` ends it (``point_m`` is kept, and taken again at the next ``start``);
  ``on_transition(record)`` ends it when the machine enters a phase a hold cannot pause
  (:data:`HOLD_ENDS`).
- :data:`HOLDABLE`: the phases a hold can pause (airborne, flying toward or along the mission).

Written by the commander (hold, takeoff, mission_start, set_mission commands) and by the mission
(a mission that ends in a hold); read by guidance (where to hold) and telemetry (``holding``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fsw.fsm import State
from fsw.fsm.machine import TransitionRecord

HOLDABLE = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})
HOLD_ENDS = frozenset({State.IDLE, State.RETURN_TO_HOME, State.LAND, State.EMERGENCY, State.SAFE_MODE})


@dataclass
class HoldLatch:
    """Pause in place: ``holding``, and the point held (ENU m; None until guidance takes it)."""

    holding: bool = False
    point_m: np.ndarray | None = None

    def start(self) -> None:
        self.holding = True
        self.point_m = None     # taken where guidance first holds

    def release(self) -> None:
        self.holding = False

    def on_transition(self, record: TransitionRecord) -> None:
        if record.dst in HOLD_ENDS:
            self.holding = False
