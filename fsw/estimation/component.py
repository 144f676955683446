"""Navigate: the ``navigate`` member of rg_100hz, the navigation solution of the tick.

Interface: :class:`Navigate` ``(navigator, inputs, out, phase, home, fdir, recovery)``.

- ``run(t_s)``: ``Navigator.step`` on the tick's sensor frames (:class:`~fsw.ports.InputPort`)
  gives the solution (position ENU m, velocity ENU m/s, variances, innovations, aiding), written
  to the :class:`~fsw.ports.NavPort`; a first GPS-aided fix on the ground sets home
  (:class:`~fsw.mode.home.Home`); each innovation's NIS goes to FDIR's Kalman detector and its
  report to the recovery dispatch.
- the IMU cross-check (:class:`~fsw.estimation.imu_check.AccelConsistencyCheck`, given ``imu_check``): the
  tick's IMU frames (rotated into ENU with ``rotate``, the 6-DOF vehicle's attitude; None: the point mass's
  body is ENU) and GPS fixes after the step, while FDIR holds both IMUs healthy; its fault (IMU_ACC_INCONS
  on the IMU the GPS does not follow) goes through ``fdir.report`` to the recovery dispatch.
- the baro rate check (:class:`~fsw.estimation.baro_check.BaroRateCheck`, given ``baro_check``): the tick's
  baro frames and GPS fixes, while FDIR holds the baro healthy; its fault (BARO_RATE) to the recovery dispatch.
- ``navigator``: the :class:`~fsw.estimation.navigator.Navigator` (its ``enable("gps1", False)``
  is the recovery dispatch's isolation and failover handle). Its settings (EKF*_) are
  taken at launch only: the parameter table declares them launch-only.
"""
from __future__ import annotations

from typing import Callable, Protocol

from fsw.estimation.baro_check import BaroRateCheck
from fsw.estimation.imu_check import AccelConsistencyCheck
from fsw.estimation.navigator import Navigator
from fsw.fdir.manager import FdirManager, FdirReport
from fsw.mode.home import Home
from fsw.ports import InputPort, NavPort, PhasePort


class ReportSink(Protocol):
    def handle(self, t_s: float, report: FdirReport) -> None: ...


class Navigate:
    """The navigation step of one vehicle; see the module docstring."""

    def __init__(self, navigator: Navigator, inputs: InputPort, out: NavPort, phase: PhasePort, home: Home,
                 fdir: FdirManager, recovery: ReportSink, imu_check: AccelConsistencyCheck | None = None,
                 rotate: Callable[[tuple[float, float, float]], tuple[float, float, float]] | None = None,
                 baro_check: BaroRateCheck | None = None) -> None:
        self.navigator = navigator
        self.inputs = inputs
        self.out = out
        self.phase = phase
        self.home = home
        self.fdir = fdir
        self.recovery = recovery
        self.imu_check = imu_check
        self.rotate = rotate
        self.baro_check = baro_check
        if imu_check is not None:
            self._pair = (f"imu{imu_check.a}", f"imu{imu_check.b}")

    def run(self, t_s: float) -> None:
        self.out.solution = sol = self.navigator.step(t_s, self.inputs.latest.sensors)
        self.home.on_solution(t_s, self.phase.state)
        for innovation in sol.innovations:
            self.recovery.handle(t_s, self.fdir.nis(innovation.source, t_s, innovation.nis, innovation.dof))
        check = self.imu_check
        if check is not None and not check.reported:
            self._cross_check(t_s, check)
        baro = self.baro_check
        if baro is not None and not baro.reported and self.fdir.health.is_healthy(baro.source):
            sensors = self.inputs.latest.sensors
            fault = baro.book(t_s, sensors.baro, sensors.gps)
            if fault is not None:
                self.recovery.handle(t_s, self.fdir.report(fault))

    def _cross_check(self, t_s: float, check: AccelConsistencyCheck) -> None:
        health = self.fdir.health
        if not (health.is_healthy(self._pair[0]) and health.is_healthy(self._pair[1])):
            return
        sensors = self.inputs.latest.sensors
        fault = check.book_imu(sensors.imu, self.rotate)
        for fix in sensors.gps:
            fault = fault or check.book_gps(fix, t_s)
        if fault is not None:
            self.recovery.handle(t_s, self.fdir.report(fault))
