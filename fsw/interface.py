"""The messages that cross the flight-software boundary.

Frames and units: world frame ENU, origin at home; positions in metres,
velocities in m/s, forces in newtons, times in simulated seconds.

One :class:`VehicleConfig` is given at launch (the mission upload). On every
100 Hz base tick the host hands the vehicle :class:`FswInputs` (the sensor frames
that arrived, the radio frames delivered to it, operator commands) and takes back
:class:`FswOutputs` (the actuator command, a radio frame, telemetry, events and
command acks). Vehicles learn about each other only through :class:`NeighborMsg`
carried by a radio link the host owns.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Vec3 = tuple[float, float, float]

GRAVITY_MPS2 = 9.80665   # standard gravity (m/s²), the one value every fsw room uses

# Home when a scenario names none: PX4 SITL's default (Zurich), WGS-84 latitude deg, longitude deg,
# altitude m. The ENU frame's origin; MAVLink reports positions about it.
DEFAULT_ORIGIN_LLA: tuple[float, float, float] = (47.397742, 8.545594, 488.0)

GuidanceLaw = Literal["apf3d", "apf2d"]
ControlLaw = Literal["lqr", "velocity"]
ActuatorMode = Literal["thrust", "velocity", "motors"]
# What the flight software flies (the launch configuration says which): the point mass takes a thrust
# vector (or a velocity set-point); the X quad takes four motor commands from the 6-DOF control chain.
Airframe = Literal["point_mass", "quad_x"]


@dataclass(frozen=True, slots=True)
class SphereObstacle:
    """A spherical obstacle in the vehicle's map: centre (ENU, m) and radius (m)."""

    center_m: Vec3
    radius_m: float


@dataclass(frozen=True, slots=True)
class Corridor:
    """A rectangular 2-D corridor: walls at x = ±x_half_m and y = ±y_half_m (ENU, m)."""

    x_half_m: float
    y_half_m: float


@dataclass(frozen=True, slots=True)
class RecoveryRuleSpec:
    """One row of a recovery policy given with the mission: faults matching ``detector``,
    ``fault_id`` and ``source_kind`` (None matches any) get ``escalation``, a sequence of
    steps from: failover, isolate, rtl, land, emergency, terminate (flight termination: motors
    cut), none."""

    detector: str | None
    fault_id: str | None
    source_kind: str | None
    escalation: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class VehicleConfig:
    """What a vehicle is told before flight: its identity, its mission and its map.

    ``formation_offsets_m`` maps every swarm member's id to its nominal offset in
    the formation frame (x forward along the leader's filtered velocity, y up,
    z = x × y, to the right of travel), metres. A vehicle needs every offset, not
    only its own, because consensus acts on relative offsets.
    """

    vehicle_id: int
    leader_id: int
    waypoints_m: tuple[Vec3, ...]
    guidance: GuidanceLaw = "apf3d"
    control: ControlLaw = "lqr"
    formation_offsets_m: tuple[tuple[int, Vec3], ...] = ()
    obstacles: tuple[SphereObstacle, ...] = ()
    corridor: Corridor | None = None
    recovery: tuple[RecoveryRuleSpec, ...] | None = None   # None: the flight software's default policy
    airframe: Airframe = "point_mass"

    @property
    def is_leader(self) -> bool:
        return self.vehicle_id == self.leader_id


@dataclass(frozen=True, slots=True)
class NavState:
    """The vehicle's navigation solution: position (ENU, m) and velocity (ENU, m/s)."""

    pos_m: np.ndarray
    vel_mps: np.ndarray


@dataclass(frozen=True, slots=True)
class NeighborMsg:
    """What a vehicle broadcasts on the radio each time the link carries a frame.

    ``t_s`` is the sender's time of validity, so a receiver can extrapolate.
    ``wp_index`` is the sender's active waypoint (its mission progress).
    ``in_formation``: the sender flies its formation slot (TAKEOFF, CRUISE, WAYPOINT_TRACK, not
    holding). False (SAFE_MODE, EMERGENCY, LAND, RETURN_TO_HOME, on the ground, holding): its
    receivers drop it from the consensus graph and steer clear of it as they would of an obstacle.
    """

    sender_id: int
    t_s: float
    pos_m: Vec3
    vel_mps: Vec3
    wp_index: int
    in_formation: bool = True


