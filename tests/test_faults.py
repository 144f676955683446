"""Fault specs (CLI, scenario table, PX4 ids) and the injector's effect on synthetic sensor frames."""
from __future__ import annotations

import math

import pytest

from fsw.interface import BaroSample, BatterySample, GpsFix, ImuSample, SensorFrames
from simhost.faults import (
    DEFAULT_MAGNITUDE,
    SUPPORTED,
    FaultInjector,
    FaultSpec,
    FaultSpecError,
    FaultTableError,
    Px4FailureType,
    Px4FailureUnit,
    Px4Unsupported,
    check_vehicle,
    from_px4,
    from_table,
    parse_fault,
    to_px4,
)
from simhost.scenario.errors import ScenarioError

DT_S = 0.02   # one frame per stream per 50 Hz tick in these tests


# -- synthetic frames ---------------------------------------------------------------------------


def imu(t_s: float, counter: int, instance: int = 1) -> ImuSample:
    return ImuSample(instance, t_s, counter, (0.01 * counter, 0.0, 9.80665), (0.0, 0.001 * counter, 0.0))


def gps(t_s: float, counter: int, instance: int = 1) -> GpsFix:
    return GpsFix(instance, t_s, counter, (1.0 * counter, 2.0, 10.0), (1.0, 0.0, 0.0), 3, 12, 0.5, 0.8, 0.1)


def baro(t_s: float, counter: int, instance: int = 1) -> BaroSample:
    return BaroSample(instance, t_s, counter, 10.0 + 0.01 * counter)


def battery(t_s: float, counter: int, instance: int = 1) -> BatterySample:
    return BatterySample(instance, t_s, counter, 16.0, 10.0, 0.9)


def run(injector: FaultInjector, make, n_ticks: int, instances: tuple[int, ...] = (1,)) -> list[tuple[float, object]]:
    """Tick n_ticks times, one frame per instance per tick from ``make``; return (tick time, frame) delivered."""
    kind = {imu: "imu", gps: "gps", baro: "baro", battery: "battery"}[make]
    out = []
    for k in range(n_ticks):
        t_s = k * DT_S
        frames = SensorFrames(**{kind: tuple(make(t_s, k, inst) for inst in instances)})
        out.extend((t_s, f) for f in getattr(injector.filter(t_s, frames), kind))
    return out


def injector(*specs: str, seed: int = 7, vehicle: int = 0) -> FaultInjector:
    return FaultInjector(vehicle, [parse_fault(s) for s in specs], seed)


# -- CLI form -----------------------------------------------------------------------------------


@pytest.mark.parametrize("text, expected", [
    ("gps:off@10", FaultSpec(0, "gps", "off", 0, 10.0, None, None)),
    ("v2/gyro:stuck:1@12.5+4", FaultSpec(2, "gyro", "stuck", 1, 12.5, 4.0, None)),
    ("baro:delayed:2@3+0.25", FaultSpec(0, "baro", "delayed", 2, 3.0, 0.25, None)),
    ("v1/accel:wrong@0", FaultSpec(1, "accel", "wrong", 0, 0.0, None, 0.5)),
    ("battery:off:1@.5", FaultSpec(0, "battery", "off", 1, 0.5, None, None)),
    ("task:hang:50@20+0.5", FaultSpec(0, "task", "hang", 50, 20.0, 0.5, None)),
    ("v3/task:hang:1@7", FaultSpec(3, "task", "hang", 1, 7.0, None, None)),
    ("gps:intermittent@1e+2+5", FaultSpec(0, "gps", "intermittent", 0, 100.0, 5.0, None)),
])
def test_parser_accepts_documented_forms(text, expected):
    """Every documented CLI form yields exactly the fields it spells; instance defaults to 0 (all), vehicle to v0."""
    assert parse_fault(text) == expected


