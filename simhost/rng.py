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
    out = np.empty_like(drive)
    if drive.ndim == 1:
        out[:] = list(accumulate(drive.tolist(), lambda y, x: a * y + x))
        return out
    y = out[..., 0] = drive[..., 0]
    for k in range(1, drive.shape[-1]):
        y = out[..., k] = a * y + drive[..., k]
    return out
