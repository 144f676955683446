"""A frozen copy of the navigation estimator before its per-axis optimisation (git 5ae5b87).

The reference for tests/test_estimator.py's equivalence test: the optimised
``fsw.estimation`` must give the same states, covariances and innovations as this code.
Both modules are copied verbatim, in one file: ``fsw/estimation/kalman.py`` first, then
``fsw/estimation/navigator.py``. Only the module docstrings, the ``__future__`` import
(once, here) and the navigator's import of the kalman names are left out. Do not edit or
optimise it: its worth is that it is the old arithmetic.
"""
from __future__ import annotations

# ==== fsw/estimation/kalman.py (5ae5b87) ======================================================

from bisect import bisect_left
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

GRAVITY_MPS2 = np.array([0.0, 0.0, 9.80665])
TIME_TOL_S = 1e-6  # two times closer than this are the same epoch
_MAX_STEP_MODELS = 64   # cached (F, Q) pairs per filter; split steps add new lengths
N_STATE = 6


@dataclass(frozen=True, slots=True)
class Innovation:
    """One measurement's innovation ``y = z − H·x⁻`` and its covariance ``S = H·P⁻·Hᵀ + R``.

    ``source`` names the sensor and quantity (``"gps1:pos"``, ``"gps1:vel"``, ``"baro1"``);
    ``t_s`` is the measurement's time of validity (s); ``nis = yᵀS⁻¹y`` is χ²(dof) when the
    filter and its noise model are right; ``fused`` says whether the state was updated.
    """

    source: str
    t_s: float
    y: np.ndarray
    S: np.ndarray
    nis: float
    dof: int
    fused: bool


@dataclass(frozen=True, slots=True)
class Measurement:
    """A linear measurement ``z = H·x + w``, ``w ~ N(0, R)``, valid at ``t_s`` (s)."""

    source: str
    t_s: float
    H: np.ndarray
    z: np.ndarray
    R: np.ndarray


@dataclass(frozen=True, slots=True)
class StateReset:
    """Overwrite states ``indices`` with ``values`` and variances ``variances`` at ``t_s``;
    their cross-covariances with every other state become zero."""

    source: str
    t_s: float
    indices: tuple[int, ...]
    values: np.ndarray
    variances: np.ndarray


@dataclass(frozen=True, slots=True)
class KalmanConfig:
    """``accel_noise_density`` and ``accel_bias_allowance`` in m/s²/√Hz; ``horizon_s`` in s."""

    accel_noise_density: float
    accel_bias_allowance: float
    horizon_s: float

    @property
    def accel_psd(self) -> float:
        """Continuous white-acceleration power spectral density q, (m/s²)²/Hz."""
        return self.accel_noise_density ** 2 + self.accel_bias_allowance ** 2


# -- the filter's algebra (pure functions) --------------------------------------------------

def _read_only(matrix: np.ndarray) -> np.ndarray:
    matrix.flags.writeable = False
    return matrix


def _block_mask(rows: slice, cols: slice) -> np.ndarray:
    """A 6×6 matrix with the identity in block (rows, cols) and zeros elsewhere."""
    mask = np.zeros((N_STATE, N_STATE))
    mask[rows, cols] = np.eye(3)
    return mask


_P, _V = slice(0, 3), slice(3, 6)
_MASK_PV = _read_only(_block_mask(_P, _V))
_MASK_PV_VP = _read_only(_block_mask(_P, _V) + _block_mask(_V, _P))
_MASK_PP = _read_only(_block_mask(_P, _P))
_MASK_VV = _read_only(_block_mask(_V, _V))
_EYE = _read_only(np.eye(N_STATE))


def transition_matrix(dt_s: float) -> np.ndarray:
    # Built from constant masks rather than np.block: the filter calls this ~10⁴ times per
    # simulated minute per lane, and np.block dominated the cost.
    return _EYE + dt_s * _MASK_PV


def process_noise(dt_s: float, accel_psd: float) -> np.ndarray:
    """Exact discrete Q of continuous white acceleration with PSD ``accel_psd`` over ``dt_s``."""
    return accel_psd * (dt_s ** 3 / 3.0 * _MASK_PP + dt_s ** 2 / 2.0 * _MASK_PV_VP + dt_s * _MASK_VV)


def predict(x: np.ndarray, P: np.ndarray, accel_mps2: np.ndarray, dt_s: float,
            accel_psd: float) -> tuple[np.ndarray, np.ndarray]:
    """Propagate (x, P) over ``dt_s`` with the acceleration ``accel_mps2`` (ENU, m/s²) held."""
    return propagate(x, P, accel_mps2, dt_s, transition_matrix(dt_s), process_noise(dt_s, accel_psd))


