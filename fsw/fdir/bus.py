"""The bus-error monitor: a sustained rate of frames the vehicle's CAN node had to drop.

Interface: :class:`BusErrorConfig` ``(window_s, limit)`` (``from_params``: FD_BUS_WIN, FD_BUS_ERR);
:class:`BusErrorMonitor` ``(config)``: ``add(t_s, count)`` with the frames dropped since the last tick
(:attr:`fsw.interface.FswInputs.bus_frames_bad`: malformed, or a sensor sample failing its end-to-end
CRC, :mod:`fsw.icd.codec`), ``check(t_s) -> list[Fault]``: one ``BUS_FRAME_ERR`` (detector ``"bus"``, source
``"can"``) once FD_BUS_ERR or more were dropped within the last FD_BUS_WIN seconds, latched for the flight.

Why: a dropped frame is harmless once (the sample is lost, the next one comes); many mean a node or a
gateway that corrupts payloads above CAN's CRC (what ``can:garbage`` models), which the operator must know
of, blamed on the bus, not on the sensor whose values it would otherwise have corrupted. What the lost
samples do to each sensor is the heartbeat monitor's to judge (its timeouts and rate checks), so the
default policy only logs it (fsw.recovery_policy). Nominal flights drop none.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Mapping

from fsw.fdir.fault import Fault


@dataclass(frozen=True, slots=True)
class BusErrorConfig:
    """``window_s`` (s), ``limit`` (frames within the window that make a fault)."""

    window_s: float = 1.0
    limit: int = 5

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> BusErrorConfig:
        return cls(float(params["FD_BUS_WIN"]), int(params["FD_BUS_ERR"]))


class BusErrorMonitor:
    """Dropped frames counted over a sliding window; see the module docstring."""

    def __init__(self, config: BusErrorConfig) -> None:
        self.config = config
        self._drops: deque[tuple[float, int]] = deque()
        self._in_window = 0
        self._raised = False
        self.total = 0

    def add(self, t_s: float, count: int) -> None:
        if count > 0:
            self._drops.append((t_s, count))
            self._in_window += count
            self.total += count

    def check(self, t_s: float) -> list[Fault]:
        while self._drops and self._drops[0][0] <= t_s - self.config.window_s:
            self._in_window -= self._drops.popleft()[1]
        if self._raised or self._in_window < self.config.limit:
            return []
        self._raised = True
        return [Fault("BUS_FRAME_ERR", "bus", "can", t_s,
                      f"{self._in_window} frames dropped as malformed or failing their E2E check in the last "
                      f"{self.config.window_s:g} s (FD_BUS_ERR {self.config.limit})")]
