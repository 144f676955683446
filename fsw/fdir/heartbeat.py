"""Heartbeat monitor (pull model): a source silent for longer than its period plus its jitter.

Each source is registered with the period it should be heard at and the jitter allowed on top;
``check(t_s)`` raises one ``HB_TIMEOUT`` fault naming the source when

    t_s − (time of its last fresh beat) > period_s + jitter_s      (strictly greater).

Fresh beats: ``beat(source, t_s, counter)`` is called with the time the frame was received (the
current simulated time, not the frame's time of validity). A frame whose ``counter`` equals the
previous frame's is a repeat (a stuck or replayed sender), counted but not a fresh beat;
``counter=None`` (a source without a counter) is always fresh.

Arming: a sensor source (``arm_on_first_beat=False``) is monitored from registration, but its
first deadline is pushed back by the start-up grace ``grace_s`` (FD_HB_GRACE), so a sensor
that never speaks is caught. A link source (``arm_on_first_beat=True``: the GCS link, radio
neighbours) is monitored only once it has been heard: a link that was never up cannot be
lost (a vehicle flown without a ground station raises no link-loss fault).

One fault per outage: a source in outage raises nothing more until a fresh beat ends the
outage, which re-arms it for the next one.

Update rate (sensor sources only, and only those due at least FD_RATE_FRAMES (``rate_min_frames``, 5)
times a window: with a handful of frames a window's count is too coarse, one late frame a 20 % drop,
and the heartbeat timeout covers them): a
sensor can keep every gap under its timeout and still deliver too few frames (PX4's sensor-rate
checks: a driver publishing at a fifth of its rate starves the estimator; measured here, an IMU at
20 Hz instead of 100 left the navigator's GPS velocity innovations to fail 27 s later and end the
flight in SAFE_MODE). ``check`` raises one ``HB_RATE_LOW`` fault naming the source when, over the
last FD_RATE_WIN seconds (``rate_window_s``), it was heard fresh fewer than FD_RATE_MIN
(``rate_min_frac``) of the window / period times due. Counting starts at its first fresh beat and
again after each outage, so a source needs a whole window of history before it can be judged; one
fault per low-rate spell (a window at the full rate again re-arms it).

Common outage (every sensor at once, of two or more heard): when no sensor has been heard fresh for the
fastest one's period plus FD_CM_SIL (0.035 s with a 100 Hz IMU, under its 0.06 s timeout)
(``common_silence_s``, 0.025 s), the silence is common to every sensor: their
shared path (the CAN bus, a stall or delay of it), not each sensor, has stopped. The sensors' timeouts and
rate checks are then held; when frames return within FD_CM_TOUT (``common_timeout_s``), every sensor's
silence is counted without the outage (its last beat moved on by the outage's length), so a bus that
stalled for 0.1 s and then delivered every frame late fails over nothing; past FD_CM_TOUT one
``HB_ALL_SILENT`` fault (source ``sensors``) is raised and the hold ends (the sensors then time out as
before). Measured: a 0.1 s bus delay (``can:delayed``) timed out every IMU and the baro at once, and
faults being latched, ended the mission in SAFE_MODE.

Latency (sensor sources): ``beat(..., t_valid_s=...)`` with the sample's time of validity; a sample older
than FD_SNS_LAT (``latency_s``) on arrival raises one ``HB_LATENCY`` fault naming the source per late
spell (a timely sample re-arms it). The caller passes no validity for GPS fixes, which arrive their
receiver's latency late by design (the estimator fuses them at their time of validity).

Interface: ``HeartbeatMonitor(config)``; ``register(source, period_s, jitter_s, t_s,
arm_on_first_beat=False)`` (a sensor, rate-checked, or with True a link, not rate-checked); ``beat(source, t_s, counter=None)``; ``check(t_s) -> list[Fault]``;
queries ``in_outage(source)``, ``last_fresh_s(source)``, ``repeats(source)``, ``jitter_s(source)``.
:class:`HeartbeatConfig` also carries the settings the manager uses to register sensors
(``sensor_jitter_s``) and the GCS link (``gcs_timeout_s``, PX4's COM_DL_LOSS_T).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Mapping

from fsw.fdir.fault import Fault

# MAVLink HEARTBEAT is sent at 1 Hz; the GCS link is registered with this period.
GCS_HEARTBEAT_PERIOD_S = 1.0


@dataclass(frozen=True, slots=True)
class HeartbeatConfig:
    """Start-up grace for sensors (s); sensor jitter allowance: ``max(k·period, min)``; GCS
    link timeout (s, COM_DL_LOSS_T)."""

    grace_s: float = 2.0
    sensor_jitter_periods: float = 1.5
    sensor_jitter_min_s: float = 0.05
    gcs_timeout_s: float = 10.0
    rate_window_s: float = 1.0
    rate_min_frac: float = 0.5
    rate_min_frames: int = 5
    common_silence_s: float = 0.025
    common_timeout_s: float = 0.3
    latency_s: float = 0.05

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> HeartbeatConfig:
        return cls(grace_s=float(params["FD_HB_GRACE"]),
                   sensor_jitter_periods=float(params["FD_SNS_JIT_K"]),
                   sensor_jitter_min_s=float(params["FD_SNS_JIT_MIN"]),
                   gcs_timeout_s=float(params["COM_DL_LOSS_T"]),
                   rate_window_s=float(params["FD_RATE_WIN"]), rate_min_frac=float(params["FD_RATE_MIN"]),
                   rate_min_frames=int(params["FD_RATE_FRAMES"]),
                   common_silence_s=float(params["FD_CM_SIL"]), common_timeout_s=float(params["FD_CM_TOUT"]),
                   latency_s=float(params["FD_SNS_LAT"]))

    def sensor_jitter_s(self, period_s: float) -> float:
        """Jitter allowed for a sensor of ``period_s``. The floor covers the monitor's own
        sampling: frames are handed over once per control tick, so a 250 Hz IMU is seen in
        20 ms batches at 50 Hz."""
        return max(self.sensor_jitter_periods * period_s, self.sensor_jitter_min_s)


@dataclass(slots=True)
class _Source:
    period_s: float
    jitter_s: float
    registered_s: float
    armed: bool
    last_fresh_s: float | None = None
    last_counter: int | None = None
    repeats: int = 0
    in_outage: bool = False
    active: bool = True
    rate_checked: bool = False
    beats: deque = field(default_factory=deque)   # fresh-beat times of the rate window (rate-checked only)
    counting_since_s: float | None = None          # the start of the rate history (first beat, outage end)
    rate_low: bool = False
    late: bool = False                             # in a late spell (HB_LATENCY raised)
    late_fault: Fault | None = None                # raised by beat, reported by the next check


class HeartbeatMonitor:
    """Period-plus-jitter timeouts per source; one fault per outage."""

    def __init__(self, config: HeartbeatConfig) -> None:
        self.config = config
        self._sources: dict[str, _Source] = {}
        self._held_since: float | None = None     # a common outage of every sensor: from the newest beat
        self._all_silent = False                  # HB_ALL_SILENT raised, until a sensor is heard again

    def register(self, source: str, period_s: float, jitter_s: float, t_s: float,
                 arm_on_first_beat: bool = False) -> None:
        """Monitor ``source`` (period and jitter in s) from ``t_s`` (or from its first beat)."""
        if period_s <= 0.0 or jitter_s < 0.0:
            raise ValueError(f"{source}: period must be > 0 and jitter >= 0, got {period_s}, {jitter_s}")
        self._sources[source] = _Source(period_s, jitter_s, t_s, armed=not arm_on_first_beat,
                                        rate_checked=not arm_on_first_beat)

    def period_s(self, source: str) -> float:
        return self._sources[source].period_s

    def jitter_s(self, source: str) -> float:
        """The jitter allowance (s) of a registered source: it times out after period + jitter."""
        return self._sources[source].jitter_s

    def is_registered(self, source: str) -> bool:
        return source in self._sources

    def retime(self, source: str, jitter_s: float) -> None:
        """A new jitter allowance for a registered source (a changed link-loss parameter); its
        history (last beat, outage) is kept."""
        if jitter_s < 0.0:
            raise ValueError(f"{source}: jitter must be >= 0, got {jitter_s}")
        self._sources[source].jitter_s = jitter_s

    def set_active(self, source: str, active: bool, t_s: float) -> None:
        """Watch ``source`` only while ``active`` (the GCS link while armed, as PX4). On resuming,
        the silence counts from ``t_s`` at the earliest, so a link quiet while it did not matter
        gets its full timeout."""
        s = self._sources[source]
        if active and not s.active and s.last_fresh_s is not None:
            s.last_fresh_s = max(s.last_fresh_s, t_s)
        s.active = active

    def beat(self, source: str, t_s: float, counter: int | None = None, t_valid_s: float | None = None) -> bool:
        """A frame from ``source`` arrived at ``t_s`` (valid at ``t_valid_s``, if given: its latency is
        checked); returns whether it was a fresh beat."""
        s = self._sources[source]
        if counter is not None and counter == s.last_counter:
            s.repeats += 1
            return False
        if t_valid_s is not None and s.rate_checked:
            self._check_latency(source, s, t_s, t_s - t_valid_s)
        s.last_counter = counter
        s.last_fresh_s = t_s
        s.armed = True
        if s.rate_checked:
            if s.in_outage or s.counting_since_s is None:
                s.beats.clear()
                s.counting_since_s = t_s
            s.beats.append(t_s)
            self._trim(s, t_s)
        s.in_outage = False
        return True

    def check(self, t_s: float) -> list[Fault]:
        """New outages at ``t_s``, in registration order (a common outage's fault first)."""
        faults = self._common_outage(t_s)
        for name, s in self._sources.items():
            if s.late_fault is not None:
                faults.append(s.late_fault)
                s.late_fault = None
            if not s.armed or s.in_outage or not s.active or (s.rate_checked and self._held_since is not None):
                continue
            limit_s = s.period_s + s.jitter_s
            if s.last_fresh_s is None:
                silent_s = t_s - (s.registered_s + self.config.grace_s)
                if silent_s > limit_s:
                    faults.append(self._fault(name, s, t_s, (
                        f"{name} never heard in {t_s - s.registered_s:.3f} s since registration "
                        f"(grace {self.config.grace_s:.3f} s + period {s.period_s:.3f} s "
                        f"+ jitter {s.jitter_s:.3f} s)")))
            elif t_s - s.last_fresh_s > limit_s:
                faults.append(self._fault(name, s, t_s, (
                    f"{name} silent for {t_s - s.last_fresh_s:.3f} s "
                    f"(period {s.period_s:.3f} s + jitter {s.jitter_s:.3f} s)")))
            elif s.rate_checked and s.counting_since_s is not None:
                fault = self._check_rate(name, s, t_s)
                if fault is not None:
                    faults.append(fault)
        return faults

    def _common_outage(self, t_s: float) -> list[Fault]:
        """Hold the sensors' checks while none of them is heard (see the module docstring); release the
        hold, with each sensor's silence shortened by the outage, once one is; HB_ALL_SILENT past
        FD_CM_TOUT."""
        # the sensors heard and not already in an outage of their own (a failed one is not part of it)
        sensors = [s for s in self._sources.values()
                   if s.rate_checked and s.last_fresh_s is not None and not s.in_outage]
        if not sensors or (len(sensors) < 2 and self._held_since is None):
            return []                               # one sensor's silence is its own
        newest = max(s.last_fresh_s for s in sensors)
        # silent for FD_CM_SIL beyond the fastest sensor's period: every sensor has missed a frame
        silence_s = min(s.period_s for s in sensors) + self.config.common_silence_s
        if self._held_since is not None and newest > self._held_since:
            outage = newest - self._held_since
            for s in self._sources.values():
                if s.rate_checked and s.last_fresh_s is not None and s.last_fresh_s <= self._held_since:
                    s.last_fresh_s += outage
            self._held_since = None
        if self._all_silent:
            if t_s - newest >= silence_s - 1e-9:
                return []                           # still silent: its fault is raised, the sensors time out
            self._all_silent = False
        if self._held_since is None and t_s - newest >= silence_s - 1e-9:
            self._held_since = newest
        if self._held_since is not None and t_s - self._held_since > self.config.common_timeout_s:
            self._held_since, self._all_silent = None, True
            return [Fault("HB_ALL_SILENT", "heartbeat", "sensors", t_s,
                          f"no sensor heard for {t_s - newest:.3f} s (a common outage longer than FD_CM_TOUT "
                          f"{self.config.common_timeout_s:.3f} s: their bus or supply)")]
        return []

    def _check_latency(self, name: str, s: _Source, t_s: float, age_s: float) -> None:
        if age_s <= self.config.latency_s + 1e-9:
            s.late = False
        elif not s.late:
            s.late = True
            s.late_fault = Fault("HB_LATENCY", "heartbeat", name, t_s,
                                 f"{name} sample {age_s:.3f} s old on arrival (FD_SNS_LAT {self.config.latency_s:.3f} s)")

    def _check_rate(self, name: str, s: _Source, t_s: float) -> Fault | None:
        """HB_RATE_LOW once the source's fresh beats over the last window fall below the minimum."""
        window = self.config.rate_window_s
        self._trim(s, t_s)
        due = window / s.period_s
        if due < self.config.rate_min_frames:
            return None
        if t_s - s.counting_since_s < window:
            return None                   # not a whole window of history yet
        heard, needed = len(s.beats), self.config.rate_min_frac * due
        if heard >= needed:
            s.rate_low = False
            return None
        if s.rate_low:
            return None
        s.rate_low = True
        return Fault("HB_RATE_LOW", "heartbeat", name, t_s,
                     f"{name} heard {heard} times in the last {window:.2f} s, {due:.0f} due "
                     f"(at least {needed:.0f}: FD_RATE_MIN {self.config.rate_min_frac:g})")

    def _trim(self, s: _Source, t_s: float) -> None:
        """Drop the beats older than the rate window (kept bounded for every sensor, checked or not)."""
        horizon = t_s - self.config.rate_window_s
        while s.beats and s.beats[0] <= horizon:
            s.beats.popleft()

    @staticmethod
    def _fault(name: str, s: _Source, t_s: float, reason: str) -> Fault:
        s.in_outage = True
        return Fault("HB_TIMEOUT", "heartbeat", name, t_s, reason)

    def in_outage(self, source: str) -> bool:
        return self._sources[source].in_outage

    def last_fresh_s(self, source: str) -> float | None:
        return self._sources[source].last_fresh_s

    def repeats(self, source: str) -> int:
        """Frames from ``source`` rejected as repeats (unchanged counter)."""
        return self._sources[source].repeats
