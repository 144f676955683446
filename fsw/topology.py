"""One vehicle's flight software: its components, their ports, and the rate groups that run them.

The harness calls :meth:`FlightSoftware.tick` on every 100 Hz base tick. The tick first lets
a parameter change take effect (:class:`~fsw.param_watch.ParamWatch`), then the rate-group
driver runs the groups due, fastest first, each member in this order:

rg_100hz  ingest     sensor frames -> heartbeats (quad_x: mag1 too), battery monitor; radio frames -> neighbour table;
                     GCS heartbeats -> the link monitor (watched while armed); operator commands queued
          estimate_attitude  (quad_x only) primary IMU gyro + accel, mag -> attitude estimate;
                     every IMU's gyro -> the frozen-value check -> FDIR
          navigate   Navigator.step(frames) -> nav solution (quad_x: the specific force rotated into
                     ENU with the attitude estimate); home at the first fix; each NIS -> FDIR
          motor_check  (quad_x only) ESC frames -> heartbeats; rpm vs the lag-filtered motor
                     commands -> MOTOR_FAILURE -> recovery (default: flight termination)
          thrust_check  (point mass only) IMU specific force vs the commanded thrust -> THRUST_LOSS
                     -> recovery (default: flight termination)
          fdir       FdirManager.check(limit values) -> faults -> recovery actions
          mode       commands (hold, offboard and its set-points, POSCTL/ALTCTL and the sticks, orbit,
                     follow-me and its target, mission upload and set-current here, the rest as machine
                     events), queued machine events (guidance, touchdown, recovery RTL/LAND), the
                     offboard-loss check (COM_OF_LOSS_T -> COM_OBL_RC_ACT), the RC-loss check
                     (COM_RC_LOSS_T -> NAV_RCL_ACT), the follow-target loss check and a TICK -> the
                     flight-phase machine
          actuate    LQR on the latest velocity set-point (SAFE_MODE's descent computed here, so a
                     hung 50 Hz group cannot stop it); land detector
          quad_actuate  (quad_x only) the LQR's force -> thrust mapping, attitude loop, rate loop,
                     mixer -> four motor commands
rg_50hz   guidance   the phase's set-point: takeoff climb, mission (APF + formation + consensus),
                     return, landing, or the offboard set-point or the sticks -> v_cmd, and the events
                     guidance raises
          radio_out  own estimated position, velocity and progress
rg_10hz   watchdog   a second watchdog check, so a hung 100 Hz group is caught too
rg_1hz    (none)     the group runs empty: its completed cycles stroke the watchdog

Every group strokes the FDIR watchdog when its cycle completes. Each member is a component
(the rooms are named below, each module's docstring states its interface and units); the
components hand each other data only through the ports of :mod:`fsw.ports`, built here and
connected by the constructors' arguments. Every recovery action that concerns the flight phase
enters the machine through :meth:`fsw.mode.commander.Commander.recover`. Nothing is shared with
another vehicle. After the groups ran, the tick's telemetry is assembled from the ports.
"""
from __future__ import annotations

from fsw.control.component import Actuate
from fsw.control.quad_actuate import QuadActuate
from fsw.estimation.attitude_component import EstimateAttitude
from fsw.estimation.baro_check import BaroCheckConfig, BaroRateCheck
from fsw.estimation.component import Navigate
from fsw.estimation.imu_check import AccelConsistencyCheck, ImuCheckConfig
from fsw.estimation.navigator import Navigator, NavigatorConfig
from fsw.fdir.component import FdirCheck, RecoveryDispatch, WatchdogCheck
from fsw.fdir.geofence import GeofenceStore
from fsw.fdir.limit_values import LimitValues
from fsw.fdir.manager import FdirManager
from fsw.fdir.motor import ESC_PERIOD_S, MotorCheck, MotorCheckConfig, MotorFailureCheck
from fsw.fdir.thrust import ThrustCheck, ThrustCheckConfig, ThrustLossCheck
from fsw.fdir.recovery import policy_from_specs
from fsw.formation.neighbors import NeighborTable
from fsw.formation.radio_out import RadioOut
from fsw.fsm import State
from fsw.guidance.component import Guidance
from fsw.guidance.guided import GuidedSources
from fsw.guidance.mission import WaypointSequencer
from fsw.guidance.mission_flight import MissionFlight
from fsw.guidance.rally import RallyStore
from fsw.ingest.component import Ingest
from fsw.interface import FswInputs, FswOutputs, VehicleConfig
from fsw.mode.commander import Commander
from fsw.mode.follow import FollowLatch
from fsw.mode.hold import HoldLatch
from fsw.mode.home import Home
from fsw.mode.manual import ManualLatch
from fsw.mode.offboard import OffboardLatch
from fsw.mode.orbit import OrbitLatch
from fsw.mode.termination import TerminationLatch
from fsw.param_watch import ParamWatch
from fsw.params import ParamStore
from fsw.ports import (AckPort, ActuatorPort, AttitudePort, CommandQueue, EventLog, GpsFixPort, GuidancePort, InputPort,
                       LandPort, MachineEvents, NavPort, PhasePort, RadioPort)
