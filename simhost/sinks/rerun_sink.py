"""A rerun.io recording of a run: the world, every vehicle, the flight software's decisions and the rig on
one timeline, fed from the flight record batch by batch (live during ``fsil serve``).

Interface:

- :class:`RerunTarget` ``.parse(text)``: ``PATH.rrd`` (save a file), ``spawn`` (start a viewer) or
  ``connect`` / ``connect=URL`` (stream to a viewer already running; default
  ``rerun+http://127.0.0.1:9876/proxy``). Anything else is a ValueError naming the text and the reason.
- :class:`RerunSink` ``(target, wall_time=False, recording_id=None)``: the sink (simhost.sinks.base).
  ``start`` opens the recording and sends the static world and the default blueprint; each ``batch``
  sends rows ``first_tick .. stop_tick - 1`` of the record as columns (``send_columns``, one call per
  entity and part of at most SEND_TICKS rows; a file is written through after each part, so a long
  flight's recording never holds more than a part in memory) and the events added since; ``end`` sends the events the run's finish added (the
  injectors' logs) and closes the recording. ``wall_time=True`` (``fsil serve``) adds a ``wall_time``
  timeline: each row stamped with the wall clock when its batch was sent.
- :func:`save_recording` ``(record, path)``: a finished record to a ``.rrd`` in one call (the campaign's
  per-run recording).

Importing this module does not import rerun: the SDK is loaded by ``start`` only (``fsil run`` without
``--rerun`` never loads it, and builds no rerun object).

Timelines: ``sim_time`` (a duration, simulated s) and ``tick`` (the base tick k, a sequence) on every row;
rerun's own ``log_time``/``log_tick`` are switched off so that a recording holds simulated time only
(plus ``wall_time`` when asked for). The entity tree is documented in docs/rerun.md (:data:`ENTITY_TREE`
lists it as the tests check it). Units: metres, m/s, newtons, seconds, ENU world frame, body FLU.

Analytics: before it starts or connects to a viewer the sink turns rerun's usage analytics off, as
``rerun analytics disable`` does (the viewer reads that setting; rerun 0.41 has no environment variable
for it). Saving a file starts no viewer and opens no connection.
"""
from __future__ import annotations

import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simhost.record import NIS_PREFIX, FlightRecord, RecordEvent
from simhost.sinks.base import Output

APP_ID = "fsil"
DEFAULT_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
TRAIL_EVERY_TICKS = 10        # a trail row every 0.1 s ...
TRAIL_SPACING_TICKS = 20      # ... through the positions of the last TRAIL_POINTS · 0.2 s
TRAIL_POINTS = 100
# A batch is sent SEND_TICKS rows at a time, each part written through before the next: the whole of a 10-minute
# swarm flight sent at once held about 0.4 GB of arrow columns beside the record (625 MB peak RSS, fsil bench)
SEND_TICKS = 3000
CAN_LOAD_BIN_S = 0.1          # the CAN bus load is averaged over bins of this length
VELOCITY_ARROW_S = 1.0        # an arrow of v m/s is v · 1 s long
THRUST_ARROW_M_PER_N = 0.2    # a thrust arrow is 0.2 m per newton
HEADING_MIN_SPEED_MPS = 0.5   # the point mass faces its horizontal velocity above this speed

# What a recording holds: entity paths ({v} = vehicle id); docs/rerun.md explains each.
ENTITY_TREE = {
    "world": ["/world/obstacles", "/world/corridor", "/world/waypoints", "/world/waypoints/path", "/world/home",
              "/world/wind",
              "/world/formation/edges"],
    "vehicle": ["/world/v{v}/body", "/world/v{v}/body/airframe", "/world/v{v}/body/arms",
                "/world/v{v}/position", "/world/v{v}/trail", "/world/v{v}/velocity",
                "/world/v{v}/velocity_cmd", "/world/v{v}/thrust", "/world/v{v}/slot"],
    "plots": ["/plots/position_error/v{v}", "/plots/formation_error/v{v}", "/plots/formation_error/rms",
              "/plots/actuator/v{v}", "/plots/saturation/v{v}", "/plots/battery/v{v}",
              "/plots/nis/v{v}/CHANNEL", "/plots/nis/threshold",
              "/plots/rig/scheduler_slips/v{v}", "/plots/rig/cycle_time_max_ms/v{v}", "/plots/rig/can_load/v{v}"],
    "events": ["/events/v{v}", "/events/v{v}/injected", "/rig/mavlink/v{v}"],
}

