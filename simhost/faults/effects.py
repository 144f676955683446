"""Fault effects: one class per thing a fault does, as PX4 has one class per check.

An effect object is built by the injector for one :class:`~simhost.faults.spec.FaultSpec` of
one vehicle (``Effect(spec, unit, context, index)``) and keeps that fault's state (a frozen
frame, a frame count, a burst pattern) per instance. It acts from ``spec.t_start_s`` until
``spec.t_end_s`` (or for good), on the instances it names (0 = every instance), unless an
``ok`` (:class:`Clear`) registered on the same unit clears it first. Five kinds, by base
class, for the five places a fault can act:

- :class:`FrameEffect` — on the sensor frames of its unit, between the sensor models and
  the flight software (``on_frame``). The frame passes the active effects in ``order``
  (values first: stuck 10, garbage 20, wrong 30; then delivery: off 40, intermittent 50,
  slow 60, delayed 70), ties by start time then listing; one that drops the frame ends
  its passage.
- :class:`PlantEffect` — on the simulated hardware (``due``: a :class:`PlantFault`, once).
- :class:`MotorEffect` — on the plant's motors while active (``on_motor``: the
  :class:`MotorHealth` of each motor it names, recomputed each tick by the injector, so a
  duration or an ``ok`` ends it).
- :class:`TaskEffect` — on a flight-software rate group (hang and resume, merged per group).
- :class:`ClearEffect` — ends earlier faults of its unit (``clears``, ``ends``).

Each effect's class attributes are what the registry (:mod:`simhost.faults.registry`) and
the spec checks read: ``type`` (the fault type it serves), ``magnitude_unit`` (None: it
takes no magnitude), ``magnitude_meaning`` and ``magnitude_range``, and ``instant`` (None:
it takes a duration; else why it does not, e.g. it acts for good). ``serves(unit)`` says
why a unit cannot carry it. The classes are registered in :mod:`simhost.faults.catalog`.

Adding an effect (the CAN bus's are in :mod:`simhost.faults.can`) is a new class plus one registration,
and touches no other effect; the motor faults were added so::

    class MotorOff(MotorEffect):
        \"\"\"``off`` on a motor: ... \"\"\"
        type = "off"
        def on_motor(self, health): return replace(health, running=False)

    # simhost/faults/catalog.py
    CATALOG.add_unit(Unit("motor", Px4FailureUnit.SYSTEM_MOTOR, instances=MotorInstances(4),
                          plants=("rigid_body",), part="motors"))   # a new unit only
    CATALOG.register(MotorOff, "motor")

The CLI (``motor:off:2@20``), the scenario table, INJECT_FAILURE (unit 101, type 1) and
their refusal messages then know it with no other change.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, ClassVar, Iterable, Literal, Protocol, Union

import numpy as np

from fsw.interface import BaroSample, BatterySample, EscSample, GpsFix, ImuSample, MagSample
from simhost.rng import stream

if TYPE_CHECKING:
    from simhost.faults.registry import Unit
    from simhost.faults.spec import FaultSpec

Frame = Union[ImuSample, GpsFix, BaroSample, BatterySample, MagSample, EscSample]
Vec3 = tuple[float, float, float]

# Garbage ranges: what the devices could physically emit.
ACCEL_FULL_SCALE_MPS2 = 16.0 * 9.80665
GYRO_FULL_SCALE_RPS = math.radians(2000.0)
GPS_GARBAGE_POS_M = 1.0e4
GPS_GARBAGE_VEL_MPS = 100.0
GPS_MAX_SATELLITES = 32
BARO_GARBAGE_ALT_M = (-1000.0, 10000.0)
MAG_FULL_SCALE_GAUSS = 4.0      # a LIS3MDL-class magnetometer's ±4 gauss range (simhost.sensors.mag)


@dataclass(frozen=True, slots=True)
class InjectorConfig:
    """Fixed sizes of the delivery faults."""

    slow_divisor: int = 5          # slow: deliver 1 frame in this many
    delay_s: float = 0.5           # delayed: hold-back (s)
    burst_min_s: float = 0.2       # intermittent: shortest drop or pass burst (s)
    burst_max_s: float = 1.0       # intermittent: longest drop or pass burst (s)


@dataclass(slots=True)
class EffectContext:
    """What one vehicle's effects share: the run seed, the vehicle id, the sizes and the random
    streams (``shared_stream``: one generator per purpose for the vehicle, drawn in frame order
    by every effect that asks for it; ``own_stream``: a fresh one, for a pattern of its own)."""

    seed: int
    vehicle_id: int
    config: InjectorConfig
    _shared: dict[str, np.random.Generator] = field(default_factory=dict)

    def shared_stream(self, purpose: str) -> np.random.Generator:
        if purpose not in self._shared:
            self._shared[purpose] = stream(self.seed, purpose, self.vehicle_id)
        return self._shared[purpose]

    def own_stream(self, purpose: str) -> np.random.Generator:
        return stream(self.seed, purpose, self.vehicle_id)


@dataclass(frozen=True, slots=True)
class MagnitudeRange:
    """The values a magnitude may take beyond being finite; ``text`` names them, e.g. ``(0, 1]``."""

    low: float = -math.inf
    high: float = math.inf
    text: str = ""

    def contains(self, value: float) -> bool:
        return self.low < value <= self.high


ANY_FINITE = MagnitudeRange()


@dataclass(frozen=True, slots=True)
class PlantFault:
    """A plant-side action: remove ``capacity_loss_fraction`` of the remaining capacity of
    battery ``instance`` (0 = every pack) at t_s (s)."""

    t_s: float
    spec: FaultSpec
    instance: int
    capacity_loss_fraction: float

    def act_on(self, target: FaultTarget) -> None:
        target.lose_battery_capacity(self.instance, self.capacity_loss_fraction)


@dataclass(frozen=True, slots=True)
class TaskFault:
    """A rate group (``rate_hz``) to hang or resume at t_s (s). Overlapping hangs of one rate
    group merge: it resumes when the last of them ends."""

    t_s: float
    spec: FaultSpec
    rate_hz: int
    action: Literal["hang", "resume"]

    def act_on(self, target: FaultTarget) -> None:
        target.hang_rate_group(self.rate_hz, self.action == "hang")


class FaultTarget(Protocol):
    """What the plant, motor and task effects act on (:meth:`FaultInjector.apply`): one vehicle's
    hardware and flight software. A new kind of action adds its method here."""

    def lose_battery_capacity(self, instance: int, fraction: float) -> None:
        """Remove ``fraction`` of the remaining capacity of pack ``instance`` (0 = every pack)."""

    def set_motor_health(self, health: tuple[MotorHealth, ...]) -> None:
        """Fly the motors as ``health`` says (one per motor, PX4 order); called each tick while the
        vehicle has a motor fault, healthy again once it ends."""

    def hang_rate_group(self, rate_hz: int, hung: bool) -> None:
        """Hang (True) or resume (False) the flight software's ``rate_hz`` rate group."""


