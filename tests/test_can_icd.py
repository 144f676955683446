"""The CAN ICD (fsw.icd): the DBC's layout, codec round trips, reassembly, counters, malformed frames,
the bus load and a loopback over python-can's virtual bus."""
from __future__ import annotations

import math
from pathlib import Path

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fsw.fdir.heartbeat import HeartbeatConfig, HeartbeatMonitor
from fsw.icd.busload import bus_bits_per_frame, bus_load, markdown_table, worst_case_frame_bits
from fsw.icd.codec import Ack, DecodedFrame, Icd, IcdCodec, IcdError, NodeHealth, NodeMode, NodeStatus, Sync
from fsw.interface import ActuatorCmd, BaroSample, BatterySample, EscSample, GpsFix, ImuSample, MagSample
from fsw.params import PARAM_TABLE
from simhost.sensors.baro import BaroConfig
from simhost.sensors.gps import GpsConfig
from simhost.sensors.imu import STANDARD_GRAVITY_MPS2, ImuConfig
from simhost.sensors.mag import MagConfig

ICD = Icd.load()
DOC = Path(__file__).resolve().parents[1] / "docs" / "can-icd.md"
EXAMPLES = settings(max_examples=60, deadline=None)


def sig(message: str, signal: str):
    return ICD.message(message).signals[signal]


def within(message: str, signal: str) -> st.SearchStrategy[float]:
    """Any float in the signal's declared range."""
    s = sig(message, signal)
    return st.floats(s.minimum, s.maximum, allow_nan=False)


def vec(message: str, signals: tuple[str, str, str]) -> st.SearchStrategy[tuple[float, float, float]]:
    return st.tuples(*(within(message, s) for s in signals))


def close(decoded: float, sent: float, message: str, signal: str) -> bool:
    """Equal to within half the signal's resolution (plus float rounding)."""
    return abs(decoded - sent) <= 0.5 * sig(message, signal).scale * (1 + 1e-9) + 1e-12 * abs(sent)


def decode_all(decoder, msgs: list[can.Message]) -> list[DecodedFrame]:
    return [decoder.decode(m) for m in msgs]


def fix(counter: int = 7, t_s: float = 1.0, instance: int = 1, east_m: float = 10.0) -> GpsFix:
    return GpsFix(instance, t_s, counter, (east_m, -20.0, 30.0), (1.0, -2.0, 0.5), 3, 14, 0.79, 1.3, 0.07)


def imu(counter: int = 3, t_s: float = 0.5, instance: int = 1) -> ImuSample:
    return ImuSample(instance, t_s, counter, (0.1, -0.2, STANDARD_GRAVITY_MPS2), (0.01, -0.02, 0.03))


# -- the DBC ----------------------------------------------------------------------------------


def test_dbc_is_classic_can_with_a_counter_and_cycle_time_in_every_message():
    """Every message is a classic 2.0A frame (11-bit id, ≤ 8 bytes), ids are unique, and every one is
    periodic (GenMsgCycleTime > 0) and carries a rolling counter."""
    db = ICD.db
    ids = [m.frame_id for m in db.messages]
    assert len(ids) == len(set(ids))
    for m in db.messages:
        assert m.frame_id < 0x800 and not m.is_extended_frame and m.length <= 8, m.name
        assert m.cycle_time and m.cycle_time > 0, m.name
        assert "counter" in [s.name for s in m.signals], m.name


def test_ids_give_lockstep_and_actuator_frames_priority_then_imu():
    """SYNC, the actuator command and ACK have the lowest ids, then the IMU frames, then the rest; ACT_CMD
    is below ACK so an ACK queued behind its command cannot win arbitration over it."""
    ids = {m.name: m.frame_id for m in ICD.db.messages}
    lockstep = [ids["SYNC"], ids["ACT_CMD"], ids["ACK"]]
    imu_ids = [i for n, i in ids.items() if n.startswith("IMU")]
    rest = [i for n, i in ids.items() if i not in lockstep and i not in imu_ids]
    assert ids["ACT_CMD"] < ids["ACK"]
    assert max(lockstep) < min(imu_ids) and max(imu_ids) < min(rest)