# Levels of the event log (rerun's TextLogLevel names).
_TRANSITION_LEVELS = {"SAFE_MODE": "WARN", "EMERGENCY": "ERROR", "TERMINATE": "CRITICAL"}
_KIND_LEVELS = {"fault": "ERROR", "recovery": "WARN", "termination": "CRITICAL", "crash": "CRITICAL",
                "collision": "ERROR", "esc_timeout": "ERROR", "failure_refused": "WARN",
                "failure_requested": "WARN", "fault_injection": "WARN"}
_DEBUG_KINDS = {"home_set", "waypoint_reached", "mission_hold"}


@dataclass(frozen=True, slots=True)
class RerunTarget:
    """Where a recording goes: ``kind`` "file" (``path``), "spawn" or "connect" (``url``)."""

    kind: str
    path: str | None = None
    url: str | None = None

    @classmethod
    def parse(cls, text: str) -> RerunTarget:
        text = text.strip()
        if text == "spawn":
            return cls("spawn")
        if text == "connect":
            return cls("connect", url=DEFAULT_CONNECT_URL)
        if text.startswith("connect="):
            url = text[len("connect="):]
            if not url.startswith(("rerun://", "rerun+http://", "rerun+https://")):
                raise ValueError(f"{text}: the URL must start with rerun+http:// (e.g. {DEFAULT_CONNECT_URL})")
            return cls("connect", url=url)
        if text.lower().endswith(".rrd"):
            return cls("file", path=text)
        raise ValueError(f"{text}: expected PATH.rrd, spawn, connect or connect=URL")

    def describe(self) -> str:
        return self.path if self.kind == "file" else ("spawned viewer" if self.kind == "spawn" else self.url)


def disable_viewer_analytics() -> None:
    """Turn rerun's usage analytics off for the viewer (``rerun analytics disable``, the bundled CLI)."""
    subprocess.run([sys.executable, "-m", "rerun", "analytics", "disable"], check=False,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=30)


