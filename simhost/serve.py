"""``fsil serve``: the lockstep run paced to the wall clock, every vehicle's MAVLink endpoint open.

Interface: :class:`ServeOptions` and :func:`serve` ``(case, options, announce=print, stop=None,
sinks=None) -> ServeResult``: ``case`` is a :class:`~simhost.case.Case` (or a Scenario, flown with its
own seed); serve flies ``case.for_serve(options.duration_s)``. Stops on SIGINT or SIGTERM (or after
``duration_s`` simulated seconds) and finishes the flight record; ``sinks`` are streamed batch by batch
while it flies (a live recording), and the caller ends them once it has added serve's own report.

Time: the world loop (:class:`simhost.loop.loop.Loop`) under the
:class:`~simhost.loop.clock.Paced` clock policy at ``speed``; its docstring states the late-tick
rule, and ``late_ticks`` and ``max_lateness_s`` (wall s) report how late the simulation fell.
``--clock wall`` flies the free-running loop instead (:mod:`simhost.freerun`, the
:class:`~simhost.loop.clock.FreeRunning` policy). Heartbeats do not depend on the pacing: each
endpoint's keepalive thread sends one whenever none went out for 0.5 s of wall time. The flight
software still sees simulated time only.

Operator: vehicles wait on the ground for MAVLink commands; the scenario's ``[[operator]]``
script runs only if ``[serve] autostart = true``.
"""
from __future__ import annotations

import signal
import socket
import threading
from dataclasses import dataclass
from typing import Callable

from simhost.case import Case
from simhost.fleet import MavlinkOptions
from simhost.fsw_process import FswProcessOptions
from simhost.loop.clock import Paced
from simhost.record import FlightRecord
from simhost.runner import LockstepRunner
from simhost.scenario.model import Scenario
from simhost.sinks.base import SinkSet

DEFAULT_SERVE_DURATION_S = 900.0     # simulated s; the record is sized for it


@dataclass(frozen=True, slots=True)
class ServeOptions:
    speed: float = 1.0                # simulated seconds per wall second
    gcs_port_base: int = 14540
    bind_port_base: int = 14580
    fsw_process: bool = False
    clock: str = "lockstep"           # "wall": free-running flight computers (needs fsw_process)
    duration_s: float = DEFAULT_SERVE_DURATION_S
    capture_buses: bool = False
    can_bus: str | None = None        # with fsw_process: the rig's own buses (a --can template); None: a private hub


@dataclass(frozen=True, slots=True)
class ServeResult:
    record: FlightRecord
    stopped_by: str                   # "signal" or "duration"
    ticks: int
    late_ticks: int                   # ticks that started more than one (paced) period late
    max_lateness_s: float             # wall seconds


class StopOnSignal:
    """Set ``event`` on SIGINT or SIGTERM while installed (the handlers restored afterwards); a caller in
    another thread may set it too.

    The handler itself never touches ``event``: a Python signal handler runs in the main thread between
    two bytecodes, possibly while that thread is inside ``event.wait()`` holding the event's lock, and
    ``Event.set()`` there waits for that lock for ever (seen: a paced serve deaf to SIGTERM). Instead the
    interpreter's C-level handler writes the signal's number to a wakeup socket
    (:func:`signal.set_wakeup_fd`, async-signal-safe) and a watcher thread sets the event.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, event: threading.Event | None = None) -> None:
        self.event = event if event is not None else threading.Event()
        self._saved: dict[int, object] = {}
        self._saved_wakeup_fd = -1
        self._sockets: tuple[socket.socket, socket.socket] | None = None
        self._watcher: threading.Thread | None = None

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        reader, writer = socket.socketpair()
        writer.setblocking(False)
        self._sockets = (reader, writer)
        self._saved_wakeup_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        for sig in self.SIGNALS:
            self._saved[sig] = signal.signal(sig, _noted)
        self._watcher = threading.Thread(target=self._watch, args=(reader,), name="serve-stop-signal", daemon=True)
        self._watcher.start()

    def _watch(self, reader: socket.socket) -> None:
        wanted = {int(sig) for sig in self.SIGNALS}
        while True:
            try:
                numbers = reader.recv(64)
            except OSError:
                return
            if not numbers:          # restore() closed the writer
                return
            if wanted & set(numbers):
                self.event.set()

    def restore(self) -> None:
        if self._sockets is None:
            return
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)
        self._saved.clear()
        signal.set_wakeup_fd(self._saved_wakeup_fd)
        reader, writer = self._sockets
        writer.close()
        if self._watcher is not None:
            self._watcher.join(timeout=1.0)
        reader.close()
        self._sockets, self._watcher = None, None


def _noted(signum: int, frame: object) -> None:
    """The Python-level handler of a signal that StopOnSignal's wakeup socket carries: nothing to do here."""


