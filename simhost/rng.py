"""Seeded random streams, one per (purpose, vehicle), so adding a vehicle changes no other stream; and the
first-order recursion their Gauss-Markov paths are filtered with (:func:`ar1`)."""
from __future__ import annotations

import zlib
from itertools import accumulate

import numpy as np


def stream(seed: int, purpose: str, vehicle_id: int = 0) -> np.random.Generator:
    """An independent generator keyed by the run seed, a purpose name and a vehicle id."""
    key = zlib.crc32(purpose.encode())
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(key, vehicle_id))))


def ar1(drive: np.ndarray, a: float) -> np.ndarray:
    """``y[..., 0] = drive[..., 0]``, ``y[..., k] = a·y[..., k−1] + drive[..., k]`` along the last axis.

    What ``scipy.signal.lfilter([1], [1, −a], drive, axis=-1)`` computes, to the same doubles (its direct form
    multiplies, then adds, as here: tests/test_sensors.py checks the equality). Written out because importing
    scipy.signal (which imports scipy.stats) costs every simulator process about a second of start-up, for a
    recursion that runs once per block of samples."""
    out = np.empty(drive.shape)          # C order, so that the reshape below is a view
    rows, flat = drive.reshape(-1, drive.shape[-1]), out.reshape(-1, drive.shape[-1])
    for row, into in zip(rows, flat):     # a few rows (channels, vehicles) of a block's samples each
        into[:] = list(accumulate(row.tolist(), lambda y, x: a * y + x))
    return out
