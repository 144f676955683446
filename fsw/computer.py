"""One vehicle's flight computer as its own process: ``python -m fsw``.

Usage::

    python -m fsw --vehicle N --config VEHICLE.json --can socketcand:127.0.0.1:PORT:CHANNEL
                  [--mavlink GCS_PORT | --mavlink off] [--mavlink-bind PORT] [--origin LAT,LON,ALT]
                  [--rig stdio | --rig none] [--clock lockstep | --clock wall] [--wait-s S]

- ``--config``: the launch configuration and parameter overrides (:func:`fsw.rig.config_to_json`).
- ``--can``: ``virtual:CHANNEL`` (tests in one process only), ``socketcand:HOST:PORT:CHANNEL``
  (python-can's socketcand client; HOST must be a loopback address here) or
  ``socketcan:CHANNEL`` (``vcan0``/``can0`` on a rig with kernel CAN).
- ``--mavlink``: the ground station's UDP port (default 14540 + N); it sends there from
  127.0.0.1:(``--mavlink-bind``, default 14580 + N) as system N + 1, component 1. ``off``: none.
- ``--origin``: the geodetic origin of the ENU frame (home), ``lat_deg,lon_deg,alt_m`` (WGS-84).
- ``--rig stdio``: the rig link (:mod:`fsw.rig`) on stdin/stdout, as a supervisor launches it;
  ``none``: a flight computer on its own, commanded over MAVLink only.
- ``--clock lockstep`` (default): one tick per SYNC on CAN. ``wall``: free-running on the
  WallClock at 100 Hz under :class:`fsw.scheduler.executive.WallClockExecutive` (whose docstring
  states the late-tick rule); sensor frames are taken as they arrive and no SYNC/ACK is exchanged.

Exit status 0 on a clean stop (RigStop, end of the rig input, SIGTERM or SIGINT), 2 on bad
arguments, 1 on a fault of the process itself. Diagnostics go to stderr, never to stdout
(stdout carries the rig link).
"""
from __future__ import annotations

import argparse
import collections
import os
import queue
import signal
import sys
import threading
from pathlib import Path
from typing import BinaryIO, Sequence


from fsw.bus.can_node import CanNode
from fsw.interface import DEFAULT_ORIGIN_LLA
from fsw.launch import BASE_RATE_HZ, launch, mavlink_link
from fsw.mavlink.bridge import MavlinkBridge
from fsw.rig import (CanSpec, RigFinal, RigHello, RigReport, RigStop, RigTick, config_from_json, read_message,
                     write_message)
from fsw.scheduler import WallClock
from fsw.scheduler.executive import ExecutiveRun, WallClockExecutive, lateness_stats