class RerunSink:
    """The run as a rerun recording (see the module docstring)."""

    def __init__(self, target: RerunTarget | str | Path, wall_time: bool = False,
                 recording_id: str | None = None) -> None:
        if isinstance(target, Path):
            target = RerunTarget("file", path=str(target))
        self.target = target if isinstance(target, RerunTarget) else RerunTarget.parse(target)
        self.wall_time = wall_time
        self.recording_id = recording_id
        self._rec = None
        self._rr = None
        self._sent_events: set[int] = set()
        self._ended = False

    # -- the sink protocol ------------------------------------------------------------------------------
    def start(self, record: FlightRecord) -> None:
        import rerun as rr         # only when a recording is asked for
        import rerun.blueprint as rrb
        from simhost.sinks.rerun_blueprint import default_blueprint
        self._rr = rr
        self._layout = _Layout(record)
        rec = rr.RecordingStream(APP_ID, recording_id=self.recording_id or
                                 f"{record.scenario.name}-seed{record.seed}")
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        blueprint = default_blueprint(rrb, record)
        t = self.target
        if t.kind == "file":
            Path(t.path).parent.mkdir(parents=True, exist_ok=True)
            rec.save(t.path, default_blueprint=blueprint)
        else:
            disable_viewer_analytics()
            if t.kind == "spawn":
                rec.spawn(default_blueprint=blueprint)
            else:
                rec.connect_grpc(t.url, default_blueprint=blueprint)
        self._rec = rec
        self._state = _Carry(len(record.vehicle_ids))
        _send_static(rr, rec, record, self._layout)
        self._send_planned_faults(record)

    def batch(self, record: FlightRecord, first_tick: int, stop_tick: int) -> None:
        if self._rec is None or stop_tick <= first_tick:
            return
        for start in range(first_tick, stop_tick, SEND_TICKS):
            self._send_rows(record, start, min(start + SEND_TICKS, stop_tick))
            if self.target.kind == "file" and stop_tick - first_tick > SEND_TICKS:
                self._rec.flush()           # written through before the next part is built
        self._send_events(record)
        if self.target.kind != "file":
            self._rec.flush(timeout_sec=0.0)      # a viewer watching live gets the batch now

    def _send_rows(self, record: FlightRecord, first_tick: int, stop_tick: int) -> None:
        rr, rec = self._rr, self._rec
        ticks = np.arange(first_tick, stop_tick)
        indexes = [rr.TimeColumn("sim_time", duration=record.times[first_tick:stop_tick]),
                   rr.TimeColumn("tick", sequence=ticks)]
        if self.wall_time:
            indexes.append(rr.TimeColumn("wall_time", timestamp=np.full(len(ticks), time.time())))
        rows = slice(first_tick, stop_tick)
        _send_vehicles(rr, rec, record, rows, indexes, self._layout, self._state)
        _send_swarm(rr, rec, record, rows, indexes, self._layout)
        _send_plots(rr, rec, record, rows, indexes, self._layout)
        _send_trails(rr, rec, record, rows, self._layout, self.wall_time)
        _send_can_load(rr, rec, record, stop_tick, self._state)

    def end(self, record: FlightRecord) -> None:
        if self._rec is None or self._ended:
            return
        self._send_events(record)           # those the finish added (the injectors' logs)
        _send_can_load(self._rr, self._rec, record, record.n, self._state, final=True)
        self._rec.disconnect()
        self._ended = True

    def flush(self) -> None:
        """Write what was sent so far through to the file or the viewer (a live reader sees it)."""
        if self._rec is not None and not self._ended:
            self._rec.flush()

    def outputs(self) -> list[Output]:
        return [("rerun", self.target.describe())] if self._ended else []

    # -- events -------------------------------------------------------------------------------------------
    def _send_planned_faults(self, record: FlightRecord) -> None:
        """The faults the run injects (scenario and ``--fault``), annotated at their start."""
        for spec in record.faults_injected:
            end = f" for {spec['duration_s']:g} s" if spec.get("duration_s") else ""
            self._text(f"/events/v{spec['vehicle']}/injected", spec["t_start_s"], record,
                       f"v{spec['vehicle']} INJECTED {spec['spec']} at {spec['t_start_s']:.2f} s{end}", "WARN")

    def _send_events(self, record: FlightRecord) -> None:
        """Every event of the record not sent yet, each to its vehicle's log at its time."""
        by_entity: dict[str, list[tuple[float, str, str]]] = {}
        for e in record.events:
            if id(e) in self._sent_events:
                continue
            self._sent_events.add(id(e))
            entry = _event_entry(e)
            if entry is not None:
                by_entity.setdefault(entry[0], []).append(entry[1:])
        for entity, entries in by_entity.items():
            times = np.array([t for t, _, _ in entries])
            self._rec.send_columns(entity, indexes=[self._rr.TimeColumn("sim_time", duration=times),
                                                    self._rr.TimeColumn("tick", sequence=_ticks(times, record))],
                                   columns=self._rr.TextLog.columns(text=[x for _, x, _ in entries],
                                                                    level=[lv for _, _, lv in entries]))

    def _text(self, entity: str, t_s: float, record: FlightRecord, text: str, level: str) -> None:
        rr = self._rr
        self._rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=[t_s]),
                                                rr.TimeColumn("tick", sequence=_ticks(np.array([t_s]), record))],
                               columns=rr.TextLog.columns(text=[text], level=[level]))


