"""Flight software in its own processes: launch, handshake, per-tick rig link, clean shutdown.

Interface:
- :class:`FswProcessOptions` ``(clock="lockstep", mavlink=False, gcs_port_base=14540,
  bind_port_base=14580, origin_lla=..., startup_timeout_s=30, wait_s=10, can_bus=None)``.
- :class:`FswProcesses` ``(configs, params, options)``: ``start() -> list[can.BusABC]`` starts a
  :class:`~simhost.can.socketcand_hub.SocketcandHub` on 127.0.0.1 with one channel per vehicle
  (or, with ``can_bus``, uses the rig's buses: :func:`~simhost.can.transports.rig_buses`),
  launches ``python -m fsw --rig stdio`` per vehicle on its bus, waits for every
  :class:`~fsw.rig.RigHello`, and returns the simulator's end of each bus (vehicle order).
  ``send(ticks)`` writes one :class:`~fsw.rig.RigTick` per vehicle; ``reports() ->
  list[RigReport]`` reads one per vehicle; ``stop() -> list[RigFinal | None]`` sends RigStop,
  waits, and reaps every child. ``close()`` (also ``__exit__`` and an ``atexit`` hook) kills
  whatever still runs, so an exception or Ctrl-C in the supervisor leaves no orphans; a child
  also exits by itself when its rig input closes (the supervisor died).
- :class:`FswProcessError`: a child died or broke the protocol; names the vehicle, its exit
  status and the tail of its stderr.

Wall time: ``startup_timeout_s`` and ``wait_s`` only bound how long a dead child is waited for.
"""
from __future__ import annotations

import atexit
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import can

from fsw.interface import DEFAULT_ORIGIN_LLA, VehicleConfig
from fsw.rig import RigFinal, RigHello, RigReport, RigStop, RigTick, config_to_json, read_message, write_message
from simhost.can.socketcand_hub import SocketcandHub
from simhost.can.transports import BusConfig, open_bus, rig_buses



class FswProcessError(RuntimeError):
    """A flight-software process failed."""


@dataclass(frozen=True, slots=True)
class FswProcessOptions:
    """How the flight computers are launched. Ports: vehicle N talks to ``gcs_port_base + N`` from
    ``bind_port_base + N`` (PX4 SITL's 14540/14580) when ``mavlink`` is on."""

    clock: str = "lockstep"
    mavlink: bool = False
    gcs_port_base: int = 14540
    bind_port_base: int = 14580
    origin_lla: tuple[float, float, float] = DEFAULT_ORIGIN_LLA
    startup_timeout_s: float = 30.0
    wait_s: float = 10.0
    can_bus: str | None = None     # a --can template ({N}: vehicle id) for a rig's own buses; None: a private hub


class _Child:
    def __init__(self, vehicle_id: int, process: subprocess.Popen, stderr_path: Path) -> None:
        self.vehicle_id = vehicle_id
        self.process = process
        self.stderr_path = stderr_path
        self.hello: RigHello | None = None

    def tail(self, lines: int = 15) -> str:
        try:
            text = self.stderr_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def error(self, what: str) -> FswProcessError:
        code = self.process.poll()
        status = "still running" if code is None else f"exit status {code}"
        return FswProcessError(f"vehicle {self.vehicle_id} flight software (pid {self.process.pid}, {status}): "
                               f"{what}\n{self.tail()}")