@pytest.mark.parametrize("unit", ["gps", "accel", "gyro", "baro", "battery"])
def test_wrong_takes_the_units_default_magnitude(unit):
    """A wrong fault without a magnitude gets the unit's documented default; other types carry none."""
    assert parse_fault(f"{unit}:wrong@1").magnitude == DEFAULT_MAGNITUDE[unit]
    assert parse_fault(f"{unit}:off@1").magnitude is None


def test_default_magnitudes_are_the_documented_values():
    """GPS 0.3 m/s, accel 0.5 m/s², gyro 0.05 rad/s, baro 0.2 m/s, battery 0.8 of capacity, mag 0.2 gauss,
    a motor's thrust left 0.5."""
    assert dict(DEFAULT_MAGNITUDE) == {"gps": 0.3, "accel": 0.5, "gyro": 0.05, "baro": 0.2, "battery": 0.8,
                                       "mag": 0.2, "motor": 0.5}


@pytest.mark.parametrize("text", ["gps:off@10", "v2/gyro:stuck:1@12.5+4", "task:hang:10@0.1+1e-05",
                                  "baro:wrong:3@1234.5678901"])
def test_describe_reads_back_to_the_same_spec(text):
    """The canonical text of a spec parses back to an equal spec (no precision lost)."""
    spec = parse_fault(text)
    assert parse_fault(spec.describe()) == spec


BAD_SPECS = [
    ("", "empty"),
    ("gps:off", "missing '@"),
    ("gps:off@1@2", "more than one '@'"),
    ("lidar:off@1", "unknown unit 'lidar'"),
    ("gps:explode@1", "unknown type 'explode'"),
    ("GPS:off@1", "unknown unit 'GPS'"),
    ("gps@1", "expected UNIT:TYPE"),
    ("gps:off:1:2@1", "too many ':'"),
    ("battery:stuck@1", "battery:stuck is unsupported: battery supports off, wrong, sag, ok"),
    ("battery:garbage@1", "battery supports off, wrong, sag, ok"),
    ("gps:hang@1", "gps:hang is unsupported"),
    ("task:off:50@1", "task:off is unsupported: task supports hang"),
    ("task:hang@1", "needs the rate group's rate"),
    ("task:hang:20@1", "task rate 20 Hz is not a rate group"),
    ("task:hang:0@1", "task rate 0 Hz is not a rate group"),
    ("gps:off:x@1", "instance 'x' is not an integer"),
    ("gps:off:-1@1", "instance '-1' is not an integer"),
    ("gps:off@-1", "start time must be >= 0"),
    ("gps:off@abc", "start time 'abc' is not a number"),
    ("gps:off@1x", "junk 'x' after the start time"),
    ("gps:off@1+", "duration '' after '+' is not a number"),
    ("gps:off@1+2x", "junk 'x' after the duration"),
    ("gps:off@1+2+3", "junk '+3' after the duration"),
    ("gps:off@1+0", "duration must be a finite number > 0"),
    ("gps:off@1+-2", "duration must be > 0"),
    ("gps:ok@1+2", "takes no duration"),
    ("battery:wrong@1+2", "takes no duration"),
    ("vx/gps:off@1", "vehicle 'vx' is not vN"),
    ("v/gps:off@1", "vehicle 'v' is not vN"),
    ("v-1/gps:off@1", "vehicle 'v-1' is not vN"),
    ("v1/v2/gps:off@1", "more than one '/'"),
    ("gps:off@nan", "start time 'nan' is not a number"),
    ("gps:off@inf", "start time 'inf' is not a number"),
]


@pytest.mark.parametrize("text, fragment", BAD_SPECS)
def test_bad_spec_is_refused_naming_the_problem(text, fragment):
    """Each malformed or unsupported spec raises FaultSpecError whose message names the spec and the problem."""
    with pytest.raises(FaultSpecError) as info:
        parse_fault(text)
    assert fragment in str(info.value)
    assert str(info.value).startswith(text or "''")