def test_heartbeat_ids_are_0x700_plus_the_node_id():
    """Each node has its own heartbeat id, 0x700 + its NodeId (a CAN id has exactly one sender)."""
    for name, node_id in ICD.node_ids.items():
        assert ICD.message(f"NODE_STATUS_{name}").frame_id == 0x700 + node_id


def test_resolutions_are_well_below_the_sensor_noise():
    """Quantisation noise (resolution/√12) is under 5 % of the simulated sensors' white noise σ for the
    IMU, and under 1 % for GPS position and baro altitude."""
    imu_cfg, gps_cfg, baro_cfg = ImuConfig(), GpsConfig(), BaroConfig()
    q = lambda message, signal: sig(message, signal).scale / math.sqrt(12.0)  # noqa: E731
    assert q("IMU1_ACCEL", "accel_x") < 0.05 * imu_cfg.accel_white_sigma_mps2
    assert q("IMU1_GYRO", "gyro_x") < 0.05 * imu_cfg.gyro_white_sigma_rps
    assert q("GPS1_POS_EN", "pos_e") < 0.01 * gps_cfg.h_white_sigma_m
    assert q("GPS1_VEL", "vel_e") < 0.05 * gps_cfg.vel_sigma_mps
    assert q("BARO1", "alt") < 0.01 * baro_cfg.white_sigma_m
    assert q("MAG1", "field_x") < 0.01 * MagConfig().white_sigma_gauss


def test_ranges_cover_the_physics():
    """Accel ±16 g, gyro ±2000 °/s, GPS position ±32 km, and thrust up to the hover thrust of the
    heaviest vehicle the parameter table allows (VEH_MASS max × g)."""
    assert sig("IMU1_ACCEL", "accel_x").maximum >= 16 * STANDARD_GRAVITY_MPS2 - 0.5 * sig("IMU1_ACCEL", "accel_x").scale
    assert sig("IMU1_GYRO", "gyro_x").maximum >= math.radians(2000.0)
    assert sig("GPS1_POS_EN", "pos_e").maximum >= 32000.0 and sig("GPS1_POS_EN", "pos_e").minimum <= -32000.0
    assert sig("ACT_CMD", "thrust_u").maximum >= PARAM_TABLE["VEH_MASS"].max * STANDARD_GRAVITY_MPS2


# -- round trips ------------------------------------------------------------------------------------

ticks = st.integers(0, 2**31)
offsets = st.integers(-2047, 2047)   # the reference (latest SYNC) may be this far from the validity tick


@EXAMPLES
@given(vec("IMU1_ACCEL", ("accel_x", "accel_y", "accel_z")), vec("IMU1_GYRO", ("gyro_x", "gyro_y", "gyro_z")),
       ticks, offsets, st.integers(0, 10**6), st.sampled_from([1, 2]))
def test_imu_round_trip(accel, gyro, tick, offset, counter, instance):
    """An IMU sample survives encode/decode to within the resolution, with its validity time and counter."""
    sample = ImuSample(instance, ICD.time_of(tick), counter, accel, gyro)
    decoder = IcdCodec(ICD).decoder(reference_tick=tick + offset)
    frames = decode_all(decoder, IcdCodec(ICD).encode_imu(sample))
    out = frames[-1].value
    assert [f.name[5:] for f in frames] == ["ACCEL", "GYRO", "E2E"]
    assert [f.value for f in frames[:-1]] == [None, None] and isinstance(out, ImuSample)
    assert out.instance == instance and out.counter == counter % 16 and out.t_s == ICD.time_of(tick)
    assert all(close(a, b, "IMU1_ACCEL", "accel_x") for a, b in zip(out.accel_mps2, accel))
    assert all(close(a, b, "IMU1_GYRO", "gyro_x") for a, b in zip(out.gyro_rps, gyro))


@EXAMPLES
@given(vec("GPS1_POS_EN", ("pos_e", "pos_n", "pos_n")), within("GPS1_POS_U", "pos_u"),
       vec("GPS1_VEL", ("vel_e", "vel_n", "vel_u")), st.integers(0, 8), st.integers(0, 63),
       within("GPS1_STATUS", "h_acc"), within("GPS1_STATUS", "v_acc"), within("GPS1_STATUS", "s_acc"),
       ticks, offsets, st.integers(0, 10**6), st.sampled_from([1, 2]))
