"""A socketcand-protocol hub on loopback: CAN buses between processes on one machine.

Interface
---------
:class:`SocketcandHub` ``(host="127.0.0.1", port=0, channels=("vcan0",), ...)`` is a
TCP server speaking enough of the socketcand ASCII protocol (the daemon in front of
a SocketCAN interface, https://github.com/linux-can/socketcand, ``doc/protocol.md``)
for python-can's stock ``socketcand`` client interface
(``can/interfaces/socketcand/socketcand.py`` in python-can 4.6). ``start()`` binds,
starts one background thread (a :mod:`selectors` loop) and returns the bound TCP
port; ``stop()`` closes every socket and joins the thread; the hub is a context
manager. :meth:`SocketcandHub.stats` returns a :class:`HubStats` snapshot.

Each channel is a broadcast bus. A frame one client sends is delivered to every
*other* client in raw mode on that channel, never back to its sender: that is what
the real daemon does (its CAN_RAW socket does not receive its own frames, while
other sockets on the interface do), what python-can's ``virtual`` bus does by
default (``receive_own_messages=False``), and what python-can's socketcand client
assumes (it has no local-echo option and marks every received frame ``is_rx``).

Wire protocol (every message is ``< ... >``; no newlines; whitespace between
messages is ignored)
--------------------------------------------------------------------------------
- hub on connect: ``< hi >``
- client ``< open CHANNEL >``: hub ``< ok >`` (mode BCM), or for a channel it does
  not serve ``< error could not open bus >`` and closes the connection.
- client ``< rawmode >``: hub ``< ok >`` (mode RAW: every frame on the channel is
  delivered); ``< bcmmode >``: hub ``< ok >`` (delivery stops).
- client ``< send ID LEN B0 .. B7 >``: one classic frame. ``ID`` is hex, 1..3 digits
  for an 11-bit id (at most 7FF) or exactly 8 digits for a 29-bit id (at most
  1FFFFFFF); ``LEN`` 0..8 (decimal, as the daemon parses it; python-can writes it
  in hex, identical for 0..8); exactly ``LEN`` data bytes of 1..2 hex digits each.
  Accepted in BCM and RAW mode, as by the daemon.
- hub ``< frame ID SECONDS.USECONDS DATA >`` to receivers: ``ID`` as ``%03X`` or
  ``%08X`` (python-can decides 11/29 bit from the id's length: 3 digits means
  11-bit), the hub's receive time, and the data as one run of upper-case hex digits
  (``%02X`` per byte). With no data the line is ``< frame 123 1.000000  >``: the
  double space is required, python-can's parser splits the body into three fields.
- client ``< echo >``: hub ``< echo >``.

Deliberate differences from the daemon: commands this hub does not implement (BCM
``add``/``update``/``delete``/``filter``/``subscribe``, ``sendrtr``, ``fdsend``,
control and ISO-TP modes) and malformed commands are dropped and counted in
``HubStats.malformed_commands``; after ``open`` no error reply is sent, because
python-can's client would parse ``< error unknown command >`` as an error frame and
raise ``CanError`` from ``recv``. Bytes outside ``< >``, non-ASCII bytes, and an
unterminated command longer than ``max_command_bytes`` are counted the same way.

Handshake hold: python-can reads the ``< ok >`` that answers ``< rawmode >`` with a
single ``recv(256)`` and requires it to be exactly that string, so frames must not
follow it in the same TCP read. The hub therefore queues, but does not send, frames
to a client for ``raw_hold_s`` (wall-clock seconds, default 0.02) after that
``< ok >``; nothing is lost, frames arrive slightly late.

Bounded buffers: a client whose pending output exceeds ``max_send_buffer_bytes``
(default 1 MiB) has stopped reading; it is disconnected and counted in
``HubStats.slow_client_disconnects``. Input is bounded by ``max_command_bytes``.

Loopback only: ``host`` must be an IPv4 loopback address (127.0.0.0/8) or
``localhost`` (python-can's client is IPv4-only); anything else is a ValueError.

Times: frame timestamps come from ``clock_s`` (seconds since the Unix epoch,
default :func:`time.time`, like the daemon's kernel receive timestamps); the
handshake hold uses :func:`time.monotonic`. This is rig transport, not fsw logic.
"""
from __future__ import annotations

