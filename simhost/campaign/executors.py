"""Where campaign runs are flown: a local process pool (the default), or a Dask cluster.

Interface: every executor has ``run(tasks) -> Iterator[(index, result)]``, yielding each task's
result dict (simhost.campaign.worker) as it finishes, in finishing order, each task exactly once.

- :class:`LocalPool` ``(workers, run_fn=run_task, grace_s=10)``: ``workers`` processes (multiprocessing,
  forkserver start: a clean interpreter with simhost imported once, then forked per worker), one task at a
  time each over its own pipe, so the pool knows which task each process flies. A process that dies
  (a crash in C, a kill) gives its task ERROR and is replaced; one still flying ``grace_s`` wall seconds
  after its task's bound (a run hung inside one tick, which the worker's own check never reaches) is
  killed, its task TIMEOUT, and replaced.
- :class:`DaskExecutor` ``(address=None, workers=2, run_fn=run_task)``: a ``distributed.Client`` to the
  scheduler at ``address`` (``tcp://HOST:PORT``), or with ``address`` None a ``LocalCluster`` of
  ``workers`` single-threaded worker processes bound to 127.0.0.1, no dashboard (it writes
  ``$TMPDIR/dask-scratch-space``). A worker that dies is retried by Dask, then the task is ERROR
  (``KilledWorker``). The timeout is the worker's own check: Dask cannot kill a task's thread, so a run hung
  inside one tick is caught on the local pool only. The workers of a remote cluster need fsil installed.

Runs are independent and lockstep: where a task runs changes nothing in its summary.
"""
from __future__ import annotations

import multiprocessing as mp
import time
import uuid
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Iterator, Sequence

from simhost.campaign.worker import Task, run_task

RunFn = Callable[[Task], dict[str, Any]]
POLL_S = 0.5        # how often the pool looks at its processes' deadlines (wall s)


def _worker_main(conn: Connection, run_fn: RunFn) -> None:
    """A pool process: fly the tasks the parent sends (``(index, task)``) until it sends None or goes."""
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):       # the parent is gone (killed): nothing to report to
            return
        if msg is None:
            return
        index, task = msg
        result = run_fn(task)
        try:
            conn.send((index, result))
        except (BrokenPipeError, OSError):
            return


@dataclass
class _Slot:
    process: Any
    conn: Connection
    index: int | None = None
    started: float = 0.0


class LocalPool:
    """The default executor: ``workers`` local processes (see the module docstring)."""

    def __init__(self, workers: int, run_fn: RunFn = run_task, grace_s: float = 10.0) -> None:
        if workers < 1:
            raise ValueError(f"workers {workers} must be at least 1")
        self.workers, self.run_fn, self.grace_s = workers, run_fn, grace_s
        self.ctx = mp.get_context("forkserver")
        self.ctx.set_forkserver_preload(["simhost.campaign.worker", "simhost.runner"])

    def _spawn(self) -> _Slot:
        parent, child = self.ctx.Pipe()
        process = self.ctx.Process(target=_worker_main, args=(child, self.run_fn), daemon=True)
        process.start()
        child.close()
        return _Slot(process, parent)

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, dict[str, Any]]]:
        pending = list(range(len(tasks)))[::-1]          # popped from the end: first task first
        slots = [self._spawn() for _ in range(min(self.workers, len(tasks)))]
        try:
            for slot in slots:
                self._assign(slot, tasks, pending)
            while any(s.index is not None for s in slots):
                busy = [s for s in slots if s.index is not None]
                ready = wait([s.conn for s in busy] + [s.process.sentinel for s in busy], timeout=POLL_S)
                for k, slot in enumerate(slots):
                    if slot.index is None:
                        continue
                    result = self._collect(slot, ready, tasks)
                    if result is None:
                        continue
                    index, outcome, replace = result
                    if replace:
                        _stop(slot)
                        slots[k] = slot = self._spawn()
                    yield index, outcome
                    self._assign(slot, tasks, pending)
        finally:
            for slot in slots:
                _stop(slot, polite=True)

    def _assign(self, slot: _Slot, tasks: Sequence[Task], pending: list[int]) -> None:
        if not pending:
            slot.index = None
            return
        slot.index = pending.pop()
        slot.started = time.monotonic()
        slot.conn.send((slot.index, tasks[slot.index]))

    def _collect(self, slot: _Slot, ready: list, tasks: Sequence[Task]):
        """(index, result, replace the process?) if the slot's task is over, else None."""
        index = slot.index
        if slot.conn in ready or slot.process.sentinel in ready:
            try:
                if slot.conn.poll():
                    got, result = slot.conn.recv()
                    return got, result, False
            except (EOFError, OSError):
                pass
            slot.process.join(1.0)
            return index, {"status": "ERROR", "wall_s": time.monotonic() - slot.started, "artifacts": [],
                           "message": f"worker process died (exit code {slot.process.exitcode})"}, True
        elapsed = time.monotonic() - slot.started
        if elapsed > tasks[index].timeout_s + self.grace_s:
            return index, {"status": "TIMEOUT", "wall_s": elapsed, "artifacts": [],
                           "message": f"{elapsed:.1f} s wall without an answer: over the {tasks[index].timeout_s:.1f} s "
                                      "bound, the worker process was killed"}, True
        return None


def _stop(slot: _Slot, polite: bool = False) -> None:
    if polite and slot.process.is_alive() and slot.index is None:
        try:
            slot.conn.send(None)
            slot.process.join(2.0)
        except (BrokenPipeError, OSError):
            pass
    if slot.process.is_alive():
        slot.process.kill()
        slot.process.join(2.0)
    slot.conn.close()


class DaskExecutor:
    """Runs on Dask: a scheduler at ``address``, or a LocalCluster on 127.0.0.1 (see the module docstring)."""

    def __init__(self, address: str | None = None, workers: int = 2, run_fn: RunFn = run_task) -> None:
        self.address, self.workers, self.run_fn = address, workers, run_fn

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[int, dict[str, Any]]]:
        import logging

        from distributed import Client, LocalCluster, as_completed
        cluster = None
        if self.address is None:
            cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR)
            client = Client(cluster)
        else:
            client = Client(self.address, timeout="20s")
        token = uuid.uuid4().hex[:8]       # keys unique on a shared scheduler
        try:
            futures = {client.submit(self.run_fn, task, key=f"fsil-{token}-{i}", pure=False, retries=0): i
                       for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                index = futures[future]
                try:
                    result = future.result()
                except Exception as exc:     # the worker died under it (KilledWorker), or Dask failed it
                    result = {"status": "ERROR", "wall_s": 0.0, "artifacts": [],
                              "message": f"{type(exc).__name__}: {exc}".splitlines()[0]}
                future.release()
                yield index, result
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
