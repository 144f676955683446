"""The ESC failsafe (simhost.dynamics.esc) and the freshness sequence that feeds it (fsw Actuate, the CAN ICD)."""
import numpy as np
import pytest

from fsw.icd.codec import IcdCodec
from fsw.interface import ActuatorCmd, FswInputs
from fsw.params import ParamStore
from fsw.topology import FlightSoftware
from simhost.dynamics.esc import ESC_TIMEOUT_S, Esc
from simhost.freerun import GENERAL_PURPOSE_HOST_PARAMS
from simhost.loop.world import vehicle_configs
from simhost.scenario import load_scenario

HOVER = np.array([0.0, 0.0, 14.7])
TIMEOUT_TICKS = int(round(ESC_TIMEOUT_S / 0.01))


def fly_fresh(esc: Esc, ticks: range, command=HOVER) -> list[np.ndarray]:
    return [esc.update(k, k + 1, command).command for k in ticks]


def test_fresh_set_points_pass_through():
    """A set-point whose sequence advances every tick is flown as it is, and never cut."""
    esc = Esc()
    outputs = fly_fresh(esc, range(200))
    assert all(np.array_equal(o, HOVER) for o in outputs) and not esc.cut


def test_stale_set_point_is_held_within_the_timeout_and_cut_beyond_it():
    """The last fresh set-point at tick 9 (seq 10): held through tick 9 + 49, cut to zero at tick 9 + 50
    (ESC_TIMEOUT_S = 0.5 s after it), cut_now on that tick only, and cut from then on."""
    esc = Esc()
    fly_fresh(esc, range(10))
    held = [esc.update(k, 10, HOVER) for k in range(10, 9 + TIMEOUT_TICKS)]
    assert all(np.array_equal(o.command, HOVER) and not o.cut_now for o in held)
    cut = esc.update(9 + TIMEOUT_TICKS, 10, HOVER)
    assert cut.cut_now and np.array_equal(cut.command, np.zeros(3)) and esc.last_fresh_tick == 9
    after = esc.update(10 + TIMEOUT_TICKS, 10, HOVER)
    assert not after.cut_now and np.array_equal(after.command, np.zeros(3))


def test_after_a_cut_only_a_fresh_zero_set_point_re_arms():
    """As a real ESC after signal loss: a fresh non-zero set-point stays cut; a fresh zero one
    (the arming throttle) re-arms, and the set-points after it fly."""
    esc = Esc()
    fly_fresh(esc, range(3))
    for k in range(3, 3 + TIMEOUT_TICKS + 1):
        esc.update(k, 3, HOVER)
    assert esc.cut
    k = 4 + TIMEOUT_TICKS
    assert np.array_equal(esc.update(k, 100, HOVER).command, np.zeros(3)) and esc.cut
    assert np.array_equal(esc.update(k + 1, 101, np.zeros(3)).command, np.zeros(3)) and not esc.cut
    assert np.array_equal(esc.update(k + 2, 102, HOVER).command, HOVER)


def test_no_set_point_yet_is_not_a_timeout():
    """Before the first set-point (seq None: a free-running flight computer booting) the ESC is not
    armed: it passes the zero held and never times out."""
    esc = Esc()
    outs = [esc.update(k, None, np.zeros(3)) for k in range(5 * TIMEOUT_TICKS)]
    assert not any(o.cut_now for o in outs) and not esc.cut


def test_wire_counter_wrap_is_still_fresh():
    """Over CAN the sequence is the 4-bit counter: 15 -> 0 is an advance, not a repeat."""
    esc = Esc()
    outs = [esc.update(k, k % 16, HOVER) for k in range(10 * TIMEOUT_TICKS)]
    assert not esc.cut and all(np.array_equal(o.command, HOVER) for o in outs)


def test_timeout_exceeds_the_free_running_host_allowances():
    """Free-running flights ride out host freezes of up to the 0.3 s allowances, with the command held:
    the ESC must not cut them."""
    allowances_s = [v for k, v in GENERAL_PURPOSE_HOST_PARAMS.items() if k != "FD_WDG_MISSES"]
    assert ESC_TIMEOUT_S > max(allowances_s) and ESC_TIMEOUT_S > GENERAL_PURPOSE_HOST_PARAMS["FD_WDG_MISSES"] * 0.01


@pytest.mark.parametrize("mode", ["thrust", "velocity"])
def test_act_cmd_counter_is_the_freshness_sequence(mode):
    """ACT_CMD's counter is ActuatorCmd.seq modulo 16, decoded back as seq: a re-sent stale command
    repeats its counter (the encoder adds no rolling count of its own)."""
    codec = IcdCodec()
    decoder = codec.decoder()
    cmd = ActuatorCmd(mode, np.array([1.0, -2.0, 3.0]), 37)
    decoded = [decoder.decode(codec.encode_actuator(cmd)[0]) for _ in range(3)]
    assert [d.counter for d in decoded] == [37 % 16] * 3
    assert all(d.value.seq == 37 % 16 and d.value.mode == mode for d in decoded)
    assert decoder.decode(codec.encode_actuator(ActuatorCmd(mode, np.zeros(3), 38))[0]).value.seq == 38 % 16


def test_actuate_advances_the_sequence_once_per_run_and_not_when_hung():
    """The flight software's actuator output advances its seq by one per 100 Hz tick; with rg_100hz hung
    the output it keeps returning is the stale command, its seq frozen."""
    sc = load_scenario("scenarios/mission_single.toml")
    sw = FlightSoftware(vehicle_configs(sc)[0], ParamStore(sc.params))
    seqs = [sw.tick(FswInputs(k / 100)).actuator.seq for k in range(5)]
    sw.hang_rate_group(100, True)
    hung = [sw.tick(FswInputs(k / 100)).actuator.seq for k in range(5, 10)]
    assert seqs == [1, 2, 3, 4, 5] and hung == [5] * 5