def test_gps_round_trip(pos_en, up, vel, fix_type, sats, h_acc, v_acc, s_acc, tick, offset, counter, instance):
    """A GPS fix survives its four frames to within each signal's resolution, validity time included."""
    sent = GpsFix(instance, ICD.time_of(tick), counter, (pos_en[0], pos_en[1], up), vel, fix_type, sats,
                  h_acc, v_acc, s_acc)
    frames = decode_all(IcdCodec(ICD).decoder(tick + offset), IcdCodec(ICD).encode_gps(sent))
    out = frames[-1].value
    assert [f.value for f in frames[:-1]] == [None] * 3 and isinstance(out, GpsFix)
    assert (out.instance, out.counter, out.t_s, out.fix_type, out.satellites) == (
        instance, counter % 256, ICD.time_of(tick), fix_type, sats)
    assert all(close(a, b, "GPS1_POS_EN", "pos_e") for a, b in zip(out.pos_m, sent.pos_m))
    assert all(close(a, b, "GPS1_VEL", "vel_e") for a, b in zip(out.vel_mps, vel))
    assert close(out.h_acc_m, h_acc, "GPS1_STATUS", "h_acc") and close(out.v_acc_m, v_acc, "GPS1_STATUS", "v_acc")
    assert close(out.s_acc_mps, s_acc, "GPS1_STATUS", "s_acc")


@EXAMPLES
@given(within("BARO1", "alt"), within("BAT1", "voltage"), within("BAT1", "current"), within("BAT1", "remaining"),
       ticks, st.integers(0, 10**6))
def test_baro_and_battery_round_trip(alt, volts, amps, remaining, tick, counter):
    """Baro altitude and the battery's voltage, current and remaining charge survive to within resolution."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder(tick)
    baro = decoder.decode(codec.encode_baro(BaroSample(1, ICD.time_of(tick), counter, alt))[0]).value
    bat = decode_all(decoder, codec.encode_battery(BatterySample(1, ICD.time_of(tick), counter, volts, amps,
                                                                remaining)))[-1].value
    assert baro.counter == bat.counter == counter % 16 and baro.t_s == bat.t_s == ICD.time_of(tick)
    assert close(baro.alt_m, alt, "BARO1", "alt")
    assert close(bat.voltage_v, volts, "BAT1", "voltage") and close(bat.current_a, amps, "BAT1", "current")
    assert close(bat.remaining, remaining, "BAT1", "remaining")


@EXAMPLES
@given(vec("ACT_CMD", ("thrust_e", "thrust_n", "thrust_u")), vec("ACT_CMD", ("vel_e", "vel_n", "vel_u")),
       st.tuples(*(within("ACT_CMD", f"motor{k}") for k in range(1, 5))))
def test_actuator_variants_round_trip(thrust, velocity, motors):
    """The thrust, velocity and motor variants of ACT_CMD each come back as sent, to within resolution."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    t_out = decoder.decode(codec.encode_actuator(ActuatorCmd("thrust", np.array(thrust)))[0]).value
    v_out = decoder.decode(codec.encode_actuator(ActuatorCmd("velocity", np.array(velocity)))[0]).value
    m_out = decoder.decode(codec.encode_actuator(ActuatorCmd("motors", np.array(motors), 21))[0]).value
    assert t_out.mode == "thrust" and all(close(a, b, "ACT_CMD", "thrust_e") for a, b in zip(t_out.value, thrust))
    assert v_out.mode == "velocity" and all(close(a, b, "ACT_CMD", "vel_e") for a, b in zip(v_out.value, velocity))
    assert m_out.mode == "motors" and m_out.seq == 21 % 16
    assert all(close(a, b, "ACT_CMD", "motor1") for a, b in zip(m_out.value, motors))


