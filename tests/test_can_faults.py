"""The CAN bus faults (simhost.faults.can): each effect on the frames, deterministic for a seed; the refusal
on the direct, in-memory transport; what the decoder makes of corrupted frames; short flights over
--bus virtual and one over --fsw-process, against the expected outcome."""
from __future__ import annotations

import dataclasses

import pytest

from fsw.icd.busload import bus_bits_per_frame
from fsw.icd.codec import Decoder, IcdCodec, IcdError
from fsw.interface import BaroSample, GpsFix, ImuSample
from simhost.case import Case
from simhost.cli import main
from simhost.faults import CATALOG, FaultInjector, FaultSpecError, parse_fault, to_px4
from simhost.faults.can import BUS_BITS_PER_TICK, FC_TO_SIM, QUEUE_LIMIT_FRAMES, SIM_TO_FC
from simhost.faults.expectations import expected_outcome
from simhost.metrics import fault_responses
from simhost.runner import LockstepRunner, fly_case
from simhost.scenario import load_scenario
from simhost.testing.flight import Flight

SINGLE = "scenarios/mission_single.toml"
CODEC = IcdCodec()


def tick_frames(k: int) -> list:
    """The sensor frames of tick k as the simulator encodes them: an IMU sample (3 frames), a baro sample
    and, every 10th tick, a GPS fix (4 frames)."""
    t = k * 0.01
    frames = CODEC.encode(ImuSample(1, t, k, (0.1, -0.2, 9.8), (0.01, 0.02, -0.03))) + \
        CODEC.encode(BaroSample(1, t, k, 8.0 + 0.001 * k))
    if k % 10 == 0:
        frames += CODEC.encode(GpsFix(1, t, k // 10, (1.0, 2.0, 8.0), (0.5, 0.0, 0.1), 3, 12, 0.7, 1.2, 0.2))
    return frames


def through(spec_texts: list[str], ticks: range, direction: int = SIM_TO_FC, seed: int = 1) -> dict[int, list]:
    """What crosses the bus each tick for the given faults (tick -> frames)."""
    inj = FaultInjector(0, [parse_fault(s) for s in spec_texts], seed=seed)
    return {k: inj.can_frames(k, direction, tick_frames(k)) for k in ticks}


def as_bytes(out: dict[int, list]) -> list:
    return [(k, m.arbitration_id, bytes(m.data)) for k, frames in out.items() for m in frames]


def test_bus_off_stops_every_frame_in_its_window_and_direction():
    """can:off:1@1+1 (ticks 100..199): no sensor frame crosses then, all do before and after; the other
    direction (FC -> simulator) is untouched."""
    out = through(["can:off:1@1+1"], range(90, 210))
    assert all(out[k] == [] for k in range(100, 200))
    assert all(len(out[k]) == len(tick_frames(k)) for k in [*range(90, 100), *range(200, 210)])
    back = through(["can:off:1@1+1"], range(100, 110), direction=FC_TO_SIM)
    assert all(len(back[k]) == len(tick_frames(k)) for k in back)


def test_drop_loses_its_fraction_of_frames_deterministically():
    """can:drop@0 (20 %): of 3 400 frames between 0.17 and 0.23 are lost; the same seed loses the same
    frames, another seed others."""
    ticks = range(0, 1000)
    sent = sum(len(tick_frames(k)) for k in ticks)
    out = through(["can:drop@0"], ticks)
    kept = sum(len(v) for v in out.values())
    assert 0.17 < 1 - kept / sent < 0.23
    assert as_bytes(out) == as_bytes(through(["can:drop@0"], ticks))
    assert as_bytes(out) != as_bytes(through(["can:drop@0"], ticks, seed=2))


def test_corruption_flips_one_payload_bit_per_hit_frame():
    """can:garbage@0 with magnitude 1 (every frame): each frame crosses with exactly one data bit inverted,
    id and length kept; the pattern repeats for the seed."""
    spec = dataclasses.replace(parse_fault("can:garbage@0"), magnitude=1.0)
    inj = FaultInjector(0, [spec], seed=1)
    for k in range(50):
        sent = tick_frames(k)
        got = inj.can_frames(k, SIM_TO_FC, sent)
        for a, b in zip(sent, got):
            diff = int.from_bytes(a.data, "little") ^ int.from_bytes(b.data, "little")
            assert a.arbitration_id == b.arbitration_id and len(a.data) == len(b.data)
            assert bin(diff).count("1") == 1


def test_corrupted_frames_never_decode_into_a_wrong_sample():
    """The sensor samples' end-to-end CRC (fsw.icd.codec): over 2 000 ticks with 10 % of the frames hit by a flipped
    bit, every sample that still decodes is one that was sent, value for value, and each hit costs at most its
    sample (before the CRC, 93 % of the hit frames decoded into a wrong value)."""
    clean, dirty = Decoder(), Decoder()
    inj = FaultInjector(0, [parse_fault("can:garbage@0")], seed=1)
    hit = total = 0
    sent_samples, got_samples = [], []
    for k in range(2000):
        sent = tick_frames(k)
        for a, b in zip(sent, inj.can_frames(k, SIM_TO_FC, sent)):
            total += 1
            hit += bytes(a.data) != bytes(b.data)
            value = clean.decode(a).value
            if value is not None:
                sent_samples.append(repr(value))
            try:
                value = dirty.decode(b).value
            except IcdError:
                continue
            if value is not None:
                got_samples.append(repr(value))
    assert 0.08 < hit / total < 0.12
    assert set(got_samples) <= set(sent_samples)
    assert 0 < len(sent_samples) - len(got_samples) <= hit


def test_delay_holds_frames_n_ticks_without_reordering():
    """can:delayed:1@1+0.5 (10 ticks): a frame sent at tick k in [100, 150) crosses at k + 10; after the end,
    newer frames queue behind the held ones (those of ticks 150..158 cross with the last held, at 159), so
    every frame crosses exactly once and in order."""
    out = through(["can:delayed:1@1+0.5"], range(90, 200))
    assert all(out[k] == [] for k in range(100, 110))
    assert [bytes(m.data) for m in out[110]] == [bytes(m.data) for m in tick_frames(100)]
    sent = [bytes(m.data) for k in range(90, 200) for m in tick_frames(k)]
    got = [bytes(m.data) for k in range(90, 200) for m in out[k]]
    assert got == sent
    tail = [bytes(m.data) for m in tick_frames(158) + tick_frames(159)]
    assert [bytes(m.data) for m in out[159]][-len(tail):] == tail


def test_babble_starves_the_bus_then_drains_at_its_rate():
    """can:babble@1+1 (the whole bus): nothing crosses in [1, 2) s; the queue keeps its 64 frames and
    loses the rest; after the end it drains at most 10 000 bit times a tick, in order."""
    inj = FaultInjector(0, [parse_fault("can:babble@1+1")], seed=1)
    out = {k: inj.can_frames(k, SIM_TO_FC, tick_frames(k)) for k in range(100, 210)}
    assert all(out[k] == [] for k in range(100, 200))
    (babbler,) = inj.can_effects
    assert babbler.overflowed == sum(len(tick_frames(k)) for k in range(100, 200)) - QUEUE_LIMIT_FRAMES
    assert sum(bus_bits_per_frame(len(m.data)) for m in out[200]) <= BUS_BITS_PER_TICK
    # the 64 queued (the oldest: tick 100's first) and tick 200's own fit in one tick's 10 000 bit times
    assert len(out[200]) == QUEUE_LIMIT_FRAMES + len(tick_frames(200))
    assert [bytes(m.data) for m in out[200][:len(tick_frames(100))]] == [bytes(m.data) for m in tick_frames(100)]


def test_half_a_bus_babbler_leaves_half_the_bit_times():
    """can:babble@0 at magnitude 0.5: each tick carries at most 5 000 bit times of the vehicle's frames."""
    spec = dataclasses.replace(parse_fault("can:babble@0"), magnitude=0.5)
    inj = FaultInjector(0, [spec], seed=1)
    for k in range(0, 30):
        frames = tick_frames(k) * 6            # a heavier bus than the vehicle's, so the share binds
        sent = inj.can_frames(k, SIM_TO_FC, frames)
        assert sum(bus_bits_per_frame(len(m.data)) for m in sent) <= BUS_BITS_PER_TICK // 2


def test_ok_clears_a_can_fault():
    """can:off@1 then can:ok@1.5: frames cross again from tick 150."""
    out = through(["can:off@1", "can:ok@1.5"], range(140, 160))
    assert [bool(out[k]) for k in (140, 149, 150, 159)] == [False, False, True, True]


def test_can_faults_are_refused_without_a_bus():
    """On --bus direct: the CLI exits 2 naming the reason; a scenario's [[faults]] entry and an injection
    into a running in-memory flight are refused; the direction and the babbler's instance are checked;
    PX4 has no FAILURE_UNIT for a CAN bus, so INJECT_FAILURE cannot name one."""
    assert main(["run", SINGLE, "--fault", "can:off@30", "--quiet"]) == 2
    scenario = load_scenario(SINGLE)
    with pytest.raises(FaultSpecError, match="--bus virtual or --fsw-process"):
        LockstepRunner(dataclasses.replace(scenario, faults=(parse_fault("can:drop@5"),)))
    with Flight(SINGLE) as flight, pytest.raises(FaultSpecError, match="no bus"):
        flight.inject("can:off")
    with pytest.raises(FaultSpecError, match="not a direction"):
        parse_fault("can:off:3@1")
    with pytest.raises(FaultSpecError, match="whole bus"):
        parse_fault("can:babble:2@1")
    assert CATALOG.unit("can").px4_unit is None and to_px4(parse_fault("can:off@1")) is None


def test_bus_off_flight_over_the_virtual_bus_ends_as_expected():
    """mission_single --bus virtual, can:off@25 (both directions): every sensor falls silent at once, which the
    heartbeat monitor holds their timeouts through until FD_CM_TOUT (0.3 s), then raises HB_ALL_SILENT and the
    policy's emergency starts; SYNC and ACK still cross (the run completes its ticks); the ESCs, fed no fresh
    ACT_CMD, cut 0.5 s after the last one."""
    case = Case.of(SINGLE, faults=["can:off@25"], duration_s=27.0)
    expected = expected_outcome(case.extra_faults[0], case)
    record = fly_case(case, bus="virtual")
    (row,) = fault_responses(record)
    assert record.sim_time_s == pytest.approx(27.0)
    assert row["detected_by"]["detector"] == expected["detector"] == "heartbeat"
    assert row["detected_by"]["fault_id"] in expected["fault_ids"]
    assert row["latency_s"] <= expected["latency_max_s"]
    assert row["detected_by"]["fault_id"] == "HB_ALL_SILENT" and 0.28 <= row["latency_s"] <= 0.31
    assert row["recovery"][:1] == expected["recovery"] == ["emergency"]
    (cut,) = record.events_of("esc_timeout", "world", 0)
    assert cut.t_s == pytest.approx(25.49)


def test_drop_flight_is_the_same_twice_and_over_fsw_process():
    """can:drop@20+2 over --bus virtual twice and once over --fsw-process (the lockstep across processes):
    frames are lost, yet no tick waits for one (SYNC and ACK are exempt), the heartbeat catches the lost frames
    as expected, and the three records agree event for event and position for position."""
    case = Case.of(SINGLE, faults=["can:drop@20+2"], duration_s=22.5)

    def fly(fsw_process: bool):
        runner = LockstepRunner(case.scenario, seed=case.seed, extra_faults=case.extra_faults,
                                bus="virtual", fsw_process=fsw_process)
        record = runner.run()
        return record, [(e.t_s, e.kind, e.detail) for e in record.events], record["pos_m"].tobytes()

    first, second, process = fly(False), fly(False), fly(True)
    assert first[1:] == second[1:] == process[1:]
    assert first[0].sim_time_s == pytest.approx(22.5)
    (row,) = fault_responses(first[0])
    assert row["detected_by"]["detector"] == expected_outcome(case.extra_faults[0], case)["detector"] == "heartbeat"