@dataclass(slots=True)
class InFlight:
    """A sensor frame on its way through the frame effects: ``frame`` as it stands, the stream's
    previous raw frame (``last_raw``, None before the first) and the hold-back asked (s)."""

    frame: Frame
    last_raw: Frame | None
    delay_s: float = 0.0


# -- the four kinds ---------------------------------------------------------------------------------


class Effect:
    """One fault of one vehicle; see the module docstring. Subclasses set the class attributes."""

    type: ClassVar[str]
    magnitude_unit: ClassVar[str | None] = None
    magnitude_meaning: ClassVar[str] = ""
    magnitude_range: ClassVar[MagnitudeRange] = ANY_FINITE
    instant: ClassVar[str | None] = None
    # How the fault shows to the flight software's detectors (simhost.faults.expectations turns it, with
    # the unit and the detectors' parameters, into the detector, fault ids and latency bound expected).
    shows_as: ClassVar[str] = "unseen"

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        """``index``: the spec's place in its vehicle's list; with the start it orders effects."""
        self.spec, self.unit, self.context = spec, unit, context
        self.key: tuple[float, int] = (spec.t_start_s, index)

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        """Why ``unit`` cannot carry this effect, or None if it can (checked at registration)."""
        return None

    @property
    def lasting(self) -> bool:
        """An effect without a duration acts at its start, for good: it has no end to log."""
        return self.instant is not None

    def names(self, instance: int) -> bool:
        """Whether the spec names ``instance`` (its own, or 0 = every instance)."""
        return self.spec.instance in (0, instance)

    def in_window(self, t_s: float) -> bool:
        """Whether ``t_s`` (s) is in [t_start, t_start + duration), clearing aside."""
        end_s = self.spec.t_end_s
        return self.spec.t_start_s <= t_s and (end_s is None or t_s < end_s)


