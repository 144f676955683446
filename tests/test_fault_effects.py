"""The fault effects and their registry.

The injector built from one class per effect must act exactly as the injector it replaced
(tests/_reference_injector.py, a verbatim copy): for any set of specs, the same frames
(value for value, in the same order), plant faults, rate-group hangs, log and summary
list, tick by tick, the random draws included. And everything that refuses or accepts a
fault reads the registry: the supported table, the defaults, PX4's ids.
"""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import _reference_injector as reference
from fsw.interface import BaroSample, BatterySample, GpsFix, ImuSample, SensorFrames
from simhost.faults import (
    CATALOG,
    DEFAULT_MAGNITUDE,
    SUPPORTED,
    TASK_RATES_HZ,
    ClearEffect,
    FaultInjector,
    FaultSpec,
    FrameEffect,
    MotorEffect,
    PlantEffect,
    Px4FailureUnit,
    Px4Unsupported,
    TaskEffect,
    from_px4,
    parse_fault,
)
from simhost.faults.can import CanEffect
from simhost.faults.effects import LinkEffect, WindEffect
from simhost.faults.spec import MAGNITUDE_UNIT

DT_S = 0.01


def frames_at(k: int) -> SensorFrames:
    """Two IMUs every tick, two GPS every 10th (valid 0.15 s earlier), two baros every 4th, a battery every 10th."""
    t_s = k * DT_S
    imu = tuple(ImuSample(i, t_s, k, (0.01 * k + i, -0.02 * k, 9.8), (0.001 * k, 0.0, -0.003 * k * i))
                for i in (1, 2))
    gps = tuple(GpsFix(i, t_s - 0.15, k // 10, (0.5 * k, 2.0 * i, 10.0), (1.0, 0.0, 0.1 * i), 3, 12, 0.5, 0.8, 0.1)
                for i in (1, 2)) if k % 10 == 0 else ()
    baro = tuple(BaroSample(i, t_s, k // 4, 10.0 + 0.01 * k + i) for i in (1, 2)) if k % 4 == 0 else ()
    battery = (BatterySample(1, t_s, k // 10, 16.0 - 0.001 * k, 10.0, 0.9),) if k % 10 == 0 else ()
    return SensorFrames(imu=imu, gps=gps, baro=baro, battery=battery)


def fly_both(specs: list[FaultSpec], n_ticks: int, seed: int, added: list[FaultSpec] = (), add_at: int = 0):
    """Both injectors tick by tick; every output is compared as it comes."""
    new, old = FaultInjector(0, specs, seed), reference.FaultInjector(0, specs, seed)
    assert new.injected == old.injected
    for k in range(n_ticks):
        t_s = k * DT_S
        if k == add_at:
            for spec in added:
                new.add(spec)
                old.add(spec)
        plant_new, plant_old = new.plant_faults(t_s), old.plant_faults(t_s)
        assert [(f.t_s, f.spec, f.instance, f.capacity_loss_fraction) for f in plant_new] == \
            [(f.t_s, f.spec, f.instance, f.capacity_loss_fraction) for f in plant_old]
        task_new, task_old = new.task_faults(t_s), old.task_faults(t_s)
        assert [(f.t_s, f.spec, f.rate_hz, f.action) for f in task_new] == \
            [(f.t_s, f.spec, f.rate_hz, f.action) for f in task_old]
        frames = frames_at(k)
        assert new.filter(t_s, frames) == old.filter(t_s, frames), f"tick {k}"
    assert [t.to_dict() for t in new.log] == [t.to_dict() for t in old.log]
    assert new.injected == old.injected and new.specs == old.specs


PAIRS = [(unit, type_) for unit, types in SUPPORTED.items() for type_ in types]
# The reference injector predates the motor faults (they act on the plant's motors, which it has no
# output for: tests/test_motor_faults.py checks them); every other pair is compared with it.
# Nor the catalogue's later effects (battery sag, the links, the air: tests/test_fault_catalog.py; the CAN
# bus, which acts on CAN frames, not on the sensor frames: tests/test_can_faults.py).
LATER_UNITS = ("gcs", "radio", "wind", "can")
REFERENCE_UNITS = tuple(u for u in SUPPORTED if CATALOG.unit(u).part != "motors" and u not in LATER_UNITS)
REFERENCE_PAIRS = [(unit, type_) for unit, type_ in PAIRS if unit in REFERENCE_UNITS and (unit, type_) != ("battery", "sag")]


@st.composite
def specs(draw, units: tuple[str, ...] = REFERENCE_UNITS) -> FaultSpec:
    unit, type_ = draw(st.sampled_from([(u, t) for u, t in REFERENCE_PAIRS if u in units]))
    instance = draw(st.sampled_from(TASK_RATES_HZ)) if unit == "task" else draw(st.sampled_from((0, 0, 1, 2)))
    start = draw(st.integers(0, 120)) * 0.05
    takes_duration = CATALOG.lookup(unit, type_).effect.instant is None
    duration = draw(st.none() | st.sampled_from((0.05, 0.3, 0.5, 1.0, 2.5))) if takes_duration else None
    magnitude = None
    if CATALOG.lookup(unit, type_).effect.magnitude_unit is not None:
        magnitude = draw(st.none() | st.sampled_from((0.1, 0.9, 1.0) if unit == "battery" else (-0.4, 0.1, 3.0)))
    return FaultSpec(0, unit, type_, instance, start, duration, magnitude)


# Specs on one or two units at a time, so that effects stack on one stream (and accel with gyro on the IMU's).
SPEC_SETS = st.lists(st.sampled_from(REFERENCE_UNITS), min_size=1, max_size=2).flatmap(
    lambda units: st.tuples(st.lists(specs(tuple(units)), min_size=1, max_size=6),
                            st.lists(specs(tuple(units)), max_size=2)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(SPEC_SETS, st.integers(0, 3))
def test_effects_act_as_the_injector_they_replaced(spec_sets, seed):
    """Random spec sets over 8 s of frames (and some added mid-run, at 4 s, starting no earlier):
    frames, plant faults, hangs and the log are the old injector's, draw for draw."""
    listed, added = spec_sets
    late = [FaultSpec(0, s.unit, s.type, s.instance, s.t_start_s + 4.0, s.duration_s, s.magnitude) for s in added]
    fly_both(listed, 800, seed, late, add_at=400)


@pytest.mark.parametrize("units", [("gps",), ("baro",), ("accel", "gyro"), ("battery",)])
def test_every_effect_stacked_on_one_stream_acts_as_before(units):
    """All of a unit's effects at once, staggered and overlapping, on every instance and on one:
    the order of passage (values, then off, intermittent, slow, delayed) and every draw are the old ones."""
    texts = []
    for n, (unit, type_) in enumerate((u, t) for u, t in PAIRS if u in units):
        duration = "" if CATALOG.lookup(unit, type_).effect.instant else f"+{2.0 + 0.5 * n:g}"
        texts.append(f"{unit}:{type_}:{n % 2}@{0.5 + 0.25 * n:g}{duration}")
    fly_both([parse_fault(t) for t in texts], 800, 5)
    fly_both([parse_fault(t) for t in reversed(texts)], 800, 6)


@pytest.mark.parametrize("unit, type_", REFERENCE_PAIRS)
def test_every_kind_alone_acts_as_before(unit, type_):
    """Each (unit, type) the CLI accepts, on every instance and on instance 1, with and without an end."""
    rate = 50 if unit == "task" else None
    for instance in ((rate,) if rate else (0, 1)):
        text = f"{unit}:{type_}:{instance}@1.5"
        fly_both([parse_fault(text)], 500, 7)
        if CATALOG.lookup(unit, type_).effect.instant is None:
            fly_both([parse_fault(text + "+1.25")], 500, 7)


def test_registry_serves_every_supported_pair_with_a_documented_class():
    """Each supported (unit, type) has one effect class of a known kind, with a docstring naming its effect."""
    kinds = (FrameEffect, PlantEffect, MotorEffect, TaskEffect, ClearEffect, LinkEffect, WindEffect, CanEffect)
    for unit, type_ in PAIRS:
        effect = CATALOG.lookup(unit, type_).effect
        assert effect.type == type_ and issubclass(effect, kinds)
        assert effect.__doc__ and f"``{type_}``" in effect.__doc__, effect


def test_tables_are_read_from_the_registry():
    """SUPPORTED, DEFAULT_MAGNITUDE and MAGNITUDE_UNIT are the registrations' view, nothing restated."""
    for r in CATALOG.registrations():
        assert r.type in SUPPORTED[r.unit]
        if r.type == "wrong":
            assert DEFAULT_MAGNITUDE[r.unit] == r.default_magnitude
            assert MAGNITUDE_UNIT[r.unit] == r.effect.magnitude_unit
    assert sum(len(types) for types in SUPPORTED.values()) == len(CATALOG.registrations())


def test_px4_answers_follow_the_registry():
    """Every PX4 unit the catalog simulates maps each registered type; every other PX4 unit is UNSUPPORTED."""
    for unit_id in Px4FailureUnit:
        unit = CATALOG.px4_unit(int(unit_id))
        for type_id, type_name in enumerate(("ok", "off", "stuck", "garbage", "wrong", "slow", "delayed",
                                             "intermittent")):
            result = from_px4(int(unit_id), type_id, 0, 1.0)
            if unit is not None and CATALOG.lookup(unit.name, type_name) is not None:
                assert isinstance(result, FaultSpec) and (result.unit, result.type) == (unit.name, type_name)
            else:
                assert isinstance(result, Px4Unsupported)
                assert "not simulated" in result.reason or "is unsupported" in result.reason


def test_a_registry_refuses_a_class_on_a_unit_it_cannot_serve():
    """A frame effect on the rate groups, or a second class for one pair, is refused at registration."""
    from simhost.faults import Off, Stuck

    with pytest.raises(ValueError, match="produces no sensor frames"):
        CATALOG.register(Off, "task")
    with pytest.raises(ValueError, match="served twice"):
        CATALOG.register(Stuck, "gps")
    assert CATALOG.lookup("task", "off") is None


def test_apply_carries_out_plant_and_task_faults_on_the_target():
    """apply() = plant_faults, task_faults, filter, acting on a FaultTarget."""
    class Target:
        def __init__(self) -> None:
            self.calls: list[tuple] = []

        def lose_battery_capacity(self, instance: int, fraction: float) -> None:
            self.calls.append(("capacity", instance, fraction))

        def hang_rate_group(self, rate_hz: int, hung: bool) -> None:
            self.calls.append(("hang", rate_hz, hung))

    target = Target()
    inj = FaultInjector(0, [parse_fault(s) for s in ("battery:wrong:1@0.5", "task:hang:10@0.2+0.3", "gps:off@0")], 1)
    delivered = [inj.apply(k * DT_S, frames_at(k), target) for k in range(100)]
    assert target.calls == [("hang", 10, True), ("capacity", 1, 0.8), ("hang", 10, False)]
    assert all(fix.t_s < 0.0 for f in delivered for fix in f.gps)      # only the fix valid before the start
    assert all(len(f.imu) == 2 for f in delivered)
    assert math.isclose(inj.log[0].t_s, 0.0)
