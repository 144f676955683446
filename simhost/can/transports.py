"""CAN transports chosen by configuration: one python-can bus per vehicle.

Interface
---------
- :class:`BusConfig` ``(interface, channel, host=None, port=None)``: which
  python-can interface to open, validated on construction (ValueError).
- :func:`open_bus` ``(config) -> can.BusABC``: opens it. The caller owns the bus
  and calls ``shutdown()``.
- ``BusConfig.parse(text)`` reads the ``python -m fsw --can`` form (``virtual:CHANNEL``,
  ``socketcand:HOST:PORT:CHANNEL``, ``socketcan:CHANNEL``); ``config.spec`` writes it.
- :func:`rig_buses` ``(template, vehicle_ids) -> list[BusConfig]``: the buses of a rig that has
  its own (``fsil run --fsw-process --can TEMPLATE``): ``{N}`` in the template is the vehicle id,
  e.g. ``socketcan:vcan{N}`` or ``socketcand:127.0.0.1:29536:vcan{N}`` (a socketcand daemon).

Interfaces
----------
- ``virtual``: in one process only (python-can keeps its virtual buses in a
  module-level dict); the default for a single-process run. Own frames are not
  received back (``receive_own_messages=False``), as on the other transports.
  :func:`open_bus` opens a :class:`CopyingVirtualBus` (python-can's, with a cheaper copy).
- ``socketcand``: python-can's socketcand client, between processes on one
  machine, against :class:`~simhost.can.socketcand_hub.SocketcandHub` or the real
  socketcand daemon. ``host`` (an IPv4 loopback address or ``localhost``) and
  ``port`` are required; other hosts are refused with a ValueError naming them.
- ``socketcan``: passed to python-can unchanged (``vcan0``/``can0`` on a rig with
  kernel CAN support; these development machines have none). No host or port.

``udp_multicast`` is refused outright: it sends to a multicast group, off this
machine. Other python-can interfaces are refused until a rig needs one.

No units: channels are names, ports TCP port numbers.
"""
from __future__ import annotations

import queue
import time
from dataclasses import dataclass

import can
from can.interfaces.virtual import VirtualBus, channels_lock

from fsw.rig import CanSpec, require_loopback_ipv4

SUPPORTED_INTERFACES = ("virtual", "socketcand", "socketcan")
_NETWORKED_INTERFACES = ("socketcand",)


@dataclass(frozen=True, slots=True)
class BusConfig:
    """One vehicle's CAN bus: python-can ``interface`` name, ``channel`` name, and
    for ``socketcand`` the server's loopback ``host`` and TCP ``port``."""

    interface: str
    channel: str
    host: str | None = None
    port: int | None = None

    def __post_init__(self) -> None:
        _check_interface(self.interface)
        if not self.channel:
            raise ValueError("a CAN bus needs a channel name")
        if self.interface in _NETWORKED_INTERFACES:
            _check_endpoint(self.interface, self.host, self.port)
        elif self.host is not None or self.port is not None:
            raise ValueError(f"interface {self.interface!r} takes no host or port")

    @classmethod
    def parse(cls, text: str) -> BusConfig:
        """The flight computer's ``--can`` form (:class:`fsw.rig.CanSpec`, one grammar for both sides);
        ValueError naming the text and what is wrong."""
        spec = CanSpec.parse(text)
        try:
            return cls(spec.interface, spec.channel, spec.host, spec.port)
        except ValueError as exc:
            raise ValueError(f"{text}: {exc}") from None

    @property
    def spec(self) -> str:
        """The ``--can`` form of this bus (what ``python -m fsw --can`` takes)."""
        return CanSpec(self.interface, self.channel, self.host, self.port).text


def _check_interface(interface: str) -> None:
    if interface == "udp_multicast":
        raise ValueError(
            "interface 'udp_multicast' is refused: it sends to a multicast group off this "
            "machine; use 'socketcand' with a SocketcandHub on 127.0.0.1 between processes"
        )
    if interface not in SUPPORTED_INTERFACES:
        raise ValueError(f"interface {interface!r} is not one of {SUPPORTED_INTERFACES}")


