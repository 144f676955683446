"""The rig link: what a test rig exchanges with a flight computer besides its buses.

On a HIL rig the simulator host also plays the vehicle's radio modem and the test operator, and
it records what the flight software reports about itself (a debug telemetry port). Here that
link is a pipe between the supervisor (simhost) and the flight-software process
(``python -m fsw``): length-prefixed pickles of the dataclasses below, one stream each way.
The pipe is trusted (parent and child of one run); nothing else may write to it.

Lockstep, per tick k (``docs/architecture.md``, "Lockstep over CAN, in one process or across processes"):

1. supervisor -> FSW: :class:`RigTick` k (radio frames delivered, operator commands, rate-group
   hangs), then on CAN the sensor frames and SYNC(k);
2. FSW: runs tick k, answers on CAN with ACT_CMD and ACK(k), then :class:`RigReport` k (its
   outputs: telemetry, events, acks and radio frame; INJECT_FAILURE requests; MAVLink traffic).

Start-up: the FSW sends :class:`RigHello` once its bus and MAVLink ports are open. Shutdown: the
supervisor sends :class:`RigStop`; the FSW answers :class:`RigFinal` and exits. End of input (the
supervisor died) also ends the FSW, so a crash leaves no orphan. In free-running mode
(``--clock wall``) the same messages flow without the per-tick pairing.

Interface: :func:`write_message` ``(stream, message)``, :func:`read_message` ``(stream) ->
message | None`` (None at end of input), the message dataclasses,
:func:`config_to_json` / :func:`config_from_json` for the :class:`~fsw.interface.VehicleConfig`
a flight computer is launched with, and :class:`CanSpec`, the bus it is launched on (``python -m
fsw --can``: ``virtual:CHANNEL``, ``socketcand:HOST:PORT:CHANNEL`` with HOST a loopback address,
``socketcan:CHANNEL``; ``CanSpec.parse(text)``, ``spec.text``, ``spec.open()``), with
:func:`require_loopback_ipv4`, the one loopback check of both sides (the simulator's hub too). Times are simulated seconds; ``tick`` counts 0.01 s.
"""
from __future__ import annotations

import ipaddress
import json
import pickle
import struct
from dataclasses import asdict, dataclass, field
from typing import Any, BinaryIO

import can
from can.interfaces.socketcand.socketcand import SocketCanDaemonBus, convert_can_message_to_ascii_message

from fsw.interface import (Command, Corridor, FailureAnswer, FailureRequest, FswOutputs, NeighborMsg, RecoveryRuleSpec,
                           SphereObstacle, VehicleConfig)

@dataclass(frozen=True, slots=True)
class CanSpec:
    """A flight computer's bus (``python -m fsw --can``): python-can interface, channel, and for
    socketcand the server's loopback host and TCP port."""

    interface: str
    channel: str
    host: str | None = None
    port: int | None = None

    @classmethod
    def parse(cls, text: str) -> CanSpec:
        """ValueError naming the text and what is wrong with it."""
        parts = text.split(":")
        kind = parts[0]
        if kind in ("virtual", "socketcan") and len(parts) == 2 and parts[1]:
            return cls(kind, parts[1])
        if kind == "socketcand" and len(parts) == 4 and parts[3]:
            host, port_text, channel = parts[1], parts[2], parts[3]
            try:
                require_loopback_ipv4(host)
            except ValueError as exc:
                raise ValueError(f"{text}: {exc}") from None
            if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
                raise ValueError(f"{text}: port {port_text!r} is not 1..65535")
            return cls(kind, channel, host, int(port_text))
        raise ValueError(f"{text}: expected virtual:CHANNEL, socketcand:HOST:PORT:CHANNEL or socketcan:CHANNEL")

    @property
    def text(self) -> str:
        """The ``--can`` form (``CanSpec.parse(spec.text) == spec``)."""
        if self.interface == "socketcand":
            return f"socketcand:{self.host}:{self.port}:{self.channel}"
        return f"{self.interface}:{self.channel}"

    def open(self) -> can.BusABC:
        if self.interface == "socketcand":
            return SocketcandBus(channel=self.channel, host=self.host, port=self.port)
        if self.interface == "virtual":
            return can.Bus(interface="virtual", channel=self.channel, receive_own_messages=False)
        return can.Bus(interface="socketcan", channel=self.channel)


class SocketcandBus(SocketCanDaemonBus):
    """python-can's socketcand client that can also write several frames in one TCP write (:func:`send_frames`).

    Why: python-can writes each frame with its own ``sendall``. A lockstep tick's frames (a vehicle's sensor
    frames and SYNC one way, ACT_CMD and ACK the other) are one burst whose round trip gates the tick, and
    each separate write is a wake-up of the hub and of the reader, and of the hub's thread, which shares the
    simulator's interpreter: written at once they cost one. The bytes on the wire are the same
    ``< send ... >`` commands, in the same order."""

    def send_many(self, messages: list[can.Message]) -> None:
        if messages:
            self._tcp_send("".join([convert_can_message_to_ascii_message(msg) for msg in messages]))