def save_recording(record: FlightRecord, path: str | Path, recording_id: str | None = None) -> Path:
    """Write a finished flight record to ``path`` (a ``.rrd``) as :class:`RerunSink` would while it flew."""
    sink = RerunSink(RerunTarget("file", path=str(path)), recording_id=recording_id)
    sink.start(record)
    sink.batch(record, 0, record.n)
    sink.end(record)
    return Path(path)


# -- what is sent -----------------------------------------------------------------------------------------
def _ticks(times: np.ndarray, record: FlightRecord) -> np.ndarray:
    return np.rint(np.asarray(times) / record.dt_s).astype(np.int64)


def _event_entry(e: RecordEvent) -> tuple[str, float, str, str] | None:
    """(entity, t_s, text, level) of one record event in the event log; None for those not shown."""
    v = e.vehicle_id
    if e.kind == "ack":
        ok = e.data.get("accepted", True)
        why = f": {e.data['reason']}" if not ok and e.data.get("reason") else ""
        return (f"/rig/mavlink/v{v}", e.t_s, f"v{v} {e.detail} {'accepted' if ok else 'REFUSED'}{why}",
                "INFO" if ok else "WARN")
    if e.kind == "transition":
        src, dst = e.data.get("src"), e.data.get("dst", e.detail)
        if src == dst:
            return None
        return (f"/events/v{v}", e.t_s, f"v{v} {src} -> {dst}", _TRANSITION_LEVELS.get(dst, "INFO"))
    if e.source == "harness":
        return (f"/events/v{v}/injected", e.t_s, f"v{v} {e.kind.upper()} {e.detail}", _KIND_LEVELS.get(e.kind, "WARN"))
    if e.kind == "fault":
        d = e.data
        text = f"v{v} FAULT {d.get('fault_id', e.detail)} ({d.get('detector')}, {d.get('source')}): {d.get('reason', '')}"
        return (f"/events/v{v}", e.t_s, text, "ERROR")
    level = "DEBUG" if e.kind in _DEBUG_KINDS else _KIND_LEVELS.get(e.kind, "INFO")
    detail = f"{e.detail} m/s" if e.kind == "ground_contact" else e.detail
    return (f"/events/v{v}", e.t_s, f"v{v} {e.source}: {e.kind.upper()} {detail}".rstrip(), level)


class _Layout:
    """What the sink needs of the scenario and the plant, worked out once."""

    def __init__(self, record: FlightRecord) -> None:
        from fsw.params import ParamStore
        from simhost.dynamics.quadx import QuadParams
        from simhost.radio import RadioLink
        sc = record.scenario
        self.ids = list(record.vehicle_ids)
        self.plant = record.plant_layout.get("plant", sc.plant)
        self.has_attitude = "attitude_q" in record.plant_channels
        self.rotor_channel = "rotor_speed_rps" if "rotor_speed_rps" in record.plant_channels else None
        self.actuator_kind = record.plant_layout.get("actuator", {}).get("kind", "thrust")
        self.actuator_labels = list(record.plant_layout.get("actuator", {}).get("labels", ()))
        params = ParamStore(dict(sc.params))
        self.t_max_n = float(params["LQR_T_MAX"])
        self.hover_n = float(params["VEH_MASS"]) * 9.80665
        self.k_f = QuadParams().k_f
        self.arm_m = max(QuadParams().arm_m, sc.vehicle_radius_m)
        self.formation = len(self.ids) >= 3
        self.offsets_m = np.asarray(sc.offsets_m, dtype=float)
        self.radio_range_m = float(sc.radio_range_m)
        self.adjacency = RadioLink.adjacency


@dataclass(slots=True)
class _Carry:
    """What one batch leaves to the next: the point mass's last heading, the CAN bins sent."""

    n: int
    yaw: np.ndarray | None = None
    can_bins_sent: int = 0
    can_index: dict | None = None        # per vehicle id: the bus-log frames already binned

    def __post_init__(self) -> None:
        self.yaw = np.zeros(self.n)
        self.can_index = {}


