"""Real-time factors of the shipped scenarios and of the three ways to reach the flight software,
measured side by side in one run.

    .venv/bin/python tools/bench.py [--repeat N]

Prints, per scenario and transport, the simulated seconds flown, the best wall time of N runs,
the real-time factor, and its ratio to debris3d flown in memory. Transports: ``direct`` (in
memory), ``virtual`` (the CAN lockstep over python-can virtual buses in one process) and
``process`` (one ``python -m fsw`` per vehicle over a socketcand hub on 127.0.0.1). Figures
vary ±15 % between identical runs on shared machines: compare the ratios, not the times.
"""
from __future__ import annotations

import argparse
import time

from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario

RUNS = (
    ("scenarios/debris3d.toml", "direct"), ("scenarios/mission_single.toml", "direct"),
    ("scenarios/corridor2d.toml", "direct"), ("scenarios/mission_6dof.toml", "direct"),
    ("scenarios/debris3d_6dof.toml", "direct"),
    ("scenarios/mission_single.toml", "virtual"), ("scenarios/mission_single.toml", "process"),
    ("scenarios/debris3d.toml", "virtual"), ("scenarios/debris3d.toml", "process"),
)


def best_wall(path: str, transport: str, repeat: int) -> tuple[float, float]:
    scenario = load_scenario(path)
    best, sim = float("inf"), 0.0
    for _ in range(repeat):
        runner = LockstepRunner(scenario, bus="direct" if transport == "direct" else "virtual",
                                fsw_process=transport == "process")
        start = time.perf_counter()        # process start-up (about 1 s) is not flight time
        record = runner.run()
        best = min(best, time.perf_counter() - start)
        sim = record.sim_time_s
    return sim, best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    rows = [(path, transport, *best_wall(path, transport, args.repeat)) for path, transport in RUNS]
    reference = rows[0][2] / rows[0][3]
    print(f"{'scenario':<30}{'transport':>10}{'sim s':>8}{'wall s':>9}{'x real time':>13}{'vs debris3d':>13}")
    for path, transport, sim, wall in rows:
        factor = sim / wall
        print(f"{path:<30}{transport:>10}{sim:>8.1f}{wall:>9.2f}{factor:>13.1f}{factor / reference:>13.2f}")


if __name__ == "__main__":
    main()