def test_constructing_an_invalid_spec_directly_is_refused():
    """FaultSpec checks itself, so no path yields an unsupported combination."""
    with pytest.raises(FaultSpecError, match="battery:slow is unsupported"):
        FaultSpec(0, "battery", "slow", 0, 1.0)
    with pytest.raises(FaultSpecError, match="magnitude applies only to wrong"):
        FaultSpec(0, "gps", "off", 0, 1.0, None, 2.0)


def test_supported_table_matches_the_brief():
    """Sensors (the magnetometer too) take every PX4 failure type; battery off/wrong/sag/ok; task hang only."""
    sensor = {"off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent", "ok"}
    for unit in ("gps", "accel", "gyro", "baro", "mag"):
        assert set(SUPPORTED[unit]) == sensor
    assert SUPPORTED["battery"] == ("off", "wrong", "sag", "ok")
    assert SUPPORTED["task"] == ("hang",)


def test_check_vehicle_refuses_a_missing_vehicle():
    """A spec for v3 in a 3-vehicle run (v0..v2) is an error, not a fault that silently hits nothing."""
    check_vehicle(parse_fault("v2/gps:off@1"), 3)
    with pytest.raises(FaultSpecError, match="vehicle v3 does not exist"):
        check_vehicle(parse_fault("v3/gps:off@1"), 3)


# -- scenario table form -------------------------------------------------------------------------


def test_table_entry_gives_exact_fields():
    """A full [[faults]] entry maps key by key onto the spec, magnitude included."""
    entry = {"vehicle": 1, "unit": "gps", "type": "wrong", "instance": 2, "at_s": 5, "duration_s": 10.0,
             "magnitude": 1.5}
    assert from_table("s.toml", 0, entry) == FaultSpec(1, "gps", "wrong", 2, 5.0, 10.0, 1.5)


def test_table_entry_defaults():
    """Only unit, type and at_s are required: vehicle 0, instance 0 (all), lasting, default magnitude."""
    assert from_table("s.toml", 0, {"unit": "baro", "type": "wrong", "at_s": 2.0}) == \
        FaultSpec(0, "baro", "wrong", 0, 2.0, None, 0.2)


@pytest.mark.parametrize("entry, key, fragment", [
    ({"unit": "battery", "type": "stuck", "at_s": 1}, "faults[2].type", "battery supports off, wrong, sag, ok"),
    ({"unit": "gps", "type": "off", "at_s": 1, "when": 3}, "faults[2].when", "unknown key"),
    ({"unit": "gps", "type": "off"}, "faults[2].at_s", "is required"),
    ({"type": "off", "at_s": 1}, "faults[2].unit", "is required"),
    ({"unit": "task", "type": "hang", "at_s": 1}, "faults[2].instance", "rate group's rate"),
    ({"unit": "task", "type": "hang", "instance": 25, "at_s": 1}, "faults[2].instance", "not a rate group"),
    ({"unit": "gps", "type": "off", "at_s": True}, "faults[2].at_s", "finite number >= 0"),
    ({"unit": "gps", "type": "off", "at_s": -3.0}, "faults[2].at_s", "finite number >= 0"),
    ({"unit": "gps", "type": "off", "at_s": 1, "vehicle": "v1"}, "faults[2].vehicle", "integer >= 0"),
    ({"unit": "gps", "type": "off", "at_s": 1, "instance": 1.5}, "faults[2].instance", "integer >= 0"),
    ({"unit": "gps", "type": "off", "at_s": 1, "duration_s": 0}, "faults[2].duration_s", "> 0"),
    ({"unit": "gps", "type": "off", "at_s": 1, "magnitude": 1.0}, "faults[2].magnitude", "only to wrong"),
    ({"unit": "battery", "type": "wrong", "at_s": 1, "magnitude": 1.5}, "faults[2].magnitude", "in (0, 1]"),
    ({"unit": 4, "type": "off", "at_s": 1}, "faults[2].unit", "must be a string"),
])
def test_table_errors_carry_file_key_and_reason(entry, key, fragment):
    """A bad entry raises FaultTableError (a ScenarioError and a FaultSpecError) printing file: key: reason."""
    with pytest.raises(FaultTableError) as info:
        from_table("s.toml", 2, entry)
    err = info.value
    assert isinstance(err, ScenarioError) and isinstance(err, FaultSpecError)
    assert (err.path, err.key) == ("s.toml", key)
    assert str(err) == f"s.toml: {key}: {err.reason}" and fragment in err.reason