def test_motor_commands_are_exact_at_the_resolution_and_its_edges():
    """ACT_CMD mode 2 carries four 14-bit commands at 1e-4 over [0, 1] (10 001 steps in the 56 bits the counter
    and mode leave): 0, 1e-4, 0.5, 0.9999 and 1 come back exactly, in quad-X order; a value rounds to the
    nearest step (0.70714 -> 0.7071, 0.70716 -> 0.7072)."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    for sent in ((0.0, 1e-4, 0.5, 1.0), (0.9999, 0.0, 1.0, 0.25), (0.70714, 0.70716, 0.0, 0.0)):
        out = decoder.decode(codec.encode_actuator(ActuatorCmd("motors", np.array(sent), 5))[0]).value
        expected = [round(u * 1e4) * 1e-4 for u in sent]
        assert out.value.tolist() == expected
    assert sig("ACT_CMD", "motor4").length == 14 and sig("ACT_CMD", "motor1").scale == 1e-4


@EXAMPLES
@given(vec("MAG1", ("field_x", "field_y", "field_z")), ticks, offsets, st.integers(0, 10_000))
def test_mag_round_trip(field_gauss, tick, offset, counter):
    """A magnetometer sample comes back as sent: the field to within 1.25e-4 gauss, its validity tick exactly
    (restored around a reference up to ±2047 ticks away) and its counter modulo 16."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder(reference_tick=tick + offset)
    out = decode_all(decoder, codec.encode_mag(MagSample(1, ICD.time_of(tick), counter, field_gauss)))[-1].value
    assert isinstance(out, MagSample) and out.t_s == ICD.time_of(tick) and out.counter == counter % 16
    assert all(close(a, b, "MAG1", "field_x") for a, b in zip(out.field_gauss, field_gauss))


def test_mag_is_exact_at_its_range_edges():
    """±4 gauss (raw ±32 000 of an int16) and one step (1.25e-4 gauss) come back exactly; 4.0001 gauss is refused."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    sent = (4.0, -4.0, 1.25e-4)
    out = decode_all(decoder, codec.encode_mag(MagSample(1, 0.02, 1, sent)))[-1].value
    assert out.field_gauss == sent
    with pytest.raises(IcdError, match="field_z = 4.0001"):
        codec.encode_mag(MagSample(1, 0.02, 1, (0.0, 0.0, 4.0001)))


@EXAMPLES
@given(st.integers(1, 4), within("ESC1_STATUS", "speed"), within("ESC1_STATUS", "current"), ticks, offsets,
       st.integers(0, 10_000), st.sampled_from(sorted(ICD.node_ids.values())),
       st.integers(0, 2**32 - 1), st.sampled_from(list(NodeHealth)), st.sampled_from(list(NodeMode)))
def test_esc_heartbeat_sync_and_ack_round_trip(motor, rpm, amps, tick, offset, counter, node_id, uptime, health,
                                               mode):
    """ESC telemetry (rpm to 1 rpm, current to 10 mA, its validity tick, its counter mod 16), every node's
    heartbeat, SYNC and ACK come back as sent (ticks and ids exactly)."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder(reference_tick=tick + offset)
    esc = decoder.decode(codec.encode_esc(EscSample(motor, ICD.time_of(tick), counter, rpm, amps))[0]).value
    assert isinstance(esc, EscSample) and esc.instance == motor and esc.counter == counter % 16
    assert esc.t_s == ICD.time_of(tick) and close(esc.rpm, rpm, "ESC1_STATUS", "speed")
    assert close(esc.current_a, amps, "ESC1_STATUS", "current")
    status = NodeStatus(node_id, uptime, health, mode)
    assert decoder.decode(codec.encode_node_status(status)[0]).value == status
    assert decoder.decode(codec.encode_sync(tick)[0]).value == Sync(tick, ICD.time_of(tick))
    assert decoder.decode(codec.encode_ack(tick)[0]).value == Ack(tick, ICD.time_of(tick), ICD.node_ids["FC"])


# -- multi-frame reassembly --------------------------------------------------------------------------