def _send_static(rr, rec, record: FlightRecord, layout: _Layout) -> None:
    sc = record.scenario
    if sc.obstacles:
        rec.log("/world/obstacles", rr.Ellipsoids3D(
            centers=[o.center_m for o in sc.obstacles], half_sizes=[[o.radius_m] * 3 for o in sc.obstacles],
            colors=[150, 150, 150, 255], fill_mode="solid"), static=True)
    if sc.corridor is not None:
        rec.log("/world/corridor", rr.LineStrips3D(_corridor_strips(sc), colors=[90, 90, 90, 255]), static=True)
    wp = np.asarray(sc.waypoints_m, dtype=float)
    rec.log("/world/waypoints", rr.Points3D(wp, radii=0.4, colors=[230, 50, 50, 255],
                                            labels=[f"wp{i}" for i in range(len(wp))]), static=True)
    rec.log("/world/waypoints/path", rr.LineStrips3D([wp], colors=[230, 50, 50, 120]), static=True)
    from simhost.loop.world import start_positions
    rec.log("/world/home", rr.Points3D(start_positions(sc), radii=0.3, colors=[40, 160, 40, 255],
                                       labels=[f"home v{v}" for v in layout.ids]), static=True)
    s = layout.arm_m
    arms = s * np.array([[1, -1, 0], [-1, 1, 0], [1, 1, 0], [-1, -1, 0]]) / math.sqrt(2.0)
    for i, v in enumerate(layout.ids):
        color = _color(i)
        rec.log(f"/world/v{v}/body/airframe", rr.Boxes3D(half_sizes=[[0.4 * s, 0.25 * s, 0.12 * s]],
                                                         colors=[color], labels=[f"v{v}"]), static=True)
        rec.log(f"/world/v{v}/body/arms", rr.Arrows3D(
            vectors=[*arms, [1.6 * s, 0.0, 0.0]], colors=[color] * 4 + [[230, 40, 40, 255]]), static=True)
        rec.log(f"/world/v{v}/trail", rr.LineStrips3D.from_fields(colors=[color]), static=True)
        rec.log(f"/world/v{v}/position", rr.Points3D.from_fields(colors=[color], radii=0.15), static=True)
        rec.log(f"/world/v{v}/velocity", rr.Arrows3D.from_fields(colors=[[40, 120, 230, 255]]), static=True)
        rec.log(f"/world/v{v}/velocity_cmd", rr.Arrows3D.from_fields(colors=[[230, 160, 30, 255]]), static=True)
        rec.log(f"/world/v{v}/thrust", rr.Arrows3D.from_fields(colors=[[200, 40, 200, 255]]), static=True)
        if layout.formation:
            rec.log(f"/world/v{v}/slot", rr.Points3D.from_fields(colors=[color], radii=0.25), static=True)
        if layout.actuator_labels:
            rec.log(f"/plots/actuator/v{v}", rr.SeriesLines(names=[f"v{v} {lab}" for lab in layout.actuator_labels]),
                    static=True)
    if record.nis_channels:
        rec.log("/plots/nis/threshold", rr.SeriesLines(names=["chi2 threshold"], colors=[[230, 40, 40, 255]]),
                static=True)
    rec.log("/world/wind", rr.Arrows3D.from_fields(colors=[[120, 200, 230, 255]]), static=True)
    if len(layout.ids) >= 2:
        rec.log("/world/formation/edges", rr.LineStrips3D.from_fields(colors=[[120, 120, 200, 160]]), static=True)


def _corridor_strips(sc) -> list[np.ndarray]:
    c = sc.corridor
    top = max(10.0, float(np.max(np.asarray(sc.waypoints_m)[:, 2])) + 5.0)
    x, y = c.x_half_m, c.y_half_m
    ring = np.array([[-x, -y], [x, -y], [x, y], [-x, y], [-x, -y]])
    strips = [np.column_stack([ring, np.full(5, z)]) for z in (0.0, top)]
    strips += [np.array([[px, py, 0.0], [px, py, top]]) for px, py in ring[:4]]
    return strips


def _color(i: int) -> list[int]:
    palette = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
               [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]]
    return palette[i % len(palette)] + [255]