class FrameEffect(Effect):
    """Acts on each frame of its unit's stream while active; ``order`` places it in the passage."""

    order: ClassVar[int]

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.frame_kind is not None else f"{unit.name} produces no sensor frames"

    def on_frame(self, flight: InFlight) -> bool:
        """Act on the frame in flight; False drops it (no later effect sees it)."""
        raise NotImplementedError


class PlantEffect(Effect):
    """Acts on the simulated hardware: ``due`` returns the action once its time has come."""

    def due(self, t_s: float) -> PlantFault | None:
        raise NotImplementedError


@dataclass(frozen=True, slots=True)
class MotorHealth:
    """One motor as the plant flies it (:meth:`RigidBodyPlant.set_motor_health`): ``running``
    (False: no drive, its rotor spins down with the motor lag) and ``thrust_fraction`` (of its
    healthy thrust at the speed it turns, in [0, 1])."""

    running: bool = True
    thrust_fraction: float = 1.0


HEALTHY_MOTOR = MotorHealth()


class MotorEffect(Effect):
    """Acts on the plant's motors while active: each tick the injector passes every motor it
    names (its instance, 0 = all) through ``on_motor``, in start order, from :data:`HEALTHY_MOTOR`."""

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.part == "motors" else f"{unit.name} is not a motor"

    def on_motor(self, health: MotorHealth) -> MotorHealth:
        raise NotImplementedError


class TaskEffect(Effect):
    """Acts on a flight-software rate group (its instance is the rate in Hz)."""


class ClearEffect(Effect):
    """Ends earlier faults of its unit."""

    def clears(self, effect: Effect, instance: int, t_s: float) -> bool:
        """Whether this clear has ended ``effect`` on ``instance`` by ``t_s``."""
        raise NotImplementedError

    def ends(self, effect: Effect) -> float | None:
        """When this clear ends ``effect`` on every instance it names (s), or None."""
        raise NotImplementedError


class _ImuFieldEffect(FrameEffect):
    """A frame effect on one field of the shared IMU frame (``unit.frame_field``)."""

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        if unit.frame_kind != "imu" or unit.frame_field is None:
            return f"{unit.name} is not a field of the IMU frame"
        return None


# -- value effects ----------------------------------------------------------------------------------


class Stuck(FrameEffect):
    """``stuck``: the sensor repeats its last good frame, values AND counter (the counter, which
    normally rises by one a frame, shows the repeat); ``t_s`` keeps advancing so no consumer
    sees time go back. On a unit with its own field of a shared frame (IMU accel, gyro) only
    that field and the counter freeze."""

    type = "stuck"
    shows_as = "repeat"
    order = 10

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._frozen: dict[int, Frame] = {}        # instance -> the frame it repeats

    def on_frame(self, flight: InFlight) -> bool:
        frame = flight.frame
        if frame.instance not in self._frozen:
            self._frozen[frame.instance] = flight.last_raw if flight.last_raw is not None else frame
        frozen = self._frozen[frame.instance]
        name = self.unit.frame_field
        if name is not None:
            flight.frame = replace(frame, counter=frozen.counter, **{name: getattr(frozen, name)})
        else:
            flight.frame = replace(frozen, t_s=frame.t_s)
        return True


def _uniform3(rng: np.random.Generator, half_range: float) -> Vec3:
    x, y, z = rng.uniform(-half_range, half_range, 3)
    return float(x), float(y), float(z)


GARBAGE_STREAM = "fault-garbage"     # one stream per vehicle, drawn by every garbage effect in frame order


class _ImuFieldGarbage(_ImuFieldEffect):
    type = "garbage"
    shows_as = "gross"
    order = 20
    full_scale: ClassVar[float]

    def on_frame(self, flight: InFlight) -> bool:
        rng = self.context.shared_stream(GARBAGE_STREAM)
        flight.frame = replace(flight.frame, **{self.unit.frame_field: _uniform3(rng, self.full_scale)})
        return True


class AccelGarbage(_ImuFieldGarbage):
    """``garbage`` on the accelerometer: each axis uniform over the full scale ±16 g (m/s²)."""

    full_scale = ACCEL_FULL_SCALE_MPS2