class FlightComputer:
    """The flight software, its CAN node, its MAVLink bridge and the rig link of one process."""

    def __init__(self, node: CanNode, software, bridge: MavlinkBridge | None, rig_in: BinaryIO | None,
                 rig_out: BinaryIO | None, wait_s: float) -> None:
        self.node, self.software, self.bridge = node, software, bridge
        self.rig_in, self.rig_out = rig_in, rig_out
        self.wait_s = wait_s
        # Appended by the bridge (also from its keepalive thread), drained here: a deque, whose
        # append and popleft are atomic, so no datagram is lost between the two.
        self._mavlink_tap: collections.deque[tuple[float, str, bytes]] = collections.deque()
        self._stop = threading.Event()
        self.clock_stats: dict = {}

    def tap(self, direction: str, t_s: float, data: bytes) -> None:
        self._mavlink_tap.append((t_s, direction, data))

    def stop(self) -> None:
        self._stop.set()

    # ---- lockstep ----------------------------------------------------------------------------------
    def run_lockstep(self) -> None:
        while not self._stop.is_set():
            tick = self._next_rig_tick() if self.rig_in is not None else None
            if self.rig_in is not None and tick is None:
                return                                  # RigStop or end of input
            # Without a rig the next tick is not known before its SYNC: poll at the last tick's time.
            last = self.node.last_sync_tick if self.node.last_sync_tick is not None else 0
            t_s = (tick.tick if tick is not None else last) / BASE_RATE_HZ
            if tick is not None:
                for rate_hz, hung in tick.hangs:
                    self.software.hang_rate_group(rate_hz, hung)
                if self.bridge is not None:
                    self.bridge.answer_failures(tick.failure_answers)
            commands, heartbeats = self._mavlink_in(t_s)
            rig_commands = tick.commands if tick is not None else ()
            radio = tick.radio_rx if tick is not None else ()
            if not self.node.serve_once(self.wait_s, radio, rig_commands + commands, heartbeats):
                if tick is not None:
                    raise TimeoutError(f"rig tick {tick.tick}: no SYNC on CAN within {self.wait_s} s")
                continue
            if tick is not None and self.node.last_sync_tick != tick.tick:
                raise RuntimeError(f"rig tick {tick.tick} but SYNC({self.node.last_sync_tick}) on CAN")
            self._report(self.node.last_sync_tick / BASE_RATE_HZ, self.node.last_sync_tick)

    def _next_rig_tick(self) -> RigTick | None:
        message = read_message(self.rig_in)
        if message is None or isinstance(message, RigStop):
            return None
        if not isinstance(message, RigTick):
            raise TypeError(f"unexpected rig message {type(message).__name__}")
        return message

    # ---- free-running --------------------------------------------------------------------------------
    def run_wall_clock(self) -> None:
        """Free-running: tick at 100 Hz on the wall clock, on the simulator's tick grid, under the
        :class:`~fsw.scheduler.executive.WallClockExecutive` (its docstring states the late-tick
        rule).

        Alignment: tick k carries ``t_s = k · 0.01 s``, the time the simulator stamps the sensor
        samples of its own tick k with. RigTick k leaves the simulator when its tick k starts and
        arrives at least the pipe latency later, so the earliest ``arrival − k · 0.01 s`` seen so
        far is the simulator's tick-0 epoch on this clock (a min filter: a late RigTick never moves
        it); each tick re-aligns the executive's grid to it. Tick k runs half a base period after
        ``epoch + k · 0.01 s``: the samples of the simulator's tick k have 5 ms to arrive, and the
        actuator command 5 ms to be back before its tick k+1. The first tick waits for the first
        rig message (TimeoutError after ``wait_s``). Without a rig link the epoch is the start,
        with no offset.

        ``clock_stats`` (sent in RigFinal, :func:`~fsw.scheduler.executive.lateness_stats`) counts
        the skipped ticks, the lateness of the ticks run, and a slip for each cycle tick of a rate
        group that was skipped, started more than the group's period late or ran longer than its
        period.
        """
        import gc   # here, not at the top: only the free-running loop tunes the collector

        # Everything allocated so far (modules, the software's components) lives for the run: a full
        # collection over it takes ~20 ms, two base ticks. Freeze it: collections scan only what the
        # ticks allocate.
        gc.collect()
        gc.freeze()
        clock = WallClock()
        realtime = clock.try_realtime()     # SCHED_FIFO where permitted; the rig reader inherits it
        period_s = 1.0 / BASE_RATE_HZ
        inbox: queue.Queue = queue.Queue()
        pending_radio: list = []
        pending_commands: list = []
        executive = WallClockExecutive(clock, period_s, epoch_s=clock.now_s())
        run = ExecutiveRun()

        def tick(k: int, t_s: float, late_s: float) -> bool:
            running, epoch_s = self._drain_inbox(inbox, pending_radio, pending_commands, executive.epoch_s)
            executive.align(epoch_s)
            if not running:
                return False
            # The bus carries validity ticks modulo 4096 (40.96 s); the decoder restores them
            # nearest its reference tick, which only SYNC frames move: here it is our own tick.
            self.node.set_reference_tick(k)
            commands, heartbeats = self._mavlink_in(t_s)
            self.node.run_free(t_s, tuple(pending_radio), tuple(pending_commands) + commands, heartbeats)
            pending_radio.clear()
            pending_commands.clear()
            self._report(t_s, k)
            return True

        try:
            if self.rig_in is not None:
                threading.Thread(target=self._read_rig_into, args=(inbox, clock), daemon=True).start()
                executive.phase_s = 0.5 * period_s
                running, epoch_s = self._drain_inbox(inbox, pending_radio, pending_commands, float("inf"),
                                                     self.wait_s)
                if not running:
                    return
                executive.align(min(epoch_s, clock.now_s()))    # the first message was no RigTick: start now
            executive.run(tick, self._stop.is_set, out=run)
        finally:
            if realtime:
                clock.release_realtime()
            groups = [(g.name, round(BASE_RATE_HZ / g.rate_hz)) for g in self.software.driver.groups]
            self.clock_stats = lateness_stats(run, period_s, groups)
            self.clock_stats.update(phase_s=executive.phase_s, realtime=realtime,
                                    aligned_to="rig" if self.rig_in is not None else "start")

    def _read_rig_into(self, inbox: queue.Queue, clock: WallClock) -> None:
        """Reader thread: every rig message with its arrival time on ``clock``; None at the end."""
        while True:
            try:
                message = read_message(self.rig_in)
            except (OSError, ValueError) as exc:       # a broken rig link ends the run as its end does
                print(f"python -m fsw: rig link: {exc}", file=sys.stderr)
                message = None
            inbox.put((clock.now_s(), message))
            if message is None or isinstance(message, RigStop):
                return

    def _drain_inbox(self, inbox: queue.Queue, radio: list, commands: list, epoch_s: float,
                     block_s: float = 0.0) -> tuple[bool, float]:
        """Take every rig message that arrived, waiting up to ``block_s`` (wall s) for the first.

        Returns (False once the rig said stop or closed, the epoch estimate lowered by each RigTick's
        ``arrival − tick · 0.01 s``). TimeoutError if ``block_s`` passes with no message.
        """
        timeout_s = block_s
        while True:
            try:
                arrival_s, message = inbox.get(timeout=timeout_s) if timeout_s > 0 else inbox.get_nowait()
            except queue.Empty:
                if timeout_s > 0:
                    raise TimeoutError(f"free-running: no rig message within {block_s:g} s") from None
                return True, epoch_s
            timeout_s = 0.0
            if message is None or isinstance(message, RigStop):
                return False, epoch_s
            if not isinstance(message, RigTick):
                raise TypeError(f"unexpected rig message {type(message).__name__}")
            epoch_s = min(epoch_s, arrival_s - message.tick / BASE_RATE_HZ)
            radio.extend(message.radio_rx)
            commands.extend(message.commands)
            for rate_hz, hung in message.hangs:
                self.software.hang_rate_group(rate_hz, hung)
            if self.bridge is not None:
                self.bridge.answer_failures(message.failure_answers)

    # ---- shared ---------------------------------------------------------------------------------------
    def _mavlink_in(self, t_s: float) -> tuple[tuple, int]:
        if self.bridge is None:
            return (), 0
        return self.bridge.before_tick(t_s)

    def _report(self, t_s: float, tick: int) -> None:
        outputs = self.node.last_outputs
        failures = ()
        if self.bridge is not None:
            self.bridge.after_tick(t_s, outputs)
            failures = self.bridge.take_failure_requests()
        if self.rig_out is not None:
            tap = _drain(self._mavlink_tap)
            write_message(self.rig_out, RigReport(tick, outputs, failures, tap))
        else:
            self._mavlink_tap.clear()

    def final(self) -> RigFinal:
        return RigFinal(tuple(self.software.rate_group_report()), dict(self.clock_stats))