def _orientation(record: FlightRecord, rows: slice, layout: _Layout, carry: _Carry) -> np.ndarray:
    """T×N×4 quaternions (x, y, z, w) body → world: the 6-DOF attitude, or the point mass's heading."""
    if layout.has_attitude:
        q = record["attitude_q"][rows]                  # w, x, y, z
        return q[..., [1, 2, 3, 0]]
    vel = record["vel_mps"][rows]
    speed = np.hypot(vel[..., 0], vel[..., 1])
    yaw = np.arctan2(vel[..., 1], vel[..., 0])
    out = np.empty(speed.shape)
    for i in range(speed.shape[1]):                     # hold the last heading while slow
        moving = speed[:, i] > HEADING_MIN_SPEED_MPS
        last = np.maximum.accumulate(np.where(moving, np.arange(len(moving)), -1))
        out[:, i] = np.where(last >= 0, yaw[np.maximum(last, 0), i], carry.yaw[i])
        if len(out):
            carry.yaw[i] = out[-1, i]
    half = out / 2.0
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def _thrust_world_n(record: FlightRecord, rows: slice, layout: _Layout, quat_xyzw: np.ndarray) -> np.ndarray | None:
    """T×N×3 thrust force in the world frame (N): the point mass's command, or the rotors' along body z."""
    if layout.actuator_kind == "thrust":
        return record["actuator"][rows]
    if layout.rotor_channel is None:
        return None
    total = layout.k_f * np.sum(record[layout.rotor_channel][rows] ** 2, axis=-1)
    x, y, z, w = np.moveaxis(quat_xyzw, -1, 0)
    body_z = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return body_z * total[..., None]


def _send_vehicles(rr, rec, record: FlightRecord, rows: slice, indexes, layout: _Layout, carry: _Carry) -> None:
    pos, vel, vcmd = record["pos_m"][rows], record["vel_mps"][rows], record["v_cmd_mps"][rows]
    quat = _orientation(record, rows, layout, carry)
    thrust = _thrust_world_n(record, rows, layout, quat)
    for i, v in enumerate(layout.ids):
        base = f"/world/v{v}"
        rec.send_columns(f"{base}/body", indexes=indexes,
                         columns=rr.Transform3D.columns(translation=pos[:, i], quaternion=quat[:, i]))
        rec.send_columns(f"{base}/position", indexes=indexes, columns=rr.Points3D.columns(positions=pos[:, i]))
        rec.send_columns(f"{base}/velocity", indexes=indexes,
                         columns=rr.Arrows3D.columns(origins=pos[:, i], vectors=vel[:, i] * VELOCITY_ARROW_S))
        rec.send_columns(f"{base}/velocity_cmd", indexes=indexes,
                         columns=rr.Arrows3D.columns(origins=pos[:, i], vectors=vcmd[:, i] * VELOCITY_ARROW_S))
        if thrust is not None:
            rec.send_columns(f"{base}/thrust", indexes=indexes,
                             columns=rr.Arrows3D.columns(origins=pos[:, i],
                                                         vectors=thrust[:, i] * THRUST_ARROW_M_PER_N))


