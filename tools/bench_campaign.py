"""Benchmark: one 40-run campaign on the local pool with 1 worker, then with 2, side by side (printed,
never asserted). The target of issue 11: two workers take at most 0.6x the wall time of one. The two are
flown in turn, --repeat pairs (default 3), and the median of the pairs' ratios printed: on a shared machine
one pair's ratio moves by ±0.1.

The campaign: mission_single cut to 15 simulated s, 40 seeds (wind and noise by seed), nominal, so each
run is about a second of CPU. Each configuration writes its own results file in a temporary directory.

    PYTHONPATH=. .venv/bin/python tools/bench_campaign.py [--runs 40] [--duration 15] [--repeat 3]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simhost.campaign.engine import Options, run_campaign  # noqa: E402
from simhost.campaign.executors import LocalPool  # noqa: E402
from simhost.campaign.loader import load_campaign  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--duration", type=float, default=15.0, help="simulated s per run")
    ap.add_argument("--repeat", type=int, default=3, help="pairs (1 worker, then 2) flown; the median ratio printed")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="fsil-bench-campaign-") as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(f'[campaign]\nname = "bench"\nduration_s = {args.duration}\n'
                        f'[matrix]\nscenarios = ["{ROOT / "scenarios" / "mission_single.toml"}"]\n'
                        f'seeds = {{first = 1, count = {args.runs}}}\n[nominal]\n', encoding="utf-8")
        campaign = load_campaign(path)
        ratios = []
        for pair in range(args.repeat):
            walls = {}
            for workers in (1, 2):      # alternated, so a machine that drifts in speed moves both of a pair
                t0 = time.perf_counter()
                result = run_campaign(campaign, LocalPool(workers),
                                      Options(db=Path(tmp) / f"p{pair}w{workers}.sqlite"))
                walls[workers] = time.perf_counter() - t0
                print(f"pair {pair + 1}, {workers} worker(s): {len(result.rows)} runs in {walls[workers]:6.1f} s "
                      f"wall ({result.counts['PASS']} PASS)", flush=True)
            ratios.append(walls[2] / walls[1])
    print(f"2 workers / 1 worker: median {statistics.median(ratios):.2f}x of {len(ratios)} pairs "
          f"({', '.join(f'{r:.2f}' for r in ratios)}; target <= 0.60x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
