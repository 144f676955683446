"""Over the CAN ICD the shipped scenarios fly exactly the bus summaries stored under tests/golden/, and one
flight-software process per vehicle flies the same bytes in the same order, so the same summaries."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "golden"))
import golden  # noqa: E402

BUS = [name for name, case in golden.CASES.items() if case.transport == "bus"]


@pytest.mark.parametrize("name", BUS)
def test_virtual_bus_flight_equals_its_golden_summary(name):
    """--bus virtual: every sensor frame, SYNC, actuator command and ACK through the ICD, as stored."""
    case = golden.CASES[name]
    assert golden.fly(case) == golden.stored(case)


@pytest.mark.parametrize("name", ["mission_single_seed7_bus", "mission_single_seed1_task_hang_bus"])
def test_fsw_process_flight_equals_the_bus_golden_summary(name):
    """--fsw-process (python -m fsw per vehicle over a socketcand hub) gives the --bus virtual summary; the
    rate-group hang crosses the rig link and lands on the same tick."""
    case = golden.CASES[name]
    assert golden.fly(case, fsw_process=True) == golden.stored(case)
