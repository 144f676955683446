"""Rate groups and the driver that divides a base tick among them (after F Prime's
``Svc::ActiveRateGroup`` and ``Svc::RateGroupDriver``).

A :class:`RateGroup` is an ordered list of members ``(name, callable(t_s) -> None)``; one
cycle calls every member once, in declared order, with the tick's simulated time ``t_s``
(s). It measures execution time with an injectable ``cost_timer`` (default
``time.perf_counter``, seconds) -- compute-cost telemetry, the one place wall time is read --
and reports :class:`RateGroupTelemetry`.

Cycle slip (F Prime semantics): a new cycle tick arrives while the previous cycle has not
completed. Here that is

- a tick that arrives while the group is hung (:meth:`RateGroup.hang`, the software-hang
  fault): the group runs nothing, completes nothing and counts one slip per tick;
- under the wall clock only (the tick carries a lateness), a completed cycle whose
  execution time exceeded the period, or that started more than one period late. In
  lockstep, simulated time stands still while a cycle runs, so execution time cannot
  make the next tick arrive early and is not a slip.

Every completed cycle, slipped or not, calls ``on_cycle_complete(group_name, t_s)`` (the
watchdog stroke); every slip calls ``on_cycle_slip(group_name, t_s)`` (F Prime's
``RateGroupCycleSlip`` event). A member that raises propagates out: the cycle is then not
complete and nothing is stroked.

:class:`RateGroupDriver` owns an integer base tick ``k`` at ``base_rate_hz`` (default 100 Hz);
``t_s = k / base_rate_hz`` is computed from the integer every tick so it never accumulates
float error. A group at ``rate_hz`` runs when ``k`` is a multiple of
``base_rate_hz / rate_hz``, which must be a whole number. Within one tick groups run in
descending rate order (declared order between equal rates).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

MemberFn = Callable[[float], None]
Member = tuple[str, MemberFn]
CostTimer = Callable[[], float]
GroupCallback = Callable[[str, float], None]

DEFAULT_BASE_RATE_HZ = 100.0
STANDARD_RATES_HZ: tuple[float, ...] = (100.0, 50.0, 10.0, 1.0)
# Relative tolerance when checking that base_rate_hz / rate_hz is a whole number.
_DIVISOR_REL_TOL = 1e-9


@dataclass(frozen=True, slots=True)
class RateGroupTelemetry:
    """A snapshot of one rate group's counters.

    ``ticks``: cycle ticks received; ``cycles``: cycles completed; ``cycle_slips``: RgCycleSlips;
    ``max_time_s``: RgMaxTime, the longest cycle execution time (s, cost timer);
    ``last_time_s``: the latest completed cycle's execution time (s);
    ``last_lateness_s``: how late the latest tick started (s; 0 in lockstep);
    ``member_max_time_s``: ``(member_name, longest execution time s)`` in declared order;
    ``total_time_s``: every completed cycle's execution time summed (s, cost timer: what the group
    costs over a run, for a benchmark's breakdown); ``member_total_time_s``: the same per member.
    """

    name: str
    rate_hz: float
    ticks: int
    cycles: int
    cycle_slips: int
    max_time_s: float
    last_time_s: float
    last_lateness_s: float
    member_max_time_s: tuple[tuple[str, float], ...]
    total_time_s: float = 0.0
    member_total_time_s: tuple[tuple[str, float], ...] = ()


def _ignore(group_name: str, t_s: float) -> None:
    """The default callback: nothing is wired yet."""


class RateGroup:
    """One rate group: its members run in fixed order once per cycle at ``rate_hz``."""

    def __init__(
        self,
        name: str,
        rate_hz: float,
        members: Sequence[Member],
        cost_timer: CostTimer = time.perf_counter,
        on_cycle_complete: GroupCallback = _ignore,
        on_cycle_slip: GroupCallback = _ignore,
    ) -> None:
        if not rate_hz > 0.0:
            raise ValueError(f"rate group {name!r}: rate_hz must be positive, got {rate_hz}")
        names = [member_name for member_name, _ in members]
        if len(set(names)) != len(names):
            raise ValueError(f"rate group {name!r}: member names must be unique, got {names}")
        self.name = name
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self.members: tuple[Member, ...] = tuple(members)
        self.cost_timer = cost_timer
        self.on_cycle_complete = on_cycle_complete
        self.on_cycle_slip = on_cycle_slip
        self._hung = False
        self._ticks = 0
        self._cycles = 0
        self._slips = 0
        self._max_time_s = 0.0
        self._last_time_s = 0.0
        self._last_lateness_s = 0.0
        self._member_max_s = [0.0] * len(self.members)
        self._total_s = 0.0
        self._member_total_s = [0.0] * len(self.members)

    # -- fault injection (the software hang) -------------------------------------------------
    def hang(self) -> None:
        """From now on ticks run nothing and each one is a slip, until :meth:`resume`."""
        self._hung = True

    def resume(self) -> None:
        self._hung = False

    @property
    def is_hung(self) -> bool:
        return self._hung

    @property
    def cycle_slips(self) -> int:
        """RgCycleSlips so far (the per-tick read of the telemetry port, without building the report)."""
        return self._slips

    @property
    def max_time_s(self) -> float:
        """RgMaxTime so far: the longest cycle execution time (s, cost timer)."""
        return self._max_time_s

    # -- the cycle ---------------------------------------------------------------------------
    def cycle(self, t_s: float, lateness_s: float | None = None) -> bool:
        """One cycle tick at simulated time ``t_s`` (s). True if the cycle completed.

        ``lateness_s`` is None in lockstep; under the wall clock it is how late (s) the tick
        started, and it enables the overrun and late-start slip checks.
        """
        self._ticks += 1
        self._last_lateness_s = 0.0 if lateness_s is None else lateness_s
        if self._hung:
            self._slip(t_s)
            return False
        cycle_time_s = self._run_members(t_s)
        self._cycles += 1
        self._last_time_s = cycle_time_s
        self._max_time_s = max(self._max_time_s, cycle_time_s)
        if lateness_s is not None and (cycle_time_s > self.period_s or lateness_s > self.period_s):
            self._slip(t_s)
        self.on_cycle_complete(self.name, t_s)
        return True

    def _run_members(self, t_s: float) -> float:
        """Call every member in order; return the cycle's execution time (s)."""
        cycle_start = mark = self.cost_timer()
        worst, total = self._member_max_s, self._member_total_s
        for index, (_, member) in enumerate(self.members):
            member(t_s)
            done = self.cost_timer()
            took = done - mark
            if took > worst[index]:
                worst[index] = took
            total[index] += took
            mark = done
        self._total_s += mark - cycle_start
        return mark - cycle_start

    def _slip(self, t_s: float) -> None:
        self._slips += 1
        self.on_cycle_slip(self.name, t_s)

    @property
    def telemetry(self) -> RateGroupTelemetry:
        return RateGroupTelemetry(
            name=self.name,
            rate_hz=self.rate_hz,
            ticks=self._ticks,
            cycles=self._cycles,
            cycle_slips=self._slips,
            max_time_s=self._max_time_s,
            last_time_s=self._last_time_s,
            last_lateness_s=self._last_lateness_s,
            member_max_time_s=tuple(
                (member_name, worst_s)
                for (member_name, _), worst_s in zip(self.members, self._member_max_s)
            ),
            total_time_s=self._total_s,
            member_total_time_s=tuple((member_name, total_s) for (member_name, _), total_s
                                      in zip(self.members, self._member_total_s)),
        )


