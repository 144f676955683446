"""A linear Kalman filter for [p; v] (ENU, m and m/s) that fuses delayed measurements exactly.

State ``x = [p_e, p_n, p_u, v_e, v_n, v_u]``. The accelerometer is the control input:
``a = f − g`` with ``f`` the specific force (m/s², ENU; the point-mass plant's body FLU is
ENU) and ``g = (0, 0, 9.80665)`` m/s². Over a step ``dt`` the input is held:

    p' = p + v·dt + a·dt²/2,   v' = v + a·dt,
    Q  = q·[[dt³/3·I, dt²/2·I], [dt²/2·I, dt·I]],   q = σ_acc² + σ_bias²  ((m/s²)²/Hz)

``Q`` is the exact discretisation of continuous white acceleration noise of density ``q``.
That choice makes a step split in two exactly equal to the whole step (for F, Q and x),
which is what lets a measurement valid between two IMU samples be fused at its own time.
The bias allowance is treated as extra white acceleration (a velocity random walk): the
six-state filter has no bias state, and the allowance keeps it from trusting the IMU more
than an unmodelled bias deserves.

Measurements ``z = H·x + w``, ``w ~ N(0, R)``, are fused with the Joseph-form update.
Every update returns an :class:`Innovation` (y, S, NIS = yᵀS⁻¹y, dof, fused or not).

Per-axis form. F and Q act on each axis's (p, v) pair alone, the same 2×2 blocks on every
axis, so a covariance that starts block-diagonal per axis stays so for ever: a prediction
maps block-diagonal to block-diagonal, an update of one state has the gain P[:, j]/S, zero
outside that state's axis, so it changes only that axis's block, and a reset zeroes rows and
columns. The 6×6 filter is therefore exactly three independent 2×2 filters (east, north, up). :class:`DelayedKalman` runs it
that way, in plain float arithmetic (three axes unrolled, which is several times faster
than numpy on arrays this small): the state is a 6-tuple in the order above and the
covariance a 9-tuple ``(pp_e, pp_n, pp_u, pv_e, pv_n, pv_u, vv_e, vv_n, vv_u)``. The
measurements it takes are therefore the separable ones, :class:`AxisMeasurement`: direct
measurements of some states, at most one per axis, with independent noise (diagonal R) —
GPS position and velocity, the baro height. Such a measurement is a set of independent
scalar updates, one per axis, each exact, and its S is diagonal, so its NIS is the sum of
the axes' y²/S. A dense :class:`Measurement` of that shape is accepted and converted; any
other (one mixing axes, or with correlated noise) is refused with ``ValueError``, as is an
initial covariance that couples axes. The dense 6×6 algebra (:func:`predict`,
:func:`joseph_update`, ...) is kept below as the reference statement of the model.

Delayed fusion (:class:`DelayedKalman`): the filter keeps a short history (``horizon_s``)
of epochs (t, x, P, the input applied to reach t, the events fused at t). A measurement
valid at ``t_valid`` < now rewinds to the epoch at ``t_valid`` (splitting the IMU step that
contains it if no epoch is there), is fused there, and the stored inputs and the events
fused after it are replayed forward to now. The result is exactly the filter that would
have seen every measurement on time. PX4 EKF2's alternative — run the filter on a delayed
time horizon and carry the present forward with an output predictor — gives the same
estimate for a linear filter; rewind/replay was chosen because it needs no second
(complementary) filter and its equality with on-time fusion is testable to rounding error.
A measurement older than the history is dropped; one newer than the last IMU sample is
left to the caller to retry later.
"""
from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fsw.interface import GRAVITY_MPS2 as GRAVITY_UP_MPS2

GRAVITY_MPS2 = np.array([0.0, 0.0, GRAVITY_UP_MPS2])
TIME_TOL_S = 1e-6  # two times closer than this are the same epoch
_MAX_STEP_MODELS = 64   # cached step models per filter; split steps add new lengths
N_STATE = 6
N_AXES = 3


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
class AxisMeasurement:
    """Direct measurements ``z_i = x[indices_i] + w_i``, ``w_i ~ N(0, var_i)`` independent,
    valid at ``t_s`` (s); at most one state per axis (index mod 3).

    The separable form of :class:`Measurement` (H = rows of the identity, R diagonal) that
    :class:`DelayedKalman` fuses as one scalar update per axis. ``z`` in m or m/s,
    ``var`` in m² or m²/s².
    """

    source: str
    t_s: float
    indices: tuple[int, ...]
    z: tuple[float, ...]
    var: tuple[float, ...]

    def __post_init__(self) -> None:
        # Two states of one axis would need a joint (2×2) update, not two scalar ones.
        if len({i % N_AXES for i in self.indices}) != len(self.indices) \
                or not len(self.indices) == len(self.z) == len(self.var):
            raise ValueError(f"{self.source}: one state per axis, with one z and one var each")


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


