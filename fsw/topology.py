"""One vehicle's flight software, wired into its rate groups, top to bottom.

The harness calls :meth:`FlightSoftware.tick` on every 100 Hz base tick; the
rate-group driver runs the groups due, fastest first, each member in this order:

rg_100hz  ingest     sensor frames -> heartbeats, battery monitor; radio frames -> neighbour table;
                     GCS heartbeats -> the link monitor (watched while armed); operator commands queued
          navigate   Navigator.step(frames) -> nav solution; each innovation's NIS -> FDIR
          fdir       FdirManager.check(limit values) -> faults -> recovery actions
          mode       commands (hold, mission upload and set-current here, the rest as machine events),
                     guidance events, recovery actions and a TICK -> the flight-phase machine; a
                     parameter change re-derives the launch-time settings first (tick start)
          actuate    LQR on the latest velocity set-point (SAFE_MODE's descent computed here, so a
                     hung 50 Hz group cannot stop it); land detector
rg_50hz   guidance   the phase's set-point: takeoff climb, mission (APF + formation + consensus),
                     return, landing -> v_cmd, and the events guidance raises
          radio_out  own estimated position, velocity and progress
rg_10hz   watchdog   a second watchdog check, so a hung 100 Hz group is caught too
rg_1hz    housekeep  rate-group telemetry

Every group strokes the FDIR watchdog when its cycle completes. Each member decides only
from this vehicle's own inputs. Members pass data through the attributes set in
``__init__`` (the ports); nothing is shared with another vehicle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fsw.control.lqr import GRAVITY_MPS2, LqrVelocityController, design_lqr
from fsw.estimation.navigator import Navigator, NavigatorConfig, NavSolution
from fsw.fdir.fault import source_kind
from fsw.fdir.manager import FdirManager, FdirReport
from fsw.fdir.recovery import ActionKind, RecoveryAction, RecoveryPolicy, RecoveryRule
from fsw.formation.consensus import consensus_velocity
from fsw.formation.dcm import FormationFrame
from fsw.formation.neighbors import NeighborTable
from fsw.fsm import Event, FlightPhaseMachine, GuardInputs, GuidanceDirective, PhaseConfig, State
from fsw.fsm import behavior_for, motors_armed
from fsw.guidance import apf
from fsw.guidance.land import LandDetector
from fsw.guidance.laws import FollowerApf3d, LeaderApf3d, LeaderView, ObstacleMap, SoloApf2d
from fsw.guidance.mission import BACK_TO_DEFAULT, WaypointSequencer
from fsw.guidance.phase import PhaseGuidance
from fsw.interface import (ActuatorCmd, Command, CommandAck, FswEvent, FswInputs, FswOutputs, GpsFix,
                           NeighborMsg, SensorFrames, Telemetry, VehicleConfig)
from fsw.params import ParamStore
from fsw.power.battery import BatteryMonitor, BatteryMonitorConfig
from fsw.scheduler import RateGroupDriver, standard_rate_groups

BASE_RATE_HZ = 100.0
CONTROL_RATE_HZ = 50.0
SENSOR_PERIODS_S = {"imu1": 0.01, "imu2": 0.01, "gps1": 0.1, "gps2": 0.1, "baro1": 0.02, "battery1": 0.1}
RADIO_PERIOD_S = 1.0 / CONTROL_RATE_HZ
_SENSORS_BY_KIND = {kind: tuple(n for n in SENSOR_PERIODS_S if n.rstrip("0123456789") == kind)
                    for kind in ("imu", "baro", "gps")}

COMMAND_EVENTS = {"arm": Event.ARM, "disarm": Event.DISARM, "takeoff": Event.TAKEOFF,
                  "mission_start": Event.MISSION_START, "rtl": Event.RTL, "land": Event.LAND,
                  "reset": Event.OPERATOR_RESET}
# A command whose goal already holds is acknowledged as done (PX4 acks RTL while returning),
# although the machine's row for it is a "stay".
COMMAND_GOALS = {
    "arm": frozenset({State.PRE_ARM, State.ARMED, State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK,
                      State.RETURN_TO_HOME, State.LAND}),
    "disarm": frozenset({State.IDLE}), "takeoff": frozenset({State.TAKEOFF}),
    "rtl": frozenset({State.RETURN_TO_HOME}), "land": frozenset({State.LAND, State.SAFE_MODE}),
}
MISSION_END_ACTIONS = ("rtl", "land", "hold")    # what a mission does at its last waypoint (Command.end_action)
# The phases a hold can pause (airborne, flying toward or along the mission).
HOLDABLE = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})
_HOLD_ENDS = frozenset({State.IDLE, State.RETURN_TO_HOME, State.LAND, State.EMERGENCY, State.SAFE_MODE})
_DESCENDING_DIRECTIVES = (GuidanceDirective.VERTICAL_DESCENT, GuidanceDirective.SAFE_DESCENT)


@dataclass
class _GuidanceOut:
    """The 50 Hz group's output port, read by the 100 Hz actuator."""

    v_des: np.ndarray
    v_cons: np.ndarray
    v_cmd: np.ndarray
    wp_index: int = 0
    neighbors: int = 0


