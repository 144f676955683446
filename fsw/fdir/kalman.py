"""Kalman detector (statistical): a windowed chi-squared test on normalised innovations.

Each measurement channel (``"gps1:pos"`` 3 dof, ``"gps1:vel"`` 3 dof, ``"baro1"`` 1 dof)
reports its normalised innovation squared NIS = νᵀ S⁻¹ ν once per update. Under the null
hypothesis (a consistent filter, an unbiased sensor) NIS ~ χ²(dof) and successive values are
independent, so the sum over the last N updates is χ²(N·dof). The channel is declared faulty
when that sum exceeds

    threshold = chi2.ppf(1 − p_fa, N·dof)

with N = ``window`` (FD_NIS_WIN, samples; 20 at the 10 Hz GPS rate is 2 s) and p_fa the
probability of a false alarm per full window (FD_NIS_PFA). The test starts once N values
have arrived. A non-finite NIS (a filter that has blown up) fires at once.

Why p_fa = 1e-7 by default: a campaign of 50 runs of 150 s at 10 Hz tests 75 000 windows per
channel, so the expected number of false alarms per channel is at most 50 × 1500 × 1e-7 ≈
0.008, and about 0.16 over 7 vehicles × 3 channels. These are union bounds: the windows
overlap in N − 1 samples, a rare χ² excursion is shared by neighbouring windows, and the real
rate is lower. A smaller p_fa costs little: 1e-9 raises the 60-dof threshold from 135 to 150.
The guarantee holds only as far as the filter's NIS really is χ²; a mistuned filter (inflated
NIS from unmodelled wind) needs its own tuning, which ``max_ratio`` is for.

One fault per channel, latched for the rest of the flight: a failover moves the solution to
another receiver's lane, whose channels are separate, and no lane is re-initialised in flight, so
nothing re-arms a channel. Faults name the channel's instance as their
source (``"gps1"``) and a code built from the channel (``"gps1:pos"`` → ``"NIS_GPS_POS"``,
``"baro1"`` → ``"NIS_BARO"``).

Interface: ``KalmanDetector(config)``; ``update(source, t_s, nis, dof) -> Fault | None``;
``threshold(source)``; ``max_ratio(source)`` (the largest windowed sum / threshold seen),
``max_ratios()``; ``window_sum(source)``.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Mapping

from scipy.special import chdtri

from fsw.fdir.fault import Fault, source_instance, source_kind


@dataclass(frozen=True, slots=True)
class KalmanConfig:
    """``window``: N (samples, FD_NIS_WIN); ``p_fa``: false-alarm probability per window (FD_NIS_PFA)."""

    window: int = 20
    p_fa: float = 1e-7

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> KalmanConfig:
        return cls(window=int(params["FD_NIS_WIN"]), p_fa=float(params["FD_NIS_PFA"]))


def chi2_threshold(window: int, dof: int, p_fa: float) -> float:
    """The (1 − p_fa) quantile of χ²(window·dof): the inverse survival function, ``ppf(1 − p)`` without the
    rounding of 1 − p for tiny p. ``scipy.special.chdtri`` is what ``scipy.stats.chi2.isf`` evaluates (the
    same double); importing scipy.stats would cost each flight-computer process about a second of start-up."""
    return float(chdtri(window * dof, p_fa))


def nis_fault_id(source: str) -> str:
    """``"gps1:pos"`` → ``"NIS_GPS_POS"``; ``"baro1"`` → ``"NIS_BARO"``."""
    channel = source.split(":", 1)[1] if ":" in source else ""
    parts = [source_kind(source)] + ([channel] if channel else [])
    return "NIS_" + "_".join(p.upper() for p in parts)


@dataclass(slots=True)
class _Channel:
    dof: int
    threshold: float
    samples: deque[float]
    max_ratio: float = 0.0
    faulted: bool = False
    last_sum: float = 0.0


class KalmanDetector:
    """Sliding-window NIS test per channel; one fault per channel (latched)."""

    def __init__(self, config: KalmanConfig) -> None:
        if config.window < 1 or not 0.0 < config.p_fa < 1.0:
            raise ValueError(f"need window >= 1 and 0 < p_fa < 1, got {config}")
        self.config = config
        self._channels: dict[str, _Channel] = {}

    def reconfigure(self, config: KalmanConfig) -> None:
        """New window and false-alarm rate at once: each channel's threshold is recomputed and its
        window keeps its newest samples."""
        if config.window < 1 or not 0.0 < config.p_fa < 1.0:
            raise ValueError(f"need window >= 1 and 0 < p_fa < 1, got {config}")
        self.config = config
        for ch in self._channels.values():
            ch.threshold = chi2_threshold(config.window, ch.dof, config.p_fa)
            ch.samples = deque(ch.samples, maxlen=config.window)

    def update(self, source: str, t_s: float, nis: float, dof: int) -> Fault | None:
        """One NIS value of ``source`` (``dof`` measurement dimensions) at ``t_s``."""
        ch = self._channel(source, dof)
        if nis < 0.0:
            raise ValueError(f"{source}: NIS must be non-negative, got {nis}")
        if not math.isfinite(nis):
            return self._fire(source, ch, t_s, f"{source} NIS is {nis} (estimator diverged)")
        ch.samples.append(nis)
        if len(ch.samples) < self.config.window:
            return None
        ch.last_sum = math.fsum(ch.samples)
        ratio = ch.last_sum / ch.threshold
        ch.max_ratio = max(ch.max_ratio, ratio)
        if ratio <= 1.0:
            return None
        return self._fire(source, ch, t_s, (
            f"{source} NIS sum {ch.last_sum:.1f} over {self.config.window} samples > "
            f"{ch.threshold:.1f} (chi2 {self.config.window * dof} dof, p_fa {self.config.p_fa:.0e})"))

    def _channel(self, source: str, dof: int) -> _Channel:
        ch = self._channels.get(source)
        if ch is None:
            if dof < 1:
                raise ValueError(f"{source}: dof must be >= 1, got {dof}")
            ch = _Channel(dof, chi2_threshold(self.config.window, dof, self.config.p_fa),
                          deque(maxlen=self.config.window))
            self._channels[source] = ch
        elif ch.dof != dof:
            raise ValueError(f"{source}: dof changed from {ch.dof} to {dof}")
        return ch

    @staticmethod
    def _fire(source: str, ch: _Channel, t_s: float, reason: str) -> Fault | None:
        if ch.faulted:
            return None
        ch.faulted = True
        return Fault(nis_fault_id(source), "kalman", source_instance(source), t_s, reason)

    def threshold(self, source: str) -> float:
        """The windowed-sum threshold of ``source`` (χ² quantile for window·dof)."""
        return self._channels[source].threshold

    def window_samples(self, source: str) -> tuple[float, ...]:
        """The NIS values of ``source`` in its current window, oldest first."""
        return tuple(self._channels[source].samples)

    def window_sum(self, source: str) -> float:
        """The latest full-window NIS sum of ``source`` (0 before the window first fills)."""
        return self._channels[source].last_sum

    def max_ratio(self, source: str) -> float:
        """The largest windowed sum / threshold seen on ``source`` (> 1 means it fired)."""
        return self._channels[source].max_ratio

    def largest_ratio(self) -> float:
        """The largest ``max_ratio`` of any channel (0 before any window filled)."""
        return max((ch.max_ratio for ch in self._channels.values()), default=0.0)

    def max_ratios(self) -> dict[str, float]:
        """``max_ratio`` of every channel, by channel name in sorted order."""
        return {name: self._channels[name].max_ratio for name in sorted(self._channels)}
