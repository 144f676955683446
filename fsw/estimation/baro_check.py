"""The baro rate check: a barometer whose altitude climbs or sinks at a rate the GPS does not see.

Interface: :class:`BaroCheckConfig` ``.from_params``; ``PARAMS`` (FD_BARO_RATE, FD_BARO_TAU, launch-only);
:class:`BaroRateCheck` ``(config, instance=1)``: ``book(t_s, baro, gps) -> Fault | None`` once per tick with
the tick's baro frames and GPS fixes. Units: m (up), m/s, simulated seconds.

Why. A baro that drifts (``baro:wrong``: 0.2 m/s up, a leak in the static port or a heated sensor) was not
caught: the navigator fuses the baro at 50 Hz against GPS heights it trusts far less (their offset from the
baro is slow and several metres, EKF_GPS_VACC_SC), so the lanes follow the baro and its own innovation
stays small; the GPS height, the only other reference, carries an atmospheric error of σ 1.2 m wandering
over minutes, so a height comparison needs tens of seconds to tell a 0.2 m/s drift from it.
The GPS *velocity* has no such slow error (Doppler: white, σ 0.07 m/s per fix): what the baro's height did
since a moment is compared with the integral of the GPS vertical velocity over the same time.

The check. Each pair of fixes from two receivers valid at the same time whose vertical velocities agree
(within ``GPS_AGREE_MPS`` = 0.5 m/s, seven times the difference's σ: a broken receiver is the GPS checks'
business, and with one receiver left the check waits) gives the vertical velocity v (their mean) at that
time t; H(t) is its trapezoidal integral and δ(t) = baro(t) − H(t), the baro interpolated at t from the
tick frames kept (``RING``). δ is low-passed twice with time constant FD_BARO_TAU (4 s): δ₁, δ₂; the
difference (δ₁ − δ₂)/τ is the rate at which the baro's height departs from the GPS's, smoothed. Its
magnitude beyond FD_BARO_RATE (0.1 m/s) raises ``BARO_RATE`` on the baro (detector ``kalman``: a
consistency check of the estimator's inputs, as the IMU and magnetometer checks are); the baro rule isolates
it (the only one: the lanes fly on GPS height).

Nominal error of the rate estimate: the baro's offset wanders as a Gauss-Markov process (σ 0.5 m, τ 300 s:
a random walk of 0.0017 m²/s), giving σ ≈ 0.014 m/s after the filter; the GPS velocity's white noise
integrated, σ ≈ 0.006 m/s; the baro's white noise, 0.002 m/s: about 0.016 m/s together, so 0.1 m/s is six
of its σ. A 0.2 m/s drift is caught once the filtered rate has half of it: 1.68 τ ≈ 6.7 s after its onset.
Vertical manoeuvres cancel: the baro and the GPS are compared at the fixes' time of validity.

Cost: per baro frame, two floats into a fixed ring; per GPS pair (10 Hz), a few float operations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

from fsw.fdir.fault import Fault
from fsw.interface import BaroSample, GpsFix
from fsw.paramdef import ParamDef

BARO_RATE_FAULT_ID = "BARO_RATE"
GPS_AGREE_MPS = 0.5        # two receivers' vertical velocities closer than this are taken (7 σ of their difference)
GPS_GAP_S = 0.5            # a longer gap between taken pairs restarts the integral and the filters
RING = 32                  # baro frames kept (0.64 s at 50 Hz; the GPS latency is 0.15 s)
_GPS_3D_FIX = 3
_TIME_TOL_S = 1e-6

PARAMS: tuple[ParamDef, ...] = tuple(replace(p, launch_only=True) for p in (
    ParamDef("FD_BARO_RATE", 0.1, "m/s", 0.01, 10.0,
             "Baro rate check: largest rate at which the baro height may depart from the GPS velocity's integral"),
    ParamDef("FD_BARO_TAU", 4.0, "s", 0.5, 60.0, "Baro rate check: time constant of each of its two low passes"),
))


@dataclass(frozen=True, slots=True)
class BaroCheckConfig:
    """``rate_max_mps``: FD_BARO_RATE; ``tau_s``: FD_BARO_TAU."""

    rate_max_mps: float = 0.1
    tau_s: float = 4.0

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> BaroCheckConfig:
        return cls(float(params["FD_BARO_RATE"]), float(params["FD_BARO_TAU"]))


class BaroRateCheck:
    """The rate check of baro ``instance`` against the GPS vertical velocity (module docstring)."""

    def __init__(self, config: BaroCheckConfig, instance: int = 1) -> None:
        self.config = config
        self.instance = instance
        self.source = f"baro{instance}"
        self._ring_t = [math.nan] * RING
        self._ring_h = [0.0] * RING
        self._head = 0
        self._last_counter: int | None = None
        self._fixes: dict[int, tuple[float, float]] = {}     # per receiver: its last fix (t, v_up)
        self._t: float | None = None                          # the last pair taken
        self._v = self._h = self._d1 = self._d2 = 0.0
        self.rate_mps = 0.0
        self.max_rate_mps = 0.0
        self.reported = False

    def book(self, t_s: float, baro: tuple[BaroSample, ...], gps: tuple[GpsFix, ...]) -> Fault | None:
        if self.reported:
            return None
        for s in baro:
            if s.instance == self.instance and s.counter != self._last_counter:
                self._last_counter = s.counter
                if math.isfinite(s.alt_m):
                    self._ring_t[self._head] = s.t_s
                    self._ring_h[self._head] = s.alt_m
                    self._head = (self._head + 1) % RING
        fault = None
        for fix in gps:
            if fix.fix_type >= _GPS_3D_FIX and math.isfinite(fix.vel_mps[2]):
                fault = fault or self._fix(t_s, fix)
        return fault

    def _fix(self, t_s: float, fix: GpsFix) -> Fault | None:
        v_up = fix.vel_mps[2]
        for instance, (t_other, v_other) in self._fixes.items():
            if instance != fix.instance and abs(t_other - fix.t_s) <= _TIME_TOL_S \
                    and abs(v_other - v_up) < GPS_AGREE_MPS:
                self._fixes[fix.instance] = (fix.t_s, v_up)
                return self._pair(t_s, fix.t_s, 0.5 * (v_up + v_other))
        self._fixes[fix.instance] = (fix.t_s, v_up)
        return None

    def _pair(self, t_s: float, t_valid: float, v_up: float) -> Fault | None:
        alt = self._baro_at(t_valid)
        if self._t is None or not 0.0 < t_valid - self._t <= GPS_GAP_S:
            self._t, self._v, self._h = t_valid, v_up, 0.0
            if alt is not None:
                self._d1 = self._d2 = alt
            else:
                self._t = None
            return None
        dt = t_valid - self._t
        self._h += 0.5 * (v_up + self._v) * dt
        self._t, self._v = t_valid, v_up
        if alt is None:
            return None
        alpha = min(1.0, dt / self.config.tau_s)
        self._d1 += alpha * (alt - self._h - self._d1)
        self._d2 += alpha * (self._d1 - self._d2)
        self.rate_mps = rate = (self._d1 - self._d2) / self.config.tau_s
        self.max_rate_mps = max(self.max_rate_mps, abs(rate))
        if abs(rate) <= self.config.rate_max_mps:
            return None
        self.reported = True
        return Fault(BARO_RATE_FAULT_ID, "kalman", self.source, t_s,
                     f"{self.source} height departs from the GPS vertical velocity's integral at {rate:+.3f} m/s "
                     f"(> FD_BARO_RATE {self.config.rate_max_mps:.3f}, both receivers agreeing)")

    def _baro_at(self, t_s: float) -> float | None:
        """The baro height at ``t_s`` (m), interpolated between the kept frames around it, or None."""
        before = after = -1
        ring_t = self._ring_t
        for k in range(RING):
            tk = ring_t[k]
            if tk <= t_s + _TIME_TOL_S and (before < 0 or tk > ring_t[before]):
                before = k
            if tk >= t_s - _TIME_TOL_S and (after < 0 or tk < ring_t[after]):
                after = k
        if before < 0 or after < 0:
            return None
        t0, t1 = ring_t[before], ring_t[after]
        if t1 - t0 <= _TIME_TOL_S:
            return self._ring_h[before]
        if t1 - t0 > 0.1:
            return None        # frames missing around t: no height to compare
        w = (t_s - t0) / (t1 - t0)
        return self._ring_h[before] + w * (self._ring_h[after] - self._ring_h[before])
