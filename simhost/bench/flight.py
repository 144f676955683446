"""One benchmark flight in a process of its own, so that every run starts alike (imports, caches, the
allocator) and its peak memory is its own: ``python -m simhost.bench.flight CONFIG MODE`` prints one JSON
line.

MODE ``timed``: the configuration flown once, uninstrumented: ``sim_s``, ``wall_s`` (from the first tick
to the record complete, sinks' end included; process start-up and the flight software's launch are not
flight time) and ``max_rss_mb``. ``breakdown``: flown once with :mod:`simhost.bench.stopwatch` around its
parts, the same fields and ``breakdown``. ``memory``: the memory configuration (see
:mod:`simhost.bench.configs`): timed, with its peak RSS the figure.
"""
from __future__ import annotations

import dataclasses
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

from simhost.bench.configs import CONFIGS, MEMORY, FlightConfig
from simhost.bench.stopwatch import breakdown, instrument
from simhost.fleet import MavlinkOptions
from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.base import SinkSet

MAVLINK_PORT_BASE = 24540        # away from the ports a ground station or fsil serve may hold (14540...)


def _runner(config: FlightConfig) -> LockstepRunner:
    scenario = load_scenario(config.scenario)
    if config.duration_s is not None:
        scenario = dataclasses.replace(scenario, duration_s=config.duration_s)
    mavlink = (MavlinkOptions(scenario.origin_lla, MAVLINK_PORT_BASE, MAVLINK_PORT_BASE + 40)
               if config.mavlink else None)
    runner = LockstepRunner(scenario, bus="virtual" if config.transport == "virtual" else "direct",
                            fsw_process=config.transport == "process", mavlink=mavlink)
    if config.duration_s is not None:
        runner.end_conditions = False            # the whole duration, landed or not
    return runner


def fly(config: FlightConfig, instrumented: bool) -> dict:
    """One flight of ``config`` (see the module docstring)."""
    with tempfile.TemporaryDirectory(prefix="fsil-bench-") as tmp:
        sinks = SinkSet([])
        if config.recording:
            from simhost.sinks.rerun_sink import RerunSink
            sinks = SinkSet([RerunSink(Path(tmp) / "run.rrd")])
        runner = _runner(config)
        reports: list = []
        finish = runner.fleet.finish

        def finish_and_keep() -> list:              # the rate-group reports, kept for the breakdown
            reports.extend(finish())
            return reports

        runner.fleet.finish = finish_and_keep
        watch = instrument(runner, sinks) if instrumented else None
        started = time.perf_counter()
        record = runner.run(sinks=sinks)
        sinks.end(record)
        wall_s = time.perf_counter() - started
    out = {"name": config.name, "sim_s": record.sim_time_s, "wall_s": wall_s, "ticks": record.n,
           "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    if watch is not None:
        out["breakdown"] = breakdown(watch, wall_s, record.n, reports, config.transport != "process").to_dict()
    return out


def floor_or_peer(name: str, mode: str, sim_s: float) -> dict:
    """The floor of configuration ``name`` (mode ``kernel``) or the peer (``rotorpy``), flown ``sim_s`` s."""
    if mode == "kernel":
        from simhost.bench.kernel import fly_kernel
        config = {c.name: c for c in CONFIGS}[name]
        result = fly_kernel(load_scenario(config.scenario), sim_s)
        return {"name": result.name, "sim_s": result.sim_s, "wall_s": result.wall_s,
                "waypoints_reached": result.waypoints_reached}
    from simhost.bench.peers import fly_rotorpy
    peer = fly_rotorpy(sim_s)
    if isinstance(peer, str):
        return {"name": "rotorpy", "missing": peer}
    return {"name": peer.name, "sim_s": peer.sim_s, "wall_s": peer.wall_s}


USAGE = ("usage: python -m simhost.bench.flight CONFIG {timed,breakdown} | CONFIG kernel [SIM_S] | "
         "rotorpy peer [SIM_S]")


def main(argv: list[str] | None = None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    configs = {c.name: c for c in CONFIGS + (MEMORY,)}
    if len(args) < 2:
        print(USAGE, file=sys.stderr)
        return 2
    name, mode = args[:2]
    if mode in ("kernel", "peer") and (name in configs or name == "rotorpy"):
        print(json.dumps(floor_or_peer(name, mode, float(args[2]) if len(args) > 2 else 30.0)))
        return 0
    if name not in configs or mode not in ("timed", "breakdown"):
        print(f"{USAGE}\nCONFIG: {', '.join(configs)}", file=sys.stderr)
        return 2
    print(json.dumps(fly(configs[name], mode == "breakdown")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