def _send_swarm(rr, rec, record: FlightRecord, rows: slice, indexes, layout: _Layout) -> None:
    pos, wind = record["pos_m"][rows], record["wind_mps"][rows]
    t, n = pos.shape[:2]
    rec.send_columns("/world/wind", indexes=indexes, columns=rr.Arrows3D.columns(
        origins=pos.reshape(-1, 3), vectors=wind.reshape(-1, 3)).partition([n] * t))
    if n < 2:
        return
    dist = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    iu, ju = np.triu_indices(n, 1)
    linked = dist[:, iu, ju] <= layout.radio_range_m          # T×pairs: the radio's link graph
    k, m = np.nonzero(linked)
    ends = np.stack([pos[k, iu[m]], pos[k, ju[m]]], axis=1)    # edges×2×3
    strips = _strips(rr, ends.reshape(-1, 3), np.arange(0, 2 * len(k) + 1, 2))
    rec.send_columns("/world/formation/edges", indexes=indexes,
                     columns=rr.LineStrips3D.columns(strips=strips).partition(linked.sum(axis=1)))
    if layout.formation:
        from simhost.metrics import kabsch_residual
        residual = kabsch_residual(pos, layout.offsets_m)
        slots = pos - residual
        err = np.linalg.norm(residual, axis=-1)
        for i, v in enumerate(layout.ids):
            rec.send_columns(f"/world/v{v}/slot", indexes=indexes, columns=rr.Points3D.columns(positions=slots[:, i]))
            rec.send_columns(f"/plots/formation_error/v{v}", indexes=indexes,
                             columns=rr.Scalars.columns(scalars=err[:, i]))
        rms = np.sqrt(np.mean(np.sum(residual ** 2, axis=2), axis=1))
        rec.send_columns("/plots/formation_error/rms", indexes=indexes, columns=rr.Scalars.columns(scalars=rms))


def _saturation(record: FlightRecord, rows: slice, layout: _Layout) -> np.ndarray | None:
    """T×N: how close the command is to its limit (1 = saturated): the point mass's largest per-axis
    thrust about hover trim over LQR_T_MAX, the quad's share of motors at 0 or 1."""
    u = record["actuator"][rows]
    if layout.actuator_kind == "thrust":
        trim = np.array([0.0, 0.0, layout.hover_n])
        return np.max(np.abs(u - trim), axis=-1) / layout.t_max_n
    if layout.actuator_kind == "motors":
        return np.mean((u <= 1e-3) | (u >= 1.0 - 1e-3), axis=-1)
    return None


def _send_plots(rr, rec, record: FlightRecord, rows: slice, indexes, layout: _Layout) -> None:
    nav_err = np.linalg.norm(record["nav_pos_m"][rows] - record["pos_m"][rows], axis=-1)
    actuator = record["actuator"][rows]
    saturation = _saturation(record, rows, layout)
    battery = record["battery_remaining"][rows]
    slips = record["scheduler_slips"][rows]
    cycle_ms = record["cycle_time_max_s"][rows] * 1000.0
    nis = {name[len(NIS_PREFIX):]: record[name][rows] for name in record.channels if name.startswith(NIS_PREFIX)}
    for i, v in enumerate(layout.ids):
        send = lambda path, values: rec.send_columns(path, indexes=indexes,  # noqa: E731
                                                     columns=rr.Scalars.columns(scalars=values))
        send(f"/plots/position_error/v{v}", nav_err[:, i])
        send(f"/plots/actuator/v{v}", actuator[:, i])
        if saturation is not None:
            send(f"/plots/saturation/v{v}", saturation[:, i])
        send(f"/plots/battery/v{v}", battery[:, i])
        send(f"/plots/rig/scheduler_slips/v{v}", slips[:, i].astype(float))
        send(f"/plots/rig/cycle_time_max_ms/v{v}", cycle_ms[:, i])
        for channel, values in nis.items():
            if not np.all(np.isnan(values[:, i])):
                send(f"/plots/nis/v{v}/{channel.replace(':', '_')}", values[:, i])
    if nis:
        rec.send_columns("/plots/nis/threshold", indexes=indexes,
                         columns=rr.Scalars.columns(scalars=np.ones(rows.stop - rows.start)))