def test_table_entry_must_be_a_table():
    """A non-table element of faults is refused at faults[i]."""
    with pytest.raises(FaultTableError, match=r"^s.toml: faults\[0\]: must be a table"):
        from_table("s.toml", 0, "gps:off@1")


# -- PX4 numbering -------------------------------------------------------------------------------


def test_px4_ids_are_mavlinks():
    """Unit and type ids are MAVLink's FAILURE_UNIT and FAILURE_TYPE values."""
    assert [int(Px4FailureUnit[n]) for n in ("SENSOR_GYRO", "SENSOR_ACCEL", "SENSOR_MAG", "SENSOR_BARO",
                                             "SENSOR_GPS", "SYSTEM_BATTERY", "SYSTEM_MOTOR")] == [0, 1, 2, 3, 4, 100, 101]
    assert [int(t) for t in Px4FailureType] == list(range(8))
    assert [t.name.lower() for t in Px4FailureType] == ["ok", "off", "stuck", "garbage", "wrong", "slow",
                                                        "delayed", "intermittent"]


@pytest.mark.parametrize("unit", ["gps", "accel", "gyro", "baro", "battery", "mag"])
def test_px4_mapping_round_trips(unit):
    """Every supported sensor fault PX4 has a type for maps to PX4 ids and back to the same spec (battery
    sag, which PX4's FAILURE_TYPE lacks, has none)."""
    for type_ in SUPPORTED[unit]:
        for instance in (0, 2):
            spec = FaultSpec(3, unit, type_, instance, 4.5)
            ids = to_px4(spec)
            if type_ == "sag":
                assert ids is None
                continue
            assert ids is not None and from_px4(*ids, t_s=4.5, vehicle=3) == spec


@pytest.mark.parametrize("unit_id, type_id, fragment", [
    (5, 1, "SENSOR_OPTICAL_FLOW (5) is not simulated"),
    (102, 1, "SYSTEM_SERVO (102) is not simulated"),
    (9, 1, "unknown PX4 failure unit 9"),
    (4, 8, "unknown PX4 failure type 8"),
    (100, 2, "battery:stuck is unsupported"),
])
def test_px4_unsupported_combinations(unit_id, type_id, fragment):
    """What simhost cannot carry out comes back as Px4Unsupported (a NACK), with the reason."""
    result = from_px4(unit_id, type_id, 0, 1.0)
    assert isinstance(result, Px4Unsupported) and fragment in result.reason


def test_task_hang_has_no_px4_id():
    """PX4 has no failure unit for a rate group, so to_px4 says None."""
    assert to_px4(parse_fault("task:hang:50@1")) is None


# -- injector: each fault type --------------------------------------------------------------------


def test_no_fault_passes_frames_unchanged():
    """Without faults the injector is the identity on the frames."""
    inj = injector()
    frames = SensorFrames(imu=(imu(0.0, 0),), gps=(gps(0.0, 0),), baro=(baro(0.0, 0),), battery=(battery(0.0, 0),))
    assert inj.filter(0.0, frames) == frames


def test_off_drops_frames_for_its_duration():
    """gps:off@1+1 delivers nothing with 1 ≤ t < 2 and everything else."""
    times = [f.t_s for _, f in run(injector("gps:off@1+1"), gps, 150)]
    assert not any(1.0 <= t < 2.0 - 1e-9 for t in times)
    assert len(times) == 150 - 50


