"""One broken vehicle in a swarm: debris3d with vehicle 1 failed by every fault kind the CLI accepts.

For every (unit, type) of the fault registry (``SUPPORTED``: each sensor type on every
instance, the battery's, and a hang of each rate group), ``v1/UNIT:TYPE[:INSTANCE]@20`` is
injected into debris3d (seven vehicles in a wedge through the debris, in gusts) and the test
asserts that

- the run completes (defect 1 of issue 8: a hung 50 Hz group left v1 silent on the radio and
  ``RadioLink.deliver`` raised IndexError);
- vehicle 1 ends as its fault implies. The expectation is read from the recovery policy,
  not restated here: each recovery v1's flight software took must be a step of the rule the
  policy (``fsw.fdir.recovery``, the scenario's parameters) gives for the fault it latched,
  and the strongest of them fixes the outcome: EMERGENCY → SAFE_MODE, LAND → LAND,
  RTL → RETURN_TO_HOME, none or only failover/isolation → v1 flies its mission to the
  end with no SAFE_MODE. A rate-group hang must additionally trip the watchdog
  (WDG_MISSED) within 1 s of the injection and reach SAFE_MODE;
- the six others fly their mission (every waypoint), none enters SAFE_MODE, and nobody
  collides (obstacle or vehicle).

Run length. debris3d flies ~57 s simulated (~8 s of one core) and the suite must stay
under 10 minutes on 2 cores, so the 39 flights are shortened to keep this test near
2 minutes: the mission is cut to its first three waypoints (through the first 45 m of the
debris, 6 of its 17 obstacles, the climb to 18 m and the descent to 12 m), and each flight
stops as soon as the others have passed all three and v1's outcome is decided (v1 past its
last waypoint, or in the state its recovery implies), instead of flying the return home and
the landing; no flight goes past 60 s simulated. The fault starts at 20 s, in the debris
between the first two waypoints, so every detector has 16 s before the others finish. The
flights run two at a time (39 flights of ~37 s simulated each).

Found (issue 8): 12 of the 39 kinds failed. The others collided in the wedge while v1 descended in
SAFE_MODE still in their consensus graph (GPS lost or corrupted, a 10 Hz or 1 Hz hang), fixed by
the formation membership on the radio; a 100 Hz hang left v1 in EMERGENCY flying its last thrust
command away, fixed by the ESCs' signal-loss failsafe (for that hang the expected end is EMERGENCY,
the motors cut and a fall: `mode` is hung, so SAFE_MODE cannot come). What still fails is marked
xfail (strict) in :data:`KNOWN_DEFECTS`, each with what happens.
"""
from __future__ import annotations

import dataclasses
import os
import resource
import time
from concurrent.futures import ProcessPoolExecutor

import pytest

from fsw.fdir.fault import Fault
from fsw.fdir.recovery import ActionKind, RecoveryConfig, default_policy
from fsw.params import ParamStore
from simhost.faults import CATALOG, SUPPORTED, RateGroupInstances, parse_fault
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary

SCENARIO = "scenarios/debris3d.toml"
BROKEN = 1
FAULT_AT_S = 20.0
MISSION_WAYPOINTS = 3
DECIDE_AFTER_OTHERS_S = 15.0     # how long v1 may take to decide once the others are done
MAX_SIM_S = 60.0                 # the unbroken shortened mission is done by ~37 s; a stuck swarm stops here
STATE_OF = {ActionKind.EMERGENCY: "SAFE_MODE", ActionKind.LAND: "LAND", ActionKind.RTL: "RETURN_TO_HOME"}
# fsw/topology.py: the 100 Hz group runs `mode` and `actuate`. Hung, the machine cannot pass from EMERGENCY to
# SAFE_MODE nor fly its descent; the ESCs' signal-loss failsafe (simhost.dynamics.esc) stops the motors instead.
MODE_GROUP_HZ = 100
WATCHDOG_CHECK_S = 0.1           # the 10 Hz group's second watchdog check
DECIDED_STATES = ("SAFE_MODE", "LAND", "RETURN_TO_HOME")


