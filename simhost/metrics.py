"""Metrics: computed once, from the flight record; the summary, the checks and later the campaign rows read them.

Distances in metres. ``None`` means the metric does not apply (no obstacles,
one vehicle, ...).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np

if TYPE_CHECKING:  # the record imports the scenario model, whose loader names these metrics
    from simhost.record import FlightRecord


def _finite_min(values: np.ndarray) -> float | None:
    m = float(np.min(values)) if values.size else np.inf
    return m if np.isfinite(m) else None


def kabsch_rms(points: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """Per-sample RMS residual (m) of positions T×N×3 against a nominal shape N×3, after the best
    rotation and translation for each sample (Kabsch): the formation's shape error, whatever its heading."""
    residual = kabsch_residual(points, nominal)
    return np.sqrt(np.mean(np.sum(residual ** 2, axis=2), axis=1))


def kabsch_residual(points: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """Each vehicle's offset (T×N×3, m) from its slot in the nominal shape N×3 fitted to the sample by the
    best rotation and translation (Kabsch): ``points − residual`` are the fitted slots."""
    p = points - points.mean(axis=1, keepdims=True)
    q = nominal - nominal.mean(axis=0)
    H = np.einsum("ni,tnj->tij", q, p)             # T×3×3 cross-covariance
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", U, Vt)))
    D = np.zeros_like(H)
    D[:, 0, 0] = 1.0; D[:, 1, 1] = 1.0; D[:, 2, 2] = d
    Rt = np.einsum("tij,tjk,tkl->til", U, D, Vt)   # maps nominal (row vectors) onto points
    return p - np.einsum("nj,tjk->tnk", q, Rt)


def vehicle_rows(rec: FlightRecord) -> list[dict[str, Any]]:
    """One row per vehicle: waypoint progress and collisions (ground truth) and obstacle clearance."""
    total = len(rec.scenario.waypoints_m)
    reached = {vid: 0 for vid in rec.vehicle_ids}
    for e in rec.events_of("waypoint_reached", "world"):
        reached[e.vehicle_id] += 1
    collisions = {vid: 0 for vid in rec.vehicle_ids}
    for e in rec.events_of("collision", "world"):
        collisions[e.vehicle_id] += 1
    clearance = rec["obstacle_clearance_m"]
    wall = rec["wall_clearance_m"]
    return [{"id": vid,
             "waypoints_reached": reached[vid],
             "waypoints_total": total,
             "collisions": collisions[vid],
             "min_obstacle_clearance_m": _finite_min(clearance[:, i]),
             "min_wall_clearance_m": _finite_min(wall[:, i]),
             **_flight_software_row(rec, vid, i)}
            for i, vid in enumerate(rec.vehicle_ids)]


def _fault_row(data: dict[str, Any]) -> dict[str, Any]:
    return {k: data[k] for k in ("fault_id", "detector", "source", "t_s", "reason")}


def _flight_software_row(rec: FlightRecord, vid: int, i: int) -> dict[str, Any]:
    """What the vehicle's flight software did (its own events) and how it came down (ground truth)."""
    transitions = [e for e in rec.events_of("transition", "fsw", vid) if e.data["dst"] != e.data["src"]]
    states = ["IDLE"] + [e.data["dst"] for e in transitions]
    faults = [_fault_row(e.data) for e in rec.events_of("fault", "fsw", vid)]
    safe = [e.t_s for e in transitions if e.data["dst"] == "SAFE_MODE"]
    contacts = ground_contacts(rec, vid)
    final = rec.final.get(vid, {})
    row = {"final_state": final.get("state"),
            "states": states,
            "first_fault": faults[0] if faults else None,
            "faults": faults,
            "safe_mode_t_s": safe[0] if safe else None,
            "touchdown_speed_mps": max(c.data["speed_mps"] for c in contacts) if contacts else None,  # worst impact
            "airborne_at_end": bool(rec.n and rec["pos_m"][-1, i, 2] > 0.05) or bool(final.get("armed")),
            "home_distance_m": float(np.hypot(*(rec["pos_m"][-1, i, :2] - rec["pos_m"][0, i, :2]))) if rec.n else None,
            "max_nis_ratio": final.get("nis_max_ratio"),
            "scheduler": final.get("scheduler", {})}
    if rec.plant_layout.get("plant") == "rigid_body":
        # The 6-DOF vehicle's landing as it ended (the point mass's rows keep their fields unchanged).
        row["last_touchdown_speed_mps"] = contacts[-1].data["speed_mps"] if contacts else None
        row["crashes"] = [{"t_s": e.t_s, "reason": e.detail} for e in rec.events_of("crash", "world", vid)]
    return row


def fault_responses(rec: FlightRecord) -> list[dict[str, Any]]:
    """Each injected fault (``rec.faults_injected``, in order) with the flight software's answer, from the
    record's events: ``detected_by`` (``fault_id``, ``detector``, ``source`` of the first fault the
    vehicle's flight software raised at or after the injection's start, or None), ``latency_s`` (that
    fault's time − the injection's start, simulated s), ``recovery`` (the actions chosen for it) and
    ``outcome``: ``"FLIGHT_TERMINATION"`` if the vehicle's motors were cut (event ``termination``) after
    the injection, else the vehicle's final flight phase. The first fault after an injection is taken
    as its detection: with several injections on one vehicle, the later ones may share it."""
    rows = []
    for spec in rec.faults_injected:
        vid, t0 = spec["vehicle"], spec["t_start_s"]
        own = [e for e in rec.events if e.vehicle_id == vid and e.source == "fsw" and e.kind in ("fault", "recovery")]
        at = next((k for k, e in enumerate(own) if e.kind == "fault" and e.t_s >= t0 - 1e-9), None)
        fault = None if at is None else own[at]
        recovery = []            # the flight software logs a fault's actions right after it
        for e in own[at + 1:] if at is not None else ():
            if e.kind == "fault":
                break
            recovery.append(e.data["action"])
        terminated = any(e.t_s >= t0 - 1e-9 for e in rec.events_of("termination", "fsw", vid))
        rows.append({**spec,
                     "detected_by": None if fault is None else {k: fault.data[k] for k in ("fault_id", "detector", "source")},
                     "latency_s": None if fault is None else round(fault.t_s - t0, 9),
                     "recovery": recovery,
                     "outcome": "FLIGHT_TERMINATION" if terminated else rec.final.get(vid, {}).get("state")})
    return rows


def ground_contacts(rec: FlightRecord, vid: int) -> list:
    """The vehicle's ground contacts from the air, in time order (ground truth, each with ``speed_mps``,
    its downward speed at z = 0): the point mass's ``ground_contact`` events, the rigid body's
    ``touchdown`` events (the plant's own contact model)."""
    return [e for e in rec.events if e.vehicle_id == vid and e.source == "world"
            and e.kind in ("ground_contact", "touchdown")]


def swarm_row(rec: FlightRecord) -> dict[str, Any]:
    """Swarm-wide: minimum centre-to-centre separation and the formation's RMS shape error."""
    if len(rec.vehicle_ids) < 2:
        return {"min_separation_m": None, "formation_rms_error_m": None}
    per_sample = kabsch_rms(rec["pos_m"], rec.scenario.offsets_m) if len(rec.vehicle_ids) >= 3 else None
    return {"min_separation_m": _finite_min(rec["separation_m"]),
            "formation_rms_error_m": None if per_sample is None else float(np.sqrt(np.mean(per_sample ** 2)))}


def compute_metrics(rec: FlightRecord) -> dict[str, Any]:
    """Everything the sinks report: per-vehicle rows, the swarm row, and the named scalars of :data:`METRICS`."""
    vehicles = vehicle_rows(rec)
    swarm = swarm_row(rec)
    scalars = {name: fn(rec, vehicles, swarm) for name, fn in METRICS.items()}
    return {"vehicles": vehicles, "swarm": swarm, "scalars": scalars}


def _min_over(key: str) -> Callable[[FlightRecord, list, dict], float | None]:
    def fn(rec: FlightRecord, vehicles: list, swarm: dict) -> float | None:
        values = [v[key] for v in vehicles if v[key] is not None]
        return min(values) if values else None
    return fn


def _goal_distance(rec: FlightRecord, vehicles: list, swarm: dict) -> float | None:
    """The leader's (or the solo vehicle's) closest approach to the final waypoint (m)."""
    if rec.n == 0:
        return None
    leader = rec.vehicle_ids.index(rec.scenario.leader_id)
    return float(np.min(np.linalg.norm(rec["pos_m"][:, leader] - rec.scenario.waypoints_m[-1], axis=1)))


# The scalars a scenario's [[checks]] may name.
METRICS: dict[str, Callable[[FlightRecord, list, dict], Any]] = {
    "waypoints_missed": lambda rec, v, s: sum(r["waypoints_total"] - r["waypoints_reached"] for r in v),
    "collisions": lambda rec, v, s: sum(r["collisions"] for r in v),
    "min_obstacle_clearance_m": _min_over("min_obstacle_clearance_m"),
    "min_wall_clearance_m": _min_over("min_wall_clearance_m"),
    "min_separation_m": lambda rec, v, s: s["min_separation_m"],
    "formation_rms_error_m": lambda rec, v, s: s["formation_rms_error_m"],
    "goal_distance_m": _goal_distance,
    "faults": lambda rec, v, s: sum(len(r["faults"]) for r in v),
    "safe_mode_vehicles": lambda rec, v, s: sum(r["final_state"] == "SAFE_MODE" for r in v),
    "vehicles_airborne_at_end": lambda rec, v, s: sum(r["airborne_at_end"] for r in v),
    "home_distance_m": lambda rec, v, s: max(r["home_distance_m"] for r in v) if rec.n else None,
    "max_touchdown_speed_mps": lambda rec, v, s: max((r["touchdown_speed_mps"] for r in v
                                                      if r["touchdown_speed_mps"] is not None), default=None),
    "scheduler_slips": lambda rec, v, s: sum(g["slips"] for r in v for g in r["scheduler"].values()),
}
