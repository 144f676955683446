"""Telemetry assembly: the :class:`~fsw.interface.Telemetry` of each tick, from the ports.

Interface: :class:`TelemetryAssembly` ``(nav, phase, land, guidance, gps_fixes, battery, fdir, hold,
home, mission, attitude=None, motors=None, inputs=None, quad_actuate=None)``; ``assemble()`` is called once per tick after the rate groups ran. It reads:
the phase and the land detector (state, armed, landed), the solution (position ENU m, velocity
ENU m/s; None before the estimate is initialised), the guidance port (v_des, v_cons, v_cmd ENU
m/s, waypoint index, neighbours), the battery monitor (remaining 0..1, voltage V), FDIR (the
primary fault, the largest windowed NIS ratio, the sensor heartbeats), the hold latch, home
(ENU m) and the mission (waypoint count and those reached), and the aiding GPS's latest fix;
for the 6-DOF quad, the attitude estimate (``attitude_q``, ``body_rates_rps``) and the motor commands
(``motor_outputs``, the final :class:`~fsw.ports.ActuatorPort`); each innovation channel's latest
windowed NIS sum over its χ² threshold (``nis_ratios``) and, once the topology hands it the rate-group
driver (``scheduler``), the slips and longest cycle so far. For the ground station's raw-sensor and
estimator streams: the latest frame of the primary IMU, of the baro in use and of the magnetometer
(``inputs``, held until the next), the aiding fix's accuracies and the solution's variances; for the quad,
the attitude set-point, the rate set-point and the collective thrust of the last control step
(``quad_actuate``; None with the motors off). It writes nothing.
"""
from __future__ import annotations

from fsw.fdir.manager import FdirManager
from fsw.fsm import motors_armed
from fsw.guidance.mission_flight import MissionFlight
from fsw.interface import Telemetry
from fsw.mode.hold import HoldLatch
from fsw.mode.home import Home
from fsw.power.battery import BatteryMonitor
from fsw.ports import ActuatorPort, AttitudePort, GpsFixPort, GuidancePort, InputPort, LandPort, NavPort, PhasePort