import re
import selectors
import socket
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable

from fsw.rig import require_loopback_ipv4   # the one loopback check of both sides

DEFAULT_MAX_SEND_BUFFER_BYTES = 1 << 20
DEFAULT_MAX_COMMAND_BYTES = 512
DEFAULT_RAW_HOLD_S = 0.02
MAX_CHANNEL_NAME_CHARS = 16  # the daemon's limit on a bus name
_RECV_CHUNK_BYTES = 1 << 16
_JOIN_TIMEOUT_S = 5.0

_SFF_ID = re.compile(r"[0-9A-Fa-f]{1,3}")
_EFF_ID = re.compile(r"[0-9A-Fa-f]{8}")
_LEN = re.compile(r"[0-9]{1,2}")
_BYTE = re.compile(r"[0-9A-Fa-f]{1,2}")
_CHANNEL = re.compile(r"[A-Za-z0-9_.:-]+")

_MODE_NO_BUS = "nobus"
_MODE_BCM = "bcm"
_MODE_RAW = "raw"

_HI = b"< hi >"
_OK = b"< ok >"
_ECHO = b"< echo >"
_OPEN_REFUSED = b"< error could not open bus >"
_UNKNOWN = b"< error unknown command >"


@dataclass(frozen=True, slots=True)
class CanFrame:
    """One classic CAN frame as the hub sees it: 11- or 29-bit id, 0..8 data bytes."""

    arbitration_id: int
    is_extended_id: bool
    data: bytes


@dataclass(frozen=True, slots=True)
class HubStats:
    """Counters since ``start()``.

    ``frames_received``: valid ``send`` commands; ``frames_delivered``: frame lines
    queued to receivers (one frame to three receivers counts three);
    ``malformed_commands``: dropped input (syntax errors, unsupported commands,
    bytes outside ``< >``, over-long or non-ASCII input); ``refused_opens``: ``open``
    of a channel the hub does not serve; ``slow_client_disconnects``: clients dropped
    because their send buffer exceeded the limit.
    """

    clients_accepted: int
    clients_connected: int
    frames_received: int
    frames_delivered: int
    malformed_commands: int
    refused_opens: int
    slow_client_disconnects: int


def parse_send(tokens: list[str]) -> CanFrame | None:
    """The frame in a ``send`` command split into tokens (``["send", ID, LEN, ...]``), or None if malformed."""
    if len(tokens) < 3 or tokens[0] != "send":
        return None
    id_text, len_text, byte_texts = tokens[1], tokens[2], tokens[3:]
    is_extended = _EFF_ID.fullmatch(id_text) is not None
    if not is_extended and _SFF_ID.fullmatch(id_text) is None:
        return None
    arbitration_id = int(id_text, 16)
    if arbitration_id > (0x1FFFFFFF if is_extended else 0x7FF):
        return None
    if _LEN.fullmatch(len_text) is None:
        return None
    length = int(len_text)
    if length > 8 or len(byte_texts) != length:
        return None
    if not all(_BYTE.fullmatch(b) for b in byte_texts):
        return None
    return CanFrame(arbitration_id, is_extended, bytes(int(b, 16) for b in byte_texts))


def format_frame(frame: CanFrame, t_s: float) -> bytes:
    """The ``< frame ... >`` line the daemon sends for ``frame`` received at ``t_s`` (epoch seconds)."""
    id_text = f"{frame.arbitration_id:08X}" if frame.is_extended_id else f"{frame.arbitration_id:03X}"
    seconds, useconds = divmod(round(t_s * 1e6), 1_000_000)
    return f"< frame {id_text} {seconds}.{useconds:06d} {frame.data.hex().upper()} >".encode("ascii")


class _Client:
    """One TCP connection: its buffers and its protocol state (owned by the hub thread)."""

    __slots__ = ("sock", "inbuf", "outbuf", "mode", "channel", "hold_until_s", "closed", "writing", "skipping")

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.mode = _MODE_NO_BUS
        self.channel: str | None = None
        self.hold_until_s = 0.0
        self.closed = False
        self.writing = False  # registered for EVENT_WRITE
        self.skipping = False  # inside an over-long run already counted as malformed


