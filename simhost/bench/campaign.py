"""The campaign pool's throughput: one campaign flown on the local pool with 1 worker, then with 2, in turn,
``pairs`` times; each pair's ratio of wall times (2 workers over 1), and their median. The target (issue 11)
was at most 0.6x of the wall time; issue 13 states it as throughput: at least 1.8x (1 / 0.56).

The campaign: mission_single cut to ``duration_s`` simulated s, ``runs`` seeds (wind and noise by seed),
nominal, so each run is about a second of CPU. Each configuration writes its own results file in a temporary
directory. On a shared machine one pair's ratio moves by about ±0.1: the two of a pair are flown back to
back so that a machine that drifts in speed moves both.
"""
from __future__ import annotations

import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from simhost.campaign.engine import Options, run_campaign
from simhost.campaign.executors import LocalPool
from simhost.campaign.loader import load_campaign


@dataclass(frozen=True)
class PoolResult:
    runs: int
    walls_s: tuple[tuple[float, float], ...]       # per pair: (1 worker, 2 workers)

    @property
    def ratios(self) -> list[float]:
        """Per pair: 2 workers' wall time over 1 worker's."""
        return [two / one for one, two in self.walls_s]

    @property
    def throughput(self) -> float:
        """The median pair's throughput with 2 workers against 1 (1 / the median ratio)."""
        return 1.0 / statistics.median(self.ratios)


def pool_throughput(scenario: Path, runs: int = 40, duration_s: float = 15.0, pairs: int = 3,
                    say: Callable[[str], None] = print) -> PoolResult:
    """See the module docstring."""
    walls = []
    with tempfile.TemporaryDirectory(prefix="fsil-bench-campaign-") as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(f'[campaign]\nname = "bench"\nduration_s = {duration_s}\n'
                        f'[matrix]\nscenarios = ["{scenario.resolve()}"]\n'
                        f'seeds = {{first = 1, count = {runs}}}\n[nominal]\n', encoding="utf-8")
        campaign = load_campaign(path)
        for pair in range(pairs):
            wall = {}
            for workers in (1, 2):
                t0 = time.perf_counter()
                result = run_campaign(campaign, LocalPool(workers), Options(db=Path(tmp) / f"p{pair}w{workers}.sqlite"))
                wall[workers] = time.perf_counter() - t0
                say(f"campaign pair {pair + 1}, {workers} worker(s): {len(result.rows)} runs in {wall[workers]:6.1f} s "
                    f"wall ({result.counts['PASS']} PASS)")
            walls.append((wall[1], wall[2]))
    return PoolResult(runs, tuple(walls))
