"""The ESCs of one vehicle: the hardware failsafe between the flight software and the plant.

Interface: :class:`Esc` ``(timeout_s=ESC_TIMEOUT_S, dt_s=0.01)``, one per vehicle.

- ``update(k, seq, command) -> EscOutput``: base tick k's set-point (``seq`` its freshness
  sequence, ``fsw.interface.ActuatorCmd.seq``; ``command`` the plant's actuator row). A set-point
  is fresh when its ``seq`` differs from the previous one's (over CAN it is the 4-bit ACT_CMD
  counter: one fresh command per tick advances it by one, a re-sent stale one repeats it).
  ``seq=None`` means no set-point has arrived yet (a free-running flight computer still booting):
  the ESC is not armed and passes the (zero) command held.
- Once the sequence has not advanced for ``timeout_s`` (the last fresh set-point at tick k₀, the
  cut at the first tick k with (k − k₀)·dt ≥ timeout_s), the ESC cuts: the output is zero (for
  the point mass, zero thrust: the vehicle falls; for the kinematic plant, a zero velocity
  command, which ``ActuatorCmd`` defines as motors stopped). ``EscOutput.cut_now`` is True on
  that tick only (the world records ``esc_timeout``).
- Re-arming: as a real ESC after signal loss, the ESC re-arms only on a fresh set-point that is
  zero (motors stopped, the arming throttle); a fresh non-zero set-point after a cut stays cut.
- ``cut`` (bool), ``last_fresh_tick`` (int or None): the state.

``ESC_TIMEOUT_S`` = 0.5 s. Real ESCs stop their motors on signal loss after tens of ms to a few
seconds (SimonK/Afro: the input must be kept at 20 Hz or power is switched off, disarmed after
2 s; ArduCopter's main-loop-lockup failsafe cuts after 2 s). 0.5 s is chosen above the
free-running flight's host allowances (simhost.freerun.GENERAL_PURPOSE_HOST_PARAMS, 0.3 s:
commands are held up to ~26 ticks during host freezes, and must be ridden out) and well inside
the time a stale hover thrust takes to carry a vehicle off (a hung 100 Hz group holds its last
thrust forever). Simulated time only: ticks, never the wall clock.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ESC_TIMEOUT_S = 0.5


@dataclass(frozen=True, slots=True)
class EscOutput:
    """What the ESC drives this tick (the plant's actuator row) and whether it cut on this tick."""

    command: np.ndarray
    cut_now: bool


class Esc:
    """One vehicle's ESCs; see the module docstring."""

    def __init__(self, timeout_s: float = ESC_TIMEOUT_S, dt_s: float = 0.01) -> None:
        self.timeout_ticks = int(round(timeout_s / dt_s))
        self.cut = False
        self.last_fresh_tick: int | None = None
        self._last_seq: int | None = None

    def update(self, k: int, seq: int | None, command: np.ndarray) -> EscOutput:
        """Base tick ``k``'s set-point ``command`` with freshness sequence ``seq``; see the module docstring."""
        if seq is None:
            return EscOutput(np.asarray(command, dtype=float), False)
        if seq != self._last_seq:
            self._last_seq, self.last_fresh_tick = seq, k
            if self.cut and not np.any(command):
                self.cut = False            # a fresh zero set-point: re-armed
        cut_now = not self.cut and k - self.last_fresh_tick >= self.timeout_ticks
        self.cut = self.cut or cut_now
        return EscOutput(np.zeros_like(command, dtype=float) if self.cut else np.asarray(command, dtype=float),
                         cut_now)
