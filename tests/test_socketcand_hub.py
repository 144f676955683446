"""SocketcandHub with python-can's stock socketcand client, and open_bus configuration.

Every receive has a timeout; every hub binds an ephemeral port on 127.0.0.1.
"""
from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator

import can
import pytest

from fsw.rig import CanSpec
from simhost.can import transports
from simhost.can.socketcand_hub import SocketcandHub
from simhost.can.transports import BusConfig, open_bus

BACKLOG_TIMEOUT_S = 30.0   # s: a hub working through a client's queued backlog
RECV_TIMEOUT_S = 2.0
CHILD_START_S = 30.0      # a Python child's start-up, bounded only against a hang
QUIET_S = 0.2  # how long "nothing arrives" is watched for


@pytest.fixture
def hub() -> Iterator[SocketcandHub]:
    with SocketcandHub(channels=("vcan0", "vcan1")) as running:
        yield running


@pytest.fixture
def connect(hub: SocketcandHub) -> Iterator[Callable[[str], can.BusABC]]:
    """Opens python-can socketcand clients on the hub; shuts them all down afterwards."""
    buses: list[can.BusABC] = []

    def _connect(channel: str = "vcan0") -> can.BusABC:
        bus = open_bus(BusConfig("socketcand", channel, "127.0.0.1", hub.port))
        buses.append(bus)
        return bus

    yield _connect
    for bus in buses:
        bus.shutdown()


def _recv(bus: can.BusABC, timeout_s: float = RECV_TIMEOUT_S) -> can.Message:
    msg = bus.recv(timeout=timeout_s)
    assert msg is not None, "no frame within the timeout"
    return msg


def _raw_client(port: int, channel: str = "vcan0") -> socket.socket:
    """A plain TCP client through the handshake python-can performs, in raw mode."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=RECV_TIMEOUT_S)
    assert sock.recv(256) == b"< hi >"
    sock.sendall(f"< open {channel} >".encode())
    assert sock.recv(256) == b"< ok >"
    sock.sendall(b"< rawmode >")
    assert sock.recv(256) == b"< ok >"
    return sock


def _message(arbitration_id: int, data: bytes, extended: bool = False) -> can.Message:
    return can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=extended)


def test_frames_cross_both_ways_with_exact_ids_and_data(connect) -> None:
    """Standard 11-bit ids and DLC 0..8 arrive unchanged in both directions."""
    a, b = connect(), connect()
    cases = [(dlc, (0x000, 0x123, 0x7FF)[dlc % 3], bytes(range(0xF8, 0xF8 + dlc))) for dlc in range(9)]
    for sender, receiver in ((a, b), (b, a)):
        for dlc, arbitration_id, data in cases:
            sender.send(_message(arbitration_id, data))
            got = _recv(receiver)
            assert (got.arbitration_id, bytes(got.data), got.dlc) == (arbitration_id, data, dlc)
            assert not got.is_extended_id


def test_extended_ids_keep_29_bits(connect) -> None:
    """29-bit ids, including small ones, arrive as extended ids with the same value."""
    a, b = connect(), connect()
    for arbitration_id in (0x00000001, 0x1ABCDEF0, 0x1FFFFFFF):
        a.send(_message(arbitration_id, b"\x01\xf1", extended=True))
        got = _recv(b)
        assert got.is_extended_id and got.arbitration_id == arbitration_id
        assert bytes(got.data) == b"\x01\xf1"


def test_every_other_client_receives_but_not_the_sender(connect) -> None:
    """A channel is a broadcast bus without local loopback: all others get the frame, the sender doesn't."""
    sender, first, second = connect(), connect(), connect()
    sender.send(_message(0x42, b"\x07"))
    for receiver in (first, second):
        assert bytes(_recv(receiver).data) == b"\x07"
    assert sender.recv(timeout=QUIET_S) is None


