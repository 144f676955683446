"""fsil bench's parts: the exclusive stopwatch, the floor, and one configuration end to end (figures printed
by ``make bench``, never asserted here: these check what the breakdown adds up to and that the floor flies)."""
from __future__ import annotations

import json

import pytest

from simhost.bench.kernel import fly_kernel
from simhost.bench.report import BenchOptions, run_bench
from simhost.bench.stopwatch import Stopwatch
from simhost.scenario import load_scenario


class _Ticking:
    """Methods that advance a scripted clock: outer() costs 1 s itself and calls inner() (2 s)."""

    def __init__(self, clock: list[float]) -> None:
        self.clock = clock

    def inner(self) -> None:
        self.clock[0] += 2.0

    def outer(self) -> None:
        self.clock[0] += 1.0
        self.inner()


def test_a_wrapped_call_is_charged_its_own_time_less_the_wrapped_calls_inside_it(monkeypatch):
    """Exclusive time: the outer component gets 1 s a call, the inner 2 s; together they are the 3 s spent."""
    clock = [0.0]
    monkeypatch.setattr("simhost.bench.stopwatch.time.perf_counter", lambda: clock[0])
    obj, watch = _Ticking(clock), Stopwatch()
    watch.wrap(obj, "inner", "inner")
    watch.wrap(obj, "outer", "outer")
    for _ in range(3):
        obj.outer()
    assert dict(watch.seconds) == {"outer": 3.0, "inner": 6.0}
    assert dict(watch.calls) == {"outer": 3, "inner": 3}


@pytest.mark.parametrize("scenario", ["mission_single", "debris3d_6dof"])
def test_the_floor_flies_the_scenarios_waypoints(scenario):
    """The bare kernel is a real flight, not an empty loop: every vehicle of the scenario reaches its first
    waypoints (the point mass's velocity law, the rigid body's attitude law and mixer) and none diverges."""
    sc = load_scenario(f"scenarios/{scenario}.toml")
    result = fly_kernel(sc, sim_s=20.0)
    assert result.sim_s == pytest.approx(20.0)
    assert result.waypoints_reached >= 2 * len(sc.vehicle_ids)


def test_one_configuration_end_to_end_its_breakdown_counts_nothing_twice(tmp_path):
    """``fsil bench --only mission_single``: the JSON has the configuration's name and real-time factor, its
    floor's share, and a breakdown that counts no time twice: every component, the flight software's tick
    outside its rate groups among them, is non-negative, and so is the rest of the loop (the wall time less
    every component; negative if a nested call were charged to both its caller and itself)."""
    result = run_bench(BenchOptions(repeat=1, only=("mission_single",), campaign=False, memory=False, peers=False),
                       say=lambda line: None)
    json.dumps(result)                                   # what --json writes
    (row,) = result["configurations"]
    assert row["name"] == "mission_single" and "realtime_factor" in row    # its value is printed, never asserted
    assert row["sim_s"] > 50.0                           # the flight to its end (58 s), not a stub
    (floor,) = result["comparisons"]["floors"]
    assert floor["configuration"] == "mission_single" and "share" in floor
    b = result["breakdown"]["mission_single"]
    parts = b["components_us_per_tick"]
    assert all(us >= 0.0 for us in parts.values()), parts
    assert parts["loop and the rest"] >= 0.0
    for name in ("plant", "sensors", "wind", "record", "fsw: rg_100hz", "fsw: rg_50hz", "fsw: rg_10hz"):
        assert parts[name] > 0.0, name
    assert {"rg_100hz/navigate", "rg_50hz/guidance"} <= set(b["rate_group_members_us_per_tick"])


def test_an_unknown_configuration_is_refused_with_the_names_it_knows():
    with pytest.raises(ValueError, match="no configuration nope .*mission_single"):
        run_bench(BenchOptions(only=("nope",)), say=lambda line: None)