def _drain(queue: collections.deque) -> tuple:
    return tuple(queue.popleft() for _ in range(len(queue)))


def _exit_cleanly(signum: int, _frame) -> None:
    """SIGTERM (and SIGINT on our own): leave whatever blocking read we are in; main() cleans up."""
    raise SystemExit(0)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m fsw", description="One vehicle's flight computer.")
    p.add_argument("--vehicle", type=int, required=True, help="vehicle id N (MAVLink system N+1)")
    p.add_argument("--config", required=True, help="launch configuration JSON (fsw.rig.config_to_json)")
    p.add_argument("--can", required=True, help="virtual:CH | socketcand:HOST:PORT:CH | socketcan:CH")
    p.add_argument("--mavlink", default=None, help="GCS UDP port (default 14540+N) or 'off'")
    p.add_argument("--mavlink-bind", type=int, default=None, help="local UDP port (default 14580+N)")
    p.add_argument("--origin", default=None, help="lat_deg,lon_deg,alt_m of home (default PX4 SITL's)")
    p.add_argument("--rig", choices=("stdio", "none"), default="none")
    p.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep")
    p.add_argument("--wait-s", type=float, default=30.0, help="wall seconds to wait for SYNC before giving up")
    return p


def _origin(text: str | None) -> tuple[float, float, float]:
    if text is None:
        return DEFAULT_ORIGIN_LLA
    parts = text.split(",")
    if len(parts) != 3:
        raise ValueError(f"--origin {text}: expected lat_deg,lon_deg,alt_m")
    lat, lon, alt = (float(x) for x in parts)
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise ValueError(f"--origin {text}: latitude or longitude out of range")
    return lat, lon, alt


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        try:
            can_spec = CanSpec.parse(args.can)
        except ValueError as exc:
            raise ValueError(f"--can {exc}") from None
        origin = _origin(args.origin)
        config, params = config_from_json(Path(args.config).read_text())
        if config.vehicle_id != args.vehicle:
            raise ValueError(f"--vehicle {args.vehicle} but {args.config} configures vehicle {config.vehicle_id}")
        gcs_port = None if args.mavlink in (None, "off") else int(args.mavlink)
    except (ValueError, KeyError, TypeError, OSError) as exc:
        print(f"python -m fsw: error: {exc}", file=sys.stderr)
        return 2
    # Ctrl-C in a terminal reaches the whole process group: the supervisor stops us over the rig
    # link; on our own (no rig) SIGINT and SIGTERM stop the loop.
    rig = args.rig == "stdio"
    signal.signal(signal.SIGTERM, _exit_cleanly)
    signal.signal(signal.SIGINT, signal.SIG_IGN if rig else _exit_cleanly)
    rig_in = sys.stdin.buffer if rig else None
    rig_out = sys.stdout.buffer if rig else None
    if rig:
        sys.stdout = sys.stderr       # nothing but rig messages on the real stdout
    software = launch(config, params)
    bus = can_spec.open()
    bridge = None
    computer = FlightComputer(CanNode(software, bus), software, None, rig_in, rig_out, args.wait_s)
    try:
        if args.mavlink != "off":
            bridge = mavlink_link(software, origin, gcs_port=gcs_port, bind_port=args.mavlink_bind,
                                  tap=computer.tap if rig else None)
            computer.bridge = bridge
        if rig_out is not None:
            write_message(rig_out, RigHello(args.vehicle, os.getpid(),
                                            bridge.endpoint.bound_port if bridge is not None else 0))
        if args.clock == "wall":
            computer.run_wall_clock()
        else:
            computer.run_lockstep()
        if rig_out is not None:
            write_message(rig_out, computer.final())
        return 0
    except (BrokenPipeError, KeyboardInterrupt, SystemExit):
        return 0
    finally:
        if bridge is not None:
            bridge.close()
        bus.shutdown()