def test_frames_do_not_leak_between_channels(connect) -> None:
    """A frame sent on vcan1 never reaches a client on vcan0."""
    tx0, rx0 = connect("vcan0"), connect("vcan0")
    tx1, rx1 = connect("vcan1"), connect("vcan1")
    tx1.send(_message(0x111, b"\x01"))
    assert _recv(rx1).arbitration_id == 0x111  # the hub has handled it
    tx0.send(_message(0x222, b"\x02"))
    assert _recv(rx0).arbitration_id == 0x222
    assert rx0.recv(timeout=QUIET_S) is None


def test_open_of_an_unserved_channel_is_refused(hub: SocketcandHub) -> None:
    """Opening a channel the hub does not serve fails the handshake and is counted."""
    with pytest.raises(can.CanError, match="could not open bus"):
        open_bus(BusConfig("socketcand", "can7", "127.0.0.1", hub.port))
    assert hub.stats().refused_opens == 1


def test_frames_from_another_process_arrive_in_order(hub: SocketcandHub, connect) -> None:
    """1000 frames sent by a client in a separate process all arrive, in order, with their data."""
    n_frames = 1000
    receiver = connect()
    child_code = (
        "import can, sys\n"
        "bus = can.Bus(interface='socketcand', channel='vcan0', host='127.0.0.1', port=int(sys.argv[1]))\n"
        f"for i in range({n_frames}):\n"
        "    bus.send(can.Message(arbitration_id=i & 0x7FF, data=i.to_bytes(2, 'big'), is_extended_id=False))\n"
        "bus.shutdown()\n"
    )
    child = subprocess.Popen([sys.executable, "-c", child_code, str(hub.port)], stderr=subprocess.PIPE)
    try:
        # The first frame waits for the child's interpreter to start and import python-can (seconds on a loaded
        # machine: make test runs other tests beside this one); the rest come as fast as it sends them.
        received = [_recv(receiver, CHILD_START_S)] + [_recv(receiver) for _ in range(n_frames - 1)]
        assert child.wait(timeout=10) == 0, child.stderr.read() if child.stderr else ""
    finally:
        child.kill()
        child.wait(timeout=10)
    assert [int.from_bytes(m.data, "big") for m in received] == list(range(n_frames))
    assert [m.arbitration_id for m in received] == [i & 0x7FF for i in range(n_frames)]


MALFORMED = (
    b"< send 123 >",  # no length
    b"< send 123 2 01 >",  # fewer bytes than the length
    b"< send 123 1 01 02 >",  # more bytes than the length
    b"< send 123 9 0 0 0 0 0 0 0 0 0 >",  # length above 8
    b"< send 800 1 00 >",  # 11-bit id above 7FF
    b"< send 1234 1 00 >",  # 4 hex digits: neither the 11- nor the 29-bit form
    b"< send xyz 1 00 >",  # id not hex
    b"< send 123 1 100 >",  # data byte of three digits
    b"< send 123 1 \xff >",  # not ASCII
    b"< fdsend 123 0 1 00 >",  # not implemented
    b"< frobnicate >",  # unknown command
    b"garbage >",  # bytes outside < >
)


def test_malformed_commands_are_counted_and_never_reach_others(hub: SocketcandHub, connect) -> None:
    """Each malformed command is dropped and counted once; the sender stays connected and the next valid frame goes through."""
    receiver = connect()
    sender = _raw_client(hub.port)
    try:
        sender.sendall(b"".join(MALFORMED) + b"< send 123 1 aa >")
        got = _recv(receiver)
        assert (got.arbitration_id, bytes(got.data)) == (0x123, b"\xaa")
        assert receiver.recv(timeout=QUIET_S) is None
        stats = hub.stats()
        assert stats.malformed_commands == len(MALFORMED)
        assert stats.frames_received == 1 and stats.clients_connected == 2
    finally:
        sender.close()


def test_an_unterminated_overlong_command_is_dropped(hub: SocketcandHub, connect) -> None:
    """Input that never closes with '>' is bounded: it is discarded, counted, and the following command still works."""
    receiver = connect()
    sender = _raw_client(hub.port)
    try:
        sender.sendall(b"< " + b"a" * 2000 + b"< send 7FF 0  >")
        got = _recv(receiver)
        assert (got.arbitration_id, bytes(got.data)) == (0x7FF, b"")
        assert hub.stats().malformed_commands == 1
    finally:
        sender.close()