def send_frames(bus: can.BusABC, messages: list[can.Message]) -> None:
    """Every frame of ``messages`` on ``bus``, in order: one write on a :class:`SocketcandBus`, one
    ``send`` per frame on any other bus."""
    send_many = getattr(bus, "send_many", None)
    if send_many is not None:
        send_many(messages)
        return
    for msg in messages:
        bus.send(msg)


def require_loopback_ipv4(host: str) -> str:
    """The IPv4 loopback address ``host`` names (``localhost`` is 127.0.0.1).

    Raises ValueError naming ``host`` for anything else, including IPv6 ``::1``:
    python-can's socketcand client connects over IPv4 only.
    """
    if host == "localhost":
        return "127.0.0.1"
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise ValueError(f"host {host!r} is not a loopback IPv4 address") from None
    if address.version != 4 or not address.is_loopback:
        raise ValueError(f"host {host!r} is not a loopback IPv4 address (127.0.0.0/8)")
    return host


_HEADER = struct.Struct("<I")
MAX_MESSAGE_BYTES = 64 << 20


@dataclass(frozen=True, slots=True)
class RigHello:
    """The flight computer is up: its vehicle id, process id and the MAVLink port it bound (0: none)."""

    vehicle_id: int
    pid: int
    mavlink_port: int


@dataclass(frozen=True, slots=True)
class RigTick:
    """Tick ``tick``'s inputs that do not travel on CAN: radio frames, operator commands, the
    software-hang fault (``hangs``: (rate group Hz, hung) pairs to apply before the tick), and the
    host's answers to earlier INJECT_FAILURE requests (``failure_answers``, acked over MAVLink)."""

    tick: int
    radio_rx: tuple[NeighborMsg, ...] = ()
    commands: tuple[Command, ...] = ()
    hangs: tuple[tuple[float, bool], ...] = ()
    failure_answers: tuple[FailureAnswer, ...] = ()


@dataclass(frozen=True, slots=True)
class RigReport:
    """What the flight software reported for tick ``tick``; ``mavlink``: (t_s, "in"/"out", datagram)."""

    tick: int
    outputs: FswOutputs
    failure_requests: tuple[FailureRequest, ...] = ()
    mavlink: tuple[tuple[float, str, bytes], ...] = ()


@dataclass(frozen=True, slots=True)
class RigStop:
    """End the run."""


@dataclass(frozen=True, slots=True)
class RigFinal:
    """The flight computer's last words: rate-group telemetry (name, cycles, slips, max time s) and,
    free-running, its clock's lateness statistics."""

    rate_groups: tuple[dict[str, Any], ...] = ()
    clock: dict[str, Any] = field(default_factory=dict)


def write_message(stream: BinaryIO, message: object) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def read_message(stream: BinaryIO) -> object | None:
    """The next message, or None at the end of input (the other side closed the pipe)."""
    header = _read_exactly(stream, _HEADER.size)
    if header is None:
        return None
    (size,) = _HEADER.unpack(header)
    if size > MAX_MESSAGE_BYTES:
        raise ValueError(f"rig message of {size} bytes exceeds {MAX_MESSAGE_BYTES}")
    data = _read_exactly(stream, size)
    if data is None:
        return None
    return pickle.loads(data)   # noqa: S301 - the rig pipe is trusted (see the module docstring)


def _read_exactly(stream: BinaryIO, size: int) -> bytes | None:
    chunks, left = [], size
    while left > 0:
        chunk = stream.read(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


# ---- the launch configuration as JSON ------------------------------------------------------------
def config_to_json(config: VehicleConfig, params: dict[str, float]) -> str:
    """A vehicle's launch configuration and parameter overrides, as the file a flight computer reads."""
    return json.dumps({"config": asdict(config), "params": dict(params)}, indent=1, sort_keys=True)


def config_from_json(text: str) -> tuple[VehicleConfig, dict[str, float]]:
    """Inverse of :func:`config_to_json`; a KeyError or TypeError names a missing or bad field."""
    doc = json.loads(text)
    c = doc["config"]
    obstacles = tuple(SphereObstacle(tuple(o["center_m"]), o["radius_m"]) for o in c["obstacles"])
    corridor = Corridor(**c["corridor"]) if c["corridor"] is not None else None
    recovery = (tuple(RecoveryRuleSpec(r["detector"], r["fault_id"], r["source_kind"], tuple(r["escalation"]))
                      for r in c["recovery"]) if c["recovery"] is not None else None)
    config = VehicleConfig(
        vehicle_id=c["vehicle_id"], leader_id=c["leader_id"],
        waypoints_m=tuple(tuple(w) for w in c["waypoints_m"]), guidance=c["guidance"], control=c["control"],
        formation_offsets_m=tuple((vid, tuple(off)) for vid, off in c["formation_offsets_m"]),
        obstacles=obstacles, corridor=corridor, recovery=recovery, airframe=c["airframe"])
    return config, {k: float(v) for k, v in doc["params"].items()}