class _Counters:
    """Mutable counters, written by the hub thread under ``lock``."""

    __slots__ = ("accepted", "received", "delivered", "malformed", "refused", "slow")

    def __init__(self) -> None:
        self.accepted = self.received = self.delivered = 0
        self.malformed = self.refused = self.slow = 0


def _quickack(sock: socket.socket) -> None:
    """Acknowledge at once, as the daemon's tcp_quickack() does.

    Why: a client without TCP_NODELAY (python-can's default) holds its next small
    frame until our ACK arrives, and a delayed ACK costs up to 40 ms. Linux resets
    the flag after use, so it is set after every read. No-op where unsupported.
    """
    option = getattr(socket, "TCP_QUICKACK", None)
    if option is not None:
        try:
            sock.setsockopt(socket.IPPROTO_TCP, option, 1)
        except OSError:
            pass


def _validate_channels(channels: Iterable[str]) -> tuple[str, ...]:
    names = tuple(channels)
    if not names:
        raise ValueError("a hub needs at least one channel")
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate channel names in {names!r}")
    for name in names:
        if len(name) > MAX_CHANNEL_NAME_CHARS or _CHANNEL.fullmatch(name) is None:
            raise ValueError(
                f"channel {name!r}: 1..{MAX_CHANNEL_NAME_CHARS} characters of letters, digits, _.:-"
            )
    return names


