"""The mission as flown: the waypoint sequence, the mission law, the formation frame and consensus.

Interface: :class:`MissionFlight` ``(config, params, phase, hold, neighbors, machine_events, events)``.

- ``fly(t_s, pos_m, vel_mps) -> (v_des, v_cons, neighbours)``: one 50 Hz step of the mission
  (ENU m/s): the leader or solo vehicle advances its own waypoints, a follower takes its
  leader's progress; the mission law gives v_des and the consensus v_cons. Only neighbours whose
  frame says ``in_formation`` are formation members: the consensus graph, and the leader's slot
  and frame (a follower whose leader left holds, with consensus among the rest, and still takes the
  leader's progress); a neighbour out of the formation is steered clear of (a point repulsion at
  its predicted position, APF_ETA, APF_RHO0, APF_CLIP; apf3d only), and, when FORM_SEP_DIST > 0, a
  follower keeps clear of the members whose closest approach within FORM_SEP_LEAD comes inside it (a
  point repulsion, APF_ETA, APF_CLIP; apf3d only; off by default). Raises
  FIRST_WAYPOINT_REACHED (in CRUISE), and at the last waypoint the mission's end: MISSION_COMPLETE
  (a return), LAND, or a hold at the last waypoint (:class:`~fsw.mode.hold.HoldLatch`).
- ``repulsion(pos_m)``: the obstacles' repulsion (ENU m/s) added while holding or returning.
- ``wp_index(t_s)``: the waypoint flown toward (a follower: its leader's progress).
- ``in_formation(t_s)``: whether this vehicle flies its formation slot (:data:`FORMATION_STATES`,
  not holding), what :class:`~fsw.formation.radio_out.RadioOut` sends in its frame.
- ``waypoints_reached(wp_index)``, ``waypoint_count``, ``flies_own_mission``,
  ``lands_at_mission_end``, ``last_waypoint_m``.
- The commands' side: ``load(points, leg_speeds, end_action)``, ``jump(index)``,
  ``set_speed(mps | None)``; ``sequencer`` is the :class:`~fsw.guidance.mission.WaypointSequencer`.
- ``reconfigure(params)``: NAV_ACC_RAD and the formation frame's FORM_LPF_ALPHA, FORM_VERT_COS,
  FORM_V_MIN take effect at once (the laws read their gains from the table at every use).

Reads the :class:`~fsw.ports.PhasePort` and the neighbour table; writes ``waypoint_reached``
and ``mission_hold`` events and queues machine events (:class:`~fsw.ports.MachineEvents`).
"""
from __future__ import annotations

import numpy as np

from fsw.formation.consensus import consensus_velocity
from fsw.formation.dcm import FormationFrame
from fsw.formation.neighbors import NeighborTable
from fsw.fsm import Event, State
from fsw.guidance import apf
from fsw.guidance.laws import FollowerApf3d, LeaderApf3d, LeaderView, ObstacleMap, SoloApf2d
from fsw.guidance.mission import WaypointSequencer
from fsw.interface import FswEvent, VehicleConfig
from fsw.mode.hold import HoldLatch
from fsw.params import ParamStore
from fsw.ports import EventLog, MachineEvents, PhasePort

# The phases in which a vehicle flies its formation slot: climbing in it (TAKEOFF) and flying the
# mission (CRUISE, WAYPOINT_TRACK). In any other (SAFE_MODE, EMERGENCY, LAND, RETURN_TO_HOME, on
# the ground) or while holding it has left the formation: it says so on the radio, and the others
# drop it from the consensus graph, which would otherwise pull them after it (issue 8).
FORMATION_STATES = frozenset({State.TAKEOFF, State.CRUISE, State.WAYPOINT_TRACK})


def mission_law(config: VehicleConfig, p: ParamStore, mission: WaypointSequencer):
    """The law that turns a position into the mission's desired velocity, by the vehicle's role."""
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