class GyroGarbage(_ImuFieldGarbage):
    """``garbage`` on the gyro: each axis uniform over the full scale ±2000 °/s (in rad/s)."""

    full_scale = GYRO_FULL_SCALE_RPS


class GpsGarbage(FrameEffect):
    """``garbage`` on a GPS fix: position uniform ±10 km per axis (m), velocity ±100 m/s, fix type
    0..3, satellites 0..32, accuracies h/v 0..100 m and speed 0..20 m/s; the counter stays live."""

    type = "garbage"
    shows_as = "gross"
    order = 20

    def on_frame(self, flight: InFlight) -> bool:
        rng = self.context.shared_stream(GARBAGE_STREAM)
        flight.frame = replace(flight.frame, pos_m=_uniform3(rng, GPS_GARBAGE_POS_M),
                               vel_mps=_uniform3(rng, GPS_GARBAGE_VEL_MPS),
                               fix_type=int(rng.integers(0, 4)), satellites=int(rng.integers(0, GPS_MAX_SATELLITES + 1)),
                               h_acc_m=float(rng.uniform(0.0, 100.0)), v_acc_m=float(rng.uniform(0.0, 100.0)),
                               s_acc_mps=float(rng.uniform(0.0, 20.0)))
        return True


class BaroGarbage(FrameEffect):
    """``garbage`` on the barometer: altitude uniform in [-1000, 10000] m; the counter stays live."""

    type = "garbage"
    shows_as = "gross"
    order = 20

    def on_frame(self, flight: InFlight) -> bool:
        rng = self.context.shared_stream(GARBAGE_STREAM)
        flight.frame = replace(flight.frame, alt_m=float(rng.uniform(*BARO_GARBAGE_ALT_M)))
        return True


class MagGarbage(FrameEffect):
    """``garbage`` on the magnetometer: each body axis uniform over the full scale ±4 gauss; the
    counter stays live."""

    type = "garbage"
    shows_as = "gross"
    order = 20

    def on_frame(self, flight: InFlight) -> bool:
        rng = self.context.shared_stream(GARBAGE_STREAM)
        flight.frame = replace(flight.frame, field_gauss=_uniform3(rng, MAG_FULL_SCALE_GAUSS))
        return True


class _ImuFieldBias(_ImuFieldEffect):
    type = "wrong"
    shows_as = "bias"
    order = 30

    def on_frame(self, flight: InFlight) -> bool:
        magnitude = float(self.spec.magnitude or 0.0)
        name = self.unit.frame_field
        flight.frame = replace(flight.frame, **{name: tuple(float(v) + magnitude for v in getattr(flight.frame, name))})
        return True


class AccelBias(_ImuFieldBias):
    """``wrong`` on the accelerometer: a constant bias of ``magnitude`` (m/s²) on every axis."""

    magnitude_unit = "m/s^2"
    magnitude_meaning = "the bias on every axis"


class GyroBias(_ImuFieldBias):
    """``wrong`` on the gyro: a constant bias of ``magnitude`` (rad/s) on every axis."""

    magnitude_unit = "rad/s"
    magnitude_meaning = "the bias on every axis"


class MagBias(FrameEffect):
    """``wrong`` on the magnetometer: a constant offset of ``magnitude`` (gauss) on every body axis,
    as a magnetised part or a current-carrying wire near the sensor adds (hard-iron interference)."""

    type = "wrong"
    shows_as = "bias"
    order = 30
    magnitude_unit = "gauss"
    magnitude_meaning = "the offset on every axis"

    def on_frame(self, flight: InFlight) -> bool:
        magnitude = float(self.spec.magnitude or 0.0)
        flight.frame = replace(flight.frame, field_gauss=tuple(float(v) + magnitude for v in flight.frame.field_gauss))
        return True


class _Drift(FrameEffect):
    """A bias growing as ``magnitude`` × (t − t_start), t the frame's time of validity."""

    type = "wrong"
    shows_as = "bias"
    order = 30
    magnitude_unit = "m/s"

    def drift(self, frame: Frame) -> float:
        return float(self.spec.magnitude or 0.0) * max(0.0, frame.t_s - self.spec.t_start_s)