def _policy(config: VehicleConfig) -> RecoveryPolicy | None:
    if config.recovery is None:
        return None
    rules = tuple(RecoveryRule(r.detector, r.fault_id, r.source_kind,
                               tuple(ActionKind(step) for step in r.escalation), "scenario")
                  for r in config.recovery)
    return RecoveryPolicy(rules)


class FlightSoftware:
    """The flight software of one vehicle; :meth:`tick` is one 100 Hz base tick."""

    def __init__(self, config: VehicleConfig, params: ParamStore) -> None:
        self.config = config
        self.params = p = params
        self.vid = config.vehicle_id
        # -- components ----------------------------------------------------------------------
        self.nav = Navigator(NavigatorConfig.from_params(p))
        self.fdir = FdirManager.from_params(p, check_rate_hz=BASE_RATE_HZ, policy=_policy(config))
        self.fsm = FlightPhaseMachine()
        self.phases = PhaseConfig.from_params(p)
        self.battery = BatteryMonitor(BatteryMonitorConfig.from_params(p))
        self.neighbors = NeighborTable(self.vid, p["FORM_NBR_TOUT"])
        self.frame = FormationFrame(p["FORM_LPF_ALPHA"], p["FORM_VERT_COS"], p["FORM_V_MIN"])
        self.mission = WaypointSequencer(np.asarray(config.waypoints_m, dtype=float), p["NAV_ACC_RAD"])
        self.offsets = {vid: np.asarray(off, dtype=float) for vid, off in config.formation_offsets_m}
        self.own_offset = self.offsets.get(self.vid, np.zeros(3))
        self.law = self._mission_law(config, p, self.mission)
        self.phase_guidance = PhaseGuidance(p)
        design = design_lqr(p["VEH_MASS"], p["VEH_DRAG"], p["LQR_Q_POS"], p["LQR_Q_VEL"], p["LQR_R"])
        self.lqr = LqrVelocityController(design, p["LQR_T_MAX"], p["VEH_MASS"], p["MPC_TILTMAX_AIR"])
        self.hover_thrust_n = p["VEH_MASS"] * GRAVITY_MPS2
        self.land = LandDetector(p)
        groups = standard_rate_groups(
            members_100hz=[("ingest", self._ingest), ("navigate", self._navigate), ("fdir", self._fdir),
                           ("mode", self._mode), ("actuate", self._actuate)],
            members_50hz=[("guidance", self._guidance), ("radio_out", self._radio_out)],
            members_10hz=[("watchdog", self._watchdog)],
            members_1hz=[("housekeep", self._housekeep)],
            on_cycle_complete=self.fdir.stroke)
        self.driver = RateGroupDriver(BASE_RATE_HZ, groups)
        for group in groups:
            self.fdir.register_rate_group(group.name, group.period_s, 0.0)
        for instance, period_s in SENSOR_PERIODS_S.items():
            self.fdir.register_sensor(instance, period_s, 0.0)
        # -- ports: what the members hand each other ------------------------------------------
        self._inputs = FswInputs(0.0)
        self._sol: NavSolution | None = None
        self._guide = _GuidanceOut(np.zeros(3), np.zeros(3), np.zeros(3))
        self._actuator = ActuatorCmd("thrust", np.zeros(3))
        self._pending_events: list[tuple[Event, str]] = []
        self._commands: list[Command] = []
        self._events: list[FswEvent] = []
        self._acks: list[CommandAck] = []
        self._radio_tx: NeighborMsg | None = None
        self._frame_ready = False
        self.home_m: np.ndarray | None = None
        self._phase_anchor_m: np.ndarray | None = None   # where TAKEOFF or LAND holds x, y
        self._history_seen = 0
        self._radio_links: set[str] = set()
        self._gcs_registered = False
        self._last_gps: dict[int, GpsFix] = {}           # latest fix per receiver, for telemetry
        self.holding = False                              # hold latch: pause in place (AUTO.LOITER)
        self._landing_at_home = False                     # LAND began at the end of a return home
        self._reached: set[int] = set()                   # waypoints this vehicle reached itself
        self._hold_point_m: np.ndarray | None = None
        self._params_seen = p.version
        self.rate_group_telemetry = self.driver.telemetry

    @staticmethod
    def _mission_law(config: VehicleConfig, p: ParamStore, mission: WaypointSequencer):
        obstacles = ObstacleMap(
            centers=np.array([o.center_m for o in config.obstacles], dtype=float).reshape(-1, 3),
            radii=np.array([o.radius_m for o in config.obstacles], dtype=float))
        if config.guidance == "apf2d":
            if config.corridor is None:
                raise ValueError("apf2d guidance needs a corridor")
            return SoloApf2d(p, mission, obstacles, config.corridor.x_half_m, config.corridor.y_half_m)
        if config.is_leader:
            return LeaderApf3d(p, mission, obstacles)
        offset = dict(config.formation_offsets_m).get(config.vehicle_id, (0.0, 0.0, 0.0))
        return FollowerApf3d(p, np.asarray(offset, dtype=float), obstacles)

    # -- the published tick -----------------------------------------------------------------
    def tick(self, inputs: FswInputs) -> FswOutputs:
        """Run the rate groups due at ``inputs.t_s`` (a multiple of 10 ms)."""
        self._inputs = inputs
        self._events, self._acks, self._radio_tx = [], [], None
        if self.params.version != self._params_seen:
            self._reconfigure()
        self.driver.tick(int(round(inputs.t_s * BASE_RATE_HZ)))
        return FswOutputs(self._actuator, self._radio_tx, self._telemetry(), tuple(self._events),
                          tuple(self._acks))

    def hang_rate_group(self, rate_hz: float, hung: bool) -> None:
        """The software-hang fault, applied by a test harness: the group stops completing cycles."""
        group = self.driver.group(f"rg_{rate_hz:g}hz")
        group.hang() if hung else group.resume()

    @property
    def state(self) -> State:
        return self.fsm.state

    def rate_group_report(self) -> list[dict]:
        """Each rate group's name, cycles, cycle slips and longest cycle (wall s), for the record."""
        return [{"name": g.name, "cycles": g.cycles, "slips": g.cycle_slips, "max_time_s": g.max_time_s}
                for g in self.driver.telemetry]

    def _reconfigure(self) -> None:
        """A parameter changed (over MAVLink): rebuild what was derived from the table at launch.
        Components that read the table at every use (guidance, limits, land detector) need nothing."""
        p = self.params
        self._params_seen = p.version
        self.phases = PhaseConfig.from_params(p)
        self.battery.config = BatteryMonitorConfig.from_params(p)
        self.mission.acceptance_m = p["NAV_ACC_RAD"]
        self.neighbors.timeout_s = p["FORM_NBR_TOUT"]
        design = design_lqr(p["VEH_MASS"], p["VEH_DRAG"], p["LQR_Q_POS"], p["LQR_Q_VEL"], p["LQR_R"])
        self.lqr = LqrVelocityController(design, p["LQR_T_MAX"], p["VEH_MASS"], p["MPC_TILTMAX_AIR"])
        self.hover_thrust_n = p["VEH_MASS"] * GRAVITY_MPS2
        self.fdir.reconfigure(p)

    # -- rg_100hz -----------------------------------------------------------------------------
    def _ingest(self, t_s: float) -> None:
        frames: SensorFrames = self._inputs.sensors
        for f in frames.imu:
            self.fdir.beat(f"imu{f.instance}", t_s, f.counter)
        for f in frames.gps:
            self.fdir.beat(f"gps{f.instance}", t_s, f.counter)
            self._last_gps[f.instance] = f
        for f in frames.baro:
            self.fdir.beat(f"baro{f.instance}", t_s, f.counter)
        for f in frames.battery:
            if self.fdir.beat(f"battery{f.instance}", t_s, f.counter):
                self.battery.update(f)
        for msg in self._inputs.radio_rx:
            source = f"radio:v{msg.sender_id}"
            if source not in self._radio_links:
                self.fdir.register_link(source, RADIO_PERIOD_S, self.params["FORM_NBR_TOUT"], t_s)
                self._radio_links.add(source)
            self.fdir.beat(source, t_s)
        self.neighbors.ingest(self._inputs.radio_rx)
        if self._inputs.gcs_heartbeats > 0:
            if not self._gcs_registered:
                self.fdir.register_gcs(t_s)
                self._gcs_registered = True
            self.fdir.beat("gcs", t_s)
        if self._gcs_registered:   # link loss matters only while armed (PX4): not on the ground, disarmed
            self.fdir.heartbeat.set_active("gcs", motors_armed(self.fsm.state, self.land.landed), t_s)
        self._commands.extend(self._inputs.commands)

    def _navigate(self, t_s: float) -> None:
        self._sol = sol = self.nav.step(t_s, self._inputs.sensors)
        if self.home_m is None and sol.initialised and self.fsm.state is State.IDLE \
                and any(source.startswith("gps") for source in sol.aiding):
            # As PX4: a home from the first GPS-aided fix on the ground, so a ground station sees
            # one before arming; arming sets it again where the vehicle is then.
            self.home_m = sol.pos_m.copy()
            self._events.append(FswEvent(t_s, "home_set", "first fix", {"home_m": self.home_m.tolist()}))
        for innovation in sol.innovations:
            self._handle(t_s, self.fdir.nis(innovation.source, t_s, innovation.nis, innovation.dof))

    def _fdir(self, t_s: float) -> None:
        self._handle(t_s, self.fdir.check(t_s, self._limit_values()))

    def _mode(self, t_s: float) -> None:
        for cmd in self._commands:
            accepted, reason = self._command(t_s, cmd)
            self._acks.append(CommandAck(cmd.seq, cmd.name, accepted, reason))
        self._commands.clear()
        for event, reason in self._pending_events:
            self.fsm.handle(event, t_s, self._guards(), reason)
        self._pending_events.clear()
        self.fsm.handle(Event.TICK, t_s, self._guards())
        self._log_transitions()

    def _actuate(self, t_s: float) -> None:
        sol = self._sol
        directive = behavior_for(self.fsm.state).guidance
        idle = directive in (GuidanceDirective.MOTORS_OFF, GuidanceDirective.GROUND_IDLE)
        if sol is None or not sol.initialised or idle or not motors_armed(self.fsm.state, self.land.landed):
            self._actuator = self._motors_idle()
            return
        if directive is GuidanceDirective.SAFE_DESCENT:
            v_cmd = np.array([0.0, 0.0, -self.phases.safe_descent_speed_mps])
        else:
            v_cmd = self._guide.v_cmd
        if self.config.control == "velocity":
            self._actuator = ActuatorCmd("velocity", v_cmd)
            pushing_up, pushing_down = v_cmd[2] > 0.0, v_cmd[2] < 0.0
        else:
            self._actuator = ActuatorCmd("thrust", self.lqr.total_thrust(sol.vel_mps, v_cmd))
            thrust_z = self._actuator.value[2]
            pushing_up = thrust_z > self.hover_thrust_n
            pushing_down = thrust_z < self.params["LNDMC_THR_FRAC"] * self.hover_thrust_n
        if directive in _DESCENDING_DIRECTIVES or directive is GuidanceDirective.VERTICAL_CLIMB:
            gps_aided = any(source.startswith("gps") for source in sol.aiding)
            touchdown = self.land.update(t_s, sol.vel_mps, pushing_up, pushing_down, gps_aided)
            if touchdown and directive in _DESCENDING_DIRECTIVES:
                self._events.append(FswEvent(t_s, "touchdown", ""))
                self._pending_events.append((Event.TOUCHDOWN, "land detector: on the ground"))

    def _command(self, t_s: float, cmd: Command) -> tuple[bool, str]:
        """One operator command: (accepted, reason). Hold and the mission upload are handled
        here; the rest are events of the flight-phase machine."""
        state = self.fsm.state
        if cmd.name == "set_mission":
            return self._set_mission(cmd.waypoints_m, cmd.leg_speeds_mps, cmd.end_action)
        if cmd.name == "set_current":
            if not 0 <= cmd.index < len(self.mission.waypoints):
                return False, f"rejected: no waypoint {cmd.index} in a mission of {len(self.mission.waypoints)}"
            self.mission.jump(cmd.index)
            return True, f"current waypoint {cmd.index}"
        if cmd.name == "set_speed":
            return self._set_speed(cmd.speed_mps)
        if cmd.name == "hold":
            if state not in HOLDABLE:
                return False, f"rejected: hold pauses TAKEOFF, CRUISE or WAYPOINT_TRACK, not {state.name}"
            target = np.asarray(cmd.waypoints_m[0], dtype=float) if cmd.waypoints_m else None
            if target is not None and (target.shape != (3,) or not np.all(np.isfinite(target))):
                return False, "rejected: the hold point is not a finite ENU point"
            self._start_hold()
            climbing = state is State.TAKEOFF     # the climb finishes first; the hold begins at its top
            if target is not None:      # a reposition: fly to the point and hold there
                self._hold_point_m = target
                return True, "flying to the hold point" + (" after the takeoff climb" if climbing else "")
            return True, "holding at MIS_TAKEOFF_ALT once the climb ends" if climbing else "holding position"
        if cmd.name == "mission_start" and self.mission.waypoints.shape[0] == 0:
            return False, "rejected: no mission loaded"
        if cmd.name == "mission_start" and self.holding and state in HOLDABLE:
            self.holding = False
            return True, "mission resumed"
        event = COMMAND_EVENTS.get(cmd.name)
        if event is None:   # bad input is refused and changes nothing
            return False, f"unknown command {cmd.name!r}"
        record = self.fsm.handle(event, t_s, self._guards(), f"command {cmd.name}")
        if record.accepted and cmd.name == "takeoff":
            self._start_hold()       # as PX4: take off, then hold at MIS_TAKEOFF_ALT
        if record.accepted and cmd.name == "mission_start":
            self.holding = False
        if not record.accepted and state in COMMAND_GOALS.get(cmd.name, ()):
            return True, f"already {state.name}"
        if not record.accepted and cmd.name == "rtl" and state is State.LAND and self._landing_at_home:
            return True, "already landing at home after the return"
        return record.accepted, record.reason

    def _start_hold(self) -> None:
        self.holding = True
        self._hold_point_m = None     # taken where guidance first holds

    def _set_mission(self, waypoints_m: tuple, leg_speeds_mps: tuple = (),
                     end_action: str = "rtl") -> tuple[bool, str]:
        """Replace the mission; it starts again from its first waypoint. An empty mission while
        flying one holds the vehicle where it is, so that it does not count as complete."""
        points = np.asarray(waypoints_m, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(points)):
            return False, "rejected: a waypoint is not finite"
        if leg_speeds_mps and len(leg_speeds_mps) != points.shape[0]:
            return False, f"rejected: {len(leg_speeds_mps)} leg speeds for {points.shape[0]} waypoints"
        if not all(math.isnan(v) or self._speed_ok(v) for v in leg_speeds_mps):
            return False, "rejected: a leg speed is neither positive nor 0 (back to MPC_XY_CRUISE)"
        if end_action not in MISSION_END_ACTIONS:
            return False, f"rejected: mission end {end_action!r} is not one of {MISSION_END_ACTIONS}"
        self.mission.load(points, tuple(float(v) for v in leg_speeds_mps), end_action)
        self._reached = set()
        if points.shape[0] == 0 and self.fsm.state in HOLDABLE:
            self._start_hold()
        return True, f"mission of {points.shape[0]} waypoints loaded"

    @staticmethod
    def _speed_ok(speed_mps: float) -> bool:
        """A speed to fly (m/s, finite and positive) or BACK_TO_DEFAULT; MPC_XY_VEL_MAX limits it in flight."""
        return speed_mps == BACK_TO_DEFAULT or 0.0 < speed_mps < math.inf

    def _set_speed(self, speed_mps: float) -> tuple[bool, str]:
        if not self._flies_own_mission:
            return False, "rejected: a follower flies at its leader's speed"
        if not self._speed_ok(speed_mps):
            return False, f"rejected: {speed_mps:g} m/s is neither positive nor 0 (back to MPC_XY_CRUISE)"
        if speed_mps == BACK_TO_DEFAULT:
            self.mission.set_speed(None)
            return True, "cruise speed back to MPC_XY_CRUISE"
        self.mission.set_speed(float(speed_mps))
        limit = self.params["MPC_XY_VEL_MAX"]
        return True, f"cruise speed {min(speed_mps, limit):g} m/s" + (
            f" (asked {speed_mps:g}: MPC_XY_VEL_MAX)" if speed_mps > limit else "")

    def _motors_idle(self) -> ActuatorCmd:
        mode = "velocity" if self.config.control == "velocity" else "thrust"
        return ActuatorCmd(mode, np.zeros(3))

    # -- rg_50hz ------------------------------------------------------------------------------
    def _guidance(self, t_s: float) -> None:
        sol = self._sol
        if sol is None or not sol.initialised:
            return
        pos = sol.pos_m
        directive = behavior_for(self.fsm.state).guidance
        zero = np.zeros(3)
        v_des, v_cons, neighbors = zero, zero, self._guide.neighbors
        if directive is GuidanceDirective.VERTICAL_CLIMB:
            anchor = self._anchor(pos)
            v_des, reached = self.phase_guidance.climb(pos, anchor, self._home()[2] + self.phases.takeoff_alt_m)
            if reached:
                self._raise(Event.TAKEOFF_ALT_REACHED, "takeoff altitude reached")
        elif directive is GuidanceDirective.FLY_MISSION and self.holding:
            if self._hold_point_m is None:
                self._hold_point_m = pos.copy()
            v_des, _ = self.phase_guidance.climb(pos, self._hold_point_m, float(self._hold_point_m[2]))
            v_des = v_des + self._repulsion(pos)
        elif directive is GuidanceDirective.FLY_MISSION:
            self._phase_anchor_m = None
            v_des, v_cons, neighbors = self._fly_mission(t_s, pos, sol.vel_mps)
        elif directive is GuidanceDirective.RETURN_HOME:
            self._phase_anchor_m = None
            home = self._home()
            v_des, reached = self.phase_guidance.return_home(pos, home, home[2] + self.phases.rtl_return_alt_m)
            v_des = v_des + self._repulsion(pos)
            if reached:
                self._raise(Event.HOME_REACHED, "over home")
        elif directive is GuidanceDirective.VERTICAL_DESCENT:
            v_des = self.phase_guidance.descend(pos, self._anchor(pos), self.phases.land_speed_mps)
        else:
            self._phase_anchor_m = None
        self._guide = _GuidanceOut(v_des, v_cons, v_des + v_cons, self._wp_index(t_s), neighbors)

    def _radio_out(self, t_s: float) -> None:
        sol = self._sol
        if sol is None or not sol.initialised:
            return
        self._radio_tx = NeighborMsg(self.vid, t_s, tuple(sol.pos_m.tolist()), tuple(sol.vel_mps.tolist()),
                                     self._wp_index(t_s))

    # -- rg_10hz and rg_1hz -------------------------------------------------------------------
    def _watchdog(self, t_s: float) -> None:
        for fault in self.fdir.watchdog.check(t_s):
            self._handle(t_s, self.fdir.report(fault))

    def _housekeep(self, t_s: float) -> None:
        self.rate_group_telemetry = self.driver.telemetry

    # -- the mission ----------------------------------------------------------------------------
    @property
    def _flies_own_mission(self) -> bool:
        return self.config.is_leader or self.config.guidance == "apf2d"

    def _fly_mission(self, t_s: float, pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """v_des and v_cons (m/s) of the mission law, and the neighbours heard."""
        leader = self._leader_view(t_s, pos, vel)
        R = self._formation_frame(leader)
        self._advance_mission(t_s, pos, leader)
        if isinstance(self.law, FollowerApf3d):
            v_des = self.law.desired_velocity(pos, leader, R)
        else:
            v_des = self.law.desired_velocity(pos)
        v_cons, n = self._consensus(t_s, pos, R)
        return v_des, v_cons, n

    def _leader_view(self, t_s: float, pos: np.ndarray, vel: np.ndarray) -> LeaderView | None:
        if self.config.is_leader:
            return LeaderView(pos, vel, self.mission.index)
        msg = self.neighbors.get(self.config.leader_id, t_s)
        if msg is None:
            return None
        return LeaderView(NeighborTable.predicted_position(msg, t_s), np.asarray(msg.vel_mps), msg.wp_index)

    def _formation_frame(self, leader: LeaderView | None) -> np.ndarray:
        if leader is None:
            return self.frame.R
        if not self._frame_ready:
            heading = self.mission.waypoints[0] - leader.pos_m
            self.frame.initialise(heading, self.params["MPC_XY_CRUISE"])
            self._frame_ready = True
        return self.frame.update(leader.vel_mps)

    def _advance_mission(self, t_s: float, pos: np.ndarray, leader: LeaderView | None) -> None:
        if self._flies_own_mission:
            if self.mission.update(pos):
                self._reached.add(self.mission.index - 1)
                self._events.append(FswEvent(t_s, "waypoint_reached", str(self.mission.index - 1)))
            progress = self.mission.index
        else:
            progress = leader.wp_index if leader is not None else 0
        if progress >= 1 and self.fsm.state is State.CRUISE:
            self._raise(Event.FIRST_WAYPOINT_REACHED, "first waypoint reached")
        if progress >= len(self.mission.waypoints):
            self._end_mission(t_s)

    @property
    def _lands_at_mission_end(self) -> bool:
        """The mission is done and ends in a landing (NAV_LAND): LAND descends onto its last waypoint."""
        return self._flies_own_mission and self.mission.complete and self.mission.end_action == "land"

    def _end_mission(self, t_s: float) -> None:
        """The last waypoint is reached: return home, land there, or hold there (as PX4 loiters at the end
        of a mission without a return). A follower ends as its leader's progress says."""
        action = self.mission.end_action if self._flies_own_mission else "rtl"
        if action == "rtl":
            self._raise(Event.MISSION_COMPLETE, "last waypoint reached")
        elif action == "land":
            self._raise(Event.LAND, "last waypoint reached: the mission ends in a landing")
        elif not self.holding:
            self._start_hold()
            self._hold_point_m = self.mission.waypoints[-1].copy() if len(self.mission.waypoints) else None
            self._events.append(FswEvent(t_s, "mission_hold", "last waypoint reached: holding there"))

    def _consensus(self, t_s: float, pos: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, int]:
        heard = [m for m in self.neighbors.current(t_s) if m.sender_id in self.offsets]
        # The leader is the graph's root: a neighbour of every follower, but it does not itself
        # yield to them. With the leader yielding too, its velocity (which the followers feed
        # forward) closes a second loop through the consensus, and the seed's gains oscillate
        # unboundedly (measured: formation RMS error 8.8 m, 304 contacts without obstacles).
        if not heard or self.config.is_leader or self.config.guidance == "apf2d":
            return np.zeros(3), len(heard)
        p_nbrs = np.array([NeighborTable.predicted_position(m, t_s) for m in heard])
        d_nbrs = np.array([self.offsets[m.sender_id] for m in heard]) @ R.T
        v = consensus_velocity(pos, R @ self.own_offset, p_nbrs, d_nbrs, self.params["FORM_K_CONS"])
        return v, len(heard)

    def _repulsion(self, pos: np.ndarray) -> np.ndarray:
        obstacles = self.law.obstacles
        gain = self.params["APF_K_AVOID_2D"] if self.config.guidance == "apf2d" else self.params["APF_ETA"]
        return apf.sphere_repulsion(pos, obstacles.centers, obstacles.radii, gain,
                                    self.params["APF_RHO0"], self.params["APF_CLIP"])

    def _wp_index(self, t_s: float) -> int:
        if self._flies_own_mission:
            return self.mission.index
        leader = self.neighbors.get(self.config.leader_id, t_s)
        return leader.wp_index if leader is not None else 0

    # -- helpers ---------------------------------------------------------------------------------
    def _home(self) -> np.ndarray:
        if self.home_m is None:
            self.home_m = self._sol.pos_m.copy()
        return self.home_m

    def _anchor(self, pos: np.ndarray) -> np.ndarray:
        """Where TAKEOFF and LAND hold x, y: home for a landing after RTL, else where the phase began."""
        if self._phase_anchor_m is None:
            self._phase_anchor_m = pos.copy()
        return self._phase_anchor_m

    def _raise(self, event: Event, reason: str) -> None:
        if all(e is not event for e, _ in self._pending_events):
            self._pending_events.append((event, reason))

    def _guards(self) -> GuardInputs:
        sol = self._sol
        remaining = self.battery.remaining
        return GuardInputs(
            gps_lock=sol is not None and sol.gps is not None and any(a.startswith("gps") for a in sol.aiding),
            ekf_healthy=sol is not None and sol.healthy,
            battery_ok=remaining is not None and remaining > self.params["BAT_LOW_THR"],
            prearm_checks_ok=self.fdir.primary_fault is None,
            landed=self.land.landed,
            armed=motors_armed(self.fsm.state, self.land.landed))

    def _limit_values(self) -> dict[str, float | None]:
        """The values the limit checker watches; None (STALE) where a limit does not apply.

        Altitude, speed, geofence and tilt apply only in flight (a vehicle on the ground, or
        one dead-reckoning after a safe landing, is not flying off); the altitude floor only
        while flying the mission, above the takeoff climb and before the landing descent.
        """
        sol = self._sol
        values: dict[str, float | None] = {"battery_remaining": self.battery.remaining}
        in_flight = not self.land.landed and behavior_for(self.fsm.state).in_flight
        if sol is None or not sol.initialised or not in_flight:
            return values
        home = self.home_m if self.home_m is not None else np.zeros(3)
        alt = float(sol.pos_m[2] - home[2])
        cruising = self.fsm.state in (State.CRUISE, State.WAYPOINT_TRACK)
        thrust = self._actuator.value if self._actuator.mode == "thrust" else None
        tilt = (math.degrees(math.atan2(math.hypot(thrust[0], thrust[1]), thrust[2]))
                if thrust is not None and thrust[2] > 0 else None)
        values.update({
            "alt_m": alt,
            "flight_alt_m": alt if cruising else None,
            "tilt_deg": tilt,
            "ground_speed_mps": float(np.hypot(sol.vel_mps[0], sol.vel_mps[1])),
            "home_dist_m": float(np.hypot(*(sol.pos_m[:2] - home[:2]))),
        })
        return values

    def _handle(self, t_s: float, report: FdirReport) -> None:
        for decision in report.decisions:
            f = decision.fault
            self._events.append(FswEvent(t_s, "fault", f.fault_id, {
                "fault_id": f.fault_id, "detector": f.detector, "source": f.source,
                "t_s": f.t_s, "reason": f.reason}))
            for action in decision.actions:
                self._apply(t_s, action, f.fault_id, f.source, f.reason)

    def _apply(self, t_s: float, action: RecoveryAction, fault_id: str, source: str, reason: str) -> None:
        self._events.append(FswEvent(t_s, "recovery", action.kind.value,
                                     {"action": action.kind.value, "target": action.target, "fault_id": fault_id}))
        kind = action.kind
        if kind is ActionKind.FAILOVER:
            self.nav.enable(source.split(":")[0], False)
            self.nav.enable(action.target, True)
        elif kind is ActionKind.ISOLATE:
            target = action.target or source_kind(source)
            instances = [s for s in SENSOR_PERIODS_S if s.rstrip("0123456789") == target] or [target]
            for instance in instances:
                if instance.rstrip("0123456789") in ("imu", "gps", "baro"):
                    self.nav.enable(instance, False)
        elif kind is ActionKind.RTL:
            self._pending_events.append((Event.RTL, f"{fault_id}: {reason}"))
        elif kind is ActionKind.LAND:
            self._pending_events.append((Event.LAND, f"{fault_id}: {reason}"))
        elif kind is ActionKind.EMERGENCY:
            self.fsm.handle(Event.FAULT, t_s, self._guards(), f"{fault_id}: {reason}")
            self._log_transitions()

    def _log_transitions(self) -> None:
        for rec in self.fsm.history[self._history_seen:]:
            self._events.append(FswEvent(rec.t_s, "transition", rec.dst.name, {
                "src": rec.src.name, "dst": rec.dst.name, "event": rec.event.name,
                "accepted": rec.accepted, "reason": rec.reason,
                "guards": {name: ok for name, ok in rec.guard_results}}))
            if rec.src is State.PRE_ARM and rec.dst is State.ARMED:   # home is where the vehicle armed
                self.home_m = self._sol.pos_m.copy() if self._sol is not None and self._sol.initialised else None
                if self.home_m is not None:
                    self._events.append(FswEvent(rec.t_s, "home_set", "", {"home_m": self.home_m.tolist()}))
            if rec.dst in _HOLD_ENDS:
                self.holding = False
            if rec.dst is State.LAND and rec.src is not State.LAND:
                self._landing_at_home = rec.src is State.RETURN_TO_HOME
            if rec.dst in (State.TAKEOFF, State.LAND) and rec.src is not rec.dst:
                self._phase_anchor_m = None
                if rec.dst is State.LAND and rec.src is State.RETURN_TO_HOME and self.home_m is not None:
                    self._phase_anchor_m = self.home_m.copy()
                elif rec.dst is State.LAND and self._lands_at_mission_end:
                    self._phase_anchor_m = self.mission.waypoints[-1].copy()   # on the point, not short of it
        self._history_seen = len(self.fsm.history)

    def _telemetry(self) -> Telemetry:
        sol = self._sol
        ready = sol is not None and sol.initialised
        g = self._guide
        primary = self.fdir.primary_fault
        fix = self._last_gps.get(sol.gps) if sol is not None and sol.gps is not None else None
        return Telemetry(
            state=self.fsm.state.name, armed=motors_armed(self.fsm.state, self.land.landed),
            landed=self.land.landed,
            nav_pos_m=sol.pos_m if ready else None, nav_vel_mps=sol.vel_mps if ready else None,
            v_des_mps=g.v_des, v_consensus_mps=g.v_cons, v_cmd_mps=g.v_cmd, wp_index=g.wp_index,
            mission_complete=len(self.mission.waypoints) > 0 and g.wp_index >= len(self.mission.waypoints),
            neighbor_count=g.neighbors,
            battery_remaining=self.battery.remaining,
            primary_fault=primary.fault_id if primary is not None else None,
            nis_max_ratio=self._nis_max_ratio(),
            holding=self.holding, home_m=self.home_m, mission_count=len(self.mission.waypoints),
            waypoints_reached=self._waypoints_reached(g.wp_index),
            battery_v=self.battery.voltage_v,
            gps_fix_type=fix.fix_type if fix is not None else 0,
            gps_satellites=fix.satellites if fix is not None else 0,
            sensors_healthy=self._sensors_healthy())

    def _waypoints_reached(self, wp_index: int) -> tuple[int, ...]:
        if self._flies_own_mission:
            return tuple(sorted(self._reached))
        return tuple(range(min(wp_index, len(self.mission.waypoints))))   # a follower: what its leader passed

    def _sensors_healthy(self) -> tuple[tuple[str, bool], ...]:
        """Per sensor kind: some instance heard and not in a heartbeat outage (GPS: and aiding)."""
        sol = self._sol
        aiding = sol.aiding if sol is not None else ()
        hb = self.fdir.heartbeat
        alive = {kind: any(not hb.in_outage(n) and hb.last_fresh_s(n) is not None for n in names)
                 for kind, names in _SENSORS_BY_KIND.items()}
        gps_ok = alive["gps"] and any(a.startswith("gps") for a in aiding)
        return (("imu", alive["imu"]), ("baro", alive["baro"]), ("gps", gps_ok))

    def _nis_max_ratio(self) -> float:
        return self.fdir.kalman.largest_ratio()
