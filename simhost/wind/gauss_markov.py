"""First-order Gauss-Markov gusts, discretised exactly (seed §6).

    x[k+1] = a·x[k] + σ·√(1 − a²)·n[k],   a = exp(−Δt/τ),   n[k] ~ N(0, 1)

is exact for any step Δt: the stationary standard deviation is σ and the
autocorrelation exp(−|lag|/τ), whatever Δt is. The state starts in the
stationary distribution. Each vehicle draws from its own seeded stream, so
adding a vehicle changes no other vehicle's wind.
"""
from __future__ import annotations

import numpy as np
from simhost.rng import ar1, stream

_BLOCK = 1024


class GaussMarkovWind:
    def __init__(self, vehicle_ids: list[int], sigma_mps: np.ndarray, tau_s: np.ndarray,
                 dt_s: float, seed: int) -> None:
        self.sigma = np.broadcast_to(np.asarray(sigma_mps, float), (3,)).copy()
        self.tau = np.broadcast_to(np.asarray(tau_s, float), (3,)).copy()
        self.a = np.exp(-dt_s / self.tau)
        self.c = self.sigma * np.sqrt(1.0 - self.a ** 2)
        self._rngs = [stream(seed, "wind", vid) for vid in vehicle_ids]
        self.state = np.array([self.sigma * rng.standard_normal(3) for rng in self._rngs])
        self._noise = np.empty((len(vehicle_ids), _BLOCK, 3))
        self._cursor = _BLOCK

    def _refill_if_spent(self) -> None:
        if self._cursor == _BLOCK:
            for i, rng in enumerate(self._rngs):
                self._noise[i] = rng.standard_normal((_BLOCK, 3))
            self._cursor = 0

    def step(self) -> np.ndarray:
        """The wind for the current step (N×3, m/s); the state then advances by one Δt."""
        self._refill_if_spent()
        current = self.state.copy()
        self.state = self.a * self.state + self.c * self._noise[:, self._cursor]
        self._cursor += 1
        return current

    def series(self, n_steps: int) -> np.ndarray:
        """The next ``n_steps`` winds at once (n×N×3), identical to calling :meth:`step` n times."""
        out = np.empty((n_steps, len(self._rngs), 3))
        k = 0
        while k < n_steps:
            self._refill_if_spent()
            take = min(_BLOCK - self._cursor, n_steps - k)
            noise = self._noise[:, self._cursor:self._cursor + take]  # N×take×3
            for axis in range(3):
                drive = np.concatenate([self.state[:, None, axis], self.c[axis] * noise[:, :, axis]], axis=1)
                filtered = ar1(drive, float(self.a[axis]))
                out[k:k + take, :, axis] = filtered[:, :take].T
                self.state[:, axis] = filtered[:, take]
            self._cursor += take
            k += take
        return out


class CalmWind:
    def __init__(self, n_vehicles: int) -> None:
        self._zero = np.zeros((n_vehicles, 3))

    def step(self) -> np.ndarray:
        return self._zero
