"""A pymavlink ground station that waits in simulated time, beside a :class:`harness.Flight`.

    flight = Flight(operator=False, mavlink=MavlinkOptions(ORIGIN, gcs_port_base=17540, bind_port_base=17580))
    gcs = Gcs(flight, gcs_port=17540, vehicle_port=17580)
    ack = gcs.command(400, 1)                          # arm; waits for its COMMAND_ACK
    gcs.await_message("HEARTBEAT", within_s=2, where=lambda m: m.base_mode & 128)

Every wait steps the flight one 100 Hz tick at a time; the vehicle's endpoint reads what was
sent on its next tick and its replies are on this socket when the tick returns (loopback UDP),
so a test is repeatable in simulated time. The station is system 245, component 190, as MAVSDK.
"""
from __future__ import annotations

import itertools
import math
import socket
from collections import defaultdict
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink2

from harness import Flight


class Inbox:
    """The messages received and not yet taken, by type, each tagged with its arrival order: a wait
    looks only at the types it waits for (a stream's thousands of samples are not scanned for a
    COMMAND_ACK), and a wait on several types still takes the earliest match."""

    def __init__(self) -> None:
        self._by_type: defaultdict[str, list[tuple[int, Any]]] = defaultdict(list)
        self._order = itertools.count()

    def append(self, msg: Any) -> None:
        self._by_type[msg.get_type()].append((next(self._order), msg))

    def clear(self, kinds: tuple[str, ...] | None = None) -> None:
        """Forget every message, or those of ``kinds``."""
        if kinds is None:
            self._by_type.clear()
        for kind in kinds or ():
            self._by_type.pop(kind, None)

    def take(self, kinds: tuple[str, ...], where: Callable[[Any], bool]) -> Any | None:
        """The earliest message of one of ``kinds`` that ``where`` accepts, removed; None if none has arrived."""
        best: tuple[int, list, int] | None = None
        for kind in kinds:
            queue = self._by_type.get(kind, ())
            for i, (order, msg) in enumerate(queue):
                if best is not None and order > best[0]:
                    break
                if where(msg):
                    best = (order, queue, i)
                    break
        if best is None:
            return None
        _, queue, i = best
        return queue.pop(i)[1]


class Gcs:
    def __init__(self, flight: Flight, gcs_port: int, vehicle_port: int, heartbeat_period_s: float | None = 1.0) -> None:
        self.flight = flight
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", gcs_port))
        self.sock.setblocking(False)
        self.vehicle_addr = ("127.0.0.1", vehicle_port)
        self.mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
        self.mav.robust_parsing = True
        self.inbox = Inbox()
        self.heartbeat_period_s = heartbeat_period_s
        self._next_heartbeat_s = 0.0
        flight.on_step.append(self._on_tick)

    @property
    def next_heartbeat_s(self) -> float:
        """When (simulated s) this ground station sends its next heartbeat."""
        return self._next_heartbeat_s

    def close(self) -> None:
        self.flight.on_step.remove(self._on_tick)
        self.sock.close()

    # ---- sending ---------------------------------------------------------------------------------
    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.vehicle_addr)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle_addr)

    def command(self, command: int, *params: float, within_s: float = 1.0) -> Any:
        """COMMAND_LONG to system 1; the COMMAND_ACK for it."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))
        return self.await_message("COMMAND_ACK", within_s, lambda m: m.command == command)

    def set_mode(self, main: int, sub: int) -> Any:
        return self.command(176, 1 | 128, main, sub)      # DO_SET_MODE, custom mode enabled

    def upload(self, items: list[Any], within_s: float = 2.0) -> Any:
        """The MISSION_COUNT / REQUEST_INT / ITEM_INT exchange; the final MISSION_ACK."""
        self.send(self.mav.mission_count_encode(1, 1, len(items), 0))
        while True:
            reply = self.await_message(("MISSION_REQUEST_INT", "MISSION_ACK"), within_s)
            if reply.get_type() == "MISSION_ACK":
                return reply
            self.send(items[reply.seq])

    def download(self, within_s: float = 2.0) -> list[Any]:
        self.send(self.mav.mission_request_list_encode(1, 1, 0))
        count = self.await_message("MISSION_COUNT", within_s).count
        items = []
        for seq in range(count):
            self.send(self.mav.mission_request_int_encode(1, 1, seq, 0))
            items.append(self.await_message("MISSION_ITEM_INT", within_s, lambda m, seq=seq: m.seq == seq))
        self.send(self.mav.mission_ack_encode(1, 1, 0, 0))
        return items

    def waypoint(self, seq: int, lat_deg: float, lon_deg: float, rel_alt_m: float, frame: int = 6,
                 command: int = 16) -> Any:
        return self.mav.mission_item_int_encode(1, 1, seq, frame, command, int(seq == 0), 1, 0, 0, 0, math.nan,
                                                round(lat_deg * 1e7), round(lon_deg * 1e7), rel_alt_m, 0)

    # ---- receiving -------------------------------------------------------------------------------
    def _on_tick(self) -> None:
        t = self.flight.t_s
        if self.heartbeat_period_s is not None and t >= self._next_heartbeat_s:
            self.send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            self._next_heartbeat_s = t + self.heartbeat_period_s
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, InterruptedError):
                return
            for msg in self.mav.parse_buffer(data) or []:
                self.inbox.append(msg)

    def take(self, kind: str | tuple[str, ...], where: Callable[[Any], bool] = lambda m: True) -> Any | None:
        return self.inbox.take((kind,) if isinstance(kind, str) else kind, where)

    def await_message(self, kind: str | tuple[str, ...], within_s: float,
                      where: Callable[[Any], bool] = lambda m: True, fresh: bool = False) -> Any:
        """Step until a message of ``kind`` matching ``where`` arrives. ``fresh``: ignore those already
        received (a stream's old samples), wait for one sent from now on."""
        self._on_tick()
        if fresh:
            self.inbox.clear((kind,) if isinstance(kind, str) else kind)
        return self.flight.await_until(f"MAVLink {kind}", lambda: self.take(kind, where), within_s)

    def texts(self) -> list[str]:
        """Every STATUSTEXT received so far (consumed)."""
        out = []
        while (msg := self.take("STATUSTEXT")) is not None:
            out.append(msg.text)
        return out