# -- the dense 6×6 algebra (pure functions; the reference statement of the model) -------------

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
    """S⁻¹·b; a scalar S is divided, not factorised."""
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


# -- the per-axis algebra (what DelayedKalman runs) ------------------------------------------
# State: 6-tuple (p_e, p_n, p_u, v_e, v_n, v_u). Covariance: 9-tuple, for axis a the entries
# pp = c[a], pv = c[3 + a], vv = c[6 + a]; every cross-axis covariance is exactly zero.

AxisState = tuple[float, float, float, float, float, float]
AxisCovariance = tuple[float, float, float, float, float, float, float, float, float]
StepModel = tuple[float, float, float, float, float]   # dt, dt²/2, q·dt³/3, q·dt²/2, q·dt


def step_model(dt_s: float, accel_psd: float) -> StepModel:
    """What one prediction over ``dt_s`` needs: F's dt, the input's dt²/2 and Q's three entries
    (the same floating-point expressions as :func:`process_noise`)."""
    return (dt_s, 0.5 * dt_s ** 2,
            accel_psd * (dt_s ** 3 / 3.0), accel_psd * (dt_s ** 2 / 2.0), accel_psd * dt_s)


def propagate_axes(x: AxisState, c: AxisCovariance, accel_mps2: tuple[float, float, float],
                   model: StepModel) -> tuple[AxisState, AxisCovariance]:
    """:func:`propagate` per axis: x' = F·x + input, P' = F·P·Fᵀ + Q, in the same order of
    operations as the dense product (F·P)·Fᵀ (its zero terms dropped, which is exact)."""
    dt, half_dt2, q_pp, q_pv, q_vv = model
    pe, pn, pu, ve, vn, vu = x
    ae, an, au = accel_mps2
    pp_e, pp_n, pp_u, pv_e, pv_n, pv_u, vv_e, vv_n, vv_u = c
    # (F·P) row p is (pp + dt·pv, pv + dt·vv); times Fᵀ gives pp' and pv'.
    fpv_e, fpv_n, fpv_u = pv_e + dt * vv_e, pv_n + dt * vv_n, pv_u + dt * vv_u
    return ((pe + dt * ve + half_dt2 * ae, pn + dt * vn + half_dt2 * an, pu + dt * vu + half_dt2 * au,
             ve + dt * ae, vn + dt * an, vu + dt * au),
            (pp_e + dt * pv_e + dt * fpv_e + q_pp, pp_n + dt * pv_n + dt * fpv_n + q_pp,
             pp_u + dt * pv_u + dt * fpv_u + q_pp,
             fpv_e + q_pv, fpv_n + q_pv, fpv_u + q_pv,
             vv_e + q_vv, vv_n + q_vv, vv_u + q_vv))


def scalar_joseph(x: list[float], c: list[float], index: int, y: float, s: float, var: float) -> None:
    """Fuse, in place, one direct measurement of state ``index`` with innovation ``y``, its
    variance ``s = P[index, index] + var`` and noise variance ``var``: x += K·y and the Joseph
    form (I−KH)P(I−KH)ᵀ + K·var·Kᵀ on that axis's 2×2 block (the other axes are untouched:
    their gain is zero because their covariance with this state is).

    For the measured state m and the other state o of the axis (variances mm, oo, covariance
    mo): K = (mm, mo)/s and, with u = 1 − K_m and w = mo − K_o·mm,
        mm' = u²·mm + K_m²·var,   mo' = u·w + K_m·K_o·var,   oo' = oo − K_o·(mo + w) + K_o²·var.
    The simple form (I−KH)P equals this exactly in real arithmetic (the optimal gain makes
    the extra terms cancel); Joseph is kept because it is as cheap here and stays symmetric
    positive semi-definite under rounding."""
    axis, is_vel = index % N_AXES, index >= N_AXES
    i_mm, i_oo = (6 + axis, axis) if is_vel else (axis, 6 + axis)
    i_mo = 3 + axis
    mm, mo, oo = c[i_mm], c[i_mo], c[i_oo]
    k_m, k_o = mm / s, mo / s
    u, w = 1.0 - k_m, mo - k_o * mm
    c[i_mm] = u * u * mm + k_m * k_m * var
    c[i_mo] = u * w + k_m * k_o * var
    c[i_oo] = oo - k_o * (mo + w) + k_o * k_o * var
    x[index] += k_m * y
    other = index - N_AXES if is_vel else index + N_AXES
    x[other] += k_o * y