class GpsDrift(_Drift):
    """``wrong`` on a GPS: the position drifts east (+x) at ``magnitude`` m/s; velocity untouched,
    so position and velocity disagree."""

    magnitude_meaning = "the east position drift rate"

    def on_frame(self, flight: InFlight) -> bool:
        x, y, z = flight.frame.pos_m
        flight.frame = replace(flight.frame, pos_m=(x + self.drift(flight.frame), y, z))
        return True


class BaroDrift(_Drift):
    """``wrong`` on the barometer: the altitude drifts up at ``magnitude`` m/s."""

    magnitude_meaning = "the altitude drift rate"

    def on_frame(self, flight: InFlight) -> bool:
        flight.frame = replace(flight.frame, alt_m=flight.frame.alt_m + self.drift(flight.frame))
        return True


# -- delivery effects -------------------------------------------------------------------------------


class Off(FrameEffect):
    """``off``: no frames of the unit are delivered (on a shared frame, the whole IMU frame)."""

    type = "off"
    shows_as = "silence"
    order = 40

    def on_frame(self, flight: InFlight) -> bool:
        return False


class Bursts:
    """Drop/pass periods from t0 on, alternating and each uniform in [lo, hi] s, first a drop."""

    def __init__(self, t0_s: float, rng: np.random.Generator, lo_s: float, hi_s: float) -> None:
        self._edges = [t0_s]
        self._rng, self._lo_s, self._hi_s = rng, lo_s, hi_s

    def edges_until(self, t_s: float) -> tuple[float, ...]:
        """The burst edges (s) drawn up to past ``t_s``: drops are [e0, e1), [e2, e3), ..."""
        self.dropping(t_s)
        return tuple(self._edges)

    def dropping(self, t_s: float) -> bool:
        while self._edges[-1] <= t_s:
            self._edges.append(self._edges[-1] + float(self._rng.uniform(self._lo_s, self._hi_s)))
        period = bisect.bisect_right(self._edges, t_s) - 1
        return period >= 0 and period % 2 == 0


class Intermittent(FrameEffect):
    """``intermittent``: alternating drop and pass bursts from the start, each uniform in
    [burst_min_s, burst_max_s] = [0.2, 1.0] s, first a drop (≈ 50 % of frames dropped); the
    pattern is seeded per spec and instance (by the spec's text, so other specs change nothing)."""

    type = "intermittent"
    shows_as = "intermittent"
    order = 50

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._bursts: dict[int, Bursts] = {}

    def on_frame(self, flight: InFlight) -> bool:
        instance = flight.frame.instance
        if instance not in self._bursts:
            config = self.context.config
            purpose = f"fault-intermittent:{self.spec.describe()}:{self.unit.frame_kind}{instance}"
            self._bursts[instance] = Bursts(self.spec.t_start_s, self.context.own_stream(purpose),
                                             config.burst_min_s, config.burst_max_s)
        return not self._bursts[instance].dropping(flight.frame.t_s)


class Slow(FrameEffect):
    """``slow``: one frame in ``slow_divisor`` (5) reaching it is delivered, the first included."""

    type = "slow"
    shows_as = "slow"
    order = 60

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._seen: dict[int, int] = {}            # instance -> frames seen while active

    def on_frame(self, flight: InFlight) -> bool:
        instance = flight.frame.instance
        seen = self._seen.get(instance, 0)
        self._seen[instance] = seen + 1
        return seen % self.context.config.slow_divisor == 0


class Delayed(FrameEffect):
    """``delayed``: frames are held back ``delay_s`` (0.5 s) past their time of validity. A stream
    never reorders: once the delay ends, newer frames queue behind the held ones."""

    type = "delayed"
    shows_as = "delayed"
    order = 70

    def on_frame(self, flight: InFlight) -> bool:
        flight.delay_s = max(flight.delay_s, self.context.config.delay_s)
        return True


# -- clearing, plant, task --------------------------------------------------------------------------


class Clear(ClearEffect):
    """``ok``: from its time on, clears every earlier fault (earlier start, or the same start
    listed before) of its unit on the instances it names; later faults are untouched."""

    type = "ok"
    shows_as = "clear"
    instant = "clears faults at an instant"

    def _covers(self, effect: Effect, instance: int) -> bool:
        return effect.spec.unit == self.spec.unit and self.key > effect.key and self.spec.instance in (0, instance)

    def clears(self, effect: Effect, instance: int, t_s: float) -> bool:
        return self._covers(effect, instance) and self.spec.t_start_s <= t_s

    def ends(self, effect: Effect) -> float | None:
        return self.spec.t_start_s if self._covers(effect, effect.spec.instance) else None


