"""The shipped scenarios fly, in memory, exactly the summaries stored under tests/golden/ (bit for bit, less
the wall-clock fields). A change that moves a figure regenerates them (``make golden``) in the same commit."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
import golden  # noqa: E402

MEMORY = [name for name, case in golden.CASES.items() if case.transport == "memory"]


@pytest.mark.parametrize("name", MEMORY)
def test_in_memory_flight_equals_its_golden_summary(name):
    """Lockstep in memory is deterministic and unchanged: the same scenario and seed give the stored summary."""
    case = golden.CASES[name]
    assert golden.fly(case) == golden.stored(case)