def axis_innovations(x: AxisState, c: AxisCovariance, meas: AxisMeasurement) -> tuple[list[float], list[float]]:
    """Per measured state, y = z − x[index] and S = P[index, index] + var (S is diagonal)."""
    ys, ss = [], []
    for index, z, var in zip(meas.indices, meas.z, meas.var):
        ys.append(z - x[index])
        ss.append((c[index + N_AXES] if index >= N_AXES else c[index]) + var)   # vv_a is c[6 + a]
    return ys, ss


def update_axes(x: AxisState, c: AxisCovariance, meas: AxisMeasurement,
                ys: list[float] | None = None, ss: list[float] | None = None) -> tuple[AxisState, AxisCovariance]:
    """:func:`joseph_update` of a separable measurement: one exact scalar update per axis
    (the axes' priors are independent, so the order of the axes does not matter).
    ``ys`` and ``ss``, when given, are :func:`axis_innovations` of the same (x, c, meas)."""
    if ys is None or ss is None:
        ys, ss = axis_innovations(x, c, meas)
    x_new, c_new = list(x), list(c)
    for index, y, s, var in zip(meas.indices, ys, ss, meas.var):
        scalar_joseph(x_new, c_new, index, y, s, var)
    return tuple(x_new), tuple(c_new)  # type: ignore[return-value]


def reset_axes(x: AxisState, c: AxisCovariance, reset: StateReset) -> tuple[AxisState, AxisCovariance]:
    """:func:`apply_reset` per axis: the reset states' covariances with the other state of
    their axis become zero (with other axes they are zero already)."""
    x_new, c_new = list(x), list(c)
    values, variances = np.asarray(reset.values, float).tolist(), np.asarray(reset.variances, float).tolist()
    for index, value, variance in zip(reset.indices, values, variances):
        axis, is_vel = index % N_AXES, index >= N_AXES
        x_new[index] = value
        c_new[3 + axis] = 0.0
        c_new[6 + axis if is_vel else axis] = variance
    return tuple(x_new), tuple(c_new)  # type: ignore[return-value]


def apply_axis_event(x: AxisState, c: AxisCovariance,
                     event: AxisMeasurement | StateReset) -> tuple[AxisState, AxisCovariance]:
    if type(event) is AxisMeasurement:
        return update_axes(x, c, event)
    return reset_axes(x, c, event)  # type: ignore[arg-type]


def axis_measurement(meas: Measurement | AxisMeasurement) -> AxisMeasurement:
    """``meas`` in separable form; ValueError unless H's rows are distinct rows of the
    identity on distinct axes and R is diagonal."""
    if isinstance(meas, AxisMeasurement):
        return meas
    H, R = np.asarray(meas.H, float), np.asarray(meas.R, float)
    z = np.asarray(meas.z, float).reshape(-1)
    if H.ndim != 2 or H.shape[1] != N_STATE or R.shape != (len(z), len(z)) or H.shape[0] != len(z):
        raise ValueError(f"{meas.source}: H must be m×6 with z of length m and R m×m")
    indices = tuple(int(i) for i in np.argmax(H, axis=1))
    selects = np.zeros_like(H)
    selects[np.arange(len(indices)), indices] = 1.0
    diagonal = np.diag(np.diag(R))
    if not np.array_equal(H, selects) or len({i % N_AXES for i in indices}) != len(indices) \
            or not np.array_equal(R, diagonal):
        raise ValueError(f"{meas.source}: not separable per axis (H must pick one state per axis, R diagonal)")
    return AxisMeasurement(meas.source, float(meas.t_s), indices, tuple(z.tolist()), tuple(np.diag(R).tolist()))