def rate_divisor(base_rate_hz: float, rate_hz: float) -> int:
    """How many base ticks make one period at ``rate_hz``; ValueError unless a whole number ≥ 1."""
    if not rate_hz > 0.0:
        raise ValueError(f"rate must be positive, got {rate_hz} Hz")
    ratio = base_rate_hz / rate_hz
    divisor = round(ratio)
    if divisor < 1 or abs(ratio - divisor) > _DIVISOR_REL_TOL * ratio:
        raise ValueError(f"{rate_hz} Hz does not divide the base rate {base_rate_hz} Hz")
    return divisor


class RateGroupDriver:
    """Divides the integer base tick among rate groups; :meth:`tick` is one base tick."""

    def __init__(self, base_rate_hz: float = DEFAULT_BASE_RATE_HZ, groups: Sequence[RateGroup] = ()) -> None:
        if not base_rate_hz > 0.0:
            raise ValueError(f"base_rate_hz must be positive, got {base_rate_hz}")
        names = [group.name for group in groups]
        if len(set(names)) != len(names):
            raise ValueError(f"rate group names must be unique, got {names}")
        self.base_rate_hz = float(base_rate_hz)
        self.base_period_s = 1.0 / self.base_rate_hz
        # sorted() is stable, so equal rates keep their declared order.
        ordered = sorted(groups, key=lambda group: -group.rate_hz)
        self.groups: tuple[RateGroup, ...] = tuple(ordered)
        self._divisors = tuple(rate_divisor(self.base_rate_hz, group.rate_hz) for group in ordered)

    def time_of_tick(self, k: int) -> float:
        """Simulated time (s) of base tick ``k``, from the integer (no accumulated error)."""
        return k / self.base_rate_hz

    def tick(self, k: int, lateness_s: float | None = None) -> tuple[str, ...]:
        """Run base tick ``k`` ≥ 0: every group whose divisor divides ``k``, fastest first.

        ``lateness_s``: None in lockstep, the tick's start lateness (s) under the wall clock.
        Returns the names of the groups ticked, in the order they ran.
        """
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"base tick must be a non-negative int, got {k!r}")
        t_s = self.time_of_tick(k)
        ran = []
        for group, divisor in zip(self.groups, self._divisors):
            if k % divisor == 0:
                group.cycle(t_s, lateness_s)
                ran.append(group.name)
        return tuple(ran)

    def group(self, name: str) -> RateGroup:
        """The group called ``name``; KeyError if there is none."""
        for group in self.groups:
            if group.name == name:
                return group
        raise KeyError(name)

    @property
    def telemetry(self) -> tuple[RateGroupTelemetry, ...]:
        """Every group's telemetry, in run order."""
        return tuple(group.telemetry for group in self.groups)


def standard_rate_groups(
    members_100hz: Sequence[Member] = (),
    members_50hz: Sequence[Member] = (),
    members_10hz: Sequence[Member] = (),
    members_1hz: Sequence[Member] = (),
    cost_timer: CostTimer = time.perf_counter,
    on_cycle_complete: GroupCallback = _ignore,
) -> tuple[RateGroup, ...]:
    """The standard set: groups ``rg_100hz``, ``rg_50hz``, ``rg_10hz``, ``rg_1hz`` (all four,
    even if empty, so each one strokes the watchdog) for a 100 Hz driver."""
    member_lists = (members_100hz, members_50hz, members_10hz, members_1hz)
    return tuple(
        RateGroup(f"rg_{rate_hz:g}hz", rate_hz, members, cost_timer, on_cycle_complete)
        for rate_hz, members in zip(STANDARD_RATES_HZ, member_lists)
    )