class CellFailure(PlantEffect):
    """``wrong`` on the battery: a cell failure at the start removes ``magnitude`` (a fraction in
    (0, 1]) of the capacity that remains, of pack ``instance`` (0 = every pack), for good."""

    type = "wrong"
    shows_as = "capacity"
    magnitude_unit = "fraction"
    magnitude_meaning = "the fraction of capacity lost"
    magnitude_range = MagnitudeRange(0.0, 1.0, "(0, 1]")
    instant = "loses capacity for good"

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._done = False

    def due(self, t_s: float) -> PlantFault | None:
        if self._done or self.spec.t_start_s > t_s:
            return None
        self._done = True
        return PlantFault(self.spec.t_start_s, self.spec, self.spec.instance, float(self.spec.magnitude or 0.0))


class RateGroupHang(TaskEffect):
    """``hang``: the flight software's rate group of ``instance`` Hz stops running its members
    from the start until the end (or for good); the harness applies it through
    ``FlightSoftware.hang_rate_group``. Overlapping hangs of one group merge (:meth:`changes`)."""

    type = "hang"
    shows_as = "hang"

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.frame_kind is None else f"{unit.name} is a sensor, not a rate group"

    @staticmethod
    def changes(hangs: Iterable[RateGroupHang], hung: bool, after_s: float, t_s: float) -> tuple[list[TaskFault], bool]:
        """The hangs and resumes of one rate group whose edges fall in (after_s, t_s], given
        whether it was ``hung`` before; returns them and whether it is hung after."""
        hangs = list(hangs)
        edges = {h.spec.t_start_s for h in hangs} | {e for h in hangs if (e := h.spec.t_end_s) is not None}
        out: list[TaskFault] = []
        for when_s in sorted(e for e in edges if after_s < e <= t_s):
            holding = [h for h in hangs if h.in_window(when_s)]
            if bool(holding) != hung:
                hung = bool(holding)
                if holding:
                    out.append(TaskFault(when_s, holding[0].spec, holding[0].spec.instance, "hang"))
                else:
                    ended = [h for h in hangs if h.spec.t_end_s == when_s]
                    out.append(TaskFault(when_s, ended[-1].spec, ended[-1].spec.instance, "resume"))
        return out, hung



class MotorOff(MotorEffect):
    """``off`` on a motor: a dead ESC or motor. From the start (until the end, or for good) it is
    not driven, whatever it is commanded: its rotor spins down from its speed with the motor lag
    (τ_m, QuadParams.tau_motor_s) and gives thrust k_f·Ω² as it slows, not an instant stop."""

    type = "off"
    shows_as = "motor_stop"

    def on_motor(self, health: MotorHealth) -> MotorHealth:
        return replace(health, running=False)


class MotorThrustLoss(MotorEffect):
    """``wrong`` on a motor: a damaged (chipped) prop. It gives ``magnitude`` (a fraction in (0, 1])
    of its healthy thrust at the same command: the prop's thrust and drag-torque coefficients are
    scaled, not the rotor speed (the ESC holds its rpm set-point, so rpm telemetry shows nothing;
    a speed scaled by √f would instead be a motor that cannot reach its speed). Two at once
    multiply."""

    type = "wrong"
    shows_as = "thrust_loss"
    magnitude_unit = "fraction"
    magnitude_meaning = "the fraction of its thrust the motor still gives"
    magnitude_range = MagnitudeRange(0.0, 1.0, "(0, 1]")

    def on_motor(self, health: MotorHealth) -> MotorHealth:
        return replace(health, thrust_fraction=health.thrust_fraction * float(self.spec.magnitude or 0.0))


class BatterySag(FrameEffect):
    """``sag`` on the battery: the pack's terminal voltage reads ``magnitude`` V low (a weak or damaged
    cell whose internal resistance has grown sags under load); current and the fuel gauge's coulomb
    count are untouched, so only a monitor that reads the voltage (fsw.power's load-compensated cell
    voltage) sees the charge it implies fall."""

    type = "sag"
    shows_as = "sag"
    order = 30
    magnitude_unit = "V"
    magnitude_meaning = "the drop of the pack's terminal voltage"
    magnitude_range = MagnitudeRange(0.0, 100.0, "(0, 100]")

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.frame_kind == "battery" else f"{unit.name} is not a battery"

    def on_frame(self, flight: InFlight) -> bool:
        flight.frame = replace(flight.frame, voltage_v=flight.frame.voltage_v - float(self.spec.magnitude or 0.0))
        return True