def axis_form(x0: np.ndarray, P0: np.ndarray) -> tuple[AxisState, AxisCovariance]:
    """(x0, P0) in per-axis form; ValueError if P0 is not symmetric or couples two axes."""
    x0, P0 = np.asarray(x0, float).reshape(N_STATE), np.asarray(P0, float)
    axis_of = np.arange(N_STATE) % N_AXES
    if P0.shape != (N_STATE, N_STATE) or not np.array_equal(P0, P0.T) \
            or np.any(P0[axis_of[:, None] != axis_of[None, :]] != 0.0):
        raise ValueError("the initial covariance must be symmetric and block-diagonal per axis")
    diag = np.diag(P0)
    c = (*diag[0:3].tolist(), *np.diag(P0, N_AXES).tolist(), *diag[3:6].tolist())
    return tuple(x0.tolist()), c  # type: ignore[return-value]


def dense_covariance(c: AxisCovariance) -> np.ndarray:
    """The 6×6 covariance of a per-axis one."""
    P = np.zeros((N_STATE, N_STATE))
    for axis in range(N_AXES):
        P[axis, axis], P[axis + 3, axis + 3] = c[axis], c[6 + axis]
        P[axis, axis + 3] = P[axis + 3, axis] = c[3 + axis]
    return P


def _innovation_record(source: str, t_s: float, ys: list[float], ss: list[float], fused: bool) -> Innovation:
    nis = 0.0
    for y, s in zip(ys, ss):
        nis += y * (y / s)   # S is diagonal: yᵀS⁻¹y is the sum over axes
    m = len(ss)
    if m == 1:
        S = np.array([ss])
    else:
        S = np.zeros((m, m))
        S.flat[::m + 1] = ss
    return Innovation(source, t_s, np.array(ys), S, nis, m, fused)


# -- the filter with its history --------------------------------------------------------------