def test_gps_fix_is_reassembled_only_from_all_four_parts():
    """The first three parts of a fix decode to None (incomplete); the fourth yields the one GpsFix."""
    frames = decode_all(IcdCodec(ICD).decoder(), IcdCodec(ICD).encode_gps(fix()))
    assert [f.name for f in frames] == ["GPS1_POS_EN", "GPS1_POS_U", "GPS1_VEL", "GPS1_STATUS"]
    assert [f.value is None for f in frames] == [True, True, True, False]
    assert frames[-1].value.pos_m == (10.0, -20.0, 30.0) and frames[-1].value.t_s == 1.0


def test_gps_part_with_another_sequence_number_is_rejected_and_the_open_fix_survives():
    """A part of fix 8 arriving inside fix 7 is rejected (naming its id and the two sequence numbers);
    the decoder is unchanged, so fix 7's remaining parts still complete fix 7 (never a mix)."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    fix_a, fix_b = codec.encode_gps(fix(counter=7, east_m=1.0)), codec.encode_gps(fix(counter=8, east_m=2.0))
    decode_all(decoder, fix_a[:2])
    with pytest.raises(IcdError) as err:
        decoder.decode(fix_b[2])
    assert err.value.frame_id == 0x102 and "sequence 8" in str(err.value) and "7" in err.value.reason
    done = decode_all(decoder, fix_a[2:])[-1].value
    assert done.counter == 7 and done.pos_m[0] == 1.0


def test_a_lost_gps_part_loses_that_fix_only():
    """With POS_U lost, the fix's VEL is rejected as out of order; the next fix's POS_EN opens a new fix,
    which completes."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    fix_a, fix_b = codec.encode_gps(fix(counter=7)), codec.encode_gps(fix(counter=8, east_m=5.0))
    decoder.decode(fix_a[0])
    with pytest.raises(IcdError, match="out of order"):
        decoder.decode(fix_a[2])
    out = decode_all(decoder, fix_b)[-1].value
    assert out.counter == 8 and out.pos_m[0] == 5.0


def test_imu_gyro_must_match_its_accel_frame():
    """A GYRO frame with no open sample, or with another sample's counter, is rejected; the next
    matching pair decodes."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    a, b = codec.encode_imu(imu(counter=3)), codec.encode_imu(imu(counter=4))
    with pytest.raises(IcdError, match="no imu1 sample open"):
        decoder.decode(a[1])
    decoder.decode(a[0])
    with pytest.raises(IcdError, match="sequence 4"):
        decoder.decode(b[1])
    assert decoder.decode(a[1]).value is None and decoder.decode(a[2]).value.counter == 3


def test_instances_are_reassembled_independently():
    """Interleaved frames of IMU1 and IMU2 each complete their own sample."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    one, two = codec.encode_imu(imu(counter=1, instance=1)), codec.encode_imu(imu(counter=9, instance=2))
    frames = decode_all(decoder, [one[0], two[0], one[1], two[1], one[2], two[2]])
    assert [(f.value.instance, f.value.counter) for f in frames[4:]] == [(1, 1), (2, 9)]


# -- counters and time ----------------------------------------------------------------------------


def test_sample_counters_wrap_to_their_field():
    """A sample's counter goes on the wire modulo its field: 4 bits for the IMU (16 -> 0), 8 for GPS (256 -> 0)."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    imu_counters = [decode_all(decoder, codec.encode_imu(imu(counter=c)))[-1].counter for c in (14, 15, 16, 17)]
    gps_counters = [decode_all(decoder, codec.encode_gps(fix(counter=c)))[-1].counter for c in (255, 256, 257)]
    assert imu_counters == [14, 15, 0, 1] and gps_counters == [255, 0, 1]


def test_encoder_counters_roll_over_per_message_and_instance():
    """The encoder's own counters (SYNC, heartbeats) run 0..15 then 0 again, one per message name; ACT_CMD's
    counter is the command's freshness sequence modulo 16 in every mode (a motors command re-sent stale
    repeats it), and an ESC's is its sample's counter modulo 16."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    act = [decoder.decode(codec.encode_actuator(ActuatorCmd("thrust", np.zeros(3), seq))[0]).counter
           for seq in range(17)]
    motors = [decoder.decode(codec.encode_actuator(ActuatorCmd("motors", np.zeros(4), seq))[0]).counter
              for seq in (30, 31, 31)]
    sync = [decoder.decode(codec.encode_sync(k)[0]).counter for k in range(17)]
    esc1 = [decoder.decode(codec.encode_esc(EscSample(1, 0.0, c, 0.0, 0.0))[0]).counter for c in (15, 16, 16)]
    assert act == list(range(16)) + [0] and sync == list(range(16)) + [0]
    assert motors == [14, 15, 15] and esc1 == [15, 0, 0]


