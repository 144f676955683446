"""Radio out: the ``radio_out`` member of rg_50hz, what this vehicle tells its neighbours.

Interface: :class:`RadioOut` ``(vehicle_id, nav, wp_index, out, in_formation=None)``; ``run(t_s)``
writes to the :class:`~fsw.ports.RadioPort` a :class:`~fsw.interface.NeighborMsg`: its own
estimated position (ENU m), velocity (ENU m/s), the waypoint it flies toward (``wp_index(t_s)``, the
mission's progress; a follower: its leader's) and whether it flies its formation slot
(``in_formation(t_s)``, :meth:`fsw.guidance.mission_flight.MissionFlight.in_formation`; without
one, always True); nothing before the estimate is initialised.
"""
from __future__ import annotations

from typing import Callable

from fsw.interface import NeighborMsg
from fsw.ports import NavPort, RadioPort


def _always_in_formation(t_s: float) -> bool:
    return True


class RadioOut:
    """The 50 Hz neighbour message of one vehicle."""

    def __init__(self, vehicle_id: int, nav: NavPort, wp_index: Callable[[float], int], out: RadioPort,
                 in_formation: Callable[[float], bool] | None = None) -> None:
        self.vehicle_id = vehicle_id
        self.nav = nav
        self.wp_index = wp_index
        self.out = out
        self.in_formation = in_formation if in_formation is not None else _always_in_formation

    def run(self, t_s: float) -> None:
        sol = self.nav.solution
        if sol is None or not sol.initialised:
            return
        self.out.tx = NeighborMsg(self.vehicle_id, t_s, tuple(sol.pos_m.tolist()), tuple(sol.vel_mps.tolist()),
                                  self.wp_index(t_s), self.in_formation(t_s))