Timing = Literal["stale", "ready", "future"]
_NO_EVENTS: tuple[AxisMeasurement | StateReset, ...] = ()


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

    The history is six parallel lists, one entry per epoch: time (s), the input held over
    the step that reached it (a 3-tuple, m/s²), that step's process PSD (None: the
    configured one; see :meth:`push_imu`), the posterior state and covariance in
    per-axis form (see the module docstring) and the events applied there (a tuple).
    """

    def __init__(self, config: KalmanConfig) -> None:
        self.config = config
        self._accel_psd = config.accel_psd
        self._t: list[float] = []
        self._accel: list[tuple[float, float, float]] = []
        self._psd: list[float | None] = []   # per epoch: the step's process PSD, None for the config's
        self._x: list[AxisState] = []
        self._c: list[AxisCovariance] = []
        self._events: list[tuple[AxisMeasurement | StateReset, ...]] = []
        self._n_fresh = 0   # epochs[:_n_fresh] hold their true posterior; the rest await replay
        self._pre_init_inputs: list[tuple[float, tuple[float, float, float], float | None]] = []
        # Step models by (step length, PSD): an IMU clock has a handful of distinct float steps.
        self._step_models: dict[tuple[float, float | None], StepModel] = {}

    # -- state --------------------------------------------------------------------------
    @property
    def initialised(self) -> bool:
        return bool(self._t)

    @property
    def t_s(self) -> float:
        """Time of validity of the current estimate (s): the last IMU sample fused."""
        return self._t[-1]

    @property
    def x(self) -> np.ndarray:
        self._refresh()
        return np.array(self._x[-1])

    @property
    def P(self) -> np.ndarray:
        self._refresh()
        return dense_covariance(self._c[-1])

    @property
    def oldest_t_s(self) -> float:
        return self._t[0]

    def extrapolate(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(x, P) carried from the current estimate to ``t_s`` with the last input held.
        Does not change the estimate."""
        x, c = self._extrapolated(t_s)
        return np.array(x), dense_covariance(c)

    def estimate_at(self, t_s: float) -> tuple[AxisState, tuple[float, ...]]:
        """:meth:`extrapolate` as floats: the state (p_e, p_n, p_u, v_e, v_n, v_u) and the
        diagonal of its covariance (m², m²/s²), same order."""
        x, c = self._extrapolated(t_s)
        return x, (c[0], c[1], c[2], c[6], c[7], c[8])

    def _extrapolated(self, t_s: float) -> tuple[AxisState, AxisCovariance]:
        self._refresh()
        t_last = self._t[-1]
        if t_s <= t_last:
            return self._x[-1], self._c[-1]
        return propagate_axes(self._x[-1], self._c[-1], self._accel[-1], self._model(t_s - t_last, self._psd[-1]))

    # -- inputs -------------------------------------------------------------------------
    def initialise(self, t_s: float, x0: np.ndarray, P0: np.ndarray) -> None:
        """Start (or restart) the filter at ``t_s`` and replay the buffered IMU samples after it.
        ``P0`` must be block-diagonal per axis (ValueError otherwise)."""
        x, c = axis_form(x0, P0)
        self._t, self._accel, self._x, self._c, self._events = [t_s], [(0.0, 0.0, 0.0)], [x], [c], [_NO_EVENTS]
        self._psd = [None]
        self._n_fresh = 1
        buffered, self._pre_init_inputs = self._pre_init_inputs, []
        for t_in, accel, psd in buffered:
            if t_in > t_s + TIME_TOL_S:
                self._append_prediction(t_in, accel, psd)
        self._trim()

    def push_imu(self, t_s: float, specific_force_mps2: Sequence[float], accel_psd: float | None = None) -> bool:
        """Predict to the sample's time with its acceleration over the step since the last one.
        Samples not newer than the estimate are ignored (returns False). ``accel_psd``
        ((m/s²)²/Hz) replaces the configured process noise over this step (None: the
        configured one): a prediction without an IMU (a coast on an assumed input) says here
        how little it knows of the real acceleration."""
        f_e, f_n, f_u = specific_force_mps2
        accel = (float(f_e), float(f_n), float(f_u) - GRAVITY_UP_MPS2)
        if not self._t:
            self._pre_init_inputs.append((t_s, accel, accel_psd))
            horizon_start = t_s - self.config.horizon_s
            self._pre_init_inputs = [i for i in self._pre_init_inputs if i[0] >= horizon_start]
            return False
        if t_s <= self._t[-1] + TIME_TOL_S:
            return False
        if self._n_fresh < len(self._t):
            self._refresh()
        self._append_prediction(t_s, accel, accel_psd)
        self._trim()
        return True

    def rewrite_inputs(self, since_t_s: float, specific_force_mps2: Sequence[float], accel_psd: float | None) -> None:
        """Replace the input (and process PSD) of every step that ends at or after ``since_t_s`` by
        ``specific_force_mps2`` (m/s², ENU) and ``accel_psd``, and replay them with their
        measurements: samples of an IMU found broken are taken back. Steps older than the
        history are out of reach."""
        f_e, f_n, f_u = specific_force_mps2
        accel = (float(f_e), float(f_n), float(f_u) - GRAVITY_UP_MPS2)
        first = max(1, bisect_left(self._t, since_t_s - TIME_TOL_S))
        for k in range(first, len(self._t)):
            self._accel[k], self._psd[k] = accel, accel_psd
        self._n_fresh = min(self._n_fresh, first)

    # -- measurements ---------------------------------------------------------------------
    def timing(self, t_valid_s: float) -> Timing:
        """Whether a measurement valid at ``t_valid_s`` can be fused now."""
        if not self._t or t_valid_s < self._t[0] - TIME_TOL_S:
            return "stale"
        if t_valid_s > self._t[-1] + TIME_TOL_S:
            return "future"
        return "ready"

    def monitor(self, meas: Measurement | AxisMeasurement) -> Innovation | None:
        """The innovation of ``meas`` at its time of validity, without fusing it."""
        meas = axis_measurement(meas)
        i = self._epoch_at(meas.t_s)
        if i is None:
            return None
        ys, ss = axis_innovations(self._x[i], self._c[i], meas)
        return _innovation_record(meas.source, meas.t_s, ys, ss, False)

    def fuse(self, meas: Measurement | AxisMeasurement, gate_sd: float | None) -> Innovation | None:
        """Fuse ``meas`` at its time of validity if it passes the gate (every axis within
        ``gate_sd`` of its own S); None outside the history."""
        meas = axis_measurement(meas)
        fused = self._fuse(meas, gate_sd)
        if fused is None:
            return None
        return _innovation_record(meas.source, meas.t_s, fused[1], fused[2], fused[0])

    def fuse_gated(self, meas: Measurement | AxisMeasurement, gate_sd: float | None) -> bool | None:
        """:meth:`fuse` without the innovation record: whether ``meas`` was fused, None
        outside the history. For a caller that does not publish the innovation."""
        fused = self._fuse(axis_measurement(meas), gate_sd)
        return None if fused is None else fused[0]

    def _fuse(self, meas: AxisMeasurement, gate_sd: float | None) -> tuple[bool, list[float], list[float]] | None:
        i = self._epoch_at(meas.t_s)
        if i is None:
            return None
        x, c = self._x[i], self._c[i]
        ys, ss = axis_innovations(x, c, meas)
        if gate_sd is not None:
            gate2 = gate_sd ** 2
            for y, s in zip(ys, ss):
                if not y * y <= gate2 * s:   # written so that a NaN fails the gate
                    return False, ys, ss
        self._x[i], self._c[i] = update_axes(x, c, meas, ys, ss)
        self._recorded_at(i, meas)
        return True, ys, ss

    def reset(self, reset: StateReset) -> bool:
        """Apply ``reset`` at its time of validity and replay; False outside the history."""
        i = self._epoch_at(reset.t_s)
        if i is None:
            return False
        self._x[i], self._c[i] = reset_axes(self._x[i], self._c[i], reset)
        self._recorded_at(i, reset)
        return True

    # -- the history ----------------------------------------------------------------------
    def _model(self, dt_s: float, accel_psd: float | None = None) -> StepModel:
        key = (dt_s, accel_psd)
        model = self._step_models.get(key)
        if model is None:
            if len(self._step_models) >= _MAX_STEP_MODELS:
                self._step_models.clear()
            psd = self._accel_psd if accel_psd is None else accel_psd
            model = self._step_models[key] = step_model(dt_s, psd)
        return model

    def _append_prediction(self, t_s: float, accel: tuple[float, float, float], accel_psd: float | None) -> None:
        """Append the prediction to ``t_s``; the history must be fresh."""
        x, c = propagate_axes(self._x[-1], self._c[-1], accel, self._model(t_s - self._t[-1], accel_psd))
        self._t.append(t_s)
        self._accel.append(accel)
        self._psd.append(accel_psd)
        self._x.append(x)
        self._c.append(c)
        self._events.append(_NO_EVENTS)
        self._n_fresh = len(self._t)

    def _trim(self) -> None:
        # Keep the newest epoch at or before now − horizon, so a measurement exactly one
        # horizon old still finds its epoch. Only called on a fresh history.
        times = self._t
        drop = bisect_right(times, times[-1] - self.config.horizon_s, 1) - 1
        if drop > 0:
            for column in (times, self._accel, self._psd, self._x, self._c, self._events):
                del column[:drop]
            self._n_fresh -= drop

    def _epoch_at(self, t_valid_s: float) -> int | None:
        """Index of the (fresh) epoch at ``t_valid_s``, splitting the step that contains it if needed."""
        if self.timing(t_valid_s) != "ready":
            return None
        times = self._t
        i = bisect_left(times, t_valid_s - TIME_TOL_S)
        self._refresh(upto=i)
        if i < len(times) and abs(times[i] - t_valid_s) <= TIME_TOL_S:
            return i
        return self._split(i, t_valid_s)

    def _split(self, i: int, t_s: float) -> int:
        """Insert an epoch at ``t_s`` inside the step (epoch i−1, epoch i], same held input.
        Epoch i's stored posterior stays valid: F and Q compose exactly over a split step."""
        accel, psd = self._accel[i], self._psd[i]
        x, c = propagate_axes(self._x[i - 1], self._c[i - 1], accel, self._model(t_s - self._t[i - 1], psd))
        self._t.insert(i, t_s)
        self._accel.insert(i, accel)
        self._psd.insert(i, psd)
        self._x.insert(i, x)
        self._c.insert(i, c)
        self._events.insert(i, _NO_EVENTS)
        self._n_fresh += 1   # the new epoch is fresh, and epoch i (now i+1) keeps its status
        return i

    def _recorded_at(self, i: int, event: AxisMeasurement | StateReset) -> None:
        """``event`` was just applied to epoch i: keep it for replays and mark the later epochs stale."""
        self._events[i] = self._events[i] + (event,)
        self._n_fresh = min(self._n_fresh, i + 1)   # every later epoch now needs a replay

    def _refresh(self, upto: int | None = None) -> None:
        """Replay the stale epochs up to index ``upto`` (every one when None) from their
        stored inputs and events."""
        n = len(self._t)
        last = n - 1 if upto is None or upto >= n else upto
        if self._n_fresh > last:
            return
        times, accels, psds, xs, cs, events = self._t, self._accel, self._psd, self._x, self._c, self._events
        x, c = xs[self._n_fresh - 1], cs[self._n_fresh - 1]
        for k in range(self._n_fresh, last + 1):
            x, c = propagate_axes(x, c, accels[k], self._model(times[k] - times[k - 1], psds[k]))
            for event in events[k]:
                x, c = apply_axis_event(x, c, event)
            xs[k], cs[k] = x, c
        self._n_fresh = last + 1