# debris3d flies point masses, which carry no magnetometer: a mag fault there would act on nothing.
NO_FRAMES_ON_THE_POINT_MASS = ("mag",)
# The matrix flies in memory (--bus direct), where a CAN fault is refused: tests/test_can_faults.py flies them.
NEEDS_A_BUS = ("can",)


def fault_kinds() -> list[str]:
    """Every fault kind the CLI accepts, on vehicle 1: each unit's types on every instance (0), a
    rate group's hang on each rate."""
    kinds = []
    for unit, types in SUPPORTED.items():
        # Nor do they have motors: a unit the point mass lacks is refused before anything flies.
        if unit in NO_FRAMES_ON_THE_POINT_MASS or CATALOG.unit(unit).plant_refusal("point_mass") is not None:
            continue
        if unit in NEEDS_A_BUS:
            continue
        rule = CATALOG.unit(unit).instances
        instances = rule.rates_hz if isinstance(rule, RateGroupInstances) else (0,)
        kinds += [f"v{BROKEN}/{unit}:{type_}:{instance}@{FAULT_AT_S:g}" for type_ in types for instance in instances]
    return kinds


KINDS = fault_kinds()

# Defects this test found (issue 8) and not yet fixed, outside simhost.faults: each kind fails today, as
# stated, deterministically (seed 1). strict=True: the day one is fixed, its xfail fails and is removed.
# Fixed in issue 8: the others colliding while a SAFE_MODE v1 stayed in their consensus graph (GPS lost,
# 10 Hz and 1 Hz hangs: a vehicle out of formation now says so on the radio, fsw.guidance.mission_flight),
# and a hung 100 Hz group flying its last thrust away (the ESC failsafe, simhost.dynamics.esc).
KNOWN_DEFECTS = {
    "v1/accel:wrong:0@20": ("a bias on both IMUs' accelerometers is blamed on GPS: both receivers fail their "
                            "velocity NIS at 22.05 s, GPS is isolated and v1 dead-reckons on the biased IMU; "
                            "2.5 m off in its estimate, its SAFE_MODE descent touches obstacle 3 at 24.35 s"),
}


# `make test` flies these (one kind per defect the matrix found, ~1 minute); `make campaign` flies every kind
# (39 flights, ~8 minutes on 2 cores: a campaign's own target, as the ground rules ask).
SMOKE = ("v1/task:hang:50@20",       # defect 1: a silent vehicle on a 50 Hz tick
         "v1/gps:off:0@20",          # a SAFE_MODE vehicle still on the radio (formation membership)
         "v1/task:hang:100@20",      # the hung mode group (the ESC failsafe)
         "v1/accel:garbage:0@20",    # no healthy IMU (coast on GPS and baro)
         "v1/gps:garbage:0@20")      # SAFE_MODE's descent off the debris


def _cases() -> list:
    cases = []
    for kind in KINDS:
        marks = [] if kind in SMOKE else [pytest.mark.campaign]
        if kind in KNOWN_DEFECTS:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_DEFECTS[kind]))
        cases.append(pytest.param(kind, marks=marks))
    return cases


def shortened_scenario():
    sc = load_scenario(SCENARIO)
    return dataclasses.replace(sc, waypoints_m=sc.waypoints_m[:MISSION_WAYPOINTS])


def fly(kind: str) -> dict:
    """Fly the shortened debris3d with ``kind`` until the outcome is decided; the summary, less bulk."""
    wall_start = time.perf_counter()
    runner = LockstepRunner(shortened_scenario(), extra_faults=[parse_fault(kind)])
    runner.start()
    others = [i for i in range(runner.scenario.n_vehicles) if i != BROKEN]
    others_done_s = None
    try:
        while runner.step() and runner.t_s < MAX_SIM_S:
            reached = runner.world.waypoints.reached
            if others_done_s is None and all(reached[i] >= MISSION_WAYPOINTS for i in others):
                others_done_s = runner.t_s
            if others_done_s is not None:
                v1_state = runner.telemetry[BROKEN].state
                if reached[BROKEN] >= MISSION_WAYPOINTS or v1_state in DECIDED_STATES or _motors_cut(runner) \
                        or runner.t_s > others_done_s + DECIDE_AFTER_OTHERS_S:
                    break
    except BaseException:
        runner.close()
        raise
    record = runner.finish()
    summary = build_summary(record)
    keep = ("id", "states", "faults", "final_state", "safe_mode_t_s", "waypoints_reached", "waypoints_total",
            "collisions")
    return {"kind": kind, "sim_time_s": summary["sim_time_s"], "wall_s": time.perf_counter() - wall_start,
            "vehicles": [{k: v[k] for k in keep} for v in summary["vehicles"]],
            "recoveries": [e for e in summary["events"] if e["kind"] == "recovery" and e["vehicle"] == BROKEN],
            "injected": [e for e in summary["events"] if e["kind"] == "fault_injection" and e["vehicle"] == BROKEN],
            "esc_cut_s": [e.t_s for e in record.events_of("esc_timeout", "world", BROKEN)],
            "ground_contacts_s": [e.t_s for e in record.events_of("ground_contact", "world", BROKEN)],
            "min_separation_m": summary["metrics"]["min_separation_m"]}


def _motors_cut(runner) -> bool:
    """v1's ESCs have cut its motors and it has hit the ground: its outcome is decided."""
    record = runner.record
    cut = record.events_of("esc_timeout", "world", BROKEN)
    return bool(cut) and any(e.t_s >= cut[0].t_s for e in record.events_of("ground_contact", "world", BROKEN))


@pytest.fixture(scope="module")
def flights(request) -> dict[str, dict]:
    """The flights of the kinds selected in this session (all of them under `make campaign`), two at a time."""
    selected = {item.callspec.params["kind"] for item in request.session.items
                if item.module is request.module and hasattr(item, "callspec") and "kind" in item.callspec.params}
    kinds = [kind for kind in KINDS if kind in selected]
    started, cpu_before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        results = {r["kind"]: r for r in pool.map(fly, kinds)}
    cpu_s = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - cpu_before
    print(f"\n{len(results)} swarm flights in {time.perf_counter() - started:.1f} s wall, {cpu_s:.1f} s CPU")
    for r in results.values():
        v1 = r["vehicles"][BROKEN]
        print(f"  {r['kind']:<28} {r['sim_time_s']:5.1f} s sim {r['wall_s']:5.1f} s wall  v1 {v1['final_state']:<15}"
              f" wp {v1['waypoints_reached']}/{v1['waypoints_total']}  "
              f"{[f['fault_id'] + ' ' + f['source'] for f in v1['faults']]}")
    return results


def policy():
    """The recovery policy the vehicles fly with: debris3d names none, so the default at its parameters."""
    sc = load_scenario(SCENARIO)
    assert sc.recovery is None, "debris3d now names a recovery policy: read it here"
    return default_policy(RecoveryConfig.from_params(ParamStore(sc.params)))