def test_stuck_freezes_values_and_counter():
    """baro:stuck repeats the last good frame: same altitude and counter, t_s still advancing."""
    out = run(injector("baro:stuck@1"), baro, 100)
    last_good = next(f for _, f in reversed(out) if f.t_s < 1.0 - 1e-9)
    stuck = [f for _, f in out if f.t_s >= 1.0 - 1e-9]
    assert len(stuck) == 50
    assert all(f.alt_m == last_good.alt_m and f.counter == last_good.counter for f in stuck)
    assert [f.t_s for f in stuck] == sorted({f.t_s for f in stuck})


def test_stuck_gps_repeats_the_whole_fix():
    """gps:stuck repeats position, velocity, fix quality and counter of the last good fix."""
    out = run(injector("gps:stuck@0.5"), gps, 60)
    last_good = out[24][1]
    for _, f in out[25:]:
        assert (f.pos_m, f.vel_mps, f.fix_type, f.counter) == (last_good.pos_m, last_good.vel_mps, 3, 24)


def test_stuck_accel_freezes_accel_only():
    """accel:stuck freezes the accel field and the counter; the gyro field stays fresh."""
    out = run(injector("accel:stuck@0.5"), imu, 60)
    last_good = out[24][1]
    for k, (_, f) in enumerate(out[25:], start=25):
        assert f.accel_mps2 == last_good.accel_mps2 and f.counter == last_good.counter
        assert f.gyro_rps == imu(0.0, k).gyro_rps


def test_garbage_is_within_field_ranges_and_seeded():
    """gps:garbage gives values in the fields' ranges; the same seed gives the same garbage, another seed other."""
    def garbage(seed: int) -> list[GpsFix]:
        return [f for _, f in run(injector("gps:garbage@0", seed=seed), gps, 50)]

    first = garbage(1)
    assert first == garbage(1) and first != garbage(2)
    assert all(0 <= f.fix_type <= 3 and 0 <= f.satellites <= 32 and f.h_acc_m >= 0 for f in first)
    assert all(abs(c) <= 1e4 for f in first for c in f.pos_m)
    assert len({f.pos_m for f in first}) == len(first)
    assert [f.counter for f in first] == list(range(50))


def test_garbage_imu_stays_within_full_scale():
    """gyro:garbage draws rates within ±2000 °/s and leaves the accel field alone."""
    out = [f for _, f in run(injector("gyro:garbage@0"), imu, 50)]
    assert all(abs(w) <= math.radians(2000.0) for f in out for w in f.gyro_rps)
    assert [f.accel_mps2 for f in out] == [imu(0.0, k).accel_mps2 for k in range(50)]


def test_wrong_gps_drifts_at_the_given_rate():
    """gps wrong with magnitude 0.3 m/s: the east position bias is 0.3 × (t − t_start), north and up untouched."""
    out = run(injector("gps:wrong@1"), gps, 200)
    for _, f in out:
        truth = gps(f.t_s, f.counter)
        assert f.pos_m[0] - truth.pos_m[0] == pytest.approx(0.3 * max(0.0, f.t_s - 1.0), abs=1e-9)
        assert f.pos_m[1:] == truth.pos_m[1:] and f.vel_mps == truth.vel_mps


def test_wrong_magnitude_from_table_sets_the_rate():
    """A scenario magnitude of 2 m/s drifts GPS 2 m per elapsed second."""
    spec = from_table("s.toml", 0, {"unit": "gps", "type": "wrong", "at_s": 0.0, "magnitude": 2.0})
    _, last = run(FaultInjector(0, [spec], 1), gps, 101)[-1]
    assert last.pos_m[0] - gps(last.t_s, last.counter).pos_m[0] == pytest.approx(2.0 * 2.0)


def test_wrong_baro_drifts_at_the_given_rate():
    """baro wrong (0.2 m/s) reads 0.2 m high per second since the start."""
    for _, f in run(injector("baro:wrong@0.5"), baro, 100):
        assert f.alt_m - baro(f.t_s, f.counter).alt_m == pytest.approx(0.2 * max(0.0, f.t_s - 0.5), abs=1e-9)


