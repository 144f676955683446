"""Benchmark: the campaign pool, 1 worker against 2, side by side (printed, never asserted); see
:mod:`simhost.bench.campaign`. ``fsil bench`` flies it too, among its targets; this runs it alone.

    .venv/bin/python tools/bench_campaign.py [--runs 40] [--duration 15] [--repeat 3]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from simhost.bench.campaign import pool_throughput

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--duration", type=float, default=15.0, help="simulated s per run")
    ap.add_argument("--repeat", type=int, default=3, help="pairs (1 worker, then 2) flown; the median ratio printed")
    args = ap.parse_args()
    result = pool_throughput(ROOT / "scenarios" / "mission_single.toml", args.runs, args.duration, args.repeat,
                             say=lambda line: print(line, flush=True))
    ratios = result.ratios
    print(f"2 workers / 1 worker: median {1 / result.throughput:.2f}x of {len(ratios)} pairs "
          f"({', '.join(f'{r:.2f}' for r in ratios)}; target <= 0.60x): throughput {result.throughput:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
