"""Radio out: the ``radio_out`` member of rg_50hz, what this vehicle tells its neighbours.

Interface: :class:`RadioOut` ``(vehicle_id, nav, wp_index, out)``; ``run(t_s)`` writes to the
:class:`~fsw.ports.RadioPort` a :class:`~fsw.interface.NeighborMsg`: its own estimated position
(ENU m), velocity (ENU m/s) and the waypoint it flies toward (``wp_index(t_s)``, the mission's
progress; a follower: its leader's); nothing before the estimate is initialised.
"""
from __future__ import annotations

from typing import Callable

from fsw.interface import NeighborMsg
from fsw.ports import NavPort, RadioPort


class RadioOut:
    """The 50 Hz neighbour message of one vehicle."""

    def __init__(self, vehicle_id: int, nav: NavPort, wp_index: Callable[[float], int], out: RadioPort) -> None:
        self.vehicle_id = vehicle_id
        self.nav = nav
        self.wp_index = wp_index
        self.out = out

    def run(self, t_s: float) -> None:
        sol = self.nav.solution
        if sol is None or not sol.initialised:
            return
        self.out.tx = NeighborMsg(self.vehicle_id, t_s, tuple(sol.pos_m.tolist()), tuple(sol.vel_mps.tolist()),
                                  self.wp_index(t_s))