def test_frames_after_the_rawmode_ok_are_held_not_lost() -> None:
    """Frames for a client that just entered raw mode wait out the hold (so '< ok >' is read alone), then arrive."""
    with SocketcandHub(raw_hold_s=1.0) as hub:
        sender = _raw_client(hub.port)  # its own hold is irrelevant: it only sends
        receiver = _raw_client(hub.port)
        try:
            sender.sendall(b"< send 123 1 aa >")
            receiver.settimeout(QUIET_S)
            with pytest.raises(socket.timeout):
                receiver.recv(256)
            receiver.settimeout(RECV_TIMEOUT_S)
            assert receiver.recv(256).startswith(b"< frame 123 ")
        finally:
            sender.close()
            receiver.close()


def test_echo_is_answered(hub: SocketcandHub) -> None:
    """'< echo >' in raw mode is answered with '< echo >' (the daemon's keep-alive)."""
    client = _raw_client(hub.port)
    try:
        client.sendall(b"< echo >")
        assert client.recv(256) == b"< echo >"
    finally:
        client.close()


def test_a_client_that_stops_reading_is_disconnected() -> None:
    """A receiver whose pending output exceeds the limit is dropped and counted; the sender keeps being served."""
    with SocketcandHub(max_send_buffer_bytes=16_384) as hub:
        stalled = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connect: small window
        stalled.settimeout(RECV_TIMEOUT_S)
        stalled.connect(("127.0.0.1", hub.port))
        assert stalled.recv(256) == b"< hi >"
        stalled.sendall(b"< open vcan0 >")
        assert stalled.recv(256) == b"< ok >"
        stalled.sendall(b"< rawmode >")
        assert stalled.recv(256) == b"< ok >"
        sender = _raw_client(hub.port)
        burst = b"< send 123 8 11 22 33 44 55 66 77 88 >" * 1000
        deadline_s = time.monotonic() + 5.0
        try:
            while hub.stats().slow_client_disconnects == 0 and time.monotonic() < deadline_s:
                sender.sendall(burst)
            sender.sendall(b"< echo >")
            # The echo is answered after every frame the sender queued before it: on a loaded 2-core
            # machine that backlog (up to 5 s of bursts) takes the hub seconds, so this wait is a
            # liveness bound, not a timing figure (it was RECV_TIMEOUT_S and timed out under load).
            sender.settimeout(BACKLOG_TIMEOUT_S)
            assert sender.recv(256) == b"< echo >"  # still served
            stats = hub.stats()
            assert stats.slow_client_disconnects == 1
            assert stats.clients_connected == 1
        finally:
            sender.close()
            stalled.close()


def test_stop_leaves_no_thread_or_listening_socket() -> None:
    """After stop() the hub thread is gone, the port refuses connections and clients see end-of-stream."""
    hub = SocketcandHub()
    port = hub.start()
    client = _raw_client(port)
    hub.stop()
    try:
        assert not hub.running
        assert not [t for t in threading.enumerate() if t.name == f"socketcand-hub:{port}"]
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection(("127.0.0.1", port), timeout=RECV_TIMEOUT_S).close()
        assert client.recv(256) == b""
    finally:
        client.close()


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.10", "::1", "example.com"])
def test_hub_refuses_a_non_loopback_host(host: str) -> None:
    """The hub binds only IPv4 loopback; any other host is a ValueError naming it."""
    with pytest.raises(ValueError, match=host.replace(".", r"\.")):
        SocketcandHub(host=host)


def test_open_bus_refuses_udp_multicast() -> None:
    """udp_multicast is never used: asking for it is a ValueError that names it."""
    with pytest.raises(ValueError, match="udp_multicast"):
        open_bus(BusConfig("udp_multicast", "239.74.163.2"))