class FswProcesses:
    """One ``python -m fsw`` process per vehicle, supervised; see the module docstring."""

    def __init__(self, configs: Sequence[VehicleConfig], params: dict[str, float],
                 options: FswProcessOptions = FswProcessOptions()) -> None:
        self.configs = list(configs)
        self.params = dict(params)
        self.options = options
        self.hub: SocketcandHub | None = None
        self._children: list[_Child] = []
        self._buses: list[can.BusABC] = []
        self._dir = tempfile.TemporaryDirectory(prefix="fsil-fsw-")
        self._closed = False
        atexit.register(self.close)

    @property
    def pids(self) -> list[int]:
        return [c.process.pid for c in self._children]

    @property
    def processes(self) -> list[subprocess.Popen]:
        """Each vehicle's flight-software process, in vehicle order (after start())."""
        return [c.process for c in self._children]

    def adopt(self, vehicle_id: int, process: subprocess.Popen, stderr_path: Path) -> None:
        """Supervise a process started elsewhere as vehicle ``vehicle_id``'s (a test's stand-in child)."""
        self._children.append(_Child(vehicle_id, process, stderr_path))

    @property
    def buses(self) -> list[can.BusABC]:
        """The simulator's end of each vehicle's bus (after start())."""
        return list(self._buses)

    @property
    def hellos(self) -> list[RigHello | None]:
        return [c.hello for c in self._children]

    def channel(self, vehicle_id: int) -> str:
        return f"fsil-v{vehicle_id}"

    def start(self) -> list[can.BusABC]:
        ids = [c.vehicle_id for c in self.configs]
        if self.options.can_bus is not None:
            buses = rig_buses(self.options.can_bus, ids)
        else:
            self.hub = SocketcandHub("127.0.0.1", 0, [self.channel(vid) for vid in ids])
            port = self.hub.start()
            buses = [BusConfig("socketcand", self.channel(vid), "127.0.0.1", port) for vid in ids]
        try:
            for config, bus in zip(self.configs, buses):
                self._children.append(self._launch(config, bus))
            self._await_hellos()
            self._buses = [open_bus(bus) for bus in buses]
        except BaseException:
            self.close()
            raise
        return list(self._buses)

    def _launch(self, config: VehicleConfig, bus: BusConfig) -> _Child:
        vid = config.vehicle_id
        opts = self.options
        config_path = Path(self._dir.name) / f"vehicle{vid}.json"
        config_path.write_text(config_to_json(config, self.params))
        stderr_path = Path(self._dir.name) / f"vehicle{vid}.stderr"
        lat, lon, alt = opts.origin_lla
        argv = [sys.executable, "-m", "fsw", "--vehicle", str(vid), "--config", str(config_path),
                "--can", bus.spec, "--rig", "stdio",
                "--clock", opts.clock, "--origin", f"{lat!r},{lon!r},{alt!r}", "--wait-s", str(opts.wait_s)]
        if opts.mavlink:
            argv += ["--mavlink", str(opts.gcs_port_base + vid), "--mavlink-bind", str(opts.bind_port_base + vid)]
        else:
            argv += ["--mavlink", "off"]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        with open(stderr_path, "wb") as stderr:
            # A session of its own: a signal to the supervisor's process group (Ctrl-C, `timeout`,
            # `kill -- -PGID`) reaches the supervisor only, which then stops the child over the rig
            # link; the child still ends by itself when the rig input closes.
            process = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=stderr,
                                       env=env, cwd=os.getcwd(), start_new_session=True)
        return _Child(vid, process, stderr_path)

    def _await_hellos(self) -> None:
        """Read each child's RigHello, with one wall-clock deadline for all of them."""
        results: dict[int, object] = {}

        def read(child: _Child) -> None:
            try:
                results[child.vehicle_id] = read_message(child.process.stdout)
            except Exception as exc:   # noqa: BLE001 - reported below with the child's stderr
                results[child.vehicle_id] = exc

        threads = [threading.Thread(target=read, args=(c,), daemon=True) for c in self._children]
        for thread in threads:
            thread.start()
        deadline = time.monotonic() + self.options.startup_timeout_s
        for thread in threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        for child in self._children:
            message = results.get(child.vehicle_id)
            if not isinstance(message, RigHello):
                raise child.error(f"no start-up handshake within {self.options.startup_timeout_s:g} s "
                                  f"(got {message!r})")
            child.hello = message

    # ---- per tick ---------------------------------------------------------------------------------
    def send(self, ticks: Sequence[RigTick]) -> None:
        for child, tick in zip(self._children, ticks):
            try:
                write_message(child.process.stdin, tick)
            except (BrokenPipeError, OSError) as exc:
                raise child.error(f"rig link closed ({exc})") from None

    def reports(self) -> list[RigReport]:
        out = []
        for child in self._children:
            message = read_message(child.process.stdout)
            if not isinstance(message, RigReport):
                raise child.error(f"expected a RigReport, got {message!r}")
            out.append(message)
        return out

    def poll_reports(self) -> list[list[RigReport]]:
        """Free-running: every report each child has sent since the last call, per child in vehicle
        order (a reader thread per child, started by the first call: call it once before the
        children start ticking, or their reports fill the pipe and block them).

        FswProcessError if a child's rig link ended without its RigFinal (it died or broke the
        protocol) — after the reports it did send were taken.
        """
        if not hasattr(self, "_inboxes"):
            self._start_readers()
        out = []
        for inbox in self._inboxes:
            with inbox[0]:
                out.append(list(inbox[1]))
                inbox[1].clear()
        for child in self._children:
            if self._reader_done[child.vehicle_id].is_set() and child.vehicle_id not in self._finals:
                raise child.error(f"rig link ended during the run ({self._reader_errors.get(child.vehicle_id)})")
        return out

    def _start_readers(self) -> None:
        self._inboxes: list[tuple[threading.Lock, list]] = []
        self._finals: dict[int, RigFinal] = {}
        self._reader_done: dict[int, threading.Event] = {c.vehicle_id: threading.Event() for c in self._children}
        self._reader_errors: dict[int, str] = {}
        for child in self._children:
            inbox: tuple[threading.Lock, list] = (threading.Lock(), [])
            self._inboxes.append(inbox)

            def read(child: _Child = child, inbox: tuple = inbox) -> None:
                vid = child.vehicle_id
                try:
                    while True:
                        message = read_message(child.process.stdout)
                        if message is None:
                            self._reader_errors[vid] = "end of output"
                            return
                        if isinstance(message, RigFinal):
                            self._finals[vid] = message
                            return
                        if not isinstance(message, RigReport):
                            self._reader_errors[vid] = f"expected a RigReport, got {type(message).__name__}"
                            return
                        with inbox[0]:
                            inbox[1].append(message)
                except Exception as exc:   # noqa: BLE001 - reported by poll_reports with the child's stderr
                    self._reader_errors[vid] = f"{type(exc).__name__}: {exc}"
                finally:
                    self._reader_done[vid].set()
            threading.Thread(target=read, daemon=True, name=f"fsil-rig-reader-v{child.vehicle_id}").start()

    # ---- shutdown --------------------------------------------------------------------------------
    def stop(self, timeout_s: float = 10.0) -> list[RigFinal | None]:
        """RigStop to every child, its RigFinal, and its exit; kills any that do not go."""
        finals: list[RigFinal | None] = []
        for child in self._children:
            try:
                write_message(child.process.stdin, RigStop())
                child.process.stdin.close()
            except (BrokenPipeError, OSError, ValueError):
                pass
        for child in self._children:
            finals.append(self._final_of(child))
        for child in self._children:
            try:
                child.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                child.process.kill()
                child.process.wait()
        self.close()
        return finals

    def _final_of(self, child: _Child) -> RigFinal | None:
        if hasattr(self, "_finals"):          # free-running: the reader thread takes it
            self._reader_done[child.vehicle_id].wait(self.options.wait_s)
            return self._finals.get(child.vehicle_id)
        # Lockstep: read on a thread so that a child alive but stuck cannot hold stop() for ever.
        found: list[RigFinal | None] = [None]

        def read() -> None:
            while True:
                try:
                    message = read_message(child.process.stdout)
                except (OSError, ValueError):
                    return
                if message is None or isinstance(message, RigFinal):
                    found[0] = message
                    return

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        reader.join(self.options.wait_s)
        return found[0]

    def close(self) -> None:
        """Kill what still runs, close the buses and the hub. Idempotent; safe from atexit."""
        if self._closed:
            return
        self._closed = True
        for child in self._children:
            if child.process.poll() is None:
                child.process.terminate()
        for child in self._children:
            try:
                child.process.wait(5.0)
            except subprocess.TimeoutExpired:
                child.process.kill()
                child.process.wait()
            for stream in (child.process.stdin, child.process.stdout):
                try:
                    if stream is not None:
                        stream.close()
                except OSError:
                    pass
        for bus in self._buses:
            bus.shutdown()
        self._buses = []
        if self.hub is not None:
            self.hub.stop()
        self._dir.cleanup()
        atexit.unregister(self.close)

    def __enter__(self) -> FswProcesses:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