def test_decoded_counter_lets_the_heartbeat_monitor_reject_a_stuck_frame():
    """A stuck sensor repeats its frame with its counter; after the bus FDIR's heartbeat monitor sees the
    repeat (not fresh) and the next fresh frame (fresh)."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    monitor = HeartbeatMonitor(HeartbeatConfig())
    monitor.register("baro1", 0.02, 0.03, 0.0)
    fresh = []
    for t_s, counter in ((0.02, 1), (0.04, 1), (0.06, 2)):
        frame = decoder.decode(codec.encode_baro(BaroSample(1, t_s, counter, 5.0))[0])
        fresh.append(monitor.beat(frame.source, t_s, frame.counter))
    assert fresh == [True, False, True] and monitor.repeats("baro1") == 1


def test_validity_tick_is_restored_across_the_12_bit_wrap():
    """Validity ticks travel modulo 4096; the decoder restores them nearest its latest SYNC, across the wrap
    and for a GPS fix valid a latency (15 ticks) before it."""
    codec, decoder = IcdCodec(ICD), IcdCodec(ICD).decoder()
    decoder.decode(codec.encode_sync(4100)[0])
    assert decoder.reference_tick == 4100
    gps = decode_all(decoder, codec.encode_gps(fix(t_s=ICD.time_of(4085))))[-1].value
    imu_out = decode_all(decoder, codec.encode_imu(imu(t_s=ICD.time_of(4101))))[-1].value
    assert gps.t_s == ICD.time_of(4085) and imu_out.t_s == ICD.time_of(4101)


# -- malformed input ----------------------------------------------------------------------------------


def good_imu_pair_decodes(decoder) -> bool:
    out = decode_all(decoder, IcdCodec(ICD).encode_imu(imu(counter=5)))[-1].value
    return isinstance(out, ImuSample) and out.counter == 5


@pytest.mark.parametrize("msg, reason", [
    (can.Message(arbitration_id=0x020, data=bytes(7), is_extended_id=False), "wrong length 7"),
    (can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False), "unknown id"),
    (can.Message(arbitration_id=0x020, data=bytes(8), is_extended_id=True), "extended"),
    (can.Message(arbitration_id=0x020, dlc=8, is_remote_frame=True, is_extended_id=False), "remote frame"),
    (can.Message(arbitration_id=0x020, data=(32767).to_bytes(2, "little") + bytes(6), is_extended_id=False),
     "accel_x = 163.835"),
    (can.Message(arbitration_id=0x018, data=bytes([0x70]) + bytes(7), is_extended_id=False), "undecodable"),
    (can.Message(arbitration_id=0x70A, data=bytes([0, 0, 0, 0, 11, 0, 0]), is_extended_id=False), "node_id 11"),
    # ACT_CMD mode 2 with motor1's raw 16383 (1.6383 > 1): above the [0, 1] range.
    (can.Message(arbitration_id=0x018, data=bytes([0x20, 0xFF, 0x3F]) + bytes(5), is_extended_id=False),
     "motor1 = 1.6383"),
    (can.Message(arbitration_id=0x018, data=bytes([0x30]) + bytes(7), is_extended_id=False), "but got 3"),
    (can.Message(arbitration_id=0x048, data=bytes(6), is_extended_id=False), "wrong length 6"),
    # MAG1 field_x raw 32767 (4.096 gauss): beyond ±4 gauss.
    (can.Message(arbitration_id=0x048, data=(32767).to_bytes(2, "little") + bytes(6), is_extended_id=False),
     "field_x = 4.09588 gauss outside"),
    (can.Message(arbitration_id=0x200, data=bytes(8), is_extended_id=False), "wrong length 8"),
    # ESC1 current raw 32767 (327.67 A): beyond ±300 A.
    (can.Message(arbitration_id=0x200, data=bytes(2) + (32767).to_bytes(2, "little") + bytes(3),
                 is_extended_id=False), "current = 327.67"),
    # BARO1 with a good layout but a CRC byte that does not match its payload (a corrupted sample).
    (can.Message(arbitration_id=0x040, data=bytes(6), is_extended_id=False), "E2E: baro1 sample CRC 0x00"),
])
def test_malformed_frame_is_reported_with_its_id_and_reason(msg, reason):
    """Wrong length, unknown or extended id, a remote frame, an out-of-range value (an IMU axis, a motor
    command above 1, a mag axis beyond ±4 gauss, an ESC current beyond ±300 A), a sample failing its CRC, an
    unknown multiplexer value
    and a heartbeat claiming another node id each raise IcdError naming the id and the reason; the decoder
    still decodes the next good frames."""
    decoder = IcdCodec(ICD).decoder()
    with pytest.raises(IcdError) as err:
        decoder.decode(msg)
    assert err.value.frame_id == msg.arbitration_id and f"0x{msg.arbitration_id:03X}" in str(err.value)
    assert reason in str(err.value)
    assert good_imu_pair_decodes(decoder)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(ICD.by_id)), st.binary(min_size=0, max_size=8))
def test_garbage_payloads_are_decoded_or_reported_never_crash(frame_id, payload):
    """Random bytes on any ICD id either decode to a record (in range by construction) or raise IcdError;
    nothing else escapes, and the decoder stays usable."""
    decoder = IcdCodec(ICD).decoder()
    try:
        frame = decoder.decode(can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False))
        assert frame.frame_id == frame_id
    except IcdError as err:
        assert err.frame_id == frame_id
    assert good_imu_pair_decodes(decoder)


LAID_OUT = sorted(name for name, spec in ICD.by_name.items() if spec.layout is not None)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(LAID_OUT), st.data())
def test_the_precompiled_bit_layout_agrees_with_cantools_bit_for_bit(name, data):
    """Every message's bit layout (built once from the DBC, the codec's hot path) packs any raw integers in
    their signals' bit ranges to cantools' payload, and unpacks any payload to cantools' raws: the same bits
    as the generic DBC codec, so moving to it changes no frame on any bus."""
    spec = ICD.by_name[name]
    raws = {s.name: data.draw(st.integers(*( (-(1 << (s.length - 1)), (1 << (s.length - 1)) - 1) if s.is_signed
                                            else (0, (1 << s.length) - 1))), label=s.name)
            for s in spec.dbc.signals}
    assert spec.layout.pack(raws) == spec.dbc.encode(raws, scaling=False, strict=False, padding=False)
    payload = data.draw(st.binary(min_size=spec.length, max_size=spec.length), label="payload")
    assert spec.layout.unpack(payload) == spec.dbc.decode(payload, decode_choices=False, scaling=False)
    assert spec.layout.unpack(spec.layout.pack(raws)) == raws


def test_only_the_multiplexed_actuator_command_goes_through_cantools():
    """Every message but ACT_CMD (multiplexed by its mode) has a precompiled layout."""
    assert sorted(set(ICD.by_name) - set(LAID_OUT)) == ["ACT_CMD"]


@pytest.mark.parametrize("record, reason", [
    (ImuSample(1, 0.0, 0, (200.0, 0.0, 0.0), (0.0, 0.0, 0.0)), "accel_x = 200"),
    (ImuSample(1, 0.0, 0, (0.0, 0.0, 0.0), (0.0, math.nan, 0.0)), "gyro_y is nan"),
    (ImuSample(3, 0.0, 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), "IMU3_ACCEL"),
    (BatterySample(1, 0.0, 0, 12.0, 1.0, 1.2), "remaining = 1.2"),
    (GpsFix(1, 0.0, 0, (40000.0, 0.0, 0.0), (0.0, 0.0, 0.0), 3, 12, 1.0, 1.0, 0.1), "pos_e = 40000"),
    (ActuatorCmd("thrust", np.array([0.0, 0.0, 700.0])), "thrust_u = 700"),
    (ActuatorCmd("motors", np.array([0.5, 0.5, 1.001, 0.5])), "motor3 = 1.001"),
    (ActuatorCmd("motors", np.array([0.5, -0.01, 0.5, 0.5])), "motor2 = -0.01"),
    (ActuatorCmd("motors", np.array([0.5, 0.5, 0.5])), "motors: 3 commands, not 4"),
    (ActuatorCmd("motors", np.array([0.5, 0.5, math.inf, 0.5])), "motor3 is inf"),
    (MagSample(2, 0.0, 0, (0.2, 0.0, -0.4)), "MAG2"),
    (EscSample(5, 0.0, 0, 1000.0, 1.0), "ESC5_STATUS"),
    (EscSample(1, 0.0, 0, 70000.0, 1.0), "speed = 70000"),
])
def test_unencodable_record_raises_naming_the_signal(record, reason):
    """A value out of the DBC's range, a NaN or an instance the ICD has no id for raises IcdError."""
    with pytest.raises(IcdError, match=reason):
        IcdCodec(ICD).encode(record)