def test_open_bus_refuses_a_non_loopback_socketcand_host() -> None:
    """A socketcand host off this machine is refused with a ValueError naming the host."""
    with pytest.raises(ValueError, match=r"10\.0\.0\.7"):
        open_bus(BusConfig("socketcand", "vcan0", "10.0.0.7", 29536))


def test_socketcand_needs_host_and_port() -> None:
    """A socketcand configuration without host or port is refused."""
    with pytest.raises(ValueError, match="host and port"):
        BusConfig("socketcand", "vcan0", "127.0.0.1", None)


def test_virtual_buses_exchange_frames_in_process() -> None:
    """Two virtual buses on one channel see each other's frames, not their own."""
    config = BusConfig("virtual", "test-socketcand-hub-virtual")
    a, b = open_bus(config), open_bus(config)
    try:
        a.send(_message(0x321, b"\x05\x06"))
        got = _recv(b)
        assert (got.arbitration_id, bytes(got.data)) == (0x321, b"\x05\x06")
        assert a.recv(timeout=QUIET_S) is None
    finally:
        a.shutdown()
        b.shutdown()


def test_socketcan_is_passed_to_python_can_unchanged(monkeypatch: pytest.MonkeyPatch) -> None:
    """socketcan (a rig's vcan0/can0) reaches python-can with exactly its interface and channel."""
    calls: list[dict[str, object]] = []
    monkeypatch.setattr(transports.can, "Bus", lambda **kwargs: calls.append(kwargs))
    open_bus(BusConfig("socketcan", "can0"))
    assert calls == [{"interface": "socketcan", "channel": "can0"}]


def test_throughput_of_10000_frames_between_two_clients(connect) -> None:
    """10 000 frames one way between two clients all arrive in order; prints the measured rate (a figure, not a limit)."""
    n_frames = 10_000
    sender, receiver = connect(), connect()
    messages = [_message(i & 0x7FF, i.to_bytes(4, "big")) for i in range(n_frames)]
    transmit = threading.Thread(target=lambda: [sender.send(m) for m in messages])
    start_s = time.perf_counter()
    transmit.start()
    received = [_recv(receiver) for _ in range(n_frames)]
    elapsed_s = time.perf_counter() - start_s
    transmit.join(timeout=RECV_TIMEOUT_S)
    assert [int.from_bytes(m.data, "big") for m in received] == list(range(n_frames))
    print(f"\nsocketcand hub: {n_frames} frames one way in {elapsed_s:.3f} s = {n_frames / elapsed_s:,.0f} frames/s")


@pytest.mark.parametrize("text", ["socketcand:127.0.0.1:29536:vcan3", "socketcan:can0", "virtual:fsil-v2"])
def test_a_bus_spec_reads_and_writes_the_flight_computers_can_form(text: str) -> None:
    """BusConfig.parse and .spec are inverse on the `python -m fsw --can` forms, and what the supervisor
    hands a child is what the child's parser (fsw.rig.CanSpec) reads."""
    assert BusConfig.parse(text).spec == text
    assert CanSpec.parse(BusConfig.parse(text).spec).text == text


@pytest.mark.parametrize("host", ["127.evil.example", "10.0.0.7", "::1"])
def test_a_socketcand_spec_names_a_loopback_address(host: str) -> None:
    """A socketcand host that is not 127.0.0.0/8 or localhost is refused by the one grammar."""
    with pytest.raises(ValueError, match="loopback|expected"):
        CanSpec.parse(f"socketcand:{host}:29536:vcan0")


def test_rig_buses_give_each_vehicle_its_own_channel() -> None:
    """{N} becomes the vehicle id: socketcan:vcan{N} for vehicles 0, 1, 6 is vcan0, vcan1, vcan6."""
    buses = transports.rig_buses("socketcan:vcan{N}", [0, 1, 6])
    assert [(b.interface, b.channel) for b in buses] == [("socketcan", "vcan0"), ("socketcan", "vcan1"),
                                                         ("socketcan", "vcan6")]
    assert transports.rig_buses("socketcan:can0", [0])[0].channel == "can0"    # one vehicle: no {N} needed