def _send_trails(rr, rec, record: FlightRecord, rows: slice, layout: _Layout, wall_time: bool) -> None:
    """Every TRAIL_EVERY_TICKS rows, each vehicle's path over the last TRAIL_POINTS · 0.2 s (to now)."""
    first = -(-rows.start // TRAIL_EVERY_TICKS) * TRAIL_EVERY_TICKS
    ks = np.arange(first, rows.stop, TRAIL_EVERY_TICKS)
    if not len(ks):
        return
    pos = record["pos_m"]
    indexes = [rr.TimeColumn("sim_time", duration=record.times[ks]), rr.TimeColumn("tick", sequence=ks)]
    if wall_time:
        indexes.append(rr.TimeColumn("wall_time", timestamp=np.full(len(ks), time.time())))
    span = TRAIL_POINTS * TRAIL_SPACING_TICKS
    picks = [np.arange(k, max(k - span, 0) - 1, -TRAIL_SPACING_TICKS)[::-1] for k in ks]
    picks = [p if len(p) > 1 else np.array([p[0], p[0]]) for p in picks]
    flat = np.concatenate(picks)
    offsets = np.concatenate([[0], np.cumsum([len(p) for p in picks])])
    for i, v in enumerate(layout.ids):
        rec.send_columns(f"/world/v{v}/trail", indexes=indexes,
                         columns=rr.LineStrips3D.columns(strips=_strips(rr, pos[flat, i], offsets)))


def line_strip_arrow_type(pa):
    """rerun's LineStrip3D component as arrow lays it out: a list of non-null float32 [3] points (the
    type ``rr.components.LineStrip3DBatch(...).as_arrow_array()`` carries; tests/test_rerun_recording.py
    checks the two agree)."""
    point = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)
    return pa.list_(pa.field("item", point, nullable=False))


def _strips(rr, points: np.ndarray, offsets: np.ndarray):
    """Line strips as one arrow array (strip j: ``points[offsets[j]:offsets[j + 1]]``, M×3): rerun's own
    conversion goes strip by strip in Python, 30 µs each."""
    import pyarrow as pa
    dtype = line_strip_arrow_type(pa)
    values = pa.FixedSizeListArray.from_arrays(pa.array(np.asarray(points, dtype=np.float32).ravel()),
                                               type=dtype.value_type)
    return pa.ListArray.from_arrays(pa.array(np.asarray(offsets, dtype=np.int32)), values, type=dtype)


def _send_can_load(rr, rec, record: FlightRecord, stop_tick: int, carry: _Carry, final: bool = False) -> None:
    """Each vehicle's CAN bus load (fraction of 1 Mbit/s) in bins of CAN_LOAD_BIN_S, once a bin is
    complete (at the end, the last bin too). Bus frames carry the time of the tick they crossed on."""
    if not any(record.bus_log.can.values()):
        return
    from fsw.icd.busload import DEFAULT_BITRATE_BPS, bus_bits_per_frame
    end_s = stop_tick * record.dt_s
    bins = end_s / CAN_LOAD_BIN_S
    n_bins = int(math.ceil(bins - 1e-9)) if final else int(math.floor(bins + 1e-9))
    if n_bins <= carry.can_bins_sent:
        return
    edges_s = np.arange(carry.can_bins_sent, n_bins + 1) * CAN_LOAD_BIN_S
    for v, frames in record.bus_log.can.items():
        start = carry.can_index.get(v, 0)
        stop = start
        limit = math.inf if final else edges_s[-1] - 1e-9     # a frame at a bin's edge opens the next bin
        while stop < len(frames) and frames[stop][0] < limit:
            stop += 1
        times = np.array([f[0] for f in frames[start:stop]])
        bits = np.array([bus_bits_per_frame(len(f[3])) for f in frames[start:stop]], dtype=float)
        load = np.histogram(times, bins=edges_s, weights=bits)[0] / (CAN_LOAD_BIN_S * DEFAULT_BITRATE_BPS)
        carry.can_index[v] = stop
        rec.send_columns(f"/plots/rig/can_load/v{v}",
                         indexes=[rr.TimeColumn("sim_time", duration=edges_s[1:]),
                                  rr.TimeColumn("tick", sequence=_ticks(edges_s[1:], record))],
                         columns=rr.Scalars.columns(scalars=load))
    carry.can_bins_sent = n_bins


def entity_paths(record: FlightRecord) -> dict[str, Any]:
    """The entity tree of this record's recording, with {v} filled in (for the docs and the tests)."""
    return {group: [p.replace("{v}", str(v)) for p in paths for v in (record.vehicle_ids if "{v}" in p else [None])]
            for group, paths in ENTITY_TREE.items()}
