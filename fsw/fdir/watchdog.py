"""Watchdog (push model): rate groups stroke it; too many missed deadlines in a row is a hang.

Like F Prime's Health component (ping every cycle, fatal threshold in cycles) and cFS Health &
Safety (a "missing" countdown per application): each rate group registers with its period and
strokes the watchdog each time it runs. ``check(t_s)`` counts the deadlines a group has missed
since its last stroke; ``misses`` (FD_WDG_MISSES) in a row raise one ``WDG_MISSED`` fault
naming the group (``"rg_50hz"``). The fault is not repeated while the hang lasts; the group's next
stroke re-arms it.

Deadline k after the last stroke at t₀ is t₀ + k·period; it counts as missed only once the
time is strictly past it (a stroke arriving at the same simulated instant is on time, whatever
the order in which the lockstep calls stroke and check).

Interface: ``Watchdog(config)``; ``register(group, period_s, t_s)``; ``stroke(group, t_s)``;
``check(t_s) -> list[Fault]``; ``missed(group, t_s) -> int``. Times in simulated seconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

from fsw.fdir.fault import Fault

# Relative slack on "strictly past a deadline", so that 3 × 0.02 s computed in floating point
# counts as exactly three periods.
_DEADLINE_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class WatchdogConfig:
    """``misses``: consecutive missed deadlines that make a hang (FD_WDG_MISSES)."""

    misses: int = 3

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> WatchdogConfig:
        return cls(misses=int(params["FD_WDG_MISSES"]))


@dataclass(slots=True)
class _Group:
    period_s: float
    last_stroke_s: float
    faulted: bool = False


class Watchdog:
    """Missed-deadline counter per rate group; one fault per hang."""

    def __init__(self, config: WatchdogConfig) -> None:
        if config.misses < 1:
            raise ValueError(f"watchdog misses must be >= 1, got {config.misses}")
        self.config = config
        self._groups: dict[str, _Group] = {}

    def register(self, group: str, period_s: float, t_s: float) -> None:
        """Watch ``group``, which runs every ``period_s``; deadlines count from ``t_s``."""
        if period_s <= 0.0:
            raise ValueError(f"{group}: period must be positive, got {period_s}")
        self._groups[group] = _Group(period_s, t_s)

    def stroke(self, group: str, t_s: float) -> None:
        """``group`` ran at ``t_s``: its missed count restarts and a past hang is re-armed."""
        g = self._groups[group]
        g.last_stroke_s = t_s
        g.faulted = False

    def missed(self, group: str, t_s: float) -> int:
        """Deadlines of ``group`` strictly past at ``t_s`` with no stroke since."""
        g = self._groups[group]
        periods = (t_s - g.last_stroke_s) / g.period_s
        return max(0, math.ceil(periods - _DEADLINE_TOL) - 1)

    def check(self, t_s: float) -> list[Fault]:
        """New hangs at ``t_s``, in registration order."""
        faults = []
        for name, g in self._groups.items():
            n = self.missed(name, t_s)
            if g.faulted or n < self.config.misses:
                continue
            g.faulted = True
            reason = (f"{name} missed {n} deadlines in a row (period {g.period_s:.3f} s, "
                      f"last stroke at {g.last_stroke_s:.3f} s, limit {self.config.misses})")
            faults.append(Fault("WDG_MISSED", "watchdog", name, t_s, reason))
        return faults