# -- links: the ground-station link and the swarm's radio ---------------------------------------------


class LinkEffect(Effect):
    """Acts on one of the vehicle's links (``unit.part`` names it: "gcs link", "radio") while active:
    ``carries(t_s)`` False drops everything the link would carry at t_s, both ways."""

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.frame_kind is None and unit.part.endswith("link") else f"{unit.name} is not a link"

    def carries(self, t_s: float) -> bool:
        raise NotImplementedError


class LinkOff(LinkEffect):
    """``off`` on a link: nothing crosses it from the start until the end (or for good). On ``gcs``
    (PX4's MAVLINK_SIGNAL): no ground-station heartbeat or command reaches the vehicle. On ``radio``:
    the vehicle neither transmits to nor hears its swarm neighbours."""

    type = "off"
    shows_as = "link_loss"

    def carries(self, t_s: float) -> bool:
        return False


class LinkIntermittent(LinkEffect):
    """``intermittent`` on a link: the drop and pass bursts of :class:`Intermittent` (uniform in
    [burst_min_s, burst_max_s], first a drop), seeded per spec."""

    type = "intermittent"
    shows_as = "link_bursts"

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        config = context.config
        self.bursts = Bursts(spec.t_start_s, context.own_stream(f"fault-intermittent:{spec.describe()}"),
                              config.burst_min_s, config.burst_max_s)

    def carries(self, t_s: float) -> bool:
        return not self.bursts.dropping(t_s)


# -- the air: wind gusts and turbulence, per vehicle ------------------------------------------------


class WindEffect(Effect):
    """Adds to the wind (ENU m/s) the plant flies one vehicle through while active: ``on_wind(t_s)``
    is the extra wind at plant time t_s; the scenario's own wind is kept underneath."""

    @classmethod
    def serves(cls, unit: Unit) -> str | None:
        return None if unit.part == "air" else f"{unit.name} is not the air"

    def on_wind(self, t_s: float) -> Vec3:
        raise NotImplementedError


class WindGust(WindEffect):
    """``gust``: a step of ``magnitude`` m/s of wind from the west (toward +x, east) from the start
    until the end (or for good): a front or a gust the vehicle must hold its track through."""

    type = "gust"
    shows_as = "weather"
    magnitude_unit = "m/s"
    magnitude_meaning = "the gust's speed toward +x (east)"
    magnitude_range = MagnitudeRange(0.0, 50.0, "(0, 50]")

    def on_wind(self, t_s: float) -> Vec3:
        return (float(self.spec.magnitude or 0.0), 0.0, 0.0)


class Turbulence(WindEffect):
    """``turbulence``: a step in turbulence: from the start, a first-order Gauss–Markov wind of σ =
    ``magnitude`` m/s per axis and correlation time ``TURBULENCE_TAU_S`` (1 s) is added, drawn from a
    stream of its own (seeded per spec, so nothing else's draws move), one draw per plant step."""

    type = "turbulence"
    shows_as = "weather"
    magnitude_unit = "m/s"
    magnitude_meaning = "the added turbulence's σ per axis"
    magnitude_range = MagnitudeRange(0.0, 20.0, "(0, 20]")
    TURBULENCE_TAU_S: ClassVar[float] = 1.0

    def __init__(self, spec: FaultSpec, unit: Unit, context: EffectContext, index: int) -> None:
        super().__init__(spec, unit, context, index)
        self._rng = context.own_stream(f"fault-turbulence:{spec.describe()}")
        self._state = np.zeros(3)
        self._last_s: float | None = None

    def on_wind(self, t_s: float) -> Vec3:
        sigma = float(self.spec.magnitude or 0.0)
        if self._last_s is None:
            self._state = sigma * self._rng.standard_normal(3)       # stationary from its first step
        elif t_s > self._last_s:
            phi = math.exp(-(t_s - self._last_s) / self.TURBULENCE_TAU_S)
            self._state = phi * self._state + sigma * math.sqrt(1.0 - phi * phi) * self._rng.standard_normal(3)
        self._last_s = t_s
        x, y, z = self._state
        return float(x), float(y), float(z)