# -- bus load --------------------------------------------------------------------------------------------


def test_worst_case_frame_length_matches_the_standard_bound():
    """8n + 44 + ⌊(34 + 8n − 1)/4⌋: 132 bits for 8 data bytes, 52 for none; +3 intermission on the bus."""
    assert worst_case_frame_bits(8) == 64 + 44 + 24 == 132
    assert worst_case_frame_bits(0) == 44 + 8 == 52
    assert bus_bits_per_frame(8) == 135


def test_bus_load_of_one_message_matches_a_hand_calculation():
    """IMU1_ACCEL: 8 bytes at 100 Hz -> (64 + 44 + 24 + 3) bits × 100 /s = 13 500 bit/s."""
    load = {m.name: m for m in bus_load(ICD.db).messages}["IMU1_ACCEL"]
    assert (load.length, load.rate_hz, load.sender, load.receivers) == (8, 100.0, "IMU1", ("FC",))
    assert load.bits_per_s == 13_500


def test_vehicle_bus_load_fits_with_margin():
    """The whole 6-DOF vehicle (IMU ×2 and SYNC/ACK/ACT at 100 Hz, baro, magnetometer and 4 ESCs at 50 Hz,
    GPS ×2 and battery at 10 Hz, 13 heartbeats at 1 Hz) uses under 50 % of 1 Mbit/s, and its busiest tick
    fits well inside 10 ms."""
    load = bus_load(ICD.db)
    assert load.bitrate_bps == 1e6
    # SYNC, ACT, ACK; IMU x2 in three frames each (the E2E one); baro; mag and its E2E frame; 4 ESCs; GPS x2 in
    # four; battery and its E2E frame; the heartbeats
    assert load.frames_per_s == 3 * 100 + 6 * 100 + 50 + 2 * 50 + 4 * 50 + 8 * 10 + 2 * 10 + 13
    assert load.utilisation < 0.5
    assert load.burst_s < 0.5 * ICD.tick_s


def test_doc_carries_the_current_message_table():
    """docs/can-icd.md holds exactly the table busload.py computes from the DBC."""
    assert markdown_table(bus_load(ICD.db)) in DOC.read_text(encoding="utf-8")


# -- loopback ------------------------------------------------------------------------------------


def test_imu_frames_cross_a_virtual_bus_to_a_decoder():
    """Two python-can virtual buses on one channel carry an encoded IMU sample to a decoder."""
    tx = can.Bus(interface="virtual", channel="t", receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel="t", receive_own_messages=False)
    try:
        sent = imu(counter=11, t_s=0.37)
        for msg in IcdCodec(ICD).encode_imu(sent):
            tx.send(msg)
        decoder = IcdCodec(ICD).decoder()
        frames = [decoder.decode(rx.recv(timeout=1.0)) for _ in range(3)]
    finally:
        tx.shutdown()
        rx.shutdown()
    out = frames[-1].value
    assert isinstance(out, ImuSample) and (out.instance, out.counter, out.t_s) == (1, 11, 0.37)
    assert all(close(a, b, "IMU1_ACCEL", "accel_x") for a, b in zip(out.accel_mps2, sent.accel_mps2))