def serve(case: Case | Scenario, options: ServeOptions, announce: Callable[[str], None] = print,
          stop: threading.Event | None = None, sinks: SinkSet | None = None) -> ServeResult:
    if options.speed <= 0:
        raise ValueError(f"speed {options.speed} must be positive")
    if options.clock == "wall" and not options.fsw_process:
        raise ValueError("serve --clock wall needs fsw_process: a free-running flight computer keeps its own clock")
    served = (case if isinstance(case, Case) else Case.of(case)).for_serve(options.duration_s)
    scenario = served.scenario
    mavlink = MavlinkOptions(scenario.origin_lla, options.gcs_port_base, options.bind_port_base)
    flag = StopOnSignal(stop)
    stop_event = flag.event
    if options.clock == "wall":
        return _free_running(served, options, mavlink, flag, announce, sinks)
    pacing = Paced(options.speed, stop_event)
    runner = LockstepRunner(scenario, seed=served.seed, extra_faults=served.extra_faults, fsw_process=options.fsw_process, mavlink=mavlink,
                            capture_buses=options.capture_buses,
                            process_options=(FswProcessOptions(wait_s=30.0, can_bus=options.can_bus)
                                             if options.fsw_process else None),
                            clock=pacing)
    runner.end_conditions = False
    flag.install()
    try:
        _announce_links(scenario, options, announce)
        if options.fsw_process:
            pids = " ".join(str(pid) for pid in runner.fleet.processes.pids)
            announce(f"flight software processes: {pids}")
        where = "one process per vehicle" if options.fsw_process else "in process"
        announce(f"serving {scenario.name} at x{options.speed:g} ({where}); Ctrl-C or SIGTERM stops")
        record = runner.run(sinks=sinks)
    finally:
        flag.restore()
    return ServeResult(record, "signal" if runner.loop.stopped else "duration", runner.k, pacing.late_ticks,
                       pacing.max_lateness_s)


def _announce_links(scenario: Scenario, options: ServeOptions, announce: Callable[[str], None]) -> None:
    for vid in scenario.vehicle_ids:
        announce(f"vehicle {vid}: MAVLink system {vid + 1} on udp 127.0.0.1:{options.bind_port_base + vid} "
                 f"-> 127.0.0.1:{options.gcs_port_base + vid}")


def _free_running(served: Case, options: ServeOptions, mavlink: MavlinkOptions, flag: StopOnSignal,
                  announce: Callable[[str], None], sinks: SinkSet | None) -> ServeResult:
    """Free-running flight computers (``--clock wall``): the simulator on the wall clock at x1."""
    from simhost.freerun import FreeRunner, FreeRunOptions      # the free-running loop, only when asked for
    if options.speed != 1.0:
        raise ValueError(f"serve --clock wall runs in real time; --speed {options.speed:g} is not 1")
    scenario = served.scenario
    runner = FreeRunner(scenario, seed=served.seed, extra_faults=served.extra_faults, capture_buses=options.capture_buses, mavlink=mavlink,
                        stop=flag.event, options=FreeRunOptions(can_bus=options.can_bus))
    runner.world.end_conditions = False
    flag.install()
    try:
        _announce_links(scenario, options, announce)
        announce(f"flight software processes: {' '.join(str(p) for p in runner.processes.pids)}")
        announce(f"serving {scenario.name} free-running (wall clock); Ctrl-C or SIGTERM stops")
        record = runner.run(sinks=sinks)
    finally:
        flag.restore()
    sim = record.free_running["simulator"]
    return ServeResult(record, "signal" if runner.loop.stopped else "duration", sim["ticks"], sim["late_ticks"],
                       sim["lateness_max_s"])
