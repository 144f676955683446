"""The rate-group scheduler (after NASA F Prime's RateGroupDriver and ActiveRateGroup).

Interface (times in seconds; rates in hertz):

- ``clock``: :class:`SimClock` (simulated time, advanced only by the harness) and
  :class:`WallClock` (host monotonic time, ``sleep_until``, ``try_realtime``).
- ``rate_group``: :class:`RateGroup` (ordered members ``(name, fn(t_s))``, cycle-slip and
  execution-time telemetry :class:`RateGroupTelemetry`, hang/resume fault, watchdog stroke
  ``on_cycle_complete(group_name, t_s)``), :class:`RateGroupDriver` (integer base tick
  ``k``, ``t_s = k / base_rate_hz``) and :func:`standard_rate_groups` (100/50/10/1 Hz).
- ``executive``: :class:`WallClockExecutive` (the flight computer's free-running loop: absolute
  deadlines, a stall skips ticks), :class:`ExecutiveRun` and :func:`lateness_stats`.

The scheduler declares no parameters.
"""
from __future__ import annotations

from fsw.scheduler.clock import SimClock, WallClock
from fsw.scheduler.executive import ExecutiveRun, WallClockExecutive, lateness_stats
from fsw.scheduler.rate_group import (
    STANDARD_RATES_HZ,
    Member,
    RateGroup,
    RateGroupDriver,
    RateGroupTelemetry,
    rate_divisor,
    standard_rate_groups,
)

__all__ = [
    "STANDARD_RATES_HZ",
    "Member",
    "RateGroup",
    "RateGroupDriver",
    "RateGroupTelemetry",
    "SimClock",
    "WallClock",
    "WallClockExecutive",
    "ExecutiveRun",
    "rate_divisor",
    "lateness_stats",
    "standard_rate_groups",
]