@dataclass(frozen=True, slots=True)
class ActuatorCmd:
    """The command to the plant.

    ``mode == "thrust"``: ``value`` is the total thrust vector in newtons (ENU),
    hover trim included (m·g up at hover), for the point-mass plant. ``mode ==
    "velocity"``: ``value`` is a velocity set-point in m/s (ENU), for an ideal inner
    loop (the 2-D corridor). ``mode == "motors"``: ``value`` is the four motor commands
    of an X quad, each in [0, 1] (the fraction of full rotor speed), in PX4's quad-X order
    (1 front right, 2 rear left, 3 front left, 4 rear right; fsw.control.mixer). Zero in
    any mode means motors stopped.

    ``seq`` is the freshness sequence: the actuate member advances it by one each time it runs
    and computes a command, so a stale command re-sent by a hung flight software keeps its
    ``seq`` (the ESCs stop the motors when it stops advancing; simhost.dynamics.esc). Over the
    CAN ICD it travels as ACT_CMD's ``counter``, i.e. modulo 16.
    """

    mode: ActuatorMode
    value: np.ndarray
    seq: int = 0


# -- Sensor frames (what the sensor nodes publish; over CAN, encoded by the ICD in fsw/icd) -----------
# Instances are 1-based, as in PX4's failure injection (instance 0 there means "all").
# Every periodic frame carries a counter that increments by one per frame, so a stuck or
# repeated frame can be told from a fresh one. t_s is the time of validity (simulated s).


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU frame. Specific force (m/s², body FLU; at rest level it reads +9.80665 on z)
    and body rates (rad/s, FLU). The point-mass plant has no attitude: body FLU = ENU."""

    instance: int
    t_s: float
    counter: int
    accel_mps2: Vec3
    gyro_rps: Vec3


@dataclass(frozen=True, slots=True)
class GpsFix:
    """One GPS solution, already in the local ENU frame (m, m/s). fix_type follows
    MAVLink GPS_FIX_TYPE (0 no GPS, 1 no fix, 2 2D, 3 3D); accuracies are 1-σ."""

    instance: int
    t_s: float
    counter: int
    pos_m: Vec3
    vel_mps: Vec3
    fix_type: int
    satellites: int
    h_acc_m: float
    v_acc_m: float
    s_acc_mps: float


@dataclass(frozen=True, slots=True)
class BaroSample:
    """Barometric altitude above home (m, up positive)."""

    instance: int
    t_s: float
    counter: int
    alt_m: float


@dataclass(frozen=True, slots=True)
class BatterySample:
    """Battery pack: terminal voltage (V), current drawn (A, positive discharging), remaining charge (0..1)."""

    instance: int
    t_s: float
    counter: int
    voltage_v: float
    current_a: float
    remaining: float


@dataclass(frozen=True, slots=True)
class MagSample:
    """One magnetometer frame: the magnetic field in the body frame (FLU), gauss. The 6-DOF vehicle
    carries one; the point mass none."""

    instance: int
    t_s: float
    counter: int
    field_gauss: Vec3


@dataclass(frozen=True, slots=True)
class EscSample:
    """One ESC's telemetry (motor ``instance``, 1-based, in PX4's quad-X order): the rotor speed (rpm)
    and the motor's current drawn from the battery (A, positive discharging). The 6-DOF vehicle's four
    ESCs report; the point mass has none."""

    instance: int
    t_s: float
    counter: int
    rpm: float
    current_a: float


@dataclass(frozen=True, slots=True)
class SensorFrames:
    """The sensor frames that arrived since the previous tick, each tuple in arrival order."""

    imu: tuple[ImuSample, ...] = ()
    gps: tuple[GpsFix, ...] = ()
    baro: tuple[BaroSample, ...] = ()
    battery: tuple[BatterySample, ...] = ()
    mag: tuple[MagSample, ...] = ()
    esc: tuple[EscSample, ...] = ()


# -- Per-tick traffic ------------------------------------------------------------------------

COMMAND_NAMES = ("arm", "disarm", "takeoff", "mission_start", "rtl", "land", "reset", "hold", "set_mission",
                 "set_current", "set_speed", "offboard", "offboard_setpoint", "orbit", "follow", "follow_target",
                 "set_geofence", "set_rally", "posctl", "altctl", "manual_control")


@dataclass(frozen=True, slots=True)
class ManualSticks:
    """One MANUAL_CONTROL message as the MAVLink edge decoded it, PX4's convention (mavlink_receiver.cpp
    handle_message_manual_control), each axis normalised to [-1, 1]: ``pitch`` forward (+) / back (MAVLink's x),
    ``roll`` right (+) / left (y), ``throttle`` up (+) / down with 0 the centre (z 0..1000, 500 the centre),
    ``yaw`` clockwise seen from above (+, r)."""

    pitch: float = 0.0
    roll: float = 0.0
    throttle: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class FenceZone:
    """One geofence zone as a ground station uploaded it (MAVLink mission_type FENCE), in ENU metres about
    home: a polygon (``vertices_m``, (east, north) in order, not closed) or a circle (``center_m``,
    ``radius_m``); ``inclusion`` True: the vehicle must stay inside (one of the inclusion zones), False:
    outside. Altitudes are not part of a zone (PX4's fence is horizontal; GF_MAX_VER_DIST is the ceiling)."""

    shape: str                                          # "polygon" or "circle"
    inclusion: bool
    vertices_m: tuple[tuple[float, float], ...] = ()
    center_m: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 0.0


@dataclass(frozen=True, slots=True)
class OffboardSetpoint:
    """One offboard set-point as the MAVLink edge decoded it (PX4's SET_POSITION_TARGET_* and
    SET_ATTITUDE_TARGET), already in fsw's frames; a field left None is not commanded (its type_mask bit).

    ``frame``: ``"local"`` — ``pos_m`` is an ENU point about home (m), ``vel_mps`` / ``acc_mps2`` ENU;
    ``"local_offset"`` — ``pos_m`` is an ENU offset from where the vehicle is when it arrives;
    ``"body"`` — ``pos_m`` as for ``"local"``, the vectors in the heading frame (x forward, y left, z up),
    which the flight software rotates by its heading on arrival (PX4's MAV_FRAME_BODY_NED);
    ``"body_offset"`` — the position too is such a vector, an offset from where the vehicle is.
    ``yaw_rad``: the heading set-point (ENU: 0 east, counter-clockwise); ``yaw_rate_rps`` (ENU, + left).
    ``attitude_q`` (w, x, y, z; body FLU -> ENU) with ``thrust`` (collective over the rotors' maximum,
    0..1) and ``body_rates_rps`` (FLU, a feed-forward): an attitude set-point, the 6-DOF quad only."""

    frame: str = "local"
    pos_m: tuple[float | None, float | None, float | None] | None = None
    vel_mps: tuple[float | None, float | None, float | None] | None = None
    acc_mps2: tuple[float | None, float | None, float | None] | None = None
    yaw_rad: float | None = None
    yaw_rate_rps: float | None = None
    attitude_q: tuple[float, float, float, float] | None = None
    thrust: float | None = None
    body_rates_rps: Vec3 | None = None


@dataclass(frozen=True, slots=True)
class OrbitRequest:
    """MAV_CMD_DO_ORBIT as the MAVLink edge decoded it, in fsw's frames; None: not given (PX4's NaN: the current
    orbit's value, else the default, :mod:`fsw.mode.orbit`). ``radius_m``: signed, positive clockwise seen from
    above (m); ``velocity_mps``: tangential speed (m/s); ``yaw_behaviour``: ORBIT_YAW_BEHAVIOUR 0-4;
    ``centre_xy_m``: (east, north) about home (m; None: the current position); ``centre_up_m``: the centre's
    height above home (m; None: the current altitude)."""

    radius_m: float | None = None
    velocity_mps: float | None = None
    yaw_behaviour: int | None = None
    centre_xy_m: tuple[float, float] | None = None
    centre_up_m: float | None = None


@dataclass(frozen=True, slots=True)
class FollowTargetFix:
    """One FOLLOW_TARGET message as the edge decoded it: the target's position (ENU m about home) and, when sent,
    its velocity (ENU m/s)."""

    pos_m: Vec3
    vel_mps: Vec3 | None = None


@dataclass(frozen=True, slots=True)
class OrbitStatus:
    """The orbit flown, as ORBIT_EXECUTION_STATUS reports it: ``radius_m`` signed (positive clockwise seen from
    above, m), ``centre_m`` (ENU m about home), ``yaw_behaviour`` (ORBIT_YAW_BEHAVIOUR)."""

    radius_m: float
    centre_m: Vec3
    yaw_behaviour: int


@dataclass(frozen=True, slots=True)
class Command:
    """An operator command (a GCS or a scenario's operator script): one of COMMAND_NAMES.

    ``hold`` pauses the flight where it is (PX4's AUTO.LOITER); ``mission_start`` resumes.
    ``set_mission`` replaces the mission with ``waypoints_m`` (ENU m about home; empty clears it);
    ``set_current`` makes waypoint ``index`` (0-based) the active one.
    ``set_mission`` may carry ``leg_speeds_mps``, one per waypoint: the cruise speed (m/s) the mission
    changes to on the way to it (MAVLink's DO_CHANGE_SPEED items; NaN: no change, 0: back to
    MPC_XY_CRUISE). ``set_speed`` flies the mission at ``speed_mps`` (m/s; 0: back to MPC_XY_CRUISE)
    from now until its next change. ``end_action`` is what ``set_mission``'s mission does when its last
    waypoint is reached: ``"rtl"`` return home (the scenarios' missions, and a MAVLink mission ending
    in NAV_RTL), ``"land"`` land there (one ending in NAV_LAND), ``"hold"`` hold there (any other
    MAVLink mission: PX4 loiters). ``offboard`` and ``posctl`` / ``altctl`` switch to PX4's OFFBOARD and
    POSCTL / ALTCTL; ``offboard_setpoint`` (with ``setpoint``) and ``manual_control`` (with ``sticks``) are one
    message of their streams, never acked.
    ``set_geofence`` replaces the geofence with ``fence`` (:class:`FenceZone`; empty clears it);
    ``set_rally`` replaces the rally points with ``waypoints_m`` (ENU m; empty clears them).
    """

    name: str
    seq: int = 0
    waypoints_m: tuple[Vec3, ...] = ()
    index: int = 0
    leg_speeds_mps: tuple[float, ...] = ()
    speed_mps: float = 0.0
    end_action: str = "rtl"
    setpoint: OffboardSetpoint | None = None    # ``offboard_setpoint``: one set-point of the offboard stream
    sticks: ManualSticks | None = None          # ``manual_control``: one message of the stick stream
    orbit: OrbitRequest | None = None           # ``orbit``: DO_ORBIT's parameters (None: PX4's defaults)
    target: FollowTargetFix | None = None       # ``follow_target``: one fix of the followed target (a stream)
    fence: tuple[FenceZone, ...] = ()           # ``set_geofence``: the zones (empty clears the fence)


@dataclass(frozen=True, slots=True)
class FailureRequest:
    """A failure injection asked for over MAVLink (MAV_CMD_INJECT_FAILURE, allowed by SYS_FAILURE_EN),
    for the simulator host, which owns the sensors and the plant. PX4's numbering: ``unit``
    FAILURE_UNIT, ``type`` FAILURE_TYPE, ``instance`` 1-based (0 = every instance); ``t_s`` when
    the flight software received it (simulated s); ``ticket``: the number its answer
    (:class:`FailureAnswer`) carries back, so the flight software can ack the command (0: no answer awaited)."""

    unit: int
    type: int
    instance: int
    t_s: float
    ticket: int = 0


@dataclass(frozen=True, slots=True)
class FailureAnswer:
    """The simulator host's answer to a :class:`FailureRequest` (its ``ticket``): carried out, or refused
    with the reason (a unit it does not simulate, a type it does not implement, a plant that lacks the
    unit). The flight software acks the MAVLink command with it: ACCEPTED or UNSUPPORTED."""

    ticket: int
    accepted: bool
    reason: str = ""


@dataclass(frozen=True, slots=True)
class CommandAck:
    """The answer to a Command: accepted, or refused with the reason (e.g. the failing guard)."""

    seq: int
    name: str
    accepted: bool
    reason: str


@dataclass(frozen=True, slots=True)
class FswEvent:
    """Something the flight software decided, for the flight record.

    kinds: ``transition`` (data: src, dst, event, guards, accepted), ``fault`` (data:
    fault_id, detector, source, reason), ``recovery`` (data: action, target, fault_id),
    ``waypoint_reached`` (detail: the index), ``mission_hold`` (the last waypoint of a mission that
    ends in a hold was reached), ``home_set``, ``touchdown``.
    """

    t_s: float
    kind: str
    detail: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class FswInputs:
    """Everything a vehicle's flight software receives on one 100 Hz base tick."""

    t_s: float
    sensors: SensorFrames = SensorFrames()
    radio_rx: tuple[NeighborMsg, ...] = ()
    commands: tuple[Command, ...] = ()
    gcs_heartbeats: int = 0       # ground-station heartbeats received since the previous tick
    # frames the vehicle's bus node dropped since the previous tick as malformed or failing their sample's
    # end-to-end check (fsw.icd.codec; 0 in memory, where nothing crosses a bus)
    bus_frames_bad: int = 0


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What the flight software reports about itself after a tick.

    ``nav_pos_m``/``nav_vel_mps``: its own estimate (ENU), None before the estimator
    has initialised. ``v_*_mps``: the guidance chain's velocities (ENU, m/s).
    """

    state: str
    armed: bool
    landed: bool
    nav_pos_m: np.ndarray | None
    nav_vel_mps: np.ndarray | None
    v_des_mps: np.ndarray
    v_consensus_mps: np.ndarray
    v_cmd_mps: np.ndarray
    wp_index: int
    mission_complete: bool
    neighbor_count: int
    battery_remaining: float | None
    primary_fault: str | None
    nis_max_ratio: float          # the Kalman-innovation detector's largest windowed NIS / threshold so far
    holding: bool = False         # paused in place (hold); a mission_start resumes
    home_m: np.ndarray | None = None        # where the vehicle armed (ENU m), None before
    mission_count: int = 0                  # waypoints in the current mission
    waypoints_reached: tuple[int, ...] = ()  # indices reached (a follower: those its leader passed)
    battery_v: float | None = None          # the latest battery voltage (V)
    gps_fix_type: int = 0                   # the aiding GPS's fix (0 none, 3 3-D, 6 RTK fixed)
    gps_satellites: int = 0
    sensors_healthy: tuple[tuple[str, bool], ...] = ()   # ("imu", ok), ("baro", ok), ("gps", ok)
    # The 6-DOF vehicle (airframe quad_x) only; None or empty for the point mass, which has no attitude:
    attitude_q: tuple[float, float, float, float] | None = None   # estimate, (w, x, y, z) body FLU → world ENU
    body_rates_rps: Vec3 | None = None                             # estimated body rates (FLU, rad/s, bias removed)
    motor_outputs: tuple[float, ...] = ()                          # the mixer's four commands in [0, 1] (quad-X order)
    # The innovation test and the scheduler, per tick (for inspection; the summary reads the final figures):
    nis_ratios: tuple[tuple[str, float], ...] = ()   # per channel ("gps1:pos", ...): latest windowed NIS sum / its χ² threshold
    scheduler_slips: int = 0                        # cycle slips of all rate groups so far
    cycle_time_max_s: float = 0.0                   # longest rate-group cycle so far (s, host-timed: wall clock)
    # What the ground station's raw-sensor and estimator streams report (HIGHRES_IMU, SCALED_PRESSURE,
    # ESTIMATOR_STATUS, ODOMETRY, GPS_RAW_INT): the latest frames the flight software received, and its
    # estimate's uncertainty; None before the first.
    imu_accel_mps2: Vec3 | None = None        # the primary IMU's specific force (body FLU, m/s²)
    imu_gyro_rps: Vec3 | None = None          # its body rates as measured (FLU, rad/s; bias not removed)
    baro_alt_m: float | None = None           # the baro in use: altitude above home (m)
    mag_gauss: Vec3 | None = None             # the magnetometer's field (body FLU, gauss; the quad only)
    gps_accuracy: tuple[float, float, float] | None = None   # the aiding fix's 1-σ: horizontal, vertical (m), speed (m/s)
    nav_pos_var_m2: Vec3 | None = None        # the estimate's position variance (ENU, m²)
    nav_vel_var_m2ps2: Vec3 | None = None     # its velocity variance (ENU, m²/s²)
    # The 6-DOF vehicle's attitude set-point (ATTITUDE_TARGET): None for the point mass and with the motors off.
    attitude_target_q: tuple[float, float, float, float] | None = None   # (w, x, y, z) body FLU → world ENU
    body_rate_target_rps: Vec3 | None = None  # the attitude loop's rate set-point (FLU, rad/s)
    thrust_target: float | None = None        # collective thrust over the four rotors' maximum (0..1)
    offboard: bool = False                    # flying the offboard set-points (PX4's OFFBOARD, main mode 6)
    manual_mode: str = ""                     # flying the sticks: "posctl" (PX4's POSCTL, 3) or "altctl" (ALTCTL, 2)
    orbit: OrbitStatus | None = None          # orbiting (PX4's POSCTL.ORBIT 3.1): the orbit flown
    follow: bool = False                      # following a target (PX4's AUTO.FOLLOW_TARGET 4.8)
    heading_sp_rad: float | None = None       # the heading an orbit or follow steers (ENU rad; the point mass's ATTITUDE)


@dataclass(frozen=True, slots=True)
class FswOutputs:
    """Everything a vehicle's flight software emits on one base tick."""

    actuator: ActuatorCmd
    radio_tx: NeighborMsg | None
    telemetry: Telemetry
    events: tuple[FswEvent, ...] = ()
    acks: tuple[CommandAck, ...] = ()
