"""Over the CAN ICD the shipped scenarios fly exactly the bus summaries stored under tests/golden/, and one
flight-software process per vehicle flies the same bytes in the same order, so the same summaries."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "golden"))
import golden  # noqa: E402

# Both transports must give a bus file. The swarm at seed 1 (the longest flight of the suite) and the 6-DOF quad
# are flown only across processes, the swarm at seed 7 only in one process; the short mission_single cases both ways.
ONLY_ACROSS_PROCESSES = ["debris3d_seed1_bus", "mission_6dof_seed1_bus"]
ACROSS_PROCESSES = ONLY_ACROSS_PROCESSES + ["mission_single_seed7_bus", "mission_single_seed1_task_hang_bus"]
BUS = [name for name, case in golden.CASES.items() if case.transport == "bus" and name not in ONLY_ACROSS_PROCESSES]


@pytest.mark.parametrize("name", BUS)
def test_virtual_bus_flight_equals_its_golden_summary(name):
    """--bus virtual: every sensor frame, SYNC, actuator command and ACK through the ICD, as stored."""
    case = golden.CASES[name]
    assert golden.fly(case) == golden.stored(case)


@pytest.mark.parametrize("name", ACROSS_PROCESSES)
def test_fsw_process_flight_equals_the_bus_golden_summary(name):
    """--fsw-process (python -m fsw per vehicle over a socketcand hub) gives the --bus virtual summary: for
    debris3d's seven processes every frame, SYNC and ACK, the radio and the operator's commands cross in the
    same order as in one process; the rate-group hang crosses the rig link and lands on the same tick."""
    case = golden.CASES[name]
    assert golden.fly(case, fsw_process=True) == golden.stored(case)