def propagate(x: np.ndarray, P: np.ndarray, accel_mps2: np.ndarray, dt_s: float,
              F: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`predict` with ``F = transition_matrix(dt_s)`` and ``Q = process_noise(dt_s, ·)`` given."""
    x_new = F @ x
    x_new[0:3] += 0.5 * dt_s ** 2 * accel_mps2
    x_new[3:6] += dt_s * accel_mps2
    P_new = F @ P @ F.T + Q
    return x_new, 0.5 * (P_new + P_new.T)


def innovation(x: np.ndarray, P: np.ndarray, meas: Measurement) -> tuple[np.ndarray, np.ndarray]:
    """(y, S) of ``meas`` against the prior (x, P)."""
    y = meas.z - meas.H @ x
    S = meas.H @ P @ meas.H.T + meas.R
    return y, 0.5 * (S + S.T)


def _solve(S: np.ndarray, b: np.ndarray) -> np.ndarray:
    """S⁻¹·b; a scalar S (the baro, the most frequent update) is divided, not factorised."""
    if S.shape == (1, 1):
        return b / S[0, 0]
    return np.linalg.solve(S, b)


def normalised_innovation_squared(y: np.ndarray, S: np.ndarray) -> float:
    return float(y @ _solve(S, y))


def passes_gate(y: np.ndarray, S: np.ndarray, gate_sd: float | None) -> bool:
    """Every component within ``gate_sd`` standard deviations of its own S (PX4's per-axis test)."""
    if gate_sd is None:
        return True
    return bool((y * y <= gate_sd ** 2 * S.diagonal()).all())


def joseph_update(x: np.ndarray, P: np.ndarray, meas: Measurement,
                  y: np.ndarray | None = None, S: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The Kalman update with the Joseph-form covariance (I−KH)P(I−KH)ᵀ + KRKᵀ.
    ``y`` and ``S``, when given, are :func:`innovation` of the same (x, P, meas)."""
    H = meas.H
    PHt = P @ H.T
    if y is None or S is None:
        y = meas.z - H @ x
        S = H @ PHt + meas.R
        S = 0.5 * (S + S.T)
    K = _solve(S, PHt.T).T  # K = P Hᵀ S⁻¹ (P and S symmetric)
    I_KH = _EYE - K @ H
    P_new = I_KH @ P @ I_KH.T + K @ meas.R @ K.T
    return x + K @ y, 0.5 * (P_new + P_new.T)


def apply_reset(x: np.ndarray, P: np.ndarray, reset: StateReset) -> tuple[np.ndarray, np.ndarray]:
    idx = list(reset.indices)
    x_new, P_new = x.copy(), P.copy()
    x_new[idx] = reset.values
    P_new[idx, :] = 0.0
    P_new[:, idx] = 0.0
    P_new[idx, idx] = reset.variances
    return x_new, P_new


def apply_event(x: np.ndarray, P: np.ndarray,
                event: Measurement | StateReset) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(event, StateReset):
        return apply_reset(x, P, event)
    return joseph_update(x, P, event)


# -- the filter with its history --------------------------------------------------------------

@dataclass(slots=True)
class _Epoch:
    """The posterior at ``t_s``: reached from the previous epoch with ``accel_mps2`` held,
    then with ``events`` applied in order."""

    t_s: float
    accel_mps2: np.ndarray
    x: np.ndarray
    P: np.ndarray
    events: list[Measurement | StateReset] = field(default_factory=list)
    accel_psd: float | None = None   # the step's process PSD; None: the configured one


Timing = Literal["stale", "ready", "future"]


class DelayedKalman:
    """The [p; v] filter on the IMU's clock, with a history for fusing delayed measurements.

    Feed every primary-IMU sample to :meth:`push_imu` (specific force, m/s², ENU). Until
    :meth:`initialise` the samples are only buffered; initialising at ``t_s`` replays the
    buffered samples that follow it. :meth:`fuse` and :meth:`monitor` take measurements
    valid at any time inside the history (:meth:`timing` says whether one is).

    The replay after a delayed fusion is lazy: the epochs after it are marked stale and
    recomputed when something first reads them, so several measurements valid at the same
    old time (a fix's position and velocity) cost one replay, not one each. The result is
    the same arithmetic in the same order as an eager replay.
    """

    def __init__(self, config: KalmanConfig) -> None:
        self.config = config
        self._epochs: list[_Epoch] = []
        self._n_fresh = 0   # epochs[:_n_fresh] hold their true posterior; the rest await replay
        self._pre_init_inputs: list[tuple[float, np.ndarray, float | None]] = []
        # (F, Q) by step length: an IMU clock has a handful of distinct float steps, and
        # building F and Q was a third of the cost of a prediction. Same values, bit for bit.
        self._step_models: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    # -- state --------------------------------------------------------------------------
    @property
    def initialised(self) -> bool:
        return bool(self._epochs)

    @property
    def t_s(self) -> float:
        """Time of validity of the current estimate (s): the last IMU sample fused."""
        return self._epochs[-1].t_s

    @property
    def x(self) -> np.ndarray:
        self._refresh()
        return self._epochs[-1].x.copy()

    @property
    def P(self) -> np.ndarray:
        self._refresh()
        return self._epochs[-1].P.copy()

    @property
    def oldest_t_s(self) -> float:
        return self._epochs[0].t_s

    def extrapolate(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, P) carried from the current estimate to ``t_s`` with the last input held.
        Does not change the estimate."""
        self._refresh()
        last = self._epochs[-1]
        if t_s <= last.t_s:
            return last.x.copy(), last.P.copy()
        return self._predict(last.x, last.P, last.accel_mps2, t_s - last.t_s, last.accel_psd)

    # -- inputs -------------------------------------------------------------------------
    def initialise(self, t_s: float, x0: np.ndarray, P0: np.ndarray) -> None:
        """Start (or restart) the filter at ``t_s`` and replay the buffered IMU samples after it."""
        first_accel = np.zeros(3)
        self._epochs = [_Epoch(t_s, first_accel, np.asarray(x0, float).copy(), np.asarray(P0, float).copy())]
        self._n_fresh = 1
        buffered, self._pre_init_inputs = self._pre_init_inputs, []
        for t_in, accel, psd in buffered:
            if t_in > t_s + TIME_TOL_S:
                self._append_prediction(t_in, accel, psd)
        self._trim()

    def push_imu(self, t_s: float, specific_force_mps2: np.ndarray, accel_psd: float | None = None) -> bool:
        """Predict to the sample's time with its acceleration over the step since the last one.
        Samples not newer than the estimate are ignored (returns False)."""
        accel = np.asarray(specific_force_mps2, dtype=float) - GRAVITY_MPS2
        if not self.initialised:
            self._pre_init_inputs.append((t_s, accel, accel_psd))
            horizon_start = t_s - self.config.horizon_s
            self._pre_init_inputs = [i for i in self._pre_init_inputs if i[0] >= horizon_start]
            return False
        if t_s <= self.t_s + TIME_TOL_S:
            return False
        self._refresh()
        self._append_prediction(t_s, accel, accel_psd)
        self._trim()
        return True

    # -- measurements ---------------------------------------------------------------------
    def timing(self, t_valid_s: float) -> Timing:
        """Whether a measurement valid at ``t_valid_s`` can be fused now."""
        if not self.initialised or t_valid_s < self.oldest_t_s - TIME_TOL_S:
            return "stale"
        if t_valid_s > self.t_s + TIME_TOL_S:
            return "future"
        return "ready"

    def monitor(self, meas: Measurement) -> Innovation | None:
        """The innovation of ``meas`` at its time of validity, without fusing it."""
        i = self._epoch_at(meas.t_s)
        if i is None:
            return None
        return self._innovation(meas, i, fused=False)

    def fuse(self, meas: Measurement, gate_sd: float | None) -> Innovation | None:
        """Fuse ``meas`` at its time of validity if it passes the gate; None outside the history."""
        i = self._epoch_at(meas.t_s)
        if i is None:
            return None
        epoch = self._epochs[i]
        y, S = innovation(epoch.x, epoch.P, meas)
        fused = passes_gate(y, S, gate_sd)
        if fused:
            epoch.x, epoch.P = joseph_update(epoch.x, epoch.P, meas, y, S)
            self._recorded_at(i, meas)
        return Innovation(meas.source, meas.t_s, y, S, normalised_innovation_squared(y, S), len(y), fused)

    def reset(self, reset: StateReset) -> bool:
        """Apply ``reset`` at its time of validity and replay; False outside the history."""
        i = self._epoch_at(reset.t_s)
        if i is None:
            return False
        self._apply_at(i, reset)
        return True

    # -- the history ----------------------------------------------------------------------
    def _predict(self, x: np.ndarray, P: np.ndarray, accel: np.ndarray, dt_s: float,
                 accel_psd: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        model = self._step_models.get((dt_s, accel_psd))
        if model is None:
            if len(self._step_models) >= _MAX_STEP_MODELS:
                self._step_models.clear()
            psd = self.config.accel_psd if accel_psd is None else accel_psd
            model = self._step_models[(dt_s, accel_psd)] = (transition_matrix(dt_s), process_noise(dt_s, psd))
        return propagate(x, P, accel, dt_s, *model)

    def _append_prediction(self, t_s: float, accel: np.ndarray, accel_psd: float | None = None) -> None:
        """Append the prediction to ``t_s``; the history must be fresh."""
        last = self._epochs[-1]
        x, P = self._predict(last.x, last.P, accel, t_s - last.t_s, accel_psd)
        self._epochs.append(_Epoch(t_s, accel, x, P, accel_psd=accel_psd))
        self._n_fresh = len(self._epochs)

    def _trim(self) -> None:
        # Keep the newest epoch at or before now − horizon, so a measurement exactly one
        # horizon old still finds its epoch. Only called on a fresh history.
        horizon_start = self.t_s - self.config.horizon_s
        drop = 0
        while drop + 1 < len(self._epochs) and self._epochs[drop + 1].t_s <= horizon_start:
            drop += 1
        if drop:
            del self._epochs[:drop]
            self._n_fresh -= drop

    def _epoch_at(self, t_valid_s: float) -> int | None:
        """Index of the (fresh) epoch at ``t_valid_s``, splitting the step that contains it if needed."""
        if self.timing(t_valid_s) != "ready":
            return None
        times = [e.t_s for e in self._epochs]
        i = bisect_left(times, t_valid_s - TIME_TOL_S)
        self._refresh(upto=i)
        if i < len(times) and abs(times[i] - t_valid_s) <= TIME_TOL_S:
            return i
        return self._split(i, t_valid_s)

    def _split(self, i: int, t_s: float) -> int:
        """Insert an epoch at ``t_s`` inside the step (epoch i−1, epoch i], same held input.
        Epoch i's stored posterior stays valid: F and Q compose exactly over a split step."""
        before, after = self._epochs[i - 1], self._epochs[i]
        x, P = self._predict(before.x, before.P, after.accel_mps2, t_s - before.t_s, after.accel_psd)
        self._epochs.insert(i, _Epoch(t_s, after.accel_mps2, x, P, accel_psd=after.accel_psd))
        self._n_fresh += 1   # the new epoch is fresh, and epoch i (now i+1) keeps its status
        return i

    def _apply_at(self, i: int, event: Measurement | StateReset) -> None:
        epoch = self._epochs[i]
        epoch.x, epoch.P = apply_event(epoch.x, epoch.P, event)
        self._recorded_at(i, event)

    def _recorded_at(self, i: int, event: Measurement | StateReset) -> None:
        """``event`` was just applied to epoch i: keep it for replays and mark the later epochs stale."""
        self._epochs[i].events.append(event)
        self._n_fresh = min(self._n_fresh, i + 1)   # every later epoch now needs a replay

    def _refresh(self, upto: int | None = None) -> None:
        """Replay the stale epochs up to index ``upto`` (every one when None) from their
        stored inputs and events."""
        last = len(self._epochs) - 1 if upto is None else min(upto, len(self._epochs) - 1)
        for k in range(self._n_fresh, last + 1):
            prev, epoch = self._epochs[k - 1], self._epochs[k]
            x, P = self._predict(prev.x, prev.P, epoch.accel_mps2, epoch.t_s - prev.t_s, epoch.accel_psd)
            for event in epoch.events:
                x, P = apply_event(x, P, event)
            epoch.x, epoch.P = x, P
        self._n_fresh = max(self._n_fresh, last + 1)

    def _innovation(self, meas: Measurement, i: int, fused: bool) -> Innovation:
        epoch = self._epochs[i]
        y, S = innovation(epoch.x, epoch.P, meas)
        return Innovation(meas.source, meas.t_s, y, S, normalised_innovation_squared(y, S), len(y), fused)


# ==== fsw/estimation/navigator.py (5ae5b87) ===================================================

import math
import re
from collections import deque
from dataclasses import dataclass, field
from typing import Literal, Mapping

import numpy as np

# (the names imported from fsw.estimation.kalman are defined above)
from fsw.interface import BaroSample, GpsFix, ImuSample, NavState, SensorFrames

SourceKind = Literal["imu", "gps", "baro"]
SOURCE_KINDS: tuple[SourceKind, ...] = ("imu", "gps", "baro")
GPS_3D_FIX = 3

_H_POS = np.hstack([np.eye(3), np.zeros((3, 3))])
_H_VEL = np.hstack([np.zeros((3, 3)), np.eye(3)])
_H_ALT = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
_SOURCE_NAME = re.compile(r"^(imu|gps|baro)([1-9][0-9]*)$")


@dataclass(frozen=True, slots=True)
class NavigatorConfig:
    """The navigator's settings; see :mod:`fsw.estimation.params` for units and meaning."""

    accel_noise_density: float
    accel_bias_allowance: float
    gps_pos_noise_m: float
    gps_vel_noise_mps: float
    gps_hacc_scale: float
    gps_vacc_scale: float
    baro_noise_m: float
    gps_pos_gate_sd: float
    gps_vel_gate_sd: float
    baro_gate_sd: float
    gps_min_sats: int
    horizon_s: float
    init_pos_sd_m: float
    init_vel_sd_mps: float
    no_aid_timeout_s: float
    pos_sd_max_m: float
    vel_sd_max_mps: float
    imu_timeout_s: float
    gps_timeout_s: float
    baro_timeout_s: float
    coast_accel_noise_density: float | None = None

    @property
    def coast_accel_psd(self) -> float | None:
        d = self.coast_accel_noise_density
        return None if d is None else d ** 2

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> NavigatorConfig:
        return cls(
            accel_noise_density=float(params["EKF2_ACC_NOISE"]),
            accel_bias_allowance=float(params["EKF_ACC_BIAS_ALW"]),
            gps_pos_noise_m=float(params["EKF2_GPS_P_NOISE"]),
            gps_vel_noise_mps=float(params["EKF2_GPS_V_NOISE"]),
            gps_hacc_scale=float(params["EKF_GPS_HACC_SC"]),
            gps_vacc_scale=float(params["EKF_GPS_VACC_SC"]),
            baro_noise_m=float(params["EKF2_BARO_NOISE"]),
            gps_pos_gate_sd=float(params["EKF2_GPS_P_GATE"]),
            gps_vel_gate_sd=float(params["EKF2_GPS_V_GATE"]),
            baro_gate_sd=float(params["EKF2_BARO_GATE"]),
            gps_min_sats=int(params["EKF2_REQ_NSATS"]),
            horizon_s=float(params["EKF_HORIZON"]),
            init_pos_sd_m=float(params["EKF_INIT_POS_SD"]),
            init_vel_sd_mps=float(params["EKF_INIT_VEL_SD"]),
            no_aid_timeout_s=float(params["EKF2_NOAID_TOUT"]),
            pos_sd_max_m=float(params["EKF_POS_SD_MAX"]),
            vel_sd_max_mps=float(params["EKF_VEL_SD_MAX"]),
            imu_timeout_s=float(params["EKF_IMU_TOUT"]),
            gps_timeout_s=float(params["EKF_GPS_TOUT"]),
            baro_timeout_s=float(params["EKF_BARO_TOUT"]),
            coast_accel_noise_density=float(params["EKF_CST_ACC_NSD"]),
        )

    @property
    def kalman(self) -> KalmanConfig:
        return KalmanConfig(self.accel_noise_density, self.accel_bias_allowance, self.horizon_s)

    def timeout_s(self, kind: SourceKind) -> float:
        return {"imu": self.imu_timeout_s, "gps": self.gps_timeout_s, "baro": self.baro_timeout_s}[kind]


@dataclass(frozen=True, slots=True)
class NavSolution:
    """The navigation solution at the tick time ``t_s``: the output lane's estimate.

    ``pos_m`` (ENU, m) and ``vel_mps`` (ENU, m/s) with the diagonals of their covariances
    (``pos_var_m2``, ``vel_var_m2ps2``); ``innovations`` produced this tick, fused or not
    (each GPS's in its own lane, the baro's in the output lane); ``aiding``: the sources the
    output lane fused within their kind's timeout (sorted); ``primary_imu``, ``baro``: the
    instances in use; ``gps``: the output lane's GPS instance while that GPS is enabled and
    healthy (so fused), else None; ``lane``: the output lane's GPS instance (None before the
    first lane), which stays the output while it dead-reckons; ``unhealthy_reasons``
    (sorted, empty when ``healthy``).
    """

    t_s: float
    pos_m: np.ndarray
    vel_mps: np.ndarray
    pos_var_m2: np.ndarray
    vel_var_m2ps2: np.ndarray
    healthy: bool
    unhealthy_reasons: tuple[str, ...]
    aiding: tuple[str, ...]
    innovations: tuple[Innovation, ...]
    initialised: bool
    primary_imu: int | None
    gps: int | None
    baro: int | None
    lane: int | None = None

    def as_nav_state(self) -> NavState:
        return NavState(self.pos_m.copy(), self.vel_mps.copy())


@dataclass(slots=True)
class _InstanceBook:
    """What the navigator knows of one sensor instance."""

    last_counter: int | None = None
    last_fresh_rx_s: float = -math.inf


@dataclass(slots=True)
class _Selection:
    imu: int | None
    gps_usable: tuple[int, ...]   # healthy enabled GPS instances, ascending
    baro: int | None

    @property
    def gps(self) -> int | None:
        return self.gps_usable[0] if self.gps_usable else None


@dataclass(slots=True)
class _Lane:
    """The filter of one GPS instance and the book of what it fused.

    ``last_pos_aid_s``: time of validity of its last fused (or reset) position;
    ``last_fused_rx_s``: per source (``"gps1:pos"``, ``"baro1"``), the tick time of its last fusion.
    """

    instance: int
    kf: DelayedKalman
    last_pos_aid_s: float
    last_fused_rx_s: dict[str, float] = field(default_factory=dict)

    def fused(self, source: str, rx_s: float) -> None:
        self.last_fused_rx_s[source] = rx_s

    def pos_aided(self, source: str, rx_s: float, t_valid_s: float) -> None:
        self.fused(source, rx_s)
        self.last_pos_aid_s = max(self.last_pos_aid_s, t_valid_s)


def parse_source(source: str) -> tuple[SourceKind, int]:
    """``"gps2"`` -> ("gps", 2); ValueError for anything else."""
    match = _SOURCE_NAME.match(source)
    if match is None:
        raise ValueError(f"not a sensor instance: {source!r} (expected e.g. 'imu1', 'gps2', 'baro1')")
    return match.group(1), int(match.group(2))  # type: ignore[return-value]


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Navigator:
    """The vehicle's navigation estimator, one lane per GPS instance; :meth:`step` once per control tick."""

    def __init__(self, config: NavigatorConfig) -> None:
        self.config = config
        self._books: dict[tuple[SourceKind, int], _InstanceBook] = {}
        self._disabled: set[tuple[SourceKind, int]] = set()
        self._lanes: dict[int, _Lane] = {}
        self._output: int | None = None            # the output lane's GPS instance
        self._clock_s = -math.inf                  # time of the last input given to the lanes
        self._inputs: deque[tuple[float, np.ndarray, float | None]] = deque()   # (t_s, specific force, PSD) within the horizon
        self._baro_fused: deque[Measurement] = deque()   # selected-baro measurements within the horizon
        self._pending: list[GpsFix | BaroSample] = []  # waiting for the IMU clock to reach them
        self._solution: NavSolution | None = None

    # -- FDIR's handles ---------------------------------------------------------------------
    def enable(self, source: str, enabled: bool) -> None:
        """Allow (True) or forbid (False) the use of one instance, e.g. ``enable("gps1", False)``.
        A disabled GPS keeps its lane, which stops fusing it and only monitors it; a disabled
        baro is still monitored."""
        key = parse_source(source)
        if enabled:
            self._disabled.discard(key)
        else:
            self._disabled.add(key)

    def is_enabled(self, source: str) -> bool:
        return parse_source(source) not in self._disabled

    # -- outputs ------------------------------------------------------------------------------
    @property
    def nav(self) -> NavSolution | None:
        """The last solution (None before the first step)."""
        return self._solution

    @property
    def innovations(self) -> tuple[Innovation, ...]:
        return () if self._solution is None else self._solution.innovations

    @property
    def healthy(self) -> bool:
        return self._solution is not None and self._solution.healthy

    @property
    def aiding(self) -> tuple[str, ...]:
        return () if self._solution is None else self._solution.aiding

    # -- the tick -----------------------------------------------------------------------------
    def step(self, t_s: float, frames: SensorFrames) -> NavSolution:
        imu = [s for s in frames.imu if self._fresh(s, t_s, _finite(*s.accel_mps2, *s.gyro_rps))]
        gps = [f for f in frames.gps if self._fresh(f, t_s, self._usable_fix(f))]
        baro = [b for b in frames.baro if self._fresh(b, t_s, _finite(b.alt_m))]
        selection = _Selection(self._select("imu", t_s), tuple(self._usable("gps", t_s)), self._select("baro", t_s))
        self._predict(t_s, imu, selection.imu)
        measurements = self._ready_measurements(gps, baro)
        self._create_lanes(t_s, measurements)
        output = self._output_lane(selection)
        innovations = self._fuse_measurements(t_s, measurements, selection, output)
        self._solution = self._solution_at(t_s, innovations, selection, output)
        return self._solution

    # -- 1. book-keeping ----------------------------------------------------------------------
    def _usable_fix(self, fix: GpsFix) -> bool:
        return (fix.fix_type >= GPS_3D_FIX and fix.satellites >= self.config.gps_min_sats
                and _finite(*fix.pos_m, *fix.vel_mps, fix.h_acc_m, fix.v_acc_m, fix.s_acc_mps))

    def _fresh(self, frame: ImuSample | GpsFix | BaroSample, t_s: float, valid: bool) -> bool:
        """Record the frame; True when it is new (counter moved), valid, and so worth using."""
        kind: SourceKind = "imu" if isinstance(frame, ImuSample) else "gps" if isinstance(frame, GpsFix) else "baro"
        book = self._books.setdefault((kind, frame.instance), _InstanceBook())
        if book.last_counter == frame.counter:
            return False
        book.last_counter = frame.counter
        if valid:
            book.last_fresh_rx_s = t_s
        return valid

    def _usable(self, kind: SourceKind, t_s: float) -> list[int]:
        """The healthy enabled instances of ``kind``, ascending."""
        timeout = self.config.timeout_s(kind)
        return sorted(inst for (k, inst), book in self._books.items()
                      if k == kind and (k, inst) not in self._disabled
                      and t_s - book.last_fresh_rx_s <= timeout)

    def _select(self, kind: SourceKind, t_s: float) -> int | None:
        usable = self._usable(kind, t_s)
        return usable[0] if usable else None

    # -- 3. prediction ------------------------------------------------------------------------
    def _predict(self, t_s: float, imu: list[ImuSample], primary: int | None) -> None:
        for sample in imu:
            if sample.instance == primary:
                self._push_input(sample.t_s, np.asarray(sample.accel_mps2, dtype=float))
        if primary is None and self._clock_s < t_s - TIME_TOL_S:
            # coast: no IMU, assume zero acceleration, with the process noise of the unknown one
            self._push_input(t_s, GRAVITY_MPS2, self.config.coast_accel_psd)

    def _push_input(self, t_s: float, specific_force_mps2: np.ndarray, accel_psd: float | None = None) -> None:
        if t_s <= self._clock_s + TIME_TOL_S:
            return
        self._clock_s = t_s
        horizon_start = t_s - self.config.horizon_s - TIME_TOL_S
        self._inputs.append((t_s, specific_force_mps2, accel_psd))
        while self._inputs[0][0] < horizon_start:
            self._inputs.popleft()
        while self._baro_fused and self._baro_fused[0].t_s < horizon_start:
            self._baro_fused.popleft()
        for lane in self._lanes.values():
            lane.kf.push_imu(t_s, specific_force_mps2, accel_psd)

    # -- 4. lanes -------------------------------------------------------------------------------
    def _ready_measurements(self, gps: list[GpsFix], baro: list[BaroSample]) -> list[GpsFix | BaroSample]:
        """This tick's frames and the pending ones that the IMU clock has reached, oldest first;
        newer ones stay pending, ones older than the history are dropped."""
        frames = self._pending + list(gps) + list(baro)
        self._pending = [f for f in frames if f.t_s > self._clock_s + TIME_TOL_S]
        oldest_s = self._clock_s - self.config.horizon_s - TIME_TOL_S
        return [f for f in frames if oldest_s <= f.t_s <= self._clock_s + TIME_TOL_S]

    def _create_lanes(self, t_s: float, measurements: list[GpsFix | BaroSample]) -> None:
        """A lane for every GPS instance that has none, from its earliest fix here (which it consumes)."""
        fixes = sorted((f for f in measurements if isinstance(f, GpsFix)), key=lambda f: (f.t_s, f.instance))
        for fix in fixes:
            if fix.instance not in self._lanes:
                self._lanes[fix.instance] = self._new_lane(t_s, fix)
                measurements.remove(fix)  # used: fusing it again would count it twice

    def _new_lane(self, t_s: float, fix: GpsFix) -> _Lane:
        cfg = self.config
        kf = DelayedKalman(cfg.kalman)
        for t_in, force, psd in self._inputs:
            kf.push_imu(t_in, force, psd)
        x0 = np.concatenate([np.asarray(fix.pos_m, float), np.asarray(fix.vel_mps, float)])
        var_h = max(cfg.init_pos_sd_m, fix.h_acc_m) ** 2
        var_v = max(cfg.init_pos_sd_m, fix.v_acc_m) ** 2
        var_vel = max(cfg.init_vel_sd_mps, fix.s_acc_mps) ** 2
        kf.initialise(fix.t_s, x0, np.diag([var_h, var_h, var_v] + [var_vel] * 3))
        lane = _Lane(fix.instance, kf, last_pos_aid_s=fix.t_s)
        for meas in self._baro_fused:
            if meas.t_s >= fix.t_s - TIME_TOL_S:  # as if it had been there when they arrived
                self._fuse_baro(t_s, lane, meas)
        return lane

    def _output_lane(self, selection: _Selection) -> _Lane | None:
        """The selected GPS's lane; else the last output lane; else the lowest lane."""
        for instance in (selection.gps, self._output):
            if instance in self._lanes:
                self._output = instance
                return self._lanes[instance]
        if not self._lanes:
            return None
        self._output = min(self._lanes)
        return self._lanes[self._output]

    # -- 5. measurements ----------------------------------------------------------------------
    def _fuse_measurements(self, t_s: float, measurements: list[GpsFix | BaroSample],
                           selection: _Selection, output: _Lane | None) -> list[Innovation]:
        def order(frame: GpsFix | BaroSample) -> tuple[float, int, str, int]:
            if isinstance(frame, GpsFix):
                return (frame.t_s, 0, "gps", frame.instance)
            return (frame.t_s, int(frame.instance == selection.baro), "baro", frame.instance)

        innovations: list[Innovation] = []
        for frame in sorted(measurements, key=order):
            if isinstance(frame, GpsFix):
                lane = self._lanes[frame.instance]
                innovations += self._gps(t_s, lane, frame, ("gps", frame.instance) not in self._disabled)
            else:
                innovations += self._baro(t_s, frame, frame.instance == selection.baro, output)
        return innovations

    def _gps_measurements(self, fix: GpsFix) -> tuple[Measurement, Measurement]:
        cfg = self.config
        sd_h = max(cfg.gps_hacc_scale * fix.h_acc_m, cfg.gps_pos_noise_m)
        sd_v = max(cfg.gps_vacc_scale * fix.v_acc_m, cfg.gps_pos_noise_m)
        sd_s = max(fix.s_acc_mps, cfg.gps_vel_noise_mps)
        name = f"gps{fix.instance}"
        pos = Measurement(f"{name}:pos", fix.t_s, _H_POS, np.asarray(fix.pos_m, float),
                          np.diag([sd_h ** 2, sd_h ** 2, sd_v ** 2]))
        vel = Measurement(f"{name}:vel", fix.t_s, _H_VEL, np.asarray(fix.vel_mps, float),
                          np.eye(3) * sd_s ** 2)
        return pos, vel

    def _gps(self, t_s: float, lane: _Lane, fix: GpsFix, fuse: bool) -> list[Innovation]:
        """The fix's innovations in its own lane, fused through the gates when ``fuse``."""
        pos, vel = self._gps_measurements(fix)
        kf = lane.kf
        if not fuse:
            return [inn for inn in (kf.monitor(pos), kf.monitor(vel)) if inn is not None]
        cfg = self.config
        inn_pos = kf.fuse(pos, cfg.gps_pos_gate_sd)
        if inn_pos is None:
            return []
        if inn_pos.fused:
            lane.pos_aided(pos.source, t_s, fix.t_s)
        elif fix.t_s - lane.last_pos_aid_s > cfg.no_aid_timeout_s:
            self._reset_to_fix(t_s, lane, fix, pos, vel)
            return [inn_pos]  # the velocity was just set from this fix
        inn_vel = kf.fuse(vel, cfg.gps_vel_gate_sd)
        if inn_vel is not None and inn_vel.fused:
            lane.fused(vel.source, t_s)
        return [inn_pos] + ([inn_vel] if inn_vel is not None else [])

    @staticmethod
    def _reset_to_fix(t_s: float, lane: _Lane, fix: GpsFix, pos: Measurement, vel: Measurement) -> None:
        values = np.concatenate([pos.z, vel.z])
        variances = np.concatenate([np.diag(pos.R), np.diag(vel.R)])
        lane.kf.reset(StateReset(pos.source, fix.t_s, tuple(range(6)), values, variances))
        lane.pos_aided(pos.source, t_s, fix.t_s)
        lane.fused(vel.source, t_s)

    def _baro(self, t_s: float, sample: BaroSample, selected: bool, output: _Lane | None) -> list[Innovation]:
        """Fuse the selected baro in every lane (or monitor another one in the output lane);
        the output lane's innovation is the one published."""
        meas = Measurement(f"baro{sample.instance}", sample.t_s, _H_ALT, np.array([sample.alt_m]),
                           np.array([[self.config.baro_noise_m ** 2]]))
        if not selected:
            inn = None if output is None else output.kf.monitor(meas)
            return [] if inn is None else [inn]
        self._baro_fused.append(meas)
        published: Innovation | None = None
        for instance in sorted(self._lanes):
            inn = self._fuse_baro(t_s, self._lanes[instance], meas)
            if output is not None and instance == output.instance:
                published = inn
        return [] if published is None else [published]

    def _fuse_baro(self, t_s: float, lane: _Lane, meas: Measurement) -> Innovation | None:
        inn = lane.kf.fuse(meas, self.config.baro_gate_sd)
        if inn is not None and inn.fused:
            lane.fused(meas.source, t_s)
        return inn

    # -- 6. the solution ----------------------------------------------------------------------
    def _solution_at(self, t_s: float, innovations: list[Innovation], selection: _Selection,
                     output: _Lane | None) -> NavSolution:
        if output is not None:
            x, P = output.kf.extrapolate(t_s)
            var = np.diag(P).copy()
        else:
            x, var = np.zeros(6), np.full(6, math.inf)
        reasons = self._unhealthy_reasons(t_s, var, selection, output)
        fused_gps = output.instance if output is not None and output.instance in selection.gps_usable else None
        return NavSolution(
            t_s=t_s, pos_m=x[0:3], vel_mps=x[3:6], pos_var_m2=var[0:3], vel_var_m2ps2=var[3:6],
            healthy=not reasons, unhealthy_reasons=reasons, aiding=self._aiding(t_s, output),
            innovations=tuple(innovations), initialised=output is not None,
            primary_imu=selection.imu, gps=fused_gps, baro=selection.baro,
            lane=None if output is None else output.instance,
        )

    def _unhealthy_reasons(self, t_s: float, var: np.ndarray, selection: _Selection,
                           output: _Lane | None) -> tuple[str, ...]:
        cfg = self.config
        if output is None:
            return ("not_initialised",)
        reasons: list[str] = []
        if selection.imu is None:
            reasons.append("no_imu")
        if not np.all(np.isfinite(var)) or np.max(var[0:3]) > cfg.pos_sd_max_m ** 2 \
                or np.max(var[3:6]) > cfg.vel_sd_max_mps ** 2:
            reasons.append("covariance")
        if t_s - output.last_pos_aid_s > cfg.no_aid_timeout_s:
            reasons.append("no_pos_aiding")
        return tuple(sorted(reasons))

    def _aiding(self, t_s: float, output: _Lane | None) -> tuple[str, ...]:
        if output is None:
            return ()

        def kind_of(source: str) -> SourceKind:
            return "gps" if source.startswith("gps") else "baro"
        return tuple(sorted(src for src, rx_s in output.last_fused_rx_s.items()
                            if t_s - rx_s <= self.config.timeout_s(kind_of(src))))
