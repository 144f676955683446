"""Navigate: the ``navigate`` member of rg_100hz, the navigation solution of the tick.

Interface: :class:`Navigate` ``(navigator, inputs, out, phase, home, fdir, recovery)``.

- ``run(t_s)``: ``Navigator.step`` on the tick's sensor frames (:class:`~fsw.ports.InputPort`)
  gives the solution (position ENU m, velocity ENU m/s, variances, innovations, aiding), written
  to the :class:`~fsw.ports.NavPort`; a first GPS-aided fix on the ground sets home
  (:class:`~fsw.mode.home.Home`); each innovation's NIS goes to FDIR's Kalman detector and its
  report to the recovery dispatch.
- ``navigator``: the :class:`~fsw.estimation.navigator.Navigator` (its ``enable("gps1", False)``
  is the recovery dispatch's isolation and failover handle). Its settings (EKF*_) are
  taken at launch only: the parameter table declares them launch-only.
"""
from __future__ import annotations

from typing import Protocol

from fsw.estimation.navigator import Navigator
from fsw.fdir.manager import FdirManager, FdirReport
from fsw.mode.home import Home
from fsw.ports import InputPort, NavPort, PhasePort


class ReportSink(Protocol):
    def handle(self, t_s: float, report: FdirReport) -> None: ...


class Navigate:
    """The navigation step of one vehicle; see the module docstring."""

    def __init__(self, navigator: Navigator, inputs: InputPort, out: NavPort, phase: PhasePort, home: Home,
                 fdir: FdirManager, recovery: ReportSink) -> None:
        self.navigator = navigator
        self.inputs = inputs
        self.out = out
        self.phase = phase
        self.home = home
        self.fdir = fdir
        self.recovery = recovery

    def run(self, t_s: float) -> None:
        self.out.solution = sol = self.navigator.step(t_s, self.inputs.latest.sensors)
        self.home.on_solution(t_s, self.phase.state)
        for innovation in sol.innovations:
            self.recovery.handle(t_s, self.fdir.nis(innovation.source, t_s, innovation.nis, innovation.dof))