def _check_endpoint(interface: str, host: str | None, port: int | None) -> None:
    if host is None or port is None:
        raise ValueError(f"interface {interface!r} needs both host and port")
    require_loopback_ipv4(host)
    if not 1 <= port <= 65535:
        raise ValueError(f"port {port} is outside 1..65535")


def rig_buses(template: str, vehicle_ids: list[int]) -> list[BusConfig]:
    """One bus per vehicle from a ``--can`` template whose ``{N}`` is the vehicle id. Refused
    (ValueError): a malformed or unsupported spec, ``virtual`` (it does not cross processes), and a
    template without ``{N}`` for more than one vehicle (the ICD's ids are the same on every bus)."""
    if "{N}" not in template and len(vehicle_ids) > 1:
        raise ValueError(f"{template}: {len(vehicle_ids)} vehicles need a bus each: put {{N}} (the vehicle id) "
                         "in the channel, e.g. socketcan:vcan{N}")
    buses = [BusConfig.parse(template.replace("{N}", str(vid))) for vid in vehicle_ids]
    if buses and buses[0].interface == "virtual":
        raise ValueError(f"{template}: python-can's virtual buses live in one process; the flight-software "
                         "processes need socketcand or socketcan")
    if len(set(buses)) < len(buses):
        raise ValueError(f"{template}: gives two vehicles the same bus; put {{N}} in the channel")
    return buses


class CopyingVirtualBus(VirtualBus):
    """python-can's virtual bus whose ``send`` copies each frame with :class:`can.Message`'s constructor
    instead of ``copy.deepcopy``: the same fields and the same fresh ``bytearray`` for every receiver, so
    nothing a receiver does to its frame reaches another, but without deepcopy's generic machinery, which
    was a tenth of a seven-vehicle flight over the virtual buses (the simulator's end sends a vehicle's
    dozen sensor frames a tick). It shares python-can's channels: any virtual bus on the channel, this class or
    python-can's own (a flight computer's, opened by ``fsw.rig``), receives its frames, and it theirs.

    Its receive queue is a :class:`queue.SimpleQueue` (implemented in C) in place of python-can's
    ``queue.Queue`` (a Python condition variable on every put and get): unbounded as python-can's default
    (``rx_queue_size=0``), first in first out, and it takes the same ``put(item, block, timeout)`` and
    ``get(block, timeout)`` calls, raising ``queue.Empty`` on a timeout."""

    def __init__(self, channel: str, receive_own_messages: bool = False) -> None:
        super().__init__(channel=channel, receive_own_messages=receive_own_messages)
        fast: queue.SimpleQueue = queue.SimpleQueue()
        with channels_lock:             # python-can's lock over its channel lists
            self.channel[self.channel.index(self.queue)] = fast
            self.queue = fast           # type: ignore[assignment]

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            copy = can.Message(timestamp=timestamp, arbitration_id=msg.arbitration_id,
                               is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                               is_error_frame=msg.is_error_frame, channel=self.channel_id, dlc=msg.dlc,
                               data=bytearray(msg.data), is_fd=msg.is_fd, is_rx=bus_queue is not self.queue,
                               bitrate_switch=msg.bitrate_switch, error_state_indicator=msg.error_state_indicator,
                               check=False)
            try:
                bus_queue.put(copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the python-can bus ``config`` describes (the simulator's end of a virtual bus:
    :class:`CopyingVirtualBus`)."""
    if config.interface == "virtual":
        return CopyingVirtualBus(channel=config.channel, receive_own_messages=False)
    if config.interface == "socketcand":
        assert config.host is not None and config.port is not None
        return CanSpec("socketcand", config.channel, require_loopback_ipv4(config.host), config.port).open()
    return can.Bus(interface=config.interface, channel=config.channel)