from fsw.power.battery import BatteryMonitor, BatteryMonitorConfig
from fsw.scheduler import RateGroupDriver, standard_rate_groups
from fsw.telemetry.component import TelemetryAssembly

BASE_RATE_HZ = 100.0
CONTROL_RATE_HZ = 50.0
# The rate group that runs `mode` (the commander, the flight-phase machine's one caller) and `actuate`: while it
# hangs the machine takes no step, so a fault latched then (the 10 Hz watchdog's EMERGENCY) stays EMERGENCY and
# SAFE_MODE comes only when the group runs again. Published (fsw.launch) for harnesses that predict outcomes.
MODE_RATE_HZ = BASE_RATE_HZ
SENSOR_PERIODS_S = {"imu1": 0.01, "imu2": 0.01, "gps1": 0.1, "gps2": 0.1, "baro1": 0.02, "battery1": 0.1}
MAG_PERIODS_S = {"mag1": 0.02}    # the 6-DOF quad's magnetometer (50 Hz); the point mass has none
SENSORS_BY_KIND = {kind: tuple(n for n in SENSOR_PERIODS_S if n.rstrip("0123456789") == kind)
                   for kind in ("imu", "baro", "gps")}


class FlightSoftware:
    """The flight software of one vehicle; :meth:`tick` is one 100 Hz base tick."""

    def __init__(self, config: VehicleConfig, params: ParamStore) -> None:
        self.config = config
        self.params = p = params
        self.vid = config.vehicle_id
        # -- ports ----------------------------------------------------------------------------
        self.inputs, self.nav_port, self.phase = InputPort(), NavPort(), PhasePort()
        self.land, self.guide, self.actuator = LandPort(), GuidancePort(), ActuatorPort()
        self.radio, self.gps_fixes, self.acks = RadioPort(), GpsFixPort(), AckPort()
        self.commands, self.machine_events, self.events = CommandQueue(), MachineEvents(), EventLog()
        self.hold = HoldLatch()
        self.offboard = OffboardLatch()
        self.manual = ManualLatch()
        self.orbit, self.follow = OrbitLatch(), FollowLatch()     # PX4's orbit and follow-me
        self.guided = GuidedSources(self.orbit, self.follow)
        self.termination = TerminationLatch()
        self.home = Home(self.nav_port, self.events)
        self.geofence = GeofenceStore()            # the uploaded fence (empty: nothing is checked)
        self.rally = RallyStore(p, self.nav_port, self.home, self.events)
        # The 6-DOF quad: actuate's thrust is a force set-point for quad_actuate, which writes the
        # motor commands to self.actuator; the attitude estimate has a port of its own.
        self.quad = config.airframe == "quad_x"
        self.attitude = AttitudePort() if self.quad else None
        self.force_sp = ActuatorPort() if self.quad else self.actuator
        # -- services the components share -------------------------------------------------------
        self.fdir = FdirManager.from_params(p, check_rate_hz=BASE_RATE_HZ,
                                            policy=policy_from_specs(config.recovery))
        self.battery = BatteryMonitor(BatteryMonitorConfig.from_params(p))
        self.neighbors = NeighborTable(self.vid, p["FORM_NBR_TOUT"])
        self.navigator = Navigator(NavigatorConfig.from_params(p),
                                   self.attitude.specific_force_enu if self.quad else None)
        # -- the components other components call: the mission (guidance's and the commands'),
        #    the commander (the machine's one entry) and the recovery dispatch (FDIR's reports) --
        self.mission_flight = MissionFlight(config, p, self.phase, self.hold, self.neighbors,
                                            self.machine_events, self.events)
        self.commander = Commander(p, self.commands, self.machine_events, self.phase, self.nav_port, self.land,
                                   self.acks, self.events, self.fdir, self.battery, self.hold,
                                   self.mission_flight, self.termination, self.offboard, self.attitude,
                                   manual=self.manual, orbit=self.orbit, follow=self.follow, home=self.home,
                                   geofence=self.geofence, rally=self.rally)
        self.mission_flight.offboard = self.offboard
        self.mission_flight.manual = self.manual
        self.mission_flight.guided = self.guided
        self.sensor_periods_s = {**SENSOR_PERIODS_S, **(MAG_PERIODS_S if self.quad else {})}
        self.recovery = RecoveryDispatch(self.events, self.navigator, self.commander, tuple(self.sensor_periods_s))
        # -- the members, in the order they run (rg_100hz, rg_50hz, rg_10hz); mode is the commander --
        self.ingest = Ingest(p, self.inputs, self.fdir, self.battery, self.neighbors, self.phase, self.land,
                             self.commands, self.gps_fixes, radio_period_s=1.0 / CONTROL_RATE_HZ,
                             leader_id=None if self.mission_flight.flies_own_mission else config.leader_id)
        self.navigate = Navigate(self.navigator, self.inputs, self.nav_port, self.phase, self.home, self.fdir,
                                 self.recovery,
                                 AccelConsistencyCheck(ImuCheckConfig.from_params(p), 1, 2, p["EKF_IMU_ACC_MAX"]),
                                 self.attitude.specific_force_enu if self.quad else None,
                                 BaroRateCheck(BaroCheckConfig.from_params(p), 1))
        self.limit_values = LimitValues(self.nav_port, self.battery, self.land, self.phase, self.home,
                                        self.actuator, self.attitude, self.geofence)
        self.fdir_check = FdirCheck(self.fdir, self.limit_values, self.recovery)
        self.actuate = Actuate(config, p, self.nav_port, self.phase, self.guide, self.land, self.force_sp,
                               self.events, self.machine_events, self.termination, self.inputs, self.attitude)
        if self.quad:
            self.estimate_attitude = EstimateAttitude(p, self.inputs, self.nav_port, self.attitude,
                                                      self.fdir, self.recovery)
            self.recovery.attitude = self.estimate_attitude     # its magnetometer switch
            self.quad_actuate = QuadActuate(p, self.force_sp, self.attitude, self.actuator,
                                            offboard=self.offboard, phase=self.phase, manual=self.manual,
                                            guided=self.guided)
            self.motor_check = MotorCheck(MotorFailureCheck(MotorCheckConfig.from_params(p), dt_s=1.0 / BASE_RATE_HZ),
                                          self.inputs, self.actuator, self.fdir, self.recovery)
        else:
            self.thrust_check = ThrustCheck(ThrustLossCheck(ThrustCheckConfig.from_params(p)), self.inputs,
                                            self.actuator, self.fdir, self.recovery)
        self.guidance = Guidance(p, self.nav_port, self.phase, self.hold, self.home, self.mission_flight,
                                 self.machine_events, self.guide, self.offboard, manual=self.manual,
                                 guided=self.guided, rally=self.rally)
        self.radio_out = RadioOut(self.vid, self.nav_port, self.mission_flight.wp_index, self.radio,
                                  self.mission_flight.in_formation)
        self.watchdog = WatchdogCheck(self.fdir, self.recovery)
        # -- after the groups: the tick's telemetry -------------------------------------------------
        self.telemetry = TelemetryAssembly(SENSORS_BY_KIND, self.nav_port, self.phase, self.land, self.guide,
                                           self.gps_fixes, self.battery, self.fdir, self.hold, self.home,
                                           self.mission_flight, self.attitude, self.actuator if self.quad else None,
                                           self.inputs, self.quad_actuate if self.quad else None)
        # -- who hears of a transition, and who re-derives its settings after a parameter change --
        self.commander.transition_out = (self.home.on_transition, self.hold.on_transition,
                                         self.offboard.on_transition, self.manual.on_transition,
                                         self.orbit.on_transition, self.follow.on_transition,
                                         self.rally.on_transition, self.guidance.on_transition)
        self.param_watch = ParamWatch(p, (self.guidance.reconfigure, self.ingest.reconfigure,
                                          self.mission_flight.reconfigure, self.actuate.reconfigure,
                                          self.fdir.reconfigure)
                                      + ((self.quad_actuate.reconfigure, self.motor_check.reconfigure)
                                         if self.quad else (self.thrust_check.reconfigure,)))
        # -- rate groups --------------------------------------------------------------------------
        quad_first = [("estimate_attitude", self.estimate_attitude.run)] if self.quad else []
        quad_last = [("quad_actuate", self.quad_actuate.run)] if self.quad else []
        quad_fdir = [("motor_check", self.motor_check.run)] if self.quad else [("thrust_check", self.thrust_check.run)]
        groups = standard_rate_groups(
            members_100hz=[("ingest", self.ingest.run), *quad_first, ("navigate", self.navigate.run), *quad_fdir,
                           ("fdir", self.fdir_check.run), ("mode", self.commander.run),
                           ("actuate", self.actuate.run), *quad_last],
            members_50hz=[("guidance", self.guidance.run), ("radio_out", self.radio_out.run)],
            members_10hz=[("watchdog", self.watchdog.run)],
            members_1hz=[],
            on_cycle_complete=self.fdir.stroke)
        self.driver = RateGroupDriver(BASE_RATE_HZ, groups)
        self.telemetry.scheduler = self.driver
        self.telemetry.offboard = self.offboard
        self.telemetry.manual = self.manual
        self.telemetry.guided = self.guided
        for group in groups:
            self.fdir.register_rate_group(group.name, group.period_s, 0.0)
        for instance, period_s in self.sensor_periods_s.items():
            self.fdir.register_sensor(instance, period_s, 0.0)
        if self.quad:       # the four ESCs' telemetry: a silent ESC raises HB_TIMEOUT on esc<i>
            for motor in range(1, 5):
                self.fdir.register_sensor(f"esc{motor}", ESC_PERIOD_S, 0.0)

    # -- the published tick -----------------------------------------------------------------
    def tick(self, inputs: FswInputs) -> FswOutputs:
        """Run the rate groups due at ``inputs.t_s`` (a multiple of 10 ms)."""
        self.inputs.latest = inputs
        self.events.begin_tick()
        self.acks.begin_tick()
        self.radio.begin_tick()
        self.param_watch.poll()
        self.driver.tick(int(round(inputs.t_s * BASE_RATE_HZ)))
        return FswOutputs(self.actuator.cmd, self.radio.tx, self.telemetry.assemble(), tuple(self.events.events),
                          tuple(self.acks.acks))

    def hang_rate_group(self, rate_hz: float, hung: bool) -> None:
        """The software-hang fault, applied by a test harness: the group stops completing cycles."""
        group = self.driver.group(f"rg_{rate_hz:g}hz")
        group.hang() if hung else group.resume()

    def rate_group_report(self) -> list[dict]:
        """Each rate group's name, cycles, cycle slips and longest cycle (wall s), for the record; the
        cycles' summed execution time (``total_time_s``) and each member's (``members``: name -> s), for a
        benchmark's breakdown (compute cost, wall s)."""
        return [{"name": g.name, "cycles": g.cycles, "slips": g.cycle_slips, "max_time_s": g.max_time_s,
                 "total_time_s": g.total_time_s, "members": dict(g.member_total_time_s)}
                for g in self.driver.telemetry]

    # -- what the host and its tests read -----------------------------------------------------
    @property
    def state(self) -> State:
        return self.commander.state

    @property
    def holding(self) -> bool:
        return self.hold.holding

    @property
    def mission(self) -> WaypointSequencer:
        return self.mission_flight.sequencer