def test_wrong_accel_and_gyro_are_constant_biases():
    """accel wrong adds 0.5 m/s² and gyro wrong 0.05 rad/s on every axis, the same at every time."""
    for _, f in run(injector("accel:wrong@0", "gyro:wrong@0"), imu, 50):
        truth = imu(f.t_s, f.counter)
        assert f.accel_mps2 == pytest.approx(tuple(a + 0.5 for a in truth.accel_mps2))
        assert f.gyro_rps == pytest.approx(tuple(w + 0.05 for w in truth.gyro_rps))


def test_slow_passes_one_frame_in_five():
    """imu:slow over 100 frames delivers exactly 20, the counters 5 apart."""
    counters = [f.counter for _, f in run(injector("gyro:slow@0"), imu, 100)]
    assert counters == list(range(0, 100, 5))


def test_delayed_shifts_delivery_by_half_a_second():
    """baro:delayed@1: a frame valid at t ≥ 1 arrives at the first tick ≥ t + 0.5, in order, none lost."""
    out = run(injector("baro:delayed@1"), baro, 150)
    for tick_s, f in out:
        expected_s = f.t_s + 0.5 if f.t_s >= 1.0 - 1e-9 else f.t_s
        assert tick_s == pytest.approx(expected_s, abs=1e-9)
    counters = [f.counter for _, f in out]
    assert counters == list(range(len(counters))) and len(counters) == 150 - 25


def test_delay_end_drains_the_backlog_without_reordering():
    """After delayed@1+1 ends, newer frames wait behind the held ones: every frame delivered once, in order."""
    out = run(injector("gps:delayed@1+1"), gps, 200)
    assert [f.counter for _, f in out] == list(range(200))


def test_intermittent_drops_about_half_in_bursts():
    """gps:intermittent over 600 s drops 50 % ± 5 % of frames, in runs each no longer than 1 s."""
    out = run(injector("gps:intermittent@0"), gps, 30_000)
    delivered = {f.counter for _, f in out}
    assert 0.45 < 1.0 - len(delivered) / 30_000 < 0.55
    run_len, longest = 0, 0
    for k in range(30_000):
        run_len = run_len + 1 if k not in delivered else 0
        longest = max(longest, run_len)
    assert longest * DT_S <= 1.0 + DT_S


def test_intermittent_is_seeded():
    """The same seed gives the same drop pattern; another seed another."""
    def pattern(seed: int) -> list[int]:
        return [f.counter for _, f in run(injector("baro:intermittent@0", seed=seed), baro, 500)]

    assert pattern(3) == pattern(3) and pattern(3) != pattern(4)


def test_ok_clears_earlier_faults():
    """gps:off@1 then gps:ok@2: frames stop at 1 and come back from 2."""
    times = [f.t_s for _, f in run(injector("gps:off@1", "gps:ok@2"), gps, 150)]
    assert not any(1.0 <= t < 2.0 - 1e-9 for t in times) and any(t >= 2.0 for t in times)
    assert len(times) == 100


def test_ok_does_not_clear_a_later_fault():
    """An ok clears only what started before it: gps:ok@1 leaves gps:off@2 in force."""
    times = [f.t_s for _, f in run(injector("gps:ok@1", "gps:off@2"), gps, 150)]
    assert max(times) < 2.0


def test_ok_on_one_instance_clears_only_that_instance():
    """An all-instance fault cleared by ok:1 keeps acting on instance 2."""
    out = run(injector("baro:off@0", "baro:ok:1@1"), baro, 100, instances=(1, 2))
    assert {f.instance for _, f in out} == {1}
    assert min(f.t_s for _, f in out) == pytest.approx(1.0)


def test_instance_zero_hits_all_and_one_only_the_first():
    """imu:off:0 silences both IMUs; imu:off:1 silences IMU 1 and leaves IMU 2."""
    assert run(injector("accel:off@0"), imu, 20, instances=(1, 2)) == []
    assert {f.instance for _, f in run(injector("accel:off:1@0"), imu, 20, instances=(1, 2))} == {2}


