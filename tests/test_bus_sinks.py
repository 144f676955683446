"""The bus sinks: the flight record's BusLog, the per-vehicle MAVLink tlogs (simhost.sinks.tlog) and the
candump log of every CAN bus (simhost.sinks.candump), each read back with the library that reads the format
in the field (pymavlink's mavutil, python-can's LogReader, cantools on the ICD)."""
from __future__ import annotations

import logging
import struct
from datetime import UTC, datetime
from pathlib import Path

import can
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from fsw.icd import load_database
from fsw.icd.codec import IcdCodec
from fsw.interface import ImuSample
from simhost.record import BusLog, FlightRecord
from simhost.scenario import load_scenario
from simhost.sinks.candump import can_messages, write_candump
from simhost.sinks.tlog import DEFAULT_EPOCH_US, build_tlog, split_datagram, write_tlogs

ROOT = Path(__file__).resolve().parents[1]
EPOCH_S = DEFAULT_EPOCH_US / 1e6
GARBAGE = b"\x00\x11garbage\x42"     # no 0xFD/0xFE byte in it, so the parser cannot take it for a packet start


@pytest.fixture(scope="module")
def swarm_scenario():
    return load_scenario(str(ROOT / "scenarios" / "debris3d.toml"))


@pytest.fixture
def record(swarm_scenario) -> FlightRecord:
    """An empty flight record of a seven-vehicle scenario, its bus log to be filled by the test."""
    return FlightRecord(scenario=swarm_scenario, seed=1, dt_s=0.01, vehicle_ids=swarm_scenario.vehicle_ids,
                        actuator_unit="N", capacity=1)


def vehicle_mav(vehicle_id: int) -> mavlink2.MAVLink:
    """The packer of vehicle ``vehicle_id`` (system id vehicle_id + 1, as fsw's endpoint)."""
    return mavlink2.MAVLink(None, srcSystem=vehicle_id + 1, srcComponent=1)


def gcs_mav() -> mavlink2.MAVLink:
    return mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)


def heartbeat(mav: mavlink2.MAVLink) -> bytes:
    return mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav)


def attitude(mav: mavlink2.MAVLink, roll_rad: float) -> bytes:
    return mav.attitude_encode(1000, roll_rad, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mav)


def command_long(mav: mavlink2.MAVLink) -> bytes:
    return mav.command_long_encode(1, 1, 400, 0, 1.0, 0, 0, 0, 0, 0, 0).pack(mav)


def read_tlog(path: Path, monkeypatch: pytest.MonkeyPatch) -> list:
    """Every message of a tlog, as QGroundControl/MAVProxy's reader (mavutil) returns them."""
    # mavutil switches itself to MAVLink 2 on the first 0xFD by setting MAVLINK20 in os.environ;
    # setting it here lets monkeypatch take it out again after the test.
    monkeypatch.setenv("MAVLINK20", "1")
    conn = mavutil.mavlink_connection(str(path))
    messages = []
    try:
        while (msg := conn.recv_match()) is not None:
            messages.append(msg)
    finally:
        conn.close()
    return messages


# -- BusLog -------------------------------------------------------------------------------------------


def test_bus_log_keeps_each_vehicles_traffic_in_crossing_order():
    """Entries are kept per vehicle id, in the order they were added, with their time and direction."""
    log = BusLog()
    assert log.empty
    log.add_mavlink(1, 0.5, "out", b"\xfd\x01")
    log.add_mavlink(1, 0.25, "in", b"\xfd\x02")
    log.add_can(0, 0.01, "tx", 0x010, bytearray(b"\x01\x02"))
    log.add_can(0, 0.01, "rx", 0x019, b"\x03")
    assert not log.empty
    assert log.mavlink == {1: [(0.5, "out", b"\xfd\x01"), (0.25, "in", b"\xfd\x02")]}
    assert log.can == {0: [(0.01, "tx", 0x010, b"\x01\x02"), (0.01, "rx", 0x019, b"\x03")]}


def test_bus_log_copies_a_reused_can_buffer():
    """A frame's data is stored as bytes: the sender reusing its bytearray does not rewrite the log."""
    log = BusLog()
    buf = bytearray(b"\x01\x02")
    log.add_can(0, 0.0, "tx", 0x010, buf)
    buf[0] = 0xFF
    assert log.can[0][0][3] == b"\x01\x02"


@pytest.mark.parametrize("direction", ["tx", "IN", ""])
def test_bus_log_rejects_a_mavlink_direction_other_than_in_or_out(direction):
    """MAVLink traffic goes "in" to or "out" of the vehicle; anything else is refused, by name, unlogged."""
    log = BusLog()
    with pytest.raises(ValueError, match=repr(direction)):
        log.add_mavlink(0, 0.0, direction, b"\xfd")
    assert log.empty


