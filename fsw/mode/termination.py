"""The flight-termination latch: once set, the motors are cut for the rest of the flight.

Interface: :class:`TerminationLatch` ``terminated`` (bool), ``t_s`` (simulated s of the termination,
or None) and ``cause`` (the fault that caused it). ``terminate(t_s, cause)`` sets it once (a second
call keeps the first time and cause); nothing clears it: PX4's flight termination lasts until the
vehicle is rebooted, and here until the flight software is launched again.

Written by the commander (the recovery action TERMINATE, :mod:`fsw.fdir.recovery`); read by actuate,
which writes the motors-off command (zero, not a flight command) on every tick once it is set, in
every flight phase, so the machine's SAFE_MODE (where it goes at the same time) flies no descent.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TerminationLatch:
    """Flight termination: ``terminated``, when (``t_s``, simulated s) and why (``cause``)."""

    terminated: bool = False
    t_s: float | None = None
    cause: str = ""

    def terminate(self, t_s: float, cause: str) -> None:
        if not self.terminated:
            self.terminated, self.t_s, self.cause = True, t_s, cause
