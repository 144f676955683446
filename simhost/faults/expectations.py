"""Expected outcomes as data: what one case with one injected fault must end in.

Interface: :func:`expected_outcome` ``(spec, case) -> dict`` in the campaign's expectation schema
(``final_state``, ``detector``, ``fault_ids``, ``recovery``, ``latency_max_s``, ``nominal``,
``others_complete``), and :func:`expected_detection` ``(spec, case) -> Detection``.

Three sources, none restated here:

- **how a fault shows**: each effect class's ``shows_as`` (:mod:`simhost.faults.effects`: silence,
  repeat, slow, delayed, intermittent, gross, bias, capacity, sag, motor_stop, thrust_loss, hang,
  link_loss, link_bursts, weather, clear; the CAN bus's bus_off, frame_loss, corrupt, bus_delay, babble), read from the registry (:data:`CATALOG`);
- **the detectors' parameters**, from the flight software's published parameter table
  (:mod:`fsw.params`, with the case's overrides) and simhost's own sensor rates and lags: a heartbeat
  times out after period + max(FD_SNS_JIT_K·period, FD_SNS_JIT_MIN); the GCS link after
  COM_DL_LOSS_T; a radio neighbour after FORM_NBR_TOUT; a limit after FD_LIM_TTRI; the watchdog after
  FD_WDG_MISSES periods (or its 10 Hz check); a follower's formation link after FORM_LDR_TOUT; the motor check after the rotor's spin-down below
  FD_ESC_RPM_FRAC plus FD_ESC_TTRI; a gross innovation within FD_NIS_WIN samples;
- **the recovery policy**: the published rows (:func:`fsw.recovery_policy.default_rule_specs`, or the
  scenario's ``[[recovery]]`` rows) evaluated with the flight software's own :func:`first_rule` and
  :func:`plan_steps` against the vehicle's sensor instances, every instance the fault hits failing in
  turn; the last step decides the final phase (terminate: FLIGHT_TERMINATION, emergency: SAFE_MODE,
  otherwise the scenario's nominal end, IDLE after landing) — except while the rate group that steps the
  flight-phase machine hangs (:data:`fsw.launch.MODE_RATE_HZ`, below).

A hang of the machine's own group (``task:hang:100``): the 10 Hz watchdog check latches WDG_MISSED and
hands the machine EMERGENCY at once (``Commander.recover``), but the machine leaves EMERGENCY for SAFE_MODE
only on its next step, which ``mode`` — hung in that group — never takes; ``actuate`` is hung with it, so
no SAFE_MODE descent is flown either, the last motor command is held, and the ESCs' signal-loss failsafe
(simhost.dynamics.esc, ESC_TIMEOUT_S) cuts the motors: the vehicle falls in EMERGENCY. That is the final
phase of a hang with no end (measured: mission_single ``task:hang:100@30``, WDG_MISSED at 30.1 s, outcome
EMERGENCY). A hang with a duration ends in SAFE_MODE: the machine's first step after it passes on.

Latency bounds are in simulated seconds from the injection; each adds two base ticks (0.02 s) for
the frame hand-over and the 100 Hz check. A bound of None: the latency is not bounded by design (a
slowly growing bias is caught when its innovation grows past the χ² threshold).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from fsw.interface import Command, RecoveryRuleSpec
from fsw.launch import MODE_RATE_HZ
from fsw.params import ParamStore
from fsw.recovery_policy import default_rule_specs, first_rule, plan_steps, source_kind
from simhost.faults.catalog import CATALOG
from simhost.faults.effects import Bursts, InjectorConfig
from simhost.faults.spec import FaultSpec
from simhost.rng import stream
from simhost.sensors.suite import SensorSuiteConfig

if TYPE_CHECKING:
    from simhost.case import Case

__all__ = ["Detection", "expected_detection", "expected_outcome"]

TICK_S = 0.01                      # the base tick (fsw.launch.BASE_RATE_HZ = 100)
SLACK_S = 2 * TICK_S               # frame hand-over + the 100 Hz check
WATCHDOG_CHECK_S = 0.1             # the 10 Hz group's second watchdog check (a hung 100 Hz group)
RADIO_PERIOD_S = 0.02              # radio_out runs in the 50 Hz group
ESC_PERIOD_S = 0.02                # the ESC telemetry's 50 Hz (simhost.sensors.esc)

# The flight software's source kind of each unit's instances (an IMU carries accel and gyro).
SOURCE_KIND = {"gps": "gps", "accel": "imu", "gyro": "imu", "baro": "baro", "mag": "mag", "battery": "battery",
               "motor": "motor", "gcs": "gcs", "radio": "radio"}


@dataclass(frozen=True, slots=True)
class Detection:
    """The first fault expected: ``detector`` (None: undetected), acceptable ``fault_ids``, the
    ``sources`` it is raised on in order (one per instance the fault hits), ``latency_max_s``; ``then``
    the faults expected after them (e.g. each sensor's timeout after the common outage)."""

    detector: str | None
    fault_ids: tuple[str, ...] = ()
    sources: tuple[str, ...] = ()
    latency_max_s: float | None = None
    then: "Detection | None" = None       # the faults expected after these (their recovery planned next)
    any_order: bool = False                # which source comes first is chance (random loss, a value fault on several)


UNDETECTED = Detection(None)


class _Rates:
    """The case's sensors (simhost's rates, lags and instance counts) and parameters."""

    def __init__(self, case: Case) -> None:
        scenario = case.scenario
        self.params = ParamStore(scenario.params)
        self.config = SensorSuiteConfig.with_overrides(scenario.sensor_params)
        self.rigid = scenario.plant == "rigid_body"
        self.n_vehicles = scenario.n_vehicles
        self.leader_id = scenario.leader_id
        self.guidance = scenario.guidance
        self.seed = case.seed

    def period_s(self, kind: str) -> float:
        c = self.config
        rate = {"gps": c.gps.rate_hz, "imu": c.imu.rate_hz, "baro": c.baro.rate_hz, "battery": c.battery.rate_hz,
                "mag": c.mag.rate_hz}[kind]
        return 1.0 / rate

    def lag_s(self, kind: str) -> float:
        return self.config.gps.latency_s if kind == "gps" else 0.0

    def count(self, kind: str) -> int:
        c = self.config
        return {"gps": c.gps_count, "imu": c.imu_count, "baro": 1, "battery": 1,
                "mag": 1 if self.rigid else 0, "motor": 4 if self.rigid else 0}.get(kind, 0)

    def timeout_s(self, kind: str) -> float:
        """Period + jitter allowance: the heartbeat's silence limit for a sensor of ``kind``."""
        p = self.period_s(kind)
        return p + max(self.params["FD_SNS_JIT_K"] * p, self.params["FD_SNS_JIT_MIN"])


def _instances(spec: FaultSpec, kind: str, rates: _Rates) -> tuple[str, ...]:
    count = rates.count(kind)
    numbers = range(1, count + 1) if spec.instance == 0 else ([spec.instance] if spec.instance <= count else [])
    return tuple(f"{kind}{n}" for n in numbers)


def _heartbeat(sources: tuple[str, ...], bound_s: float | None) -> Detection:
    return Detection("heartbeat", ("HB_TIMEOUT",), sources, bound_s) if sources else UNDETECTED


def _rate_low(sources: tuple[str, ...], period_s: float, rates: _Rates) -> Detection:
    """The heartbeat monitor's update-rate check (fsw/fdir/heartbeat.py): HB_RATE_LOW once a window of
    FD_RATE_WIN holds fewer than FD_RATE_MIN of the frames due, within one window of the injection; a
    sensor due fewer than FD_RATE_FRAMES times a window is not rate-checked."""
    window = rates.params["FD_RATE_WIN"]
    if not sources or window / period_s < rates.params["FD_RATE_FRAMES"]:
        return UNDETECTED
    return Detection("heartbeat", ("HB_RATE_LOW",), sources, window + SLACK_S)


def _first_outage_s(spec: FaultSpec, frame_kind: str, instance: int, seed: int, gap_s: float) -> float | None:
    """When the intermittent pattern of ``spec`` on one instance first drops frames for longer than
    ``gap_s`` (s after the start), from the effect's own seeded stream (the fault's definition), or None
    within 1000 bursts."""
    config = InjectorConfig()
    purpose = f"fault-intermittent:{spec.describe()}:{frame_kind}{instance}"
    bursts = Bursts(spec.t_start_s, stream(seed, purpose, spec.vehicle), config.burst_min_s, config.burst_max_s)
    edges = bursts.edges_until(spec.t_start_s + 1000.0 * config.burst_max_s)
    for k in range(0, len(edges) - 1, 2):
        if edges[k + 1] - edges[k] > gap_s:
            return edges[k] - spec.t_start_s
    return None


def _sensor_detection(spec: FaultSpec, shows: str, rates: _Rates) -> Detection:
    """The detection of a sensor fault (gps, accel, gyro, baro, mag, battery)."""
    kind = SOURCE_KIND[spec.unit]
    sources = _instances(spec, kind, rates)
    if not sources:
        return UNDETECTED                 # the plant has no such sensor (the point mass's magnetometer)
    p, lag, timeout = rates.period_s(kind), rates.lag_s(kind), rates.timeout_s(kind)
    if shows in ("silence", "repeat"):
        return _heartbeat(sources, lag + p + timeout + SLACK_S)
    if shows == "slow":
        gap = InjectorConfig().slow_divisor * p
        if gap > timeout:
            return _heartbeat(sources, lag + 2 * p + timeout + SLACK_S)
        return _rate_low(sources, p, rates)
    if shows == "delayed":
        hold = InjectorConfig().delay_s
        return _heartbeat(sources, lag + p + timeout + SLACK_S) if hold + p > timeout else UNDETECTED
    if shows == "intermittent":
        frame_kind = CATALOG.unit(spec.unit).frame_kind or ""
        starts = [_first_outage_s(spec, frame_kind, int(s[len(kind):]), rates.seed, timeout - p) for s in sources]
        found = [(t, s) for t, s in zip(starts, sources) if t is not None]
        if not found:
            return UNDETECTED
        t_first, _ = min(found)
        return _heartbeat(tuple(s for _, s in sorted(found)), t_first + lag + p + timeout + SLACK_S)
    return _value_detection(spec, shows, kind, sources, rates)


def _value_detection(spec: FaultSpec, shows: str, kind: str, sources: tuple[str, ...], rates: _Rates) -> Detection:
    """Garbage and wrong values: the navigator's innovations, its IMU range check, the attitude filter's
    heading test and field checks; the battery's limits."""
    window_s = rates.params["FD_NIS_WIN"] * rates.period_s(kind) + rates.lag_s(kind) + SLACK_S
    if kind == "battery":
        return _battery_detection(spec, shows, sources, rates)
    if spec.unit == "gyro" and not rates.rigid:
        return UNDETECTED                 # the point mass's navigator does not use the gyro
    ids = {"gps": ("NIS_GPS_POS", "NIS_GPS_VEL"), "baro": ("NIS_BARO",),
           "accel": ("NIS_IMU_ACC", "NIS_GPS_POS", "NIS_GPS_VEL", "NIS_BARO"),
           "gyro": ("NIS_MAG_HDG", "IMU_GYRO_FROZEN"),
           "mag": ("NIS_MAG_HDG", "MAG_STRENGTH", "MAG_INCLINATION")}[spec.unit]
    if spec.unit == "gyro" and _cross_checked(spec, rates):
        ids = ("IMU_GYR_INCONS",)         # the gyro cross-check, the two attitude lanes attributing (imu_check.py)
    if shows == "gross":
        if spec.unit == "accel":
            ids = ("NIS_IMU_ACC",)        # the range check: 5 of 10 samples beyond EKF_IMU_ACC_MAX
        return Detection("kalman", ids, sources, window_s)
    if shows == "bias":
        if spec.unit == "accel" and _cross_checked(spec, rates):
            ids = ("IMU_ACC_INCONS",)     # the IMU cross-check (fsw/estimation/imu_check.py), GPS attributing
        elif spec.unit == "baro":
            ids = ("BARO_RATE", "NIS_BARO")   # the baro rate check against the GPS velocity (baro_check.py)
        return Detection("kalman", ids, sources, None)
    return UNDETECTED


def _cross_checked(spec: FaultSpec, rates: _Rates) -> bool:
    """Whether a value fault on one IMU meets a healthy one to be compared with (two or more IMUs, one hit)."""
    return spec.instance != 0 and rates.count("imu") >= 2


def _battery_detection(spec: FaultSpec, shows: str, sources: tuple[str, ...], rates: _Rates) -> Detection:
    limit_s = rates.params["FD_LIM_TTRI"] + rates.period_s("battery") + SLACK_S
    low, crit = rates.params["BAT_LOW_THR"], rates.params["BAT_CRIT_THR"]
    if shows == "sag":
        # the voltage-derived charge falls below the thresholds at once (magnitude's default: below 5 %)
        return Detection("limit", ("LIMIT_BAT_LOW", "LIMIT_BAT_CRIT"), sources, limit_s)
    if shows == "capacity" and 1.0 - float(spec.magnitude or 0.0) < low:
        ids = ("LIMIT_BAT_CRIT", "LIMIT_BAT_LOW") if 1.0 - float(spec.magnitude or 0.0) < crit else ("LIMIT_BAT_LOW",)
        return Detection("limit", ids, sources, limit_s)
    return UNDETECTED                     # what remains may stay above BAT_LOW_THR for the flight


def expected_detection(spec: FaultSpec, case: Case) -> Detection:
    """The first fault the flight software should raise for ``spec`` on ``case`` (see the module docstring)."""
    rates = _Rates(case)
    shows = CATALOG.lookup(spec.unit, spec.type).effect.shows_as    # type: ignore[union-attr]
    params = rates.params
    if shows in ("clear", "weather", "thrust_loss", "unseen"):
        return UNDETECTED
    if shows == "hang":
        period = 1.0 / spec.instance
        bound = (params["FD_WDG_MISSES"] + 1) * period + (WATCHDOG_CHECK_S if spec.instance >= 100 else 0.0)
        return Detection("watchdog", ("WDG_MISSED",), (f"rg_{spec.instance}hz",), bound + SLACK_S)
    if shows == "motor_stop":
        motors = _instances(spec, "motor", rates)
        tau = _motor_lag_s()
        spin_down = tau * math.log(1.0 / params["FD_ESC_RPM_FRAC"])
        return Detection("motor", ("MOTOR_FAILURE",), motors, spin_down + params["FD_ESC_TTRI"] + ESC_PERIOD_S + SLACK_S)
    if shows in ("link_loss", "link_bursts"):
        return _link_detection(spec, shows, rates)
    if spec.unit == "can":
        return _can_detection(spec, shows, rates)
    return _sensor_detection(spec, shows, rates)


# -- the CAN bus ---------------------------------------------------------------------------------------

CAN_KINDS = ("imu", "baro", "mag", "esc", "gps", "battery")    # what the flight computer hears on the bus
# frames per sample (fsw.icd.codec.SAMPLE_PARTS: the IMU, magnetometer and battery samples end in an E2E frame)
CAN_PARTS = {"imu": 3, "gps": 4, "mag": 2, "battery": 2}
FLIGHT_S = 60.0          # a frame-loss pattern expected to open no outage in this long is expected unseen


def _can_kinds(rates: _Rates) -> list[tuple[float, str, float]]:
    """(heartbeat timeout s, kind, period s) of every sensor kind the vehicle hears on its bus, the first
    to time out first (ties in :data:`CAN_KINDS` order)."""
    out = []
    for order, kind in enumerate(CAN_KINDS):
        if rates.count(kind) == 0 and not (kind == "esc" and rates.rigid):
            continue
        p = ESC_PERIOD_S if kind == "esc" else rates.period_s(kind)
        out.append((p + max(rates.params["FD_SNS_JIT_K"] * p, rates.params["FD_SNS_JIT_MIN"]), order, kind, p))
    return [(timeout, kind, p) for timeout, _, kind, p in sorted(out)]


def _can_sources(kinds: list[str], rates: _Rates) -> tuple[str, ...]:
    counts = {"esc": 4 if rates.rigid else 0}
    return tuple(f"{k}{n}" for k in kinds for n in range(1, counts.get(k, rates.count(k)) + 1))


def _can_silence(rates: _Rates) -> Detection:
    """Every sensor frame lost from the start: a silence common to every sensor, which the heartbeat monitor
    holds the sensors' timeouts through (fsw.fdir.heartbeat, FD_CM_SIL) until it has lasted FD_CM_TOUT
    from the last frame (one tick before the fault): HB_ALL_SILENT (emergency), then every sensor's own
    HB_TIMEOUT, in the order they time out."""
    kinds = _can_kinds(rates)
    if not kinds:
        return UNDETECTED
    bound = rates.params["FD_CM_TOUT"] + SLACK_S
    return Detection("heartbeat", ("HB_ALL_SILENT",), ("sensors",), bound,
                     then=_heartbeat(_can_sources([k for _, k, _ in kinds], rates), None))


def _bus_delay(hold_s: float, rates: _Rates) -> Detection:
    """Every sensor frame held ``hold_s``: the bus is silent for that long, then delivers every frame late,
    in order. Longer than FD_CM_TOUT it is a lost bus (HB_ALL_SILENT); otherwise the heartbeat monitor
    holds the sensors' timeouts through it and the first late sample (the IMU's: sent at its time of
    validity every tick) is older than FD_SNS_LAT on arrival: HB_LATENCY on every sensor but the GPS,
    logged only; no later than FD_SNS_LAT, nothing is seen."""
    p = rates.params
    kinds = _can_kinds(rates)
    if not kinds:
        return UNDETECTED
    if hold_s > p["FD_CM_TOUT"]:
        return _can_silence(rates)
    if hold_s <= p["FD_SNS_LAT"] + 1e-9:
        return UNDETECTED
    late = [k for _, k, _ in sorted(kinds, key=lambda r: r[2]) if k != "gps"]
    return Detection("heartbeat", ("HB_LATENCY",), _can_sources(late, rates), hold_s + SLACK_S)


def _actuator_loss(rates: _Rates) -> Detection:
    """No ACT_CMD reaches the plant: the ESCs hold the last command, then cut the motors after ESC_TIMEOUT_S
    (simhost.dynamics.esc). The quad's motor check sees its rotors spin down (MOTOR_FAILURE); the point
    mass's thrust check sees its specific force vanish (THRUST_LOSS, FD_THR_TTRI after the cut)."""
    from simhost.dynamics.esc import ESC_TIMEOUT_S
    params = rates.params
    if not rates.rigid:
        return Detection("motor", ("THRUST_LOSS",), ("thrust",), ESC_TIMEOUT_S + params["FD_THR_TTRI"] + SLACK_S)
    spin_down = _motor_lag_s() * math.log(1.0 / params["FD_ESC_RPM_FRAC"])
    return Detection("motor", ("MOTOR_FAILURE",), _can_sources(["motor"], rates) or ("motor1", "motor2", "motor3",
                                                                                        "motor4"),
                     ESC_TIMEOUT_S + spin_down + params["FD_ESC_TTRI"] + ESC_PERIOD_S + SLACK_S)


def _frame_loss(rate: float, rates: _Rates) -> Detection:
    """Frames lost independently at ``rate``: per kind, the rate of outages longer than its heartbeat
    timeout (a run of n lost samples, n the fewest whose gap (n + 1)·period exceeds it); the kind with the
    most is expected first. Random: no latency bound."""
    ranked = []
    for timeout, kind, p in _can_kinds(rates):
        lost = 1.0 - (1.0 - rate) ** CAN_PARTS.get(kind, 1)
        n = math.floor(timeout / p - 1.0 + 1e-9) + 1
        per_s = (1.0 / p) * (1.0 - lost) * lost ** n
        ranked.append((per_s, kind))
    ranked.sort(key=lambda r: -r[0])
    if not ranked or ranked[0][0] * FLIGHT_S < 0.5:
        return UNDETECTED
    return Detection("heartbeat", ("HB_TIMEOUT",), _can_sources([k for r, k in ranked if r * FLIGHT_S >= 0.5], rates),
                     None, any_order=True)


def _babble_load_bits(rates: _Rates) -> float:
    """The vehicle's own bus traffic per tick (bit times, both directions; SYNC, ACK and the heartbeats,
    which are exempt or not flown, left out): the ICD's load of the messages its plant sends."""
    from fsw.icd.busload import bus_load
    skip = {"SYNC", "ACK"} | ({"MAG1", "ESC1_STATUS", "ESC2_STATUS", "ESC3_STATUS", "ESC4_STATUS"}
                              if not rates.rigid else set())
    return sum(m.bits_per_s for m in bus_load().messages
               if m.name not in skip and not m.name.startswith("NODE_STATUS")) * TICK_S


def _can_detection(spec: FaultSpec, shows: str, rates: _Rates) -> Detection:
    """A CAN fault (simhost.faults.can): the sensor frames' heartbeats when it reaches the flight
    computer's inputs; the ESCs' freshness (and on the quad the motor check) when it stops ACT_CMD."""
    from simhost.faults.can import BUS_BITS_PER_TICK, FC_TO_SIM, SIM_TO_FC
    sensors = spec.instance in (0, SIM_TO_FC)
    actuators = spec.instance in (0, FC_TO_SIM)
    magnitude = float(spec.magnitude or 0.0)
    if shows == "babble":
        left = BUS_BITS_PER_TICK * (1.0 - magnitude)
        load = _babble_load_bits(rates)
        if left <= 0.0:
            shows = "bus_off"
        elif left < load:
            return _frame_loss(1.0 - left / load, rates)     # the queues overflow: that share is lost
        else:
            return UNDETECTED                                # delays inside a tick or two: inside every timeout
    if shows == "bus_off" or (shows == "frame_loss" and magnitude >= 1.0):
        return _can_silence(rates) if sensors else _actuator_loss(rates)
    if shows == "frame_loss":
        return _frame_loss(magnitude, rates) if sensors else UNDETECTED   # 50 ACT_CMD lost in a row: never
    if shows == "bus_delay" and sensors:
        return _bus_delay(magnitude * TICK_S, rates)
    if shows == "corrupt":
        return _corruption(spec, magnitude, rates)
    # a delayed ACT_CMD is a lag the ESCs see fresh every tick
    return UNDETECTED


def _corruption(spec: FaultSpec, rate: float, rates: _Rates) -> Detection:
    """Payloads with a flipped bit. Every sensor sample carries a CRC-8 over its parts (fsw.icd.codec: end-to-end
    protection), which catches any single-bit error: the flight computer drops the sample and counts the frame,
    FD_BUS_ERR of them within FD_BUS_WIN raise BUS_FRAME_ERR (logged), and the samples lost are a frame loss
    at the same rate (their heartbeats, :func:`_frame_loss`). Random: no latency bound. ACT_CMD carries no CRC
    (its motor commands fill the frame): a corrupted command reaches the simulator's ESCs, with no outcome
    the policy can promise, so there is no expectation for directions 0 and 2."""
    from simhost.faults.can import FC_TO_SIM
    if spec.instance in (0, FC_TO_SIM):
        raise ValueError(f"{spec.describe()}: ACT_CMD carries no end-to-end check (its four 14-bit motor commands "
                         f"fill the frame), so a corrupted command reaches the ESCs and no outcome follows from "
                         f"the policy; corrupt the sensor frames only (instance 1)")
    if not _can_kinds(rates):
        return UNDETECTED
    loss = _frame_loss(rate, rates)
    return Detection("bus", ("BUS_FRAME_ERR",), ("can",), None, then=loss if loss.detector is not None else None)


def _motor_lag_s() -> float:
    from simhost.dynamics.quadx import QuadParams
    return QuadParams().tau_motor_s


def _link_detection(spec: FaultSpec, shows: str, rates: _Rates) -> Detection:
    if spec.unit == "gcs":
        if shows == "link_bursts":
            return UNDETECTED             # bursts of at most 1 s, far inside COM_DL_LOSS_T
        return Detection("heartbeat", ("HB_TIMEOUT",), ("gcs",), rates.params["COM_DL_LOSS_T"] + SLACK_S)
    if rates.n_vehicles < 2:
        return UNDETECTED                 # no neighbour to lose
    tout = rates.params["FORM_NBR_TOUT"]
    others = tuple(f"radio:v{v}" for v in range(rates.n_vehicles) if v != spec.vehicle)
    # a follower that hears no leader for FORM_LDR_TOUT has lost its formation (fsw.ingest: HB_TIMEOUT formation)
    follower = spec.vehicle != rates.leader_id and rates.guidance != "apf2d"
    lost = Detection("heartbeat", ("HB_TIMEOUT",), ("formation",), None) if follower else None
    ldr_tout = rates.params["FORM_LDR_TOUT"]
    if shows == "link_bursts":
        config = InjectorConfig()
        if config.burst_max_s <= tout:
            return UNDETECTED
        bursts = Bursts(spec.t_start_s, stream(rates.seed, f"fault-intermittent:{spec.describe()}", spec.vehicle),
                        config.burst_min_s, config.burst_max_s)
        edges = bursts.edges_until(spec.t_start_s + 1000.0 * config.burst_max_s)
        first = next((edges[k] for k in range(0, len(edges) - 1, 2) if edges[k + 1] - edges[k] > tout + RADIO_PERIOD_S),
                     None)
        if first is None:
            return UNDETECTED
        longest = max(edges[k + 1] - edges[k] for k in range(0, len(edges) - 1, 2))
        return Detection("heartbeat", ("HB_TIMEOUT",), others, first - spec.t_start_s + tout + RADIO_PERIOD_S + SLACK_S,
                         then=lost if longest > ldr_tout + RADIO_PERIOD_S else None)
    return Detection("heartbeat", ("HB_TIMEOUT",), others, tout + RADIO_PERIOD_S + SLACK_S, then=lost)


# -- the recovery the policy promises ----------------------------------------------------------------


class _Health:
    """The vehicle's sensor instances as the recovery plan sees them: all healthy at first, the lowest
    numbered in use; a planned failover or isolation changes them as the flight software's does."""

    def __init__(self, rates: _Rates) -> None:
        self._members = {k: [f"{k}{n}" for n in range(1, rates.count(k) + 1)]
                         for k in ("gps", "imu", "baro", "battery", "mag")}
        self._failed: set[str] = set()
        self._active = {k: m[0] for k, m in self._members.items() if m}
        self._isolated: set[str] = set()

    def is_healthy(self, instance: str) -> bool:
        kind = source_kind(instance)
        return instance in self._members.get(kind, ()) and instance not in self._failed and kind not in self._isolated

    def active(self, kind: str) -> str | None:
        return None if kind in self._isolated else self._active.get(kind)

    def alternate(self, kind: str, excluding: str) -> str | None:
        return next((i for i in self._members.get(kind, ()) if i != excluding and self.is_healthy(i)), None)

    def apply(self, source: str, actions: tuple[tuple[str, str | None], ...]) -> None:
        for step, target in actions:
            if step == "failover" and target is not None:
                self._failed.add(source.split(":", 1)[0])
                self._active[source_kind(target)] = target
            elif step == "isolate" and target is not None:
                if target[-1:].isdigit():
                    self._failed.add(target)
                else:
                    self._isolated.add(target)


def _rules(case: Case, rates: _Rates) -> tuple[RecoveryRuleSpec, ...]:
    rows = case.recovery
    if rows is not None:
        return tuple(RecoveryRuleSpec(r.detector, r.fault_id, r.source_kind, tuple(r.escalation)) for r in rows)
    return default_rule_specs(int(rates.params["NAV_DLL_ACT"]), int(rates.params["GF_ACTION"]))


def _final_state(steps: list[str], nominal_end: str) -> str:
    """The phase the planned steps end the faulted vehicle in. A return or a landing ends landed and disarmed
    (IDLE): on a scenario that ends on landing as every run does; on one that ends when the mission is
    complete the vehicle that left it never completes, so the run flies on (to its duration, or with
    end_when_decided until that vehicle has landed)."""
    if "terminate" in steps:
        return "FLIGHT_TERMINATION"
    if "emergency" in steps:
        return "SAFE_MODE"
    if "rtl" in steps or "land" in steps:
        return "IDLE"
    return nominal_end


# The phase a scenario's mission enters at its last waypoint: the scenarios' missions end in a return
# (fsw.interface.Command.end_action's default "rtl"; WAYPOINT_TRACK + MISSION_COMPLETE -> RETURN_TO_HOME).
MISSION_END_PHASE = {"rtl": "RETURN_TO_HOME", "land": "LAND", "hold": "WAYPOINT_TRACK"}


def _nominal_end(case: Case) -> str:
    """How the scenario ends unfaulted: landed and disarmed (IDLE) when it ends on landing; else it ends
    settle_s after the last vehicle passed the last waypoint, every vehicle in the phase its mission's end
    action entered there (RETURN_TO_HOME for the scenarios' missions)."""
    if case.scenario.end_when_landed:
        return "IDLE"
    return MISSION_END_PHASE[Command("set_mission").end_action]


def expected_outcome(spec: FaultSpec, case: Case) -> dict[str, Any]:
    """What a run of ``case`` with ``spec`` injected must end in (the campaign's expectation schema)."""
    rates = _Rates(case)
    detection = expected_detection(spec, case)
    nominal_end = _nominal_end(case)
    out: dict[str, Any] = {"detector": detection.detector, "fault_ids": list(detection.fault_ids),
                           "recovery": [], "latency_max_s": detection.latency_max_s, "nominal": False,
                           "others_complete": rates.n_vehicles > 1, "final_state": nominal_end}
    if detection.detector is None:
        return out
    rules, health = _rules(case, rates), _Health(rates)
    steps: list[str] = []
    if (detection.any_order or detection.detector == "kalman") and len(detection.sources) > 1:
        # a random loss, or a value fault on several instances: which source fails first is chance (imu2 before
        # imu1: the standby is isolated, not failed over), so only the steps every order shares are promised first
        firsts = [[step for step, _ in plan_steps(rule.escalation, src, _Health(rates))]
                  for src in detection.sources
                  if (rule := first_rule(rules, detection.detector, detection.fault_ids[0], src)) is not None]
        shared: list[str] = []
        for step in zip(*firsts):
            if any(other != step[0] for other in step):
                break
            shared.append(step[0])
        out["recovery"], out["recovery_any_order"] = shared, True
    stage: Detection | None = detection
    while stage is not None and stage.detector is not None:
        for source in stage.sources:
            rule = first_rule(rules, stage.detector, stage.fault_ids[0], source)
            actions = plan_steps(rule.escalation, source, health) if rule is not None else (("none", None),)
            health.apply(source, actions)
            if not steps and not out["recovery"] and not out.get("recovery_any_order"):
                out["recovery"] = [step for step, _ in actions]
            steps += [step for step, _ in actions]
        stage = stage.then
    out["final_state"] = _final_state(steps, nominal_end)
    out.pop("recovery_any_order", None)
    if out["final_state"] == "SAFE_MODE" and _machine_hung(spec):
        out["final_state"] = "EMERGENCY"
    return out


def _machine_hung(spec: FaultSpec) -> bool:
    """A hang with no end of the rate group that steps the flight-phase machine (module docstring)."""
    shows = CATALOG.lookup(spec.unit, spec.type).effect.shows_as    # type: ignore[union-attr]
    return shows == "hang" and spec.instance == int(MODE_RATE_HZ) and spec.duration_s is None
