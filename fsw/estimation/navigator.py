"""The navigator: sensor frames in, one navigation solution out, every control tick.

Interface: ``Navigator(config, body_to_enu=None)``; ``step(t_s, frames) -> NavSolution`` once per control
tick with the :class:`~fsw.interface.SensorFrames` that arrived since the last one;
``enable("gps1", False)`` (kinds ``imu``, ``gps``, ``baro``; instances 1-based) for FDIR's
isolation and failover. Units: ENU metres and m/s, variances m² and m²/s², times in
simulated seconds.

Lanes. The navigator runs one filter (a *lane*, a :class:`~fsw.estimation.kalman.DelayedKalman`)
per GPS instance, as PX4 EKF2's multi-instance mode and ArduPilot's EKF lanes do. Lane i is
created from GPS i's first usable fix; every lane predicts with the primary IMU and fuses
the selected baro; lane i fuses GPS i and nothing from any other GPS. Each receiver is
therefore judged by the innovations of its own lane, which no other receiver can drag: with
a single filter that fuses gps1 and monitors gps2, a slowly drifting gps1 pulls the filter
along, and gps2 — measured against the dragged filter — looks like the faulty one. The
output (the navigation solution) is the lane of the selected GPS, so a failover switches
to a lane that has been tracking all along, with no reset.

Each tick, in order:

1. Book-keeping per instance: a frame is fresh when its counter differs from that
   instance's previous one and its values are finite; a GPS frame is usable when it is also
   a 3-D fix with at least ``EKF2_REQ_NSATS`` satellites. An instance is healthy while its
   last fresh (usable) frame arrived within its timeout (``EKF_IMU_TOUT``, ``EKF_GPS_TOUT``,
   ``EKF_BARO_TOUT``).
2. Selection: the primary IMU, the selected GPS and the fused baro are each the lowest
   healthy enabled instance.
3. Prediction of every lane with every fresh sample of the primary IMU (100 Hz), its specific
   force rotated from body FLU into ENU by ``body_to_enu`` (the 6-DOF vehicle's attitude estimate;
   the point mass has none: its body frame is ENU and its samples are taken as they are). With no
   healthy IMU the lanes coast to the tick time on zero acceleration, with the process noise
   of the unknown acceleration (``EKF_CST_ACC_NSD``, 3 m/s²/√Hz: a GPS fix 0.1 s later then
   allows ≈ 1 m/s of unmodelled velocity change, what a braking multirotor does), still fused
   with GPS and baro; the solution is unhealthy (``no_imu``). IMU range check: an instance
   whose specific force exceeds ``EKF_IMU_ACC_MAX`` (8 g) in ``IMU_RANGE_MIN_OUT`` (5) of its
   last ``IMU_RANGE_WINDOW`` (10) samples is reported once as an ``imu<i>:acc`` innovation of
   infinite NIS (FDIR latches NIS_IMU_ACC at once; its FAILOVER/ISOLATE disable the IMU), is
   no longer selected, and its inputs since its first out-of-range sample are replaced in
   every lane by the coast and replayed (:meth:`DelayedKalman.rewrite_inputs`). The last ``EKF_HORIZON`` of inputs and of fused baro samples is kept, so a lane
   created later starts with the same history as the others.
4. Lane creation: a GPS instance without a lane gets one from its first usable fix
   (position and velocity, at its time of validity); the buffered IMU inputs and baro
   samples after that time are replayed into it.
5. Measurements, in order of time of validity, each at its time of validity. GPS i's fix
   gives a position (3) and a velocity (3) innovation in lane i: fused through the
   innovation gates while gps i is enabled, monitored only (``fused=False``) when it is
   disabled. Its noise, 1-σ per axis: horizontal max(``EKF_GPS_HACC_SC``·h_acc,
   ``EKF2_GPS_P_NOISE``), vertical max(``EKF_GPS_VACC_SC``·v_acc, ``EKF2_GPS_P_NOISE``),
   velocity max(s_acc, ``EKF2_GPS_V_NOISE``) (see :mod:`fsw.estimation.params` for why). The selected baro is fused in every lane; every baro instance's innovation
   (1) is published from the output lane, the unselected ones monitored only (computed
   first at equal times, so they are judged against a state their fused twin has not yet
   pulled). A measurement newer than the last IMU sample waits for the next tick; one
   older than the history is dropped. If a lane's GPS position fails its gate after more
   than ``EKF2_NOAID_TOUT`` without position aiding in that lane, the lane's position and
   velocity are reset to that fix (as EKF2 does) — FDIR must isolate a faulty GPS sooner.
6. The solution: the output lane — the selected GPS's lane; while no GPS is selected
   (every one disabled or silent) the last output lane, which dead-reckons on IMU + baro —
   carried from the last IMU sample to the tick time with the last input.

Health (:attr:`NavSolution.healthy`), of the output lane: a lane exists, a healthy IMU,
finite covariance with position and velocity 1-σ under ``EKF_POS_SD_MAX`` /
``EKF_VEL_SD_MAX``, and horizontal position aiding (a fused or reset GPS position) valid
within ``EKF2_NOAID_TOUT``. The baro aids only the height, so dead-reckoning on IMU + baro
turns unhealthy after the timeout.

Cost: each lane is one filter, run as three independent per-axis filters in float
arithmetic; the delayed-fusion replay is lazy (one replay per fix and lane, see
:class:`~fsw.estimation.kalman.DelayedKalman`). With two IMUs, two GPS (0.15 s latency) and
a baro, a 100 Hz step costs ≈ 37 µs (the dense 6×6 numpy version: ≈ 140 µs, same results
to rounding; tests/test_estimator.py compares the two). Measurements are built in the
separable form (:class:`~fsw.estimation.kalman.AxisMeasurement`), and the baro's update in
the lanes other than the output is fused without building an innovation record nobody reads.
"""
from __future__ import annotations

