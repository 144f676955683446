"""The MAVLink link of one vehicle's flight software: the endpoint wired to the tick.

Interface:
- :class:`MavlinkBridge` ``(vehicle_id, params, origin_lla, gcs_port=None, bind_port=None,
  gcs_host="127.0.0.1", tap=None)``: owns a :class:`~fsw.mavlink.endpoint.MavlinkEndpoint`
  and is its :class:`~fsw.mavlink.endpoint.VehiclePort`.
- ``before_tick(t_s) -> (commands, gcs_heartbeats)``: reads every pending datagram; what the
  GCS asked for becomes :class:`~fsw.interface.Command` s for this tick and the count of GCS
  heartbeats heard (``FswInputs.gcs_heartbeats``).
- ``after_tick(t_s, outputs)``: the tick's acks answer the deferred commands (COMMAND_ACK
  ACCEPTED or DENIED with the reason), its events become STATUSTEXTs (every transition and
  fault), and the streams due at ``t_s`` go out from its telemetry (the 6-DOF vehicle's attitude,
  body rates and motor outputs included).
- ``take_failure_requests() -> tuple[FailureRequest, ...]``: INJECT_FAILURE requests received
  since the last call, for the simulator host (the flight software owns no sensors to break);
  ``answer_failures(answers)``: the host's :class:`~fsw.interface.FailureAnswer` s, which ack them
  (ACCEPTED, or UNSUPPORTED with the host's reason: e.g. a motor failure on the point mass, which has
  no motors). A request the MAVLink enums do not define is UNSUPPORTED at once.
- ``start_keepalive()`` / ``close()``: a daemon thread that sends a HEARTBEAT whenever none went
  out for 0.5 wall seconds, so a ground station keeps the link while a tick runs late or the
  simulation is paused. Every endpoint call holds one lock, so the thread and the tick never
  interleave inside the endpoint.

Commands are decided by the flight software on its next tick (deterministic in simulated
time); the endpoint acks them then. Parameters are set in the shared ParamStore at once and
the flight software takes them on its next tick. Times: ``t_s`` simulated seconds.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink2

from fsw.interface import (Command, FailureAnswer, FailureRequest, FenceZone, FollowTargetFix, FswOutputs,
                           ManualSticks, OffboardSetpoint, OrbitRequest, Telemetry)
from fsw.mavlink.endpoint import MavlinkEndpoint
from fsw.mavlink.link import RESULT_UNSUPPORTED, SEV_CRITICAL, SEV_INFO, SEV_WARNING, Tap, Vec3, VehicleSnapshot
from fsw.params import ParamStore

KEEPALIVE_PERIOD_S = 0.2      # wall seconds between keepalive checks
_UNITS = {v: k for k, v in vars(mavlink2).items() if k.startswith("FAILURE_UNIT_") and not k.endswith("ENUM_END")}
_TYPES = {v: k for k, v in vars(mavlink2).items() if k.startswith("FAILURE_TYPE_") and not k.endswith("ENUM_END")}


class MavlinkBridge:
    """One vehicle's MAVLink endpoint and the port it reaches the flight software through."""

    def __init__(self, vehicle_id: int, params: ParamStore, origin_lla: tuple[float, float, float],
                 gcs_port: int | None = None, bind_port: int | None = None, gcs_host: str = "127.0.0.1",
                 tap: Tap | None = None, airframe: str = "point_mass") -> None:
        self.params = params
        self.attitude_control = airframe == "quad_x"    # SET_ATTITUDE_TARGET has an attitude to set
        self._lock = threading.Lock()
        self._telemetry: Telemetry | None = None
        self._telemetry_before: Telemetry | None = None   # the last tick's, for what changed in this one
        self._thrust: Vec3 | None = None
        self._t_s = 0.0
        self._texts: list[tuple[int, str]] = []
        self._queued: list[Command] = []
        self._tickets: dict[int, int] = {}          # command seq -> endpoint ticket (the same number)
        self._next_seq = 1_000_000 * (vehicle_id + 1)   # apart from any scripted command's seq
        self._gcs_heartbeats = 0
        self._failures: list[FailureRequest] = []
        self._failure_names: dict[int, str] = {}     # ticket -> what was asked for, for the STATUSTEXT
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.endpoint = MavlinkEndpoint(vehicle_id, self, *origin_lla, gcs_host=gcs_host, gcs_port=gcs_port,
                                        bind_port=bind_port, tap=tap)

    # ---- the tick --------------------------------------------------------------------------------
    def before_tick(self, t_s: float) -> tuple[tuple[Command, ...], int]:
        with self._lock:
            self._t_s = t_s
            self.endpoint.poll(t_s)
            commands, self._queued = tuple(self._queued), []
            heartbeats, self._gcs_heartbeats = self._gcs_heartbeats, 0
        return commands, heartbeats

    def after_tick(self, t_s: float, outputs: FswOutputs) -> None:
        with self._lock:
            self._t_s = t_s
            self._telemetry = outputs.telemetry
            self._thrust = (_vec(outputs.actuator.value) if outputs.actuator.mode == "thrust" else None)
            self._texts.extend(_event_texts(outputs, self._telemetry_before))
            self._telemetry_before = outputs.telemetry
            for ack in outputs.acks:
                ticket = self._tickets.pop(ack.seq, None)
                if ticket is not None:
                    self.endpoint.resolve(ticket, ack.accepted, ack.reason, text=_refusal_text(ack))
            self.endpoint.update(t_s)

    def take_failure_requests(self) -> tuple[FailureRequest, ...]:
        with self._lock:
            requests, self._failures = tuple(self._failures), []
        return requests

    def answer_failures(self, answers: tuple[FailureAnswer, ...]) -> None:
        """Ack the INJECT_FAILURE commands the simulator host has answered (PX4's words on acceptance)."""
        if not answers:
            return
        with self._lock:
            for answer in answers:
                what = self._failure_names.pop(answer.ticket, None)
                if what is None:
                    continue
                text = ((SEV_INFO, f"Failure injected: {what}") if answer.accepted else
                        (SEV_WARNING, f"Failure injection unsupported: {what}: {answer.reason}"))
                self.endpoint.resolve(answer.ticket, answer.accepted, answer.reason, RESULT_UNSUPPORTED, text)

    # ---- wall-clock keepalive --------------------------------------------------------------------
    def start_keepalive(self, clock: Callable[[], float] = time.monotonic) -> None:
        if self._thread is not None:
            return

        def run() -> None:
            while not self._stop.wait(KEEPALIVE_PERIOD_S):
                with self._lock:
                    self.endpoint.keepalive(clock())

        self._thread = threading.Thread(target=run, name=f"mavlink-keepalive-{self.endpoint.system_id}",
                                        daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self.endpoint.close()

    # ---- VehiclePort (called by the endpoint, under the lock) -------------------------------------
    def snapshot(self) -> VehicleSnapshot:
        texts, self._texts = tuple(self._texts), []
        tm = self._telemetry
        if tm is None:
            return VehicleSnapshot(self._t_s, "IDLE", False, True, None, None, None, 0.0, 0.0, 0, 0, 0, 0, (),
                                   {}, texts)
        return VehicleSnapshot(
            t_s=self._t_s, state=tm.state, armed=tm.armed, landed=tm.landed,
            pos_enu_m=_vec(tm.nav_pos_m), vel_enu_mps=_vec(tm.nav_vel_mps), home_enu_m=_vec(tm.home_m),
            battery_v=tm.battery_v or 0.0, battery_remaining=tm.battery_remaining or 0.0,
            gps_fix_type=tm.gps_fix_type, gps_sats=tm.gps_satellites,
            mission_seq=min(tm.wp_index, max(tm.mission_count - 1, 0)), mission_count=tm.mission_count,
            mission_items_reached=tm.waypoints_reached, sensors_healthy=dict(tm.sensors_healthy),
            statustexts=texts, holding=tm.holding, thrust_enu_n=self._thrust,
            attitude_q=_quat(tm.attitude_q), body_rates_rps=_vec(tm.body_rates_rps),
            motor_outputs=tuple(float(u) for u in tm.motor_outputs),
            imu_accel_mps2=_vec(tm.imu_accel_mps2), imu_gyro_rps=_vec(tm.imu_gyro_rps),
            baro_alt_m=tm.baro_alt_m, mag_gauss=_vec(tm.mag_gauss), gps_accuracy=tm.gps_accuracy,
            nav_pos_var_m2=_vec(tm.nav_pos_var_m2), nav_vel_var_m2ps2=_vec(tm.nav_vel_var_m2ps2),
            nis_ratios=tm.nis_ratios, v_cmd_enu_mps=_vec(tm.v_cmd_mps),
            attitude_target_q=_quat(tm.attitude_target_q), body_rate_target_rps=_vec(tm.body_rate_target_rps),
            thrust_target=tm.thrust_target, offboard=tm.offboard, manual=tm.manual_mode, orbit=tm.orbit,
            follow=tm.follow, heading_sp_rad=tm.heading_sp_rad)

    def command(self, name: str, target_enu_m: Vec3 | None = None) -> int:
        """Queue the command for the next tick; its seq is the endpoint's ticket."""
        if name == "goto":   # a reposition: fly there and hold (the flight software's "hold at")
            return self._queue_ticketed(lambda seq: Command(
                "hold", seq, (tuple(target_enu_m),) if target_enu_m is not None else ()))
        return self._queue_ticketed(lambda seq: Command(name, seq))

    def _queue_ticketed(self, make: Callable[[int], Command]) -> int:
        seq = self._next_seq
        self._next_seq += 1
        self._tickets[seq] = seq
        self._queued.append(make(seq))
        return seq

    def set_mission(self, waypoints_enu_m: tuple[Vec3, ...], leg_speeds_mps: tuple[float, ...] = (),
                    end_action: str = "rtl") -> None:
        self._next_seq += 1
        self._queued.append(Command("set_mission", self._next_seq, tuple(waypoints_enu_m),
                                    leg_speeds_mps=tuple(leg_speeds_mps), end_action=end_action))

    def set_speed(self, speed_mps: float) -> int:
        """Queue the speed change for the next tick; its seq is the endpoint's ticket."""
        return self._queue_ticketed(lambda seq: Command("set_speed", seq, speed_mps=float(speed_mps)))

    def set_current(self, waypoint: int) -> None:
        self._next_seq += 1
        self._queued.append(Command("set_current", self._next_seq, index=waypoint))

    def inject_failure(self, unit: int, type: int, instance: int) -> tuple[int, str] | int:
        """UNSUPPORTED at once for ids the MAVLink enums lack; else a ticket, answered by the host."""
        if unit not in _UNITS or type not in _TYPES or instance < 0:
            return RESULT_UNSUPPORTED, f"failure unit {unit} type {type} instance {instance} is not defined"
        self._next_seq += 1
        ticket = self._next_seq
        self._failures.append(FailureRequest(unit, type, instance, self._t_s, ticket))
        which = "all instances" if instance == 0 else f"instance {instance}"
        self._failure_names[ticket] = f"{_UNITS[unit][13:]} {_TYPES[type][13:]} ({which})"
        return ticket

    def gcs_heartbeat(self) -> None:
        self._gcs_heartbeats += 1

    def orbit(self, request: OrbitRequest) -> int:
        """Queue DO_ORBIT for the next tick; its seq is the endpoint's ticket."""
        return self._queue_ticketed(lambda seq: Command("orbit", seq, orbit=request))

    def follow_target(self, fix: FollowTargetFix) -> None:
        """One FOLLOW_TARGET fix, for the next tick (a stream: no ticket, no ack)."""
        self._next_seq += 1
        self._queued.append(Command("follow_target", self._next_seq, target=fix))

    def set_geofence(self, zones: tuple[FenceZone, ...]) -> None:
        """The uploaded geofence (ENU zones), for the next tick; the edge has already acked it."""
        self._next_seq += 1
        self._queued.append(Command("set_geofence", self._next_seq, fence=tuple(zones)))

    def set_rally(self, points_enu_m: tuple[Vec3, ...]) -> None:
        """The uploaded rally points (ENU m), for the next tick."""
        self._next_seq += 1
        self._queued.append(Command("set_rally", self._next_seq, tuple(points_enu_m)))

    def offboard_setpoint(self, setpoint: OffboardSetpoint) -> None:
        """One set-point of the offboard stream, for the next tick (a stream: no ticket, no ack)."""
        self._next_seq += 1
        self._queued.append(Command("offboard_setpoint", self._next_seq, setpoint=setpoint))

    def manual_control(self, sticks: ManualSticks) -> None:
        """One MANUAL_CONTROL of the stick stream, for the next tick (a stream: no ticket, no ack)."""
        self._next_seq += 1
        self._queued.append(Command("manual_control", self._next_seq, sticks=sticks))


def _refusal_text(ack) -> tuple[int, str] | None:
    """PX4's words for a refused switch to offboard (commander: "Switching to <mode> is currently not
    available"), fsil's reason after them; None: the endpoint's own "<command> denied: <reason>"."""
    mode = _SWITCHED_MODES.get(ack.name)
    if ack.accepted or mode is None:
        return None
    reason = ack.reason.removeprefix("rejected: ")
    return SEV_CRITICAL, f"Switching to {mode} is currently not available: {reason}"


_SWITCHED_MODES = {"offboard": "Offboard", "posctl": "Position", "altctl": "Altitude"}   # PX4's mode names


def _vec(value) -> Vec3 | None:
    return None if value is None else (float(value[0]), float(value[1]), float(value[2]))


def _quat(value) -> tuple[float, float, float, float] | None:
    return None if value is None else (float(value[0]), float(value[1]), float(value[2]), float(value[3]))


def _event_texts(outputs: FswOutputs, before: Telemetry | None = None) -> list[tuple[int, str]]:
    """The STATUSTEXTs of one tick (MAV_SEVERITY, text): every accepted transition, every fault and
    recovery action, a flight termination, and PX4's own words where a script may wait for them
(an offboard loss: "Failsafe activated: <COM_OBL_RC_ACT's action>, <why>"; a manual-control loss the same with
NAV_RCL_ACT's action; a refused switch to Offboard, Position or Altitude: "Switching to <mode> is currently not
available"):
    "Failsafe activated" (CRITICAL) on entering EMERGENCY or SAFE_MODE, fsil's detail after it; "Landing
    detected" at a touchdown; "Disarmed by landing" when the vehicle disarms on the ground (``before``: the
    last tick's telemetry), "Disarmed by external command" when a disarm command did it. A takeoff by MAVLink ends in a hold at the takeoff altitude, which is what the
    text then says, not the transit to a mission that the phase would otherwise begin."""
    texts: list[tuple[int, str]] = []
    tm = outputs.telemetry
    primary = tm.primary_fault
    terminated = any(ev.kind == "termination" for ev in outputs.events)
    for ev in outputs.events:
        if ev.kind == "termination":
            texts.append((SEV_CRITICAL, f"Flight termination: motors cut after {ev.data.get('cause', '')}"))
        elif ev.kind == "touchdown":
            texts.append((SEV_INFO, "Landing detected"))
        elif ev.kind == "transition" and ev.data.get("accepted") and ev.data.get("src") != ev.data.get("dst"):
            texts.append(_transition_text(ev.data, primary, terminated, tm.holding, tm.offboard, tm.manual_mode))
        elif ev.kind == "fault" and ev.data.get("fault_id") == "LIMIT_FENCE":    # PX4's words first
            detail = ev.data.get("reason", "").removeprefix("fence: Geofence violation: ")
            texts.append((SEV_CRITICAL, f"Geofence violation (LIMIT_FENCE): {detail}"))
        elif ev.kind == "fault":
            d = ev.data
            texts.append((SEV_CRITICAL, f"Fault {d.get('fault_id')} ({d.get('source')}): {d.get('reason', '')}"))
        elif ev.kind == "follow_target_lost":
            texts.append((SEV_WARNING, f"Follow target lost: {ev.data['cause']}, holding"))
        elif ev.kind == "return_destination":
            texts.append((SEV_INFO, f"RTL: returning to {ev.data['destination']}, {ev.data['distance_m']:.0f} m away"))
        elif ev.kind in ("offboard_loss", "manual_loss"):       # PX4's failsafe words, then what it does and why
            texts.append((SEV_CRITICAL, f"Failsafe activated: {ev.data['action']}, {ev.data['cause']}"))
        elif ev.kind == "recovery" and ev.data.get("action") not in (None, "none"):
            texts.append((SEV_WARNING, f"Failsafe {ev.data['action']} after {ev.data.get('fault_id')}"))
    if before is not None and before.armed and not tm.armed and tm.landed:
        # PX4's words name why (commander's arm_disarm_reason_str): a disarm command, else the land detector
        commanded = any(ev.kind == "transition" and ev.data.get("event") == "DISARM" and ev.data.get("accepted")
                        for ev in outputs.events)
        texts.append((SEV_INFO, "Disarmed by external command" if commanded else "Disarmed by landing"))
    return texts


def _transition_text(data: dict, primary: str | None, terminated: bool, holding: bool,
                     offboard: bool = False, manual: str = "") -> tuple[int, str]:
    dst = data["dst"]
    if dst == "SAFE_MODE":
        return SEV_CRITICAL, (f"Failsafe activated: SAFE_MODE, {primary or 'fault'}, "
                              + ("motors cut (flight termination)" if terminated else "controlled descent"))
    if dst == "EMERGENCY":
        return SEV_CRITICAL, f"Failsafe activated: EMERGENCY, {data.get('reason', '')}"
    if dst == "TAKEOFF" and offboard:
        return SEV_INFO, "Offboard control: taking off on the set-points"
    if dst == "CRUISE" and data.get("src") == "TAKEOFF" and offboard:
        return SEV_INFO, "Airborne under offboard control"
    if dst == "TAKEOFF" and manual:
        return SEV_INFO, "Manual control: taking off on the sticks"
    if dst == "CRUISE" and data.get("src") == "TAKEOFF" and manual:
        return SEV_INFO, "Airborne under manual control"
    if dst == "CRUISE" and data.get("src") == "TAKEOFF" and holding:
        return SEV_INFO, "Takeoff complete: holding at the takeoff altitude"
    return SEV_INFO, f"{dst}: {data.get('reason', '')}"