"""Sensor faults on the 6-DOF quad (issue 9): a stuck gyro and a lost magnetometer, each caught by a
detector and recovered from; a garbage and a biased magnetometer; a frozen gyro with a live counter. Each at
seed 1 of mission_6dof in make test (six flights, two processes), over seeds 1, 2 and 3 in the campaign tier.

- ``gyro:stuck:1@30``: the simulated stuck gyro repeats its last good frame's gyro values *and*
  its counter (simhost/faults/effects.py ``Stuck``), so the heartbeat monitor sees imu1 fall silent
  (repeated counters are not beats) before the frozen-value check (which counts fresh frames only)
  could; the imu rule fails over to imu2, which the navigator and the attitude filter (it follows the
  navigator's primary IMU) fly on to the end of the mission.
- a frozen gyro with a live counter (what the fault catalogue's stuck does not make: a frozen ADC
  behind a driver that keeps counting): the flight software's ``tick`` is wrapped here so that imu1's
  (or both IMUs') gyro values from 30 s on repeat the last frame before it, the counter moving. The
  frozen-value check (fsw/estimation/gyro_check.py) raises IMU_GYRO_FROZEN at the 10th identical
  sample: at most 0.09 s after the injection (the last good frame is the first of the ten), so the
  bound is 0.10 s. One IMU frozen: FAILOVER to imu2 and the mission flown. Both frozen: FAILOVER,
  then ISOLATE imu and EMERGENCY, SAFE_MODE within the bound — and then the quad falls (measured at
  seed 1: a 12.8 m/s impact 1.5 s later), because without any rate sensor neither the rate loop
  nor the attitude filter (its accelerometer reads the thrust axis as up) has anything to fly on.
- ``mag:off:1@30``: the magnetometer's frames stop; its heartbeat (mag1, 50 Hz) times out and the mag
  rule isolates it: the mission is flown on the gyro's heading.
- ``mag:garbage:1@30`` (each axis uniform over ±4 gauss) and ``mag:wrong:1@30`` (+0.2 gauss on every
  axis, a hard-iron disturbance of 40 % of the field): the frames keep coming, so the heartbeat cannot
  see them. Two detectors look: the heading test (fsw/estimation/attitude.py, NIS_MAG_HDG: a garbage or
  40 %-biased field is tens of standard deviations off in heading, so its first test after the injection
  fails, one in five frames, 0.10 s at most) and the field check (fsw/estimation/mag_check.py, PX4's strength
  and inclination tests: MAG_STRENGTH or MAG_INCLINATION at the fifth bad frame, 0.10 s at most); whichever
  fires first, the mag rule isolates the magnetometer and the other stops looking (measured at seed 1: the
  heading test, 0.04 s after). Seed 1 in make test, 2 and 3 in the campaign tier.

Latency bound, both: the heartbeat timeout is the period plus the jitter allowance max(1.5 periods,
50 ms) — 0.06 s for the 100 Hz IMU, 0.07 s for the 50 Hz magnetometer — counted from the last fresh
frame, which came at most one period before the fault, and seen at the next 100 Hz FDIR check (10 ms):
imu ≤ 0.06 + 0.01 + 0.01 = 0.08 s, mag ≤ 0.07 + 0.02 + 0.01 = 0.10 s after the injection.
"""
import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor

import pytest

from simhost.faults import parse_fault
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary

SCENARIO = "scenarios/mission_6dof.toml"
FAULT_AT_S = 30.0
SEEDS = (1, 2, 3)
CASES = {"gyro": f"gyro:stuck:1@{FAULT_AT_S:g}", "mag": f"mag:off:1@{FAULT_AT_S:g}",
         "mag_garbage": f"mag:garbage:1@{FAULT_AT_S:g}", "mag_wrong": f"mag:wrong:1@{FAULT_AT_S:g}"}
FIELD_CASES = {"mag_garbage": "MAG_STRENGTH", "mag_wrong": "MAG_INCLINATION"}
FROZEN = {"frozen1": (1,), "frozen_both": (1, 2)}      # the live-counter gyro freeze: which IMUs
# Seed 1 in make test, 2 and 3 in the campaign tier (each 6-DOF flight is seconds of the suite's 10 minutes).
TIERED_SEEDS = [SEEDS[0]] + [pytest.param(seed, marks=pytest.mark.campaign) for seed in SEEDS[1:]]
LATENCY_BOUND_S = {"gyro": 0.08, "mag": 0.10, "frozen": 0.10, "field": 0.10}


class _FrozenGyro:
    """Wraps a FlightSoftware's tick: the gyro of ``instances`` repeats its last value before ``t0_s``,
    every other field (the counter, the accelerometer) live."""

    def __init__(self, tick, instances: tuple[int, ...], t0_s: float) -> None:
        self.tick, self.instances, self.t0_s = tick, instances, t0_s
        self.held: dict[int, tuple[float, float, float]] = {}

    def __call__(self, inputs):
        imu = []
        for f in inputs.sensors.imu:
            if f.instance in self.instances:
                if inputs.t_s < self.t0_s - 1e-9:
                    self.held[f.instance] = f.gyro_rps
                else:
                    f = dataclasses.replace(f, gyro_rps=self.held[f.instance])
            imu.append(f)
        return self.tick(dataclasses.replace(inputs, sensors=dataclasses.replace(inputs.sensors, imu=tuple(imu))))


def _fly(job: tuple[str, int]) -> dict:
    case, seed = job
    faults = (parse_fault(CASES[case]),) if case in CASES else ()
    runner = LockstepRunner(load_scenario(SCENARIO), seed=seed, extra_faults=faults)
    if case in FROZEN:
        sw = runner.fleet.vehicles[0]
        sw.tick = _FrozenGyro(sw.tick, FROZEN[case], FAULT_AT_S)
    record = runner.run()
    s = build_summary(record)
    v = s["vehicles"][0]
    recoveries = [e["data"] for e in s["events"] if e["kind"] == "recovery"]
    return {"case": case, "seed": seed, "faults": v["faults"], "recoveries": recoveries,
            "final": v["final_state"], "states": v["states"], "crashes": v["crashes"],
            "waypoints": (v["waypoints_reached"], v["waypoints_total"]),
            "touchdown_mps": v["last_touchdown_speed_mps"], "home_m": v["home_distance_m"],
            "safe_mode_t_s": v["safe_mode_t_s"]}


@pytest.fixture(scope="module")
def flights(request) -> dict[tuple[str, int], dict]:
    """Every case at seed 1, and at every seed when the campaign tier is selected (`make campaign`); both gyros
    frozen at seed 1 only."""
    campaign = any(item.get_closest_marker("campaign") for item in request.session.items
                   if item.module is request.module)
    tier_seeds = SEEDS if campaign else SEEDS[:1]
    jobs = [(case, seed) for case in CASES for seed in tier_seeds] + [("frozen1", seed) for seed in tier_seeds]
    jobs.append(("frozen_both", 1))
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        return {(r["case"], r["seed"]): r for r in pool.map(_fly, jobs)}


@pytest.mark.parametrize("seed", TIERED_SEEDS)
def test_a_stuck_gyro_is_caught_by_the_imu_heartbeat_within_its_bound(flights, seed):
    """gyro:stuck:1: the one fault is HB_TIMEOUT on imu1 (its counter froze with its values), detected
    after the injection and within the heartbeat's bound (module docstring)."""
    r = flights[("gyro", seed)]
    assert [(f["detector"], f["fault_id"], f["source"]) for f in r["faults"]] == [("heartbeat", "HB_TIMEOUT", "imu1")]
    assert FAULT_AT_S < r["faults"][0]["t_s"] <= FAULT_AT_S + LATENCY_BOUND_S["gyro"] + 1e-9


@pytest.mark.parametrize("seed", TIERED_SEEDS)
def test_a_stuck_gyro_fails_over_to_imu2_and_the_mission_is_flown(flights, seed):
    """The imu rule's first step, FAILOVER to imu2, and no other action; then all four waypoints, the
    return and the landing in IDLE, no crash, touchdown under 1.5 m/s within 1.5 m of home."""
    r = flights[("gyro", seed)]
    assert r["recoveries"] == [{"action": "failover", "target": "imu2", "fault_id": "HB_TIMEOUT"}]
    assert r["waypoints"] == (4, 4) and r["final"] == "IDLE" and "EMERGENCY" not in r["states"]
    assert r["crashes"] == [] and r["touchdown_mps"] < 1.5 and r["home_m"] < 1.5


@pytest.mark.parametrize("seed", TIERED_SEEDS)
def test_a_lost_magnetometer_is_caught_by_its_heartbeat_within_its_bound(flights, seed):
    """mag:off:1: the one fault is HB_TIMEOUT on mag1, within 0.10 s of the injection."""
    r = flights[("mag", seed)]
    assert [(f["detector"], f["fault_id"], f["source"]) for f in r["faults"]] == [("heartbeat", "HB_TIMEOUT", "mag1")]
    assert FAULT_AT_S < r["faults"][0]["t_s"] <= FAULT_AT_S + LATENCY_BOUND_S["mag"] + 1e-9


@pytest.mark.parametrize("seed", TIERED_SEEDS)
def test_a_lost_magnetometer_is_isolated_and_the_mission_flown_on_gyro_heading(flights, seed):
    """The mag rule: no second magnetometer to fail over to, so ISOLATE mag and nothing else (no RTL, no
    EMERGENCY); the mission is completed and the quad lands softly near home."""
    r = flights[("mag", seed)]
    assert r["recoveries"] == [{"action": "isolate", "target": "mag", "fault_id": "HB_TIMEOUT"}]
    assert r["waypoints"] == (4, 4) and r["final"] == "IDLE" and "EMERGENCY" not in r["states"]
    assert r["crashes"] == [] and r["touchdown_mps"] < 1.5 and r["home_m"] < 1.5


@pytest.mark.parametrize("case", sorted(FIELD_CASES))
@pytest.mark.parametrize("seed", TIERED_SEEDS)
def test_a_garbage_or_biased_magnetometer_is_caught_within_its_bound_and_isolated(flights, case, seed):
    """mag:garbage and mag:wrong: one fault, on mag1, from the heading test (NIS_MAG_HDG) or the field check
    (MAG_STRENGTH for garbage, MAG_INCLINATION for the bias), within 0.10 s; the mag rule's ISOLATE and nothing
    else (the isolation stops both tests); the mission is flown on the gyro's heading and the quad lands softly
    near home."""
    r = flights[(case, seed)]
    (fault,) = r["faults"]
    assert (fault["detector"], fault["source"]) == ("kalman", "mag1")
    assert fault["fault_id"] in ("NIS_MAG_HDG", FIELD_CASES[case])
    # The first bad frame can be caught on arrival, in the injection's own tick (seed 3's bias: the heading
    # test's one-in-five frame at 30.00 s), so "not before the injection" is the lower bound here.
    assert FAULT_AT_S <= fault["t_s"] <= FAULT_AT_S + LATENCY_BOUND_S["field"] + 1e-9
    assert r["recoveries"] == [{"action": "isolate", "target": "mag", "fault_id": fault["fault_id"]}]
    assert r["waypoints"] == (4, 4) and r["final"] == "IDLE" and "EMERGENCY" not in r["states"]
    assert r["crashes"] == [] and r["touchdown_mps"] < 1.5 and r["home_m"] < 1.5


@pytest.mark.parametrize("seed", TIERED_SEEDS)
def test_a_frozen_gyro_with_a_live_counter_is_caught_by_the_frozen_value_check(flights, seed):
    """imu1's gyro frozen, counter live (the heartbeat cannot see it): the one fault is IMU_GYRO_FROZEN on
    imu1 within 0.10 s, answered by FAILOVER to imu2; the mission is flown and the quad lands softly."""
    r = flights[("frozen1", seed)]
    assert [(f["fault_id"], f["source"]) for f in r["faults"]] == [("IMU_GYRO_FROZEN", "imu1")]
    assert FAULT_AT_S < r["faults"][0]["t_s"] <= FAULT_AT_S + LATENCY_BOUND_S["frozen"] + 1e-9
    assert r["recoveries"] == [{"action": "failover", "target": "imu2", "fault_id": "IMU_GYRO_FROZEN"}]
    assert r["waypoints"] == (4, 4) and r["final"] == "IDLE" and r["crashes"] == []
    assert r["touchdown_mps"] < 1.5 and r["home_m"] < 1.5


def test_both_gyros_frozen_isolate_the_imus_and_reach_safe_mode_within_the_bound(flights):
    """Both gyros frozen (seed 1): imu1 fails over to imu2, imu2's fault isolates the IMUs and declares
    EMERGENCY, and the machine is in SAFE_MODE within 0.10 s of the freeze (the fall that follows is in
    the module docstring: nothing is left to measure the body rates)."""
    r = flights[("frozen_both", 1)]
    assert [(f["fault_id"], f["source"]) for f in r["faults"][:2]] == [("IMU_GYRO_FROZEN", "imu1"),
                                                                        ("IMU_GYRO_FROZEN", "imu2")]
    assert r["recoveries"][:3] == [{"action": "failover", "target": "imu2", "fault_id": "IMU_GYRO_FROZEN"},
                                   {"action": "isolate", "target": "imu", "fault_id": "IMU_GYRO_FROZEN"},
                                   {"action": "emergency", "target": None, "fault_id": "IMU_GYRO_FROZEN"}]
    assert r["states"][-2:] == ["EMERGENCY", "SAFE_MODE"]
    assert FAULT_AT_S < r["safe_mode_t_s"] <= FAULT_AT_S + LATENCY_BOUND_S["frozen"] + 1e-9
