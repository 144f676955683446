"""Over the CAN ICD the shipped scenarios fly exactly the bus summaries stored under tests/golden/, and one
flight-software process per vehicle flies the same bytes in the same order, so the same summaries."""
import dataclasses
import sys
from pathlib import Path

import pytest

from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.summary import build_summary, without_wall_clock

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "golden"))
import golden  # noqa: E402

# Both transports must give a bus file. The swarm at seed 1 (the longest flight of the suite) is flown only across
# processes, the swarm at seed 7 only in one process; the 6-DOF quad and mission_single both ways.
# make test (its 10 minutes) flies one process per vehicle for the hung rate group here, for mission_single at seed 1
# over a rig's own socketcand server (hil_tests/test_bus_lockstep.py) and for the swarm's first SWARM_CUT_S (against
# the same cut flight over the virtual bus, to the bit), and every other case over the virtual bus; the campaign
# tier flies the rest across processes and the two whole swarm flights (seven buses; seven processes, over a minute
# on two cores). The in-memory swarm flies against its golden summary in tests/test_golden_memory.py.
ONLY_ACROSS_PROCESSES = ["debris3d_seed1_bus"]
ACROSS_PROCESSES = [pytest.param(name, marks=pytest.mark.campaign)
                    for name in ("debris3d_seed1_bus", "mission_6dof_seed1_bus", "mission_single_seed7_bus")]
ACROSS_PROCESSES.append("mission_single_seed1_task_hang_bus")
CAMPAIGN_TIER = {"debris3d_seed7_bus"}
SWARM_CUT_S = 10.0
BUS = [pytest.param(name, marks=pytest.mark.campaign) if name in CAMPAIGN_TIER else name
       for name, case in golden.CASES.items() if case.transport == "bus" and name not in ONLY_ACROSS_PROCESSES]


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


def _swarm_flight(**transport) -> dict:
    scenario = dataclasses.replace(load_scenario(golden.ROOT / "scenarios" / "debris3d.toml"), duration_s=SWARM_CUT_S)
    return without_wall_clock(build_summary(LockstepRunner(scenario, seed=1, **transport).run()))


def test_the_swarm_across_processes_flies_its_virtual_bus_flight_to_the_bit():
    """debris3d at seed 1, its first 10 s (the take-off and the climb, the wedge forming on the radio),
    with seven flight-software processes over the socketcand hub gives the --bus virtual flight's summary: the
    radio between processes, the seven buses and the operator's commands cross in the same order as in one
    process. (The whole flight against its golden summary: the campaign tier.)"""
    across = _swarm_flight(fsw_process=True)
    assert across["sim_time_s"] >= SWARM_CUT_S - 0.01 and len(across["vehicles"]) == 7
    assert across == _swarm_flight(bus="virtual")