class SocketcandHub:
    """A socketcand-protocol server on loopback; each channel a broadcast CAN bus.

    ``host``: IPv4 loopback address to bind; ``port``: TCP port, 0 for an ephemeral
    one; ``channels``: the bus names clients may ``open``;
    ``max_send_buffer_bytes``: pending output beyond which a client is dropped;
    ``max_command_bytes``: longest accepted command; ``raw_hold_s``: wall-clock
    seconds frames are held after the ``rawmode`` acknowledgement; ``clock_s``: the
    frame timestamp source (epoch seconds).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        channels: Iterable[str] = ("vcan0",),
        *,
        max_send_buffer_bytes: int = DEFAULT_MAX_SEND_BUFFER_BYTES,
        max_command_bytes: int = DEFAULT_MAX_COMMAND_BYTES,
        raw_hold_s: float = DEFAULT_RAW_HOLD_S,
        clock_s: Callable[[], float] = time.time,
    ) -> None:
        self._host = require_loopback_ipv4(host)
        if not 0 <= port <= 65535:
            raise ValueError(f"port {port} is outside 0..65535")
        if max_send_buffer_bytes <= 0 or max_command_bytes <= 0 or raw_hold_s < 0:
            raise ValueError("buffer limits must be positive and raw_hold_s non-negative")
        self._requested_port = port
        self._channels = _validate_channels(channels)
        self._max_send_buffer_bytes = max_send_buffer_bytes
        self._max_command_bytes = max_command_bytes
        self._raw_hold_s = raw_hold_s
        self._clock_s = clock_s
        self._lock = threading.Lock()
        self._counters = _Counters()
        self._listener: socket.socket | None = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._selector: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._port: int | None = None
        # Hub-thread state: raw-mode receivers per channel (lists keep delivery order fixed).
        self._clients: list[_Client] = []
        self._receivers: dict[str, list[_Client]] = {name: [] for name in self._channels}
        self._pending: list[_Client] = []  # clients with output queued this pass

    # ------------------------------------------------------------------ public API

    @property
    def host(self) -> str:
        """The bound loopback address."""
        return self._host

    @property
    def port(self) -> int:
        """The bound TCP port (only after ``start()``)."""
        if self._port is None:
            raise RuntimeError("the hub is not started")
        return self._port

    @property
    def channels(self) -> tuple[str, ...]:
        """The channel names clients may open."""
        return self._channels

    @property
    def running(self) -> bool:
        """True between ``start()`` and ``stop()``."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> int:
        """Bind, listen, start the hub thread; returns the bound port."""
        if self._thread is not None:
            raise RuntimeError("a hub starts once")
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((self._host, self._requested_port))
            listener.listen(16)
            listener.setblocking(False)
        except OSError:
            listener.close()
            raise
        self._listener = listener
        self._port = listener.getsockname()[1]
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._selector = selectors.DefaultSelector()
        self._selector.register(listener, selectors.EVENT_READ, "listener")
        self._selector.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._thread = threading.Thread(target=self._run, name=f"socketcand-hub:{self._port}", daemon=True)
        self._thread.start()
        return self._port

    def stop(self) -> None:
        """Close every socket and join the hub thread. Idempotent."""
        thread = self._thread
        if thread is None or self._stopping:
            return
        self._stopping = True
        assert self._wake_w is not None
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass
        thread.join(_JOIN_TIMEOUT_S)
        if thread.is_alive():
            raise RuntimeError("socketcand hub thread did not stop")
        self._wake_w.close()

    def stats(self) -> HubStats:
        """A snapshot of the counters."""
        with self._lock:
            c = self._counters
            return HubStats(
                clients_accepted=c.accepted,
                clients_connected=len(self._clients),
                frames_received=c.received,
                frames_delivered=c.delivered,
                malformed_commands=c.malformed,
                refused_opens=c.refused,
                slow_client_disconnects=c.slow,
            )

    def __enter__(self) -> SocketcandHub:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ hub thread

    def _run(self) -> None:
        assert self._selector is not None
        try:
            while not self._stopping:
                for key, mask in self._selector.select(self._select_timeout_s()):
                    self._dispatch(key.data, mask)
                self._flush_pending()
        finally:
            self._close_all()

    def _dispatch(self, tag: object, mask: int) -> None:
        if tag == "listener":
            self._accept()
        elif tag == "wake":
            self._drain_wake()
        else:
            client = tag
            assert isinstance(client, _Client)
            if mask & selectors.EVENT_READ and not client.closed:
                self._read(client)
            if mask & selectors.EVENT_WRITE and not client.closed:
                self._pending.append(client)

    def _select_timeout_s(self) -> float | None:
        """Block until the earliest handshake hold expires, or indefinitely."""
        holds = [c.hold_until_s for c in self._pending if c.outbuf and not c.closed]
        if not holds:
            return None
        return max(0.0, min(holds) - time.monotonic())

    def _drain_wake(self) -> None:
        assert self._wake_r is not None
        try:
            self._wake_r.recv(64)
        except BlockingIOError:
            pass

    def _accept(self) -> None:
        assert self._listener is not None and self._selector is not None
        while True:
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            client = _Client(sock)
            self._selector.register(sock, selectors.EVENT_READ, client)
            with self._lock:
                self._clients.append(client)
                self._counters.accepted += 1
            self._queue(client, _HI)

    def _read(self, client: _Client) -> None:
        try:
            data = client.sock.recv(_RECV_CHUNK_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._close(client)
            return
        if not data:
            self._close(client)
            return
        _quickack(client.sock)
        client.inbuf += data
        for body in self._split_commands(client):
            self._handle(client, body)
            if client.closed:
                return

    def _split_commands(self, client: _Client) -> list[bytes]:
        """The complete ``< ... >`` bodies in the client's input; keeps the unterminated tail.

        Framing as the daemon's receive_command(): a command ends at a '>'. It starts
        at the last '<' before that, so junk (counted once as malformed) cannot
        swallow the valid command after it. Whitespace between commands is ignored.
        """
        data = bytes(client.inbuf)
        if client.skipping:
            # The rest of an over-long run, up to the next '<', was counted already.
            start = data.find(b"<")
            if start < 0:
                client.inbuf.clear()
                return []
            data, client.skipping = data[start:], False
        pieces = data.split(b">")
        tail = pieces.pop()
        bodies: list[bytes] = []
        for piece in pieces:
            start = piece.rfind(b"<")
            if start < 0 or piece[:start].strip():
                self._count_malformed()
            if start >= 0:
                bodies.append(piece[start + 1 :])
        if len(tail) > self._max_command_bytes:
            self._count_malformed()
            tail, client.skipping = b"", True
        client.inbuf = bytearray(tail)
        return bodies

    def _handle(self, client: _Client, body: bytes) -> None:
        if len(body) > self._max_command_bytes:
            self._count_malformed()
            return
        try:
            tokens = body.decode("ascii").split()
        except UnicodeDecodeError:
            self._count_malformed()
            return
        if client.mode == _MODE_NO_BUS:
            self._handle_no_bus(client, tokens)
        else:
            self._handle_open(client, tokens)

    def _handle_no_bus(self, client: _Client, tokens: list[str]) -> None:
        if len(tokens) != 2 or tokens[0] != "open":
            # Before open the daemon answers unknown commands; no frames can follow yet.
            self._count_malformed()
            self._queue(client, _UNKNOWN)
            return
        if tokens[1] not in self._receivers:
            with self._lock:
                self._counters.refused += 1
            self._queue(client, _OPEN_REFUSED)
            self._send_now(client)
            self._close(client)
            return
        client.channel = tokens[1]
        client.mode = _MODE_BCM
        self._queue(client, _OK)

    def _handle_open(self, client: _Client, tokens: list[str]) -> None:
        command = tokens[0] if tokens else ""
        if command == "send":
            frame = parse_send(tokens)
            if frame is None:
                self._count_malformed()
            else:
                self._broadcast(client, frame)
        elif command == "rawmode" and len(tokens) == 1:
            self._enter_raw(client)
        elif command == "bcmmode" and len(tokens) == 1:
            self._leave_raw(client)
        elif command == "echo" and len(tokens) == 1:
            self._queue(client, _ECHO)
        else:
            self._count_malformed()

    def _enter_raw(self, client: _Client) -> None:
        self._queue(client, _OK)
        self._send_now(client)
        if client.mode != _MODE_RAW:
            client.mode = _MODE_RAW
            assert client.channel is not None
            self._receivers[client.channel].append(client)
        # Why: python-can must read "< ok >" alone; see the module docstring.
        client.hold_until_s = time.monotonic() + self._raw_hold_s

    def _leave_raw(self, client: _Client) -> None:
        if client.mode == _MODE_RAW:
            assert client.channel is not None
            self._receivers[client.channel].remove(client)
            client.mode = _MODE_BCM
        self._queue(client, _OK)

    def _broadcast(self, sender: _Client, frame: CanFrame) -> None:
        assert sender.channel is not None
        line = format_frame(frame, self._clock_s())
        receivers = [c for c in self._receivers[sender.channel] if c is not sender]
        with self._lock:
            self._counters.received += 1
            self._counters.delivered += len(receivers)
        for receiver in receivers:
            self._queue(receiver, line)
            if len(receiver.outbuf) > self._max_send_buffer_bytes and receiver.hold_until_s <= time.monotonic():
                self._send_now(receiver)
            if len(receiver.outbuf) > self._max_send_buffer_bytes:
                with self._lock:
                    self._counters.slow += 1
                self._close(receiver)

    def _queue(self, client: _Client, line: bytes) -> None:
        if not client.outbuf:
            self._pending.append(client)
        client.outbuf += line

    def _flush_pending(self) -> None:
        """Send what each pending client can take; wait for writability for the rest."""
        pending, self._pending = self._pending, []
        now_s = time.monotonic()
        seen: set[int] = set()
        for client in pending:
            if client.closed or id(client) in seen:
                continue
            seen.add(id(client))
            if client.hold_until_s > now_s:
                self._pending.append(client)  # still inside the handshake hold
                self._want_write(client, False)
                continue
            self._send_now(client)
            if not client.closed:
                self._want_write(client, bool(client.outbuf))

    def _send_now(self, client: _Client) -> None:
        while client.outbuf and not client.closed:
            try:
                sent = client.sock.send(client.outbuf)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self._close(client)
                return
            del client.outbuf[:sent]

    def _want_write(self, client: _Client, want: bool) -> None:
        if want == client.writing:
            return
        assert self._selector is not None
        events = selectors.EVENT_READ | (selectors.EVENT_WRITE if want else 0)
        self._selector.modify(client.sock, events, client)
        client.writing = want

    def _count_malformed(self) -> None:
        with self._lock:
            self._counters.malformed += 1

    def _close(self, client: _Client) -> None:
        if client.closed:
            return
        client.closed = True
        if client.mode == _MODE_RAW and client.channel is not None:
            self._receivers[client.channel].remove(client)
        assert self._selector is not None
        try:
            self._selector.unregister(client.sock)
        except (KeyError, ValueError):
            pass
        client.sock.close()
        with self._lock:
            self._clients.remove(client)

    def _close_all(self) -> None:
        for client in list(self._clients):
            self._close(client)
        assert self._selector is not None and self._listener is not None and self._wake_r is not None
        self._selector.close()
        self._listener.close()
        self._wake_r.close()