class TelemetryAssembly:
    """One vehicle's telemetry, assembled after each tick."""

    def __init__(self, sensors_by_kind: dict[str, tuple[str, ...]], nav: NavPort, phase: PhasePort,
                 land: LandPort, guidance: GuidancePort, gps_fixes: GpsFixPort, battery: BatteryMonitor,
                 fdir: FdirManager, hold: HoldLatch, home: Home, mission: MissionFlight,
                 attitude: AttitudePort | None = None, motors: ActuatorPort | None = None,
                 inputs: InputPort | None = None, quad_actuate=None) -> None:
        self.sensors_by_kind = sensors_by_kind
        self.nav = nav
        self.phase = phase
        self.land = land
        self.guidance = guidance
        self.gps_fixes = gps_fixes
        self.battery = battery
        self.fdir = fdir
        self.hold = hold
        self.home = home
        self.mission = mission
        self.attitude = attitude
        self.motors = motors
        self.inputs = inputs
        self.quad_actuate = quad_actuate    # fsw.control.quad_actuate.QuadActuate (its ``last`` step)
        self._imu = self._baro = self._mag = None    # the latest frames seen (ImuSample, BaroSample, MagSample)
        self.scheduler = None       # the RateGroupDriver, set once the topology has built it
        self.offboard = None        # the OffboardLatch (``Telemetry.offboard``), set by the topology
        self.manual = None          # the ManualLatch (``Telemetry.manual_mode``), set by the topology
        self.guided = None          # the GuidedSources (``Telemetry.orbit``, ``follow``, ``heading_sp_rad``), likewise

    def assemble(self) -> Telemetry:
        extra = self._sensor_fields()       # one Telemetry a tick: every optional field gathered first
        if self.offboard is not None and self.offboard.active:
            extra["offboard"] = True
        if self.manual is not None and self.manual.active:
            extra["manual_mode"] = self.manual.mode
        if self.guided is not None and self.guided.orbit.active:
            extra.update(orbit=self.guided.orbit.status(), heading_sp_rad=self.guided.heading_sp_rad)
        elif self.guided is not None and self.guided.follow.active:
            extra.update(follow=True, heading_sp_rad=self.guided.heading_sp_rad)
        if self.attitude is not None:
            est = self.attitude.estimate
            extra.update(attitude_q=est.q if est is not None else None,
                         body_rates_rps=est.rate_rps if est is not None else None,
                         motor_outputs=tuple(float(u) for u in self.motors.cmd.value) if self.motors else (),
                         **self._attitude_target())
        return self._assemble(extra)

    def _sensor_fields(self) -> dict:
        """The latest raw frames (held from tick to tick), the aiding fix's accuracies and the variances."""
        sol = self.nav.solution
        if self.inputs is not None:
            frames = self.inputs.latest.sensors
            primary = sol.primary_imu if sol is not None else None
            self._imu = next((s for s in reversed(frames.imu) if primary is None or s.instance == primary), self._imu)
            baro = sol.baro if sol is not None else None
            self._baro = next((s for s in reversed(frames.baro) if baro is None or s.instance == baro), self._baro)
            self._mag = frames.mag[-1] if frames.mag else self._mag
        fix = self.gps_fixes.latest.get(sol.gps) if sol is not None and sol.gps is not None else None
        ready = sol is not None and sol.initialised
        return {"imu_accel_mps2": self._imu.accel_mps2 if self._imu is not None else None,
                "imu_gyro_rps": self._imu.gyro_rps if self._imu is not None else None,
                "baro_alt_m": self._baro.alt_m if self._baro is not None else None,
                "mag_gauss": self._mag.field_gauss if self._mag is not None else None,
                "gps_accuracy": (fix.h_acc_m, fix.v_acc_m, fix.s_acc_mps) if fix is not None else None,
                "nav_pos_var_m2": tuple(float(v) for v in sol.pos_var_m2) if ready else None,
                "nav_vel_var_m2ps2": tuple(float(v) for v in sol.vel_var_m2ps2) if ready else None}

    def _attitude_target(self) -> dict:
        """The quad's last control step: attitude and rate set-points, collective thrust over the rotors' maximum."""
        last = self.quad_actuate.last if self.quad_actuate is not None else None
        if last is None:
            return {}
        sp = last.thrust_setpoint
        return {"attitude_target_q": sp.q_desired, "body_rate_target_rps": last.attitude.rate_sp_rps,
                "thrust_target": sp.collective_n / (4.0 * self.quad_actuate.chain.mixer.geometry.thrust_max_n)}

    def _assemble(self, extra: dict) -> Telemetry:
        sol = self.nav.solution
        ready = sol is not None and sol.initialised
        g = self.guidance
        primary = self.fdir.primary_fault
        fix = self.gps_fixes.latest.get(sol.gps) if sol is not None and sol.gps is not None else None
        count = self.mission.waypoint_count
        state = self.phase.state
        return Telemetry(
            state=state.name, armed=motors_armed(state, self.land.landed),
            landed=self.land.landed,
            nav_pos_m=sol.pos_m if ready else None, nav_vel_mps=sol.vel_mps if ready else None,
            v_des_mps=g.v_des, v_consensus_mps=g.v_cons, v_cmd_mps=g.v_cmd, wp_index=g.wp_index,
            mission_complete=count > 0 and g.wp_index >= count,
            neighbor_count=g.neighbors,
            battery_remaining=self.battery.remaining,
            primary_fault=primary.fault_id if primary is not None else None,
            nis_max_ratio=self.fdir.kalman.largest_ratio(),
            holding=self.hold.holding, home_m=self.home.position_m, mission_count=count,
            waypoints_reached=self.mission.waypoints_reached(g.wp_index),
            battery_v=self.battery.voltage_v,
            gps_fix_type=fix.fix_type if fix is not None else 0,
            gps_satellites=fix.satellites if fix is not None else 0,
            sensors_healthy=self._sensors_healthy(),
            nis_ratios=self._nis_ratios(), **self._scheduler(), **extra)

    def _nis_ratios(self) -> tuple[tuple[str, float], ...]:
        """Each channel's latest windowed NIS sum / threshold (0 until its window first fills)."""
        kalman = self.fdir.kalman
        return tuple((name, kalman.window_sum(name) / kalman.threshold(name)) for name in kalman.max_ratios())

    def _scheduler(self) -> dict:
        if self.scheduler is None:
            return {}
        groups = self.scheduler.groups
        return {"scheduler_slips": sum(g.cycle_slips for g in groups),
                "cycle_time_max_s": max((g.max_time_s for g in groups), default=0.0)}

    def _sensors_healthy(self) -> tuple[tuple[str, bool], ...]:
        """Per sensor kind: some instance heard and not in a heartbeat outage (GPS: and aiding)."""
        sol = self.nav.solution
        aiding = sol.aiding if sol is not None else ()
        hb = self.fdir.heartbeat
        alive = {kind: any(not hb.in_outage(n) and hb.last_fresh_s(n) is not None for n in names)
                 for kind, names in self.sensors_by_kind.items()}
        gps_ok = alive["gps"] and any(a.startswith("gps") for a in aiding)
        return (("imu", alive["imu"]), ("baro", alive["baro"]), ("gps", gps_ok))