import math
import re
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Literal, Mapping

import numpy as np

from fsw.estimation.kalman import (
    GRAVITY_UP_MPS2,
    AxisMeasurement,
    DelayedKalman,
    Innovation,
    KalmanConfig,
    StateReset,
    TIME_TOL_S,
)
from fsw.interface import BaroSample, GpsFix, ImuSample, NavState, SensorFrames

SourceKind = Literal["imu", "gps", "baro"]
SOURCE_KINDS: tuple[SourceKind, ...] = ("imu", "gps", "baro")
GPS_3D_FIX = 3

_POS, _VEL, _ALT = (0, 1, 2), (3, 4, 5), (2,)   # the states a fix's position, velocity and a baro measure
_COAST_FORCE = (0.0, 0.0, GRAVITY_UP_MPS2)      # the specific force of zero acceleration
# The IMU range check: an instance is out of range when IMU_RANGE_MIN_OUT of its last
# IMU_RANGE_WINDOW samples exceed EKF_IMU_ACC_MAX. One or two samples are not enough: a kinematic
# plant's velocity step at take-off shows as two samples of ≈ 16 g; a garbage accelerometer
# (uniform over ±16 g per axis) exceeds 8 g in 93 % of its samples, so it is caught in ≈ 60 ms.
IMU_RANGE_WINDOW = 10
IMU_RANGE_MIN_OUT = 5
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
    imu_accel_max_mps2: float = math.inf
    coast_accel_noise_density: float | None = None   # None: coast with the IMU's process noise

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
            imu_accel_max_mps2=float(params["EKF_IMU_ACC_MAX"]),
            coast_accel_noise_density=float(params["EKF_CST_ACC_NSD"]),
        )

    @property
    def coast_accel_psd(self) -> float | None:
        """The process PSD ((m/s²)²/Hz) of a prediction without an IMU: the unknown acceleration."""
        density = self.coast_accel_noise_density
        return None if density is None else density ** 2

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
    # IMU only: (time of validity, out of range) of the last IMU_RANGE_WINDOW fresh samples
    out_of_range: deque[tuple[float, bool]] = field(default_factory=lambda: deque(maxlen=IMU_RANGE_WINDOW))
    range_reported: bool = False   # the IMU range check has reported this instance (once)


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
    ``last_fused_rx_s``: per source (``"gps1:pos"``, ``"baro1"``), the tick time of its last
    fusion; ``pos_source``, ``vel_source``: the names of its GPS's two measurements.
    """

    instance: int
    kf: DelayedKalman
    last_pos_aid_s: float
    last_fused_rx_s: dict[str, float] = field(default_factory=dict)
    pos_source: str = ""
    vel_source: str = ""

    def __post_init__(self) -> None:
        self.pos_source, self.vel_source = f"gps{self.instance}:pos", f"gps{self.instance}:vel"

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


def _finite(values: Iterable[float]) -> bool:
    return all(map(math.isfinite, values))


def _valid_imu(sample: ImuSample) -> bool:
    return _finite(sample.accel_mps2) and _finite(sample.gyro_rps)


def _specific_force_mps2(sample: ImuSample) -> float:
    fe, fn, fu = sample.accel_mps2
    return math.sqrt(fe * fe + fn * fn + fu * fu)


def _out_of_range(sample: ImuSample, limit_mps2: float) -> Innovation:
    """The range check's report of an IMU whose specific force keeps exceeding the vehicle's
    limit: a hard bound, not a statistical test, so its NIS is infinite and FDIR latches at once."""
    accel = np.asarray(sample.accel_mps2, float)
    return Innovation(f"imu{sample.instance}:acc", sample.t_s, accel, np.eye(3) * limit_mps2 ** 2,
                      math.inf, 3, False)


def _valid_baro(sample: BaroSample) -> bool:
    return math.isfinite(sample.alt_m)


class Navigator:
    """The vehicle's navigation estimator, one lane per GPS instance; :meth:`step` once per control tick."""

    def __init__(self, config: NavigatorConfig,
                 body_to_enu: Callable[[tuple[float, float, float]], tuple[float, float, float]] | None = None
                 ) -> None:
        """``body_to_enu``: rotates the IMU's body specific force (FLU) into ENU with the vehicle's
        attitude estimate (the 6-DOF vehicle); None for the point mass, whose body frame is ENU."""
        self.config = config
        self._body_to_enu = body_to_enu
        self._books: dict[SourceKind, dict[int, _InstanceBook]] = {kind: {} for kind in SOURCE_KINDS}
        self._disabled: dict[SourceKind, set[int]] = {kind: set() for kind in SOURCE_KINDS}
        self._timeout_s: dict[SourceKind, float] = {kind: config.timeout_s(kind) for kind in SOURCE_KINDS}
        self._lanes: dict[int, _Lane] = {}
        self._lane_order: tuple[int, ...] = ()     # the lanes' GPS instances, ascending
        self._output: int | None = None            # the output lane's GPS instance
        self._clock_s = -math.inf                  # time of the last input given to the lanes
        # (t_s, specific force) within the horizon
        self._inputs: deque[tuple[float, tuple[float, float, float], float | None]] = deque()   # + the step's PSD
        self._baro_fused: deque[AxisMeasurement] = deque()   # selected-baro measurements within the horizon
        self._pending: list[GpsFix | BaroSample] = []  # waiting for the IMU clock to reach them
        self._solution: NavSolution | None = None
        self._range_faults: list[Innovation] = []   # this tick's IMU samples beyond EKF_IMU_ACC_MAX
        self._out_of_range: set[int] = set()         # IMU instances the range check found broken

    # -- FDIR's handles ---------------------------------------------------------------------
    def enable(self, source: str, enabled: bool) -> None:
        """Allow (True) or forbid (False) the use of one instance, e.g. ``enable("gps1", False)``.
        A disabled GPS keeps its lane, which stops fusing it and only monitors it; a disabled
        baro is still monitored."""
        kind, instance = parse_source(source)
        if enabled:
            self._disabled[kind].discard(instance)
        else:
            self._disabled[kind].add(instance)

    def is_enabled(self, source: str) -> bool:
        kind, instance = parse_source(source)
        return instance not in self._disabled[kind]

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
        imu = self._fresh("imu", frames.imu, t_s, _valid_imu)
        if imu:
            self._range_check(imu)
        gps = self._fresh("gps", frames.gps, t_s, self._usable_fix)
        baro = self._fresh("baro", frames.baro, t_s, _valid_baro)
        selection = _Selection(self._select("imu", t_s), self._usable("gps", t_s), self._select("baro", t_s))
        self._predict(t_s, imu, selection.imu)
        measurements = self._ready_measurements(gps, baro)
        if measurements:
            self._create_lanes(t_s, measurements)
        output = self._output_lane(selection)
        innovations = self._fuse_measurements(t_s, measurements, selection, output) if measurements else []
        if self._range_faults:
            innovations = self._range_faults + innovations
            self._range_faults = []
        self._solution = self._solution_at(t_s, innovations, selection, output)
        return self._solution

    # -- 1. book-keeping ----------------------------------------------------------------------
    def _range_check(self, imu: list[ImuSample]) -> None:
        """Book each fresh IMU sample against EKF_IMU_ACC_MAX; an instance out of range in
        IMU_RANGE_MIN_OUT of its last IMU_RANGE_WINDOW samples is reported once, as an
        ``imu<i>:acc`` innovation of infinite NIS (FDIR's isolation then removes it). The samples
        themselves are used until then: a single one out of range can be real (a velocity step)."""
        limit = self.config.imu_accel_max_mps2
        books = self._books["imu"]
        for sample in imu:
            book = books[sample.instance]
            book.out_of_range.append((sample.t_s, _specific_force_mps2(sample) > limit))
            if not book.range_reported and sum(out for _, out in book.out_of_range) >= IMU_RANGE_MIN_OUT:
                book.range_reported = True
                self._range_faults.append(_out_of_range(sample, limit))
                self._take_back(sample.instance, next(t for t, out in book.out_of_range if out))

    def _take_back(self, instance: int, since_t_s: float) -> None:
        """Stop using IMU ``instance`` (as FDIR's isolation will) and replace every input since
        its first out-of-range sample by the coast prediction, replayed in every lane."""
        self._out_of_range.add(instance)
        if since_t_s > self._clock_s + TIME_TOL_S:
            return
        psd = self.config.coast_accel_psd
        self._inputs = deque((t, _COAST_FORCE, psd) if t >= since_t_s - TIME_TOL_S else (t, f, p)
                             for t, f, p in self._inputs)
        for lane in self._lanes.values():
            lane.kf.rewrite_inputs(since_t_s, _COAST_FORCE, psd)

    def _usable_fix(self, fix: GpsFix) -> bool:
        return (fix.fix_type >= GPS_3D_FIX and fix.satellites >= self.config.gps_min_sats
                and _finite(fix.pos_m) and _finite(fix.vel_mps)
                and _finite((fix.h_acc_m, fix.v_acc_m, fix.s_acc_mps)))

    def _fresh(self, kind: SourceKind, frames: tuple, t_s: float, valid: Callable[[object], bool]) -> list:
        """Record the frames; keep those that are new (counter moved) and valid, so worth using."""
        if not frames:
            return []
        books = self._books[kind]
        out = []
        for frame in frames:
            book = books.get(frame.instance)
            if book is None:
                book = books[frame.instance] = _InstanceBook()
            if book.last_counter == frame.counter:
                continue
            book.last_counter = frame.counter
            if valid(frame):
                book.last_fresh_rx_s = t_s
                out.append(frame)
        return out

    def _usable(self, kind: SourceKind, t_s: float) -> tuple[int, ...]:
        """The healthy enabled instances of ``kind``, ascending."""
        timeout, disabled = self._timeout_s[kind], self._disabled[kind]
        if kind == "imu" and self._out_of_range:
            disabled = disabled | self._out_of_range
        usable = [inst for inst, book in self._books[kind].items()
                  if inst not in disabled and t_s - book.last_fresh_rx_s <= timeout]
        if len(usable) > 1:
            usable.sort()
        return tuple(usable)

    def _select(self, kind: SourceKind, t_s: float) -> int | None:
        usable = self._usable(kind, t_s)
        return usable[0] if usable else None

    # -- 3. prediction ------------------------------------------------------------------------
    def _predict(self, t_s: float, imu: list[ImuSample], primary: int | None) -> None:
        for sample in imu:
            if sample.instance == primary:
                rotate = self._body_to_enu
                self._push_input(sample.t_s, sample.accel_mps2 if rotate is None else rotate(sample.accel_mps2))
        if primary is None and self._clock_s < t_s - TIME_TOL_S:
            # coast: no IMU, assume zero acceleration, with the process noise of the unknown one
            self._push_input(t_s, _COAST_FORCE, self.config.coast_accel_psd)

    def _push_input(self, t_s: float, specific_force_mps2: tuple[float, float, float],
                    accel_psd: float | None = None) -> None:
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
        frames = self._pending + gps + baro
        if not frames:
            return frames
        newest_s = self._clock_s + TIME_TOL_S
        self._pending = [f for f in frames if f.t_s > newest_s]
        oldest_s = self._clock_s - self.config.horizon_s - TIME_TOL_S
        return [f for f in frames if oldest_s <= f.t_s <= newest_s]

    def _create_lanes(self, t_s: float, measurements: list[GpsFix | BaroSample]) -> None:
        """A lane for every GPS instance that has none, from its earliest fix here (which it consumes)."""
        lanes = self._lanes
        fixes = sorted((f for f in measurements if isinstance(f, GpsFix) and f.instance not in lanes),
                       key=lambda f: (f.t_s, f.instance))
        for fix in fixes:
            if fix.instance not in lanes:
                lanes[fix.instance] = self._new_lane(t_s, fix)
                self._lane_order = tuple(sorted(lanes))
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
        gps_disabled = self._disabled["gps"]
        for frame in sorted(measurements, key=order) if len(measurements) > 1 else measurements:
            if isinstance(frame, GpsFix):
                lane = self._lanes[frame.instance]
                innovations += self._gps(t_s, lane, frame, frame.instance not in gps_disabled)
            else:
                innovations += self._baro(t_s, frame, frame.instance == selection.baro, output)
        return innovations

    def _gps_measurements(self, lane: _Lane, fix: GpsFix) -> tuple[AxisMeasurement, AxisMeasurement]:
        cfg = self.config
        var_h = max(cfg.gps_hacc_scale * fix.h_acc_m, cfg.gps_pos_noise_m) ** 2
        var_v = max(cfg.gps_vacc_scale * fix.v_acc_m, cfg.gps_pos_noise_m) ** 2
        var_s = max(fix.s_acc_mps, cfg.gps_vel_noise_mps) ** 2
        pe, pn, pu = fix.pos_m
        ve, vn, vu = fix.vel_mps
        pos = AxisMeasurement(lane.pos_source, fix.t_s, _POS, (float(pe), float(pn), float(pu)), (var_h, var_h, var_v))
        vel = AxisMeasurement(lane.vel_source, fix.t_s, _VEL, (float(ve), float(vn), float(vu)), (var_s, var_s, var_s))
        return pos, vel

    def _gps(self, t_s: float, lane: _Lane, fix: GpsFix, fuse: bool) -> list[Innovation]:
        """The fix's innovations in its own lane, fused through the gates when ``fuse``."""
        pos, vel = self._gps_measurements(lane, fix)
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
    def _reset_to_fix(t_s: float, lane: _Lane, fix: GpsFix, pos: AxisMeasurement, vel: AxisMeasurement) -> None:
        values = np.array(pos.z + vel.z)
        variances = np.array(pos.var + vel.var)
        lane.kf.reset(StateReset(pos.source, fix.t_s, pos.indices + vel.indices, values, variances))
        lane.pos_aided(pos.source, t_s, fix.t_s)
        lane.fused(vel.source, t_s)

    def _baro(self, t_s: float, sample: BaroSample, selected: bool, output: _Lane | None) -> list[Innovation]:
        """Fuse the selected baro in every lane (or monitor another one in the output lane);
        the output lane's innovation is the one published."""
        meas = AxisMeasurement(f"baro{sample.instance}", sample.t_s, _ALT, (float(sample.alt_m),),
                               (self.config.baro_noise_m ** 2,))
        if not selected:
            inn = None if output is None else output.kf.monitor(meas)
            return [] if inn is None else [inn]
        self._baro_fused.append(meas)
        published: Innovation | None = None
        gate_sd = self.config.baro_gate_sd
        for instance in self._lane_order:
            lane = self._lanes[instance]
            if output is not None and instance == output.instance:
                published = lane.kf.fuse(meas, gate_sd)
                fused = published is not None and published.fused
            else:
                fused = lane.kf.fuse_gated(meas, gate_sd)   # the same update; its innovation is not published
            if fused:
                lane.fused(meas.source, t_s)
        return [] if published is None else [published]

    def _fuse_baro(self, t_s: float, lane: _Lane, meas: AxisMeasurement) -> None:
        if lane.kf.fuse_gated(meas, self.config.baro_gate_sd):
            lane.fused(meas.source, t_s)

    # -- 6. the solution ----------------------------------------------------------------------
    def _solution_at(self, t_s: float, innovations: list[Innovation], selection: _Selection,
                     output: _Lane | None) -> NavSolution:
        if output is not None:
            x, var = output.kf.estimate_at(t_s)
            values = np.array(x + var)   # one array; the four published vectors are views of it
        else:
            values = np.array((0.0,) * 6 + (math.inf,) * 6)
            var = ()
        reasons = self._unhealthy_reasons(t_s, var, selection, output)
        fused_gps = output.instance if output is not None and output.instance in selection.gps_usable else None
        return NavSolution(
            t_s=t_s, pos_m=values[0:3], vel_mps=values[3:6], pos_var_m2=values[6:9], vel_var_m2ps2=values[9:12],
            healthy=not reasons, unhealthy_reasons=reasons, aiding=self._aiding(t_s, output),
            innovations=tuple(innovations), initialised=output is not None,
            primary_imu=selection.imu, gps=fused_gps, baro=selection.baro,
            lane=None if output is None else output.instance,
        )

    def _unhealthy_reasons(self, t_s: float, var: tuple[float, ...], selection: _Selection,
                           output: _Lane | None) -> tuple[str, ...]:
        cfg = self.config
        if output is None:
            return ("not_initialised",)
        reasons: list[str] = []
        if selection.imu is None:
            reasons.append("no_imu")
        if not _finite(var) or max(var[0:3]) > cfg.pos_sd_max_m ** 2 or max(var[3:6]) > cfg.vel_sd_max_mps ** 2:
            reasons.append("covariance")
        if t_s - output.last_pos_aid_s > cfg.no_aid_timeout_s:
            reasons.append("no_pos_aiding")
        return tuple(sorted(reasons)) if len(reasons) > 1 else tuple(reasons)

    def _aiding(self, t_s: float, output: _Lane | None) -> tuple[str, ...]:
        if output is None:
            return ()
        gps_timeout, baro_timeout = self._timeout_s["gps"], self._timeout_s["baro"]
        return tuple(sorted(src for src, rx_s in output.last_fused_rx_s.items()
                            if t_s - rx_s <= (gps_timeout if src.startswith("gps") else baro_timeout)))
