"""Sensor models: what one vehicle's sensors report about the true state, with realistic errors.

Modules, one per sensor, each a small class taking a frozen config dataclass
(realistic defaults, units in the docstring) and returning the frame types of
:mod:`fsw.interface`:

- ``imu``: :class:`~simhost.sensors.imu.Imu` -> ``ImuSample`` (100 Hz, two instances);
- ``gps``: :class:`~simhost.sensors.gps.Gps` -> ``GpsFix`` (10 Hz, latency, two instances);
- ``baro``: :class:`~simhost.sensors.baro.Baro` -> ``BaroSample`` (50 Hz);
- ``battery``: :class:`~simhost.sensors.battery.Battery` -> ``BatterySample`` (10 Hz), 4S LiPo;
- ``mag``: :class:`~simhost.sensors.mag.Mag` -> ``MagSample`` (50 Hz, the WMM field at home in the
  body frame; only on vehicles with an attitude);
- ``esc``: :class:`~simhost.sensors.esc.Esc` -> ``EscSample`` (50 Hz, rpm and current of each rotor from
  the plant's rotor speeds; only on vehicles with rotors; no noise, so no stream);
- ``suite``: :class:`~simhost.sensors.suite.SensorSuite`, one vehicle's sensors on the
  100 Hz base tick, returning ``SensorFrames``; its ``PARAMS`` gathers every sensor's.

Randomness: every sensor instance draws from its own stream
``simhost.rng.stream(seed, "<sensor><instance>", vehicle_id)`` (``"imu1"``, ``"gps2"``,
``"baro1"``, ``"battery1"``, ``"mag1"``), so adding a sensor or a vehicle changes no other stream.

Speed: errors do not depend on the true state, so each instance draws them in blocks
of :data:`BLOCK_LEN` samples (a few numpy calls per block, the Gauss-Markov parts by
:func:`simhost.rng.ar1`) and a sample costs one row lookup and one add.

This module holds the two noise primitives the sensors share:
:class:`GaussMarkov` (exactly discretised first-order Gauss-Markov paths) and
:class:`BlockSource` (hands out pre-drawn error rows one sample at a time).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from simhost.rng import ar1

BLOCK_LEN = 1024


class GaussMarkov:
    """A first-order Gauss-Markov process per channel, discretised exactly:

        x[k+1] = a·x[k] + σ·√(1 − a²)·n[k],   a = exp(−Δt/τ),   n[k] ~ N(0, 1)

    so the stationary standard deviation is σ and the autocorrelation exp(−|lag|/τ)
    for any sample interval Δt. The state starts in the stationary distribution
    (a turn-on offset). σ and τ broadcast over the channels; σ = 0 gives zeros.
    """

    def __init__(self, rng: np.random.Generator, sigma: np.ndarray | float, tau_s: np.ndarray | float,
                 dt_s: float) -> None:
        self.sigma = np.atleast_1d(np.asarray(sigma, dtype=float))
        tau = np.broadcast_to(np.asarray(tau_s, dtype=float), self.sigma.shape)
        if np.any(tau <= 0.0):
            raise ValueError("Gauss-Markov time constants must be positive")
        self.a = np.exp(-dt_s / tau)
        self.c = self.sigma * np.sqrt(1.0 - self.a ** 2)
        self._rng = rng
        self.state = self.sigma * rng.standard_normal(self.sigma.shape)

    def path(self, n: int) -> np.ndarray:
        """The next ``n`` samples (n×channels), starting with the current state; the state advances n steps."""
        drive = self._rng.standard_normal((n, self.sigma.size)) * self.c
        out = np.empty((n, self.sigma.size))
        for j in range(self.sigma.size):
            # y[0] = state, y[k] = a·y[k−1] + c·n[k−1]: the recursion as an IIR filter.
            y = ar1(np.concatenate([[self.state[j]], drive[:, j]]), float(self.a[j]))
            out[:, j] = y[:n]
            self.state[j] = y[n]
        return out


class BlockSource:
    """Hands out the rows of blocks made by ``make_block(n) -> n×d array``, one row per sample: as an array
    row (:meth:`next`) or as a list of floats (:meth:`next_values`, for a sampler that adds them to a few
    numbers in plain float arithmetic; the same values either way)."""

    def __init__(self, make_block: Callable[[int], np.ndarray], block_len: int = BLOCK_LEN) -> None:
        self._make_block = make_block
        self._block_len = block_len
        self._block = np.empty((0, 0))
        self._rows: list[list[float]] | None = None     # the block as lists, made on the first next_values
        self._cursor = 0

    def _advance(self) -> int:
        if self._cursor == self._block.shape[0]:
            self._block = self._make_block(self._block_len)
            self._rows = None
            self._cursor = 0
        self._cursor += 1
        return self._cursor - 1

    def next(self) -> np.ndarray:
        k = self._advance()         # first: it may replace the block
        return self._block[k]

    def next_values(self) -> list[float]:
        k = self._advance()
        if self._rows is None:
            self._rows = self._block.tolist()
        return self._rows[k]
