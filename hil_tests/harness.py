"""The hil harness, as this repository's tests import it (``from harness import Flight``).

:class:`Flight` and :func:`summary_without_wall_clock` live in :mod:`simhost.testing` (installed with
fsil, for users' own suites through its pytest plugin); this module re-exports them and adds what
only this repository has: its golden summaries.

    flight = Flight("scenarios/mission_single.toml", faults=["gps:off:0@20"])
    t = flight.await_state("SAFE_MODE", within_s=25)
    summary = flight.fly_to_end()
"""
from __future__ import annotations

import json
from pathlib import Path

from simhost.testing import Flight, summary_without_wall_clock

__all__ = ["GOLDEN_DIR", "Flight", "golden_summary", "summary_without_wall_clock"]

GOLDEN_DIR = Path(__file__).resolve().parent.parent / "tests" / "golden"


def golden_summary(case: str) -> dict:
    """The stored golden summary ``tests/golden/<case>.json`` (already without its wall-clock fields).
    ``tests/test_golden_memory.py`` and ``hil_tests/test_golden_bus.py`` prove that the code flies it, so
    a test that needs that flight compares with the file instead of flying it again."""
    return json.loads((GOLDEN_DIR / f"{case}.json").read_text())