def test_faults_of_other_vehicles_are_not_applied():
    """v1/gps:off does not touch vehicle 0's frames."""
    assert len(run(injector("v1/gps:off@0"), gps, 20)) == 20


def test_battery_off_drops_battery_frames():
    """battery:off stops the battery monitor's frames."""
    assert run(injector("battery:off@0.5"), battery, 50) == run(injector(), battery, 25)


# -- plant and task faults, log --------------------------------------------------------------------


def test_battery_wrong_is_a_plant_fault_returned_once():
    """battery:wrong@1 gives one capacity loss of 0.8 at t = 1 and touches no frame."""
    inj = injector("battery:wrong@1")
    assert inj.plant_faults(0.5) == ()
    (fault,) = inj.plant_faults(1.2)
    assert (fault.t_s, fault.capacity_loss_fraction, fault.instance) == (1.0, 0.8, 0)
    assert inj.plant_faults(5.0) == ()
    assert len(run(inj, battery, 100)) == 100


def test_task_hang_starts_and_resumes():
    """task:hang:50@1+0.5 hangs the 50 Hz group at 1 s and resumes it at 1.5 s."""
    inj = injector("task:hang:50@1+0.5")
    assert inj.task_faults(0.9) == ()
    assert [(f.t_s, f.rate_hz, f.action) for f in inj.task_faults(1.0)] == [(1.0, 50, "hang")]
    assert inj.task_faults(1.4) == ()
    assert [(f.t_s, f.action) for f in inj.task_faults(2.0)] == [(1.5, "resume")]


def test_overlapping_hangs_merge():
    """Two overlapping hangs of one rate group give one hang and one resume at the later end."""
    inj = injector("task:hang:10@1+2", "task:hang:10@2+3", "task:hang:1@4")
    assert [(f.t_s, f.rate_hz, f.action) for f in inj.task_faults(10.0)] == \
        [(1.0, 10, "hang"), (4.0, 1, "hang"), (5.0, 10, "resume")]


def test_log_records_start_and_end_at_scheduled_times():
    """The log holds each fault's start and end (by duration or by ok) at their scheduled times, in time order."""
    inj = injector("gps:off@1+0.5", "baro:stuck@2", "baro:ok@3", "battery:wrong@4")
    for k in range(300):
        inj.filter(k * DT_S, SensorFrames())
    events = [(e.t_s, e.spec.describe(), e.event) for e in inj.log]
    assert events == [(1.0, "v0/gps:off:0@1+0.5", "start"), (1.5, "v0/gps:off:0@1+0.5", "end"),
                      (2.0, "v0/baro:stuck:0@2", "start"), (3.0, "v0/baro:stuck:0@2", "end"),
                      (3.0, "v0/baro:ok:0@3", "start"), (4.0, "v0/battery:wrong:0@4", "start")]


def test_injected_lists_this_vehicles_specs_as_dicts():
    """injected holds plain dicts of this vehicle's specs, in start order."""
    inj = injector("gps:off@5", "v1/baro:off@1", "gyro:wrong:1@2")
    assert [d["spec"] for d in inj.injected] == ["v0/gyro:wrong:1@2", "v0/gps:off:0@5"]
    assert inj.injected[0] == {"spec": "v0/gyro:wrong:1@2", "vehicle": 0, "unit": "gyro", "type": "wrong",
                               "instance": 1, "t_start_s": 2.0, "duration_s": None, "magnitude": 0.05}


def test_add_refuses_a_fault_in_the_past():
    """A fault added during the run may not start before the current time."""
    inj = injector()
    inj.filter(2.0, SensorFrames())
    inj.add(parse_fault("gps:off@2"))
    with pytest.raises(ValueError, match="starts before"):
        inj.add(parse_fault("gps:off@1"))
