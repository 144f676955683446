"""The shipped scenarios fly, in memory, exactly the summaries stored under tests/golden/ (bit for bit, less
the wall-clock fields). A change that moves a figure regenerates them (``make golden``) in the same commit."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
import golden  # noqa: E402

# debris3d at seed 1 is the flagship flight that hil_tests/test_flagship.py flies for its other tests: it is
# compared with its golden file there, not flown twice.
CHECKED_ELSEWHERE = {"debris3d_seed1_memory": "hil_tests/test_flagship.py::test_debris3d_flies_its_golden_summary"}
MEMORY = [name for name, case in golden.CASES.items() if case.transport == "memory" and name not in CHECKED_ELSEWHERE]


@pytest.mark.parametrize("name", MEMORY)
def test_in_memory_flight_equals_its_golden_summary(name):
    """Lockstep in memory is deterministic and unchanged: the same scenario and seed give the stored summary."""
    case = golden.CASES[name]
    assert golden.fly(case) == golden.stored(case)