@pytest.mark.parametrize("direction", ["in", "TX", "both"])
def test_bus_log_rejects_a_can_direction_other_than_tx_or_rx(direction):
    """CAN frames are "tx" (simulator -> flight computer) or "rx"; anything else is refused, by name, unlogged."""
    log = BusLog()
    with pytest.raises(ValueError, match=repr(direction)):
        log.add_can(0, 0.0, direction, 0x010, b"")
    assert log.empty


def test_flight_record_starts_with_an_empty_bus_log(record):
    """Each flight record owns its own bus log, empty until a run fills it."""
    assert record.bus_log.empty
    assert record.bus_log is not FlightRecord(scenario=record.scenario, seed=1, dt_s=0.01,
                                              vehicle_ids=[0], actuator_unit="N", capacity=1).bus_log


# -- tlog ---------------------------------------------------------------------------------------------


def test_tlog_reads_back_every_packet_in_order_with_epoch_plus_sim_time(record, tmp_path, monkeypatch):
    """mavutil reads the tlog back: both directions, every packet of a multi-packet datagram, in order,
    with the right types and fields, each stamped epoch + simulated time."""
    veh, gcs = vehicle_mav(0), gcs_mav()
    bus = record.bus_log
    bus.add_mavlink(0, 0.0, "out", heartbeat(veh))
    bus.add_mavlink(0, 0.5, "in", command_long(gcs))
    bus.add_mavlink(0, 1.25, "out", attitude(veh, 0.1) + heartbeat(veh) + attitude(veh, -0.2))
    [path] = write_tlogs(record, tmp_path)
    messages = read_tlog(path, monkeypatch)
    assert [m.get_type() for m in messages] == ["HEARTBEAT", "COMMAND_LONG", "ATTITUDE", "HEARTBEAT", "ATTITUDE"]
    assert [m.get_srcSystem() for m in messages] == [1, 245, 1, 1, 1]
    assert messages[1].command == 400
    assert [messages[2].roll, messages[4].roll] == pytest.approx([0.1, -0.2])
    assert [m._timestamp for m in messages] == pytest.approx(
        [EPOCH_S + t for t in (0.0, 0.5, 1.25, 1.25, 1.25)], abs=1e-6)


def test_tlog_layout_is_big_endian_microseconds_then_the_raw_packet():
    """Each packet is preceded by its own 8-byte big-endian µs timestamp, and its bytes are unchanged."""
    veh = vehicle_mav(0)
    first, second = heartbeat(veh), attitude(veh, 0.3)
    tlog = build_tlog([(2.000001, "out", first + second)], epoch_us=1_000_000)
    stamp = struct.pack(">Q", 1_000_000 + 2_000_001)
    assert tlog.data == stamp + first + stamp + second
    assert (tlog.packets, tlog.garbage_bytes) == (2, 0)


def test_tlog_drops_and_counts_garbage_around_and_between_packets():
    """Bytes that are no MAVLink packet (before, between, and a packet cut off at the end of the datagram)
    are dropped and counted; the valid packets around them survive."""
    veh = vehicle_mav(0)
    cut = heartbeat(veh)[:7]
    split = split_datagram(GARBAGE + heartbeat(veh) + GARBAGE + attitude(veh, 0.5) + cut)
    assert split.garbage_bytes == 2 * len(GARBAGE) + len(cut)
    assert split.packets == [heartbeat(veh), attitude(veh, 0.5)]


def test_tlog_packet_cut_off_at_a_datagram_end_does_not_swallow_the_next(record, tmp_path, monkeypatch):
    """UDP never continues a packet in the next datagram: a truncated packet is garbage, and the next
    datagram's packet is read back whole."""
    veh = vehicle_mav(0)
    record.bus_log.add_mavlink(0, 0.1, "out", heartbeat(veh)[:9])
    record.bus_log.add_mavlink(0, 0.2, "out", attitude(veh, 0.7))
    [path] = write_tlogs(record, tmp_path)
    messages = read_tlog(path, monkeypatch)
    assert [m.get_type() for m in messages] == ["ATTITUDE"]
    assert messages[0]._timestamp == pytest.approx(EPOCH_S + 0.2, abs=1e-6)


def test_write_tlogs_logs_the_garbage_byte_count(record, tmp_path, caplog):
    """A vehicle whose traffic held garbage gets a warning with the number of bytes dropped."""
    record.bus_log.add_mavlink(3, 0.0, "in", GARBAGE + heartbeat(gcs_mav()))
    with caplog.at_level(logging.WARNING, logger="simhost.sinks.tlog"):
        write_tlogs(record, tmp_path)
    assert f"dropped {len(GARBAGE)} garbage bytes" in caplog.text
    assert "vehicle3.tlog" in caplog.text