def implied_state(flight: dict) -> str | None:
    """The state v1's recoveries imply (SAFE_MODE, LAND, RETURN_TO_HOME), or None: it flies on.

    Each recovery must be a step of the policy's rule for the fault it answered (a FAILOVER step
    isolates a standby instance, so it may show as ISOLATE)."""
    rules = policy()
    faults = {f["fault_id"] + f["source"]: f for f in flight["vehicles"][BROKEN]["faults"]}
    strongest = None
    for event in flight["recoveries"]:
        action = ActionKind(event["data"]["action"])
        answered = [f for f in faults.values() if f["fault_id"] == event["data"]["fault_id"]]
        assert answered, f"recovery {event} answers no fault v1 latched"
        escalations = [rules.rule_for(Fault(**f)).escalation for f in answered]
        allowed = {a for esc in escalations for a in esc} | (
            {ActionKind.ISOLATE} if any(ActionKind.FAILOVER in esc for esc in escalations) else set())
        assert action in allowed, f"{action} is not a step of the policy for {answered}"
        for kind in (ActionKind.EMERGENCY, ActionKind.LAND, ActionKind.RTL):
            if action is kind and (strongest is None or list(STATE_OF).index(kind) < list(STATE_OF).index(strongest)):
                strongest = kind
    return STATE_OF.get(strongest)


@pytest.mark.parametrize("kind", _cases())
def test_one_broken_vehicle_leaves_the_swarm_flying(kind, flights):
    """The run completes; v1 ends as its recovery policy implies; the others fly every waypoint,
    none in SAFE_MODE, and nobody collides."""
    flight = flights[kind]
    vehicles = flight["vehicles"]
    assert [e["detail"] for e in flight["injected"]][:1] == ["start"], "the fault was not injected"
    for v in vehicles:
        assert v["collisions"] == 0, (kind, v["id"], "collided")
        if v["id"] != BROKEN:
            assert "SAFE_MODE" not in v["states"], (kind, v["id"], v["states"], v["faults"])
            assert v["waypoints_reached"] == MISSION_WAYPOINTS, (kind, v["id"], v["waypoints_reached"])
    v1 = vehicles[BROKEN]
    expected = implied_state(flight)
    mode_hung = kind.startswith(f"v{BROKEN}/task:hang:{MODE_GROUP_HZ}@")
    if mode_hung and expected == "SAFE_MODE":
        expected = "EMERGENCY"        # SAFE_MODE needs `mode`, which is hung (see MODE_GROUP_HZ)
    if expected is None:
        assert "SAFE_MODE" not in v1["states"], (kind, v1["states"], v1["faults"])
        assert v1["waypoints_reached"] == MISSION_WAYPOINTS, (kind, v1["waypoints_reached"], v1["faults"])
    else:
        assert expected in v1["states"], (kind, expected, v1["states"], v1["faults"])
    if ":hang:" in kind:
        rate_hz = float(kind.split(":")[2].split("@")[0])
        misses = ParamStore(load_scenario(SCENARIO).params)["FD_WDG_MISSES"]
        # within 1 s (issue 8), or for a group slower than that, FD_WDG_MISSES of its periods and the next
        # watchdog check (the 1 Hz group: 3.1 s)
        detect_by_s = max(1.0, misses / rate_hz + WATCHDOG_CHECK_S)
        wdg = [f for f in v1["faults"] if f["fault_id"] == "WDG_MISSED"]
        assert wdg and wdg[0]["t_s"] - FAULT_AT_S <= detect_by_s, (kind, v1["faults"])
        assert expected == ("EMERGENCY" if mode_hung else "SAFE_MODE"), (kind, expected)
        if mode_hung:
            # EMERGENCY latched at once; SAFE_MODE needs `mode`, which is hung: the ESCs stop the motors
            # ESC_TIMEOUT_S after the last fresh command and v1 falls where it hung.
            from simhost.dynamics.esc import ESC_TIMEOUT_S
            assert "EMERGENCY" in v1["states"], (kind, v1["states"])
            assert flight["esc_cut_s"] and flight["esc_cut_s"][0] - FAULT_AT_S <= ESC_TIMEOUT_S + 0.02, flight
            assert [t for t in flight["ground_contacts_s"] if t >= flight["esc_cut_s"][0]], flight
        else:
            assert v1["safe_mode_t_s"] - wdg[0]["t_s"] <= 0.02, (kind, v1["safe_mode_t_s"], wdg)