class MissionFlight:
    """The mission phase's guidance of one vehicle; see the module docstring."""

    def __init__(self, config: VehicleConfig, params: ParamStore, phase: PhasePort, hold: HoldLatch,
                 neighbors: NeighborTable, machine_events: MachineEvents, events: EventLog) -> None:
        p = params
        self.config = config
        self.params = params
        self.phase = phase
        self.hold = hold
        self.offboard = None        # the OffboardLatch, once the topology hands it over
        self.manual = None          # the ManualLatch (PX4's POSCTL / ALTCTL), likewise
        self.guided = None          # the GuidedSources (orbit, follow-me), likewise
        self.neighbors = neighbors
        self.machine_events = machine_events
        self.events = events
        self.sequencer = WaypointSequencer(np.asarray(config.waypoints_m, dtype=float), p["NAV_ACC_RAD"])
        self.frame = FormationFrame(p["FORM_LPF_ALPHA"], p["FORM_VERT_COS"], p["FORM_V_MIN"])
        self.offsets = {vid: np.asarray(off, dtype=float) for vid, off in config.formation_offsets_m}
        self.own_offset = self.offsets.get(config.vehicle_id, np.zeros(3))
        self.law = mission_law(config, p, self.sequencer)
        self._frame_ready = False
        self._reached: set[int] = set()                   # waypoints this vehicle reached itself

    def reconfigure(self, p: ParamStore) -> None:
        self.sequencer.acceptance_m = p["NAV_ACC_RAD"]
        self.frame.alpha, self.frame.vertical_cos, self.frame.v_min = (
            p["FORM_LPF_ALPHA"], p["FORM_VERT_COS"], p["FORM_V_MIN"])

    # -- what the others read ---------------------------------------------------------------
    @property
    def flies_own_mission(self) -> bool:
        return self.config.is_leader or self.config.guidance == "apf2d"

    @property
    def waypoint_count(self) -> int:
        return len(self.sequencer.waypoints)

    @property
    def last_waypoint_m(self) -> np.ndarray | None:
        return self.sequencer.waypoints[-1].copy() if len(self.sequencer.waypoints) else None

    @property
    def lands_at_mission_end(self) -> bool:
        """The mission is done and ends in a landing (NAV_LAND): LAND descends onto its last waypoint."""
        return self.flies_own_mission and self.sequencer.complete and self.sequencer.end_action == "land"

    def in_formation(self, t_s: float) -> bool:
        """Whether this vehicle flies its formation slot now (:data:`FORMATION_STATES`, not holding)."""
        offboard = ((self.offboard is not None and self.offboard.active)     # flying someone else's set-points
                    or (self.manual is not None and self.manual.active))
        guided = self.guided is not None and self.guided.flies(self.phase.state)      # an orbit, follow-me
        return self.phase.state in FORMATION_STATES and not self.hold.holding and not offboard and not guided

    def wp_index(self, t_s: float) -> int:
        if self.flies_own_mission:
            return self.sequencer.index
        leader = self.neighbors.get(self.config.leader_id, t_s)
        return leader.wp_index if leader is not None else 0

    def waypoints_reached(self, wp_index: int) -> tuple[int, ...]:
        if self.flies_own_mission:
            return tuple(sorted(self._reached))
        return tuple(range(min(wp_index, self.waypoint_count)))   # a follower: what its leader passed

    # -- the commands' side -----------------------------------------------------------------
    def load(self, points: np.ndarray, leg_speeds_mps: tuple[float, ...], end_action: str) -> None:
        """A new mission; it starts again from its first waypoint, none reached."""
        self.sequencer.load(points, leg_speeds_mps, end_action)
        self._reached = set()

    def jump(self, index: int) -> None:
        self.sequencer.jump(index)

    def set_speed(self, speed_mps: float | None) -> None:
        self.sequencer.set_speed(speed_mps)

    # -- the 50 Hz step -----------------------------------------------------------------------
    def fly(self, t_s: float, pos: np.ndarray, vel: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """v_des and v_cons (m/s) of the mission law, and the neighbours heard."""
        leader = self._leader_view(t_s, pos, vel)
        R = self._formation_frame(leader)
        self._advance(t_s, pos, leader)
        if isinstance(self.law, FollowerApf3d):
            v_des = self.law.desired_velocity(pos, leader, R)
        else:
            v_des = self.law.desired_velocity(pos)
        if self.config.guidance != "apf2d":
            v_des = v_des + self._clearance(t_s, pos) + self._separation(t_s, pos, vel)
        v_cons, n = self._consensus(t_s, pos, R)
        return v_des, v_cons, n

    def repulsion(self, pos: np.ndarray) -> np.ndarray:
        obstacles = self.law.obstacles
        gain = self.params["APF_K_AVOID_2D"] if self.config.guidance == "apf2d" else self.params["APF_ETA"]
        return apf.sphere_repulsion(pos, obstacles.centers, obstacles.radii, gain,
                                    self.params["APF_RHO0"], self.params["APF_CLIP"])

    def _leader_view(self, t_s: float, pos: np.ndarray, vel: np.ndarray) -> LeaderView | None:
        if self.config.is_leader:
            return LeaderView(pos, vel, self.sequencer.index)
        msg = self.neighbors.get(self.config.leader_id, t_s)
        if msg is None or not msg.in_formation:
            return None     # a leader out of the formation (SAFE_MODE, LAND...) is no slot to fly on
        return LeaderView(NeighborTable.predicted_position(msg, t_s), np.asarray(msg.vel_mps), msg.wp_index)

    def _formation_frame(self, leader: LeaderView | None) -> np.ndarray:
        if leader is None:
            return self.frame.R
        if not self._frame_ready:
            heading = self.sequencer.waypoints[0] - leader.pos_m
            self.frame.initialise(heading, self.params["MPC_XY_CRUISE"])
            self._frame_ready = True
        return self.frame.update(leader.vel_mps)

    def _advance(self, t_s: float, pos: np.ndarray, leader: LeaderView | None) -> None:
        if self.flies_own_mission:
            if self.sequencer.update(pos):
                self._reached.add(self.sequencer.index - 1)
                self.events.add(FswEvent(t_s, "waypoint_reached", str(self.sequencer.index - 1)))
            progress = self.sequencer.index
        else:
            progress = self.wp_index(t_s)     # the leader's, heard whether or not it flies the formation
        if progress >= 1 and self.phase.state is State.CRUISE:
            self.machine_events.raise_once(Event.FIRST_WAYPOINT_REACHED, "first waypoint reached")
        if progress >= len(self.sequencer.waypoints):
            self._end(t_s)

    def _end(self, t_s: float) -> None:
        """The last waypoint is reached: return home, land there, or hold there (as PX4 loiters at the end
        of a mission without a return). A follower ends as its leader's progress says."""
        action = self.sequencer.end_action if self.flies_own_mission else "rtl"
        if action == "rtl":
            self.machine_events.raise_once(Event.MISSION_COMPLETE, "last waypoint reached")
        elif action == "land":
            self.machine_events.raise_once(Event.LAND, "last waypoint reached: the mission ends in a landing")
        elif not self.hold.holding:
            self.hold.start()
            self.hold.point_m = self.last_waypoint_m
            self.events.add(FswEvent(t_s, "mission_hold", "last waypoint reached: holding there"))

    def _clearance(self, t_s: float, pos: np.ndarray) -> np.ndarray:
        """Repulsion (ENU m/s) from the neighbours heard that left the formation, each a point obstacle
        at its predicted position (gains APF_ETA, APF_RHO0, APF_CLIP): a vehicle that stops and descends
        in SAFE_MODE ahead of its wingmen is no longer where the consensus kept it apart from them
        (measured in debris3d: v4, behind v1, passed it at 0.62 m between centres, contact at 0.5 m)."""
        left = [m for m in self.neighbors.current(t_s) if not m.in_formation]
        if not left:
            return np.zeros(3)
        centers = np.array([NeighborTable.predicted_position(m, t_s) for m in left])
        p = self.params
        return apf.sphere_repulsion(pos, centers, np.zeros(len(left)), p["APF_ETA"], p["APF_RHO0"], p["APF_CLIP"])

    def _separation(self, t_s: float, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """A follower's repulsion (ENU m/s) from the formation members heard that come closer than
        FORM_SEP_DIST (centre to centre, m): each a point obstacle (APF_ETA, APF_CLIP) placed by the
        closest approach within FORM_SEP_LEAD seconds at the constant relative velocity (the relative
        position now when they are not closing). Zero when FORM_SEP_DIST is 0 (the default).

        Why: the formation keeps its members apart only through its stiffness toward the slots
        (FORM_K_FOLLOW + FORM_K_CONS·(degree + 1) on the differential modes: 15.5 1/s with the seed's
        gains and six neighbours). A vehicle whose thrust direction lags its command by its attitude
        loop (the 6-DOF quad) cannot fly that stiffness: its formation loop rings and diverges above
        about 3 1/s. A softer formation lets an obstacle's repulsion, or a wingman that starts its cruise
        late, push one member onto the next (measured in debris3d_6dof: 0.29 m between centres, contact
        at 0.5 m). The look-ahead is the vehicle's reaction time (attitude rise plus the velocity loop's
        time constant, about 0.4 s on the quad): at 3 m/s of closing speed a repulsion that waits for
        the distance itself comes too late to stop. Set inside the formation's nearest slot spacing,
        the term is zero in formation flight. The leader does not yield (it is the graph's root, as for
        the consensus): its followers keep clear of it."""
        p = self.params
        dist_m = p["FORM_SEP_DIST"]
        if dist_m <= 0.0 or self.config.is_leader:
            return np.zeros(3)
        members = [m for m in self.neighbors.current(t_s) if m.in_formation]
        if not members:
            return np.zeros(3)
        rel = pos - np.array([NeighborTable.predicted_position(m, t_s) for m in members])   # M×3, from them to us
        rel_vel = vel - np.array([m.vel_mps for m in members], float)
        closing = np.einsum("ij,ij->i", rel, rel_vel)                # < 0: approaching
        speed2 = np.einsum("ij,ij->i", rel_vel, rel_vel)
        t_cpa = np.clip(-closing / np.maximum(speed2, 1e-9), 0.0, p["FORM_SEP_LEAD"])
        rel_cpa = rel + rel_vel * t_cpa[:, None]
        return apf.sphere_repulsion(np.zeros(3), -rel_cpa, np.zeros(len(members)), p["APF_ETA"], dist_m,
                                    p["APF_CLIP"])

    def _consensus(self, t_s: float, pos: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, int]:
        heard = [m for m in self.neighbors.current(t_s) if m.sender_id in self.offsets and m.in_formation]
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