def test_write_tlogs_writes_one_file_per_vehicle_with_traffic(record, tmp_path, monkeypatch):
    """Files are vehicle{id}.tlog, ascending id, only for vehicles with MAVLink traffic, each with only
    its own vehicle's packets."""
    record.bus_log.add_mavlink(4, 0.0, "out", heartbeat(vehicle_mav(4)))
    record.bus_log.add_mavlink(1, 0.0, "out", heartbeat(vehicle_mav(1)))
    record.bus_log.mavlink[2] = []
    paths = write_tlogs(record, tmp_path / "out")
    assert paths == [tmp_path / "out" / "vehicle1.tlog", tmp_path / "out" / "vehicle4.tlog"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["vehicle1.tlog", "vehicle4.tlog"]
    assert [m.get_srcSystem() for m in read_tlog(paths[1], monkeypatch)] == [5]


def test_default_tlog_epoch_is_2026_new_year_utc():
    """The fixed epoch (so replays are byte-identical) is 2026-01-01T00:00:00Z in µs."""
    new_year = datetime(2026, 1, 1, tzinfo=UTC)
    assert DEFAULT_EPOCH_US == int(new_year.timestamp()) * 1_000_000


def test_tlog_is_deterministic(record, tmp_path):
    """The same bus log writes the same bytes (no wall-clock time in the file)."""
    record.bus_log.add_mavlink(0, 3.5, "out", heartbeat(vehicle_mav(0)))
    [a] = write_tlogs(record, tmp_path / "a")
    [b] = write_tlogs(record, tmp_path / "b")
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("t_s", [-0.01, float("nan"), float("inf")])
def test_tlog_refuses_a_bad_time_and_writes_nothing(record, tmp_path, t_s):
    """A negative or non-finite time is refused naming vehicle and entry, before any file is written."""
    record.bus_log.add_mavlink(0, 0.0, "out", heartbeat(vehicle_mav(0)))
    record.bus_log.add_mavlink(5, 0.0, "out", heartbeat(vehicle_mav(5)))
    record.bus_log.add_mavlink(5, t_s, "out", heartbeat(vehicle_mav(5)))
    with pytest.raises(ValueError, match=r"vehicle 5: MAVLink entry 1: time"):
        write_tlogs(record, tmp_path)
    assert list(tmp_path.iterdir()) == []


# -- candump ------------------------------------------------------------------------------------------


def test_candump_reads_back_ids_data_channels_times_and_directions(record, tmp_path):
    """python-can's LogReader returns every frame: id, data, vcan{vehicle} channel, simulated-time
    timestamp, standard id, and the simulator's direction (tx written as T, rx as R)."""
    record.bus_log.add_can(2, 0.01, "tx", 0x010, b"\x01\x00\x00\x00\x00")
    record.bus_log.add_can(2, 0.013, "rx", 0x7FF, b"")
    record.bus_log.add_can(2, 0.02, "tx", 0x123, bytes(range(8)))
    path = tmp_path / "bus.log"
    assert write_candump(record, path) == 3
    frames = list(can.LogReader(path))
    assert [(f.arbitration_id, bytes(f.data), f.channel, f.is_rx, f.is_extended_id) for f in frames] == [
        (0x010, b"\x01\x00\x00\x00\x00", "vcan2", False, False),
        (0x7FF, b"", "vcan2", True, False),
        (0x123, bytes(range(8)), "vcan2", False, False),
    ]
    assert [f.timestamp for f in frames] == pytest.approx([0.01, 0.013, 0.02], abs=1e-9)


def test_candump_merges_vehicles_in_time_order_ties_by_vehicle_then_crossing(record, tmp_path):
    """Frames of all buses are in time order; at equal times vehicle 1 before 3, and one vehicle's frames
    keep the order they crossed."""
    bus = record.bus_log
    bus.add_can(3, 0.00, "tx", 0x010, b"\x30")
    bus.add_can(3, 0.01, "tx", 0x020, b"\x31")
    bus.add_can(3, 0.01, "tx", 0x021, b"\x32")
    bus.add_can(1, 0.01, "rx", 0x018, b"\x10")
    bus.add_can(1, 0.005, "rx", 0x019, b"\x11")
    path = tmp_path / "bus.log"
    write_candump(record, path)
    frames = [(f.channel, f.arbitration_id) for f in can.LogReader(path)]
    assert frames == [("vcan3", 0x010), ("vcan1", 0x019), ("vcan1", 0x018), ("vcan3", 0x020), ("vcan3", 0x021)]


def test_candump_frames_from_the_icd_decode_to_the_same_values(record, tmp_path):
    """Real ICD frames (SYNC and an IMU sample's three frames, its CRC's included) survive the log: cantools decodes the
    read-back data to the values fsw encoded (within each signal's resolution)."""
    codec, db = IcdCodec(), load_database()
    imu = ImuSample(instance=1, t_s=1.23, counter=7, accel_mps2=(0.5, -1.25, 9.80665), gyro_rps=(0.01, -0.02, 0.3))
    sent = codec.encode_sync(123) + codec.encode_imu(imu)
    for msg in sent:
        record.bus_log.add_can(0, 1.23, "tx", msg.arbitration_id, msg.data)
    path = tmp_path / "bus.log"
    write_candump(record, path)
    back = list(can.LogReader(path))
    assert [db.get_message_by_frame_id(f.arbitration_id).name for f in back] == ["SYNC", "IMU1_ACCEL", "IMU1_GYRO",
                                                                                     "IMU1_E2E"]
    decoded = [db.decode_message(f.arbitration_id, bytes(f.data), decode_choices=False) for f in back]
    assert decoded == [db.decode_message(m.arbitration_id, bytes(m.data), decode_choices=False) for m in sent]
    tick_s = db.get_message_by_name("SYNC").get_signal_by_name("tick").scale   # the tick signal is in seconds
    assert decoded[0]["tick"] == pytest.approx(123 * tick_s)
    accel = db.get_message_by_name("IMU1_ACCEL")
    for axis, value in zip("xyz", imu.accel_mps2):
        assert decoded[1][f"accel_{axis}"] == pytest.approx(value, abs=accel.get_signal_by_name(f"accel_{axis}").scale)
    gyro = db.get_message_by_name("IMU1_GYRO")
    for axis, value in zip("xyz", imu.gyro_rps):
        assert decoded[2][f"gyro_{axis}"] == pytest.approx(value, abs=gyro.get_signal_by_name(f"gyro_{axis}").scale)


def test_candump_frames_reassemble_in_fsws_own_decoder(record, tmp_path):
    """fsw's ICD decoder, fed the read-back frames, recovers the SYNC tick and the whole IMU sample."""
    codec = IcdCodec()
    imu = ImuSample(instance=1, t_s=0.5, counter=3, accel_mps2=(1.0, 2.0, 9.5), gyro_rps=(0.1, 0.0, -0.1))
    for msg in codec.encode_sync(50) + codec.encode_imu(imu):
        record.bus_log.add_can(0, 0.5, "tx", msg.arbitration_id, msg.data)
    path = tmp_path / "bus.log"
    write_candump(record, path)
    decoder = codec.decoder()
    sync, _accel, _gyro, sample = (decoder.decode(f).value for f in can.LogReader(path))
    assert sync.tick == 50
    assert (sample.instance, sample.counter, sample.t_s) == (1, 3, pytest.approx(0.5))
    assert sample.accel_mps2 == pytest.approx(imu.accel_mps2, abs=0.01)
    assert sample.gyro_rps == pytest.approx(imu.gyro_rps, abs=0.001)


def test_candump_of_a_run_without_can_is_an_empty_log(record, tmp_path):
    """No CAN traffic: an empty log file and 0 frames written."""
    path = tmp_path / "sub" / "bus.log"
    assert write_candump(record, path) == 0
    assert path.read_text() == ""


@pytest.mark.parametrize(("arbitration_id", "data", "reason"), [
    (0x800, b"", "2\\^11"), (-1, b"", "negative"), (0x010, bytes(9), "DLC"),
])
def test_candump_refuses_a_frame_classic_can_cannot_carry(record, tmp_path, arbitration_id, data, reason):
    """An id outside 11 bits or more than 8 bytes is refused naming vehicle and entry; no file is written."""
    record.bus_log.add_can(6, 0.0, "tx", 0x010, b"")
    record.bus_log.add_can(6, 0.0, "tx", arbitration_id, data)
    path = tmp_path / "bus.log"
    with pytest.raises(ValueError, match=rf"CAN entry 1 of vehicle 6: .*{reason}"):
        write_candump(record, path)
    assert not path.exists()


def test_candump_refuses_a_negative_time(record):
    """Times are simulated seconds from the start of the run: a negative one is refused, by entry."""
    record.bus_log.add_can(0, -0.5, "rx", 0x010, b"")
    with pytest.raises(ValueError, match=r"CAN entry 0 of vehicle 0: time t_s=-0.5"):
        can_messages(record.bus_log)
