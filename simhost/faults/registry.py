"""The fault registry: which units can fail, and which effect class serves each (unit, type).

Following PX4's one class per check, every fault effect is one class (see
:mod:`simhost.faults.effects`), registered against the units it serves. Everything that
asks "is this fault possible, and what does it take?" reads this registry:

- the spec checks (:mod:`simhost.faults.spec`): the units and types that exist, the types
  each unit supports (the CLI's and the scenario table's refusal messages), whether a type
  takes a duration or a magnitude, its default magnitude, its unit and range, and which
  instances a unit has;
- PX4's MAV_CMD_INJECT_FAILURE numbering (:func:`simhost.faults.spec.from_px4`): a unit's
  FAILURE_UNIT id; the UNSUPPORTED reasons come from the same checks;
- the injector (:mod:`simhost.faults.injectors`): the class to build for each spec.

The populated registry is :data:`simhost.faults.catalog.CATALOG`.

Interface: :class:`Unit` (name, PX4 unit id, the frames it acts on, its instances, the plants
that have it and ``plant_refusal``), :class:`SensorInstances`, :class:`RateGroupInstances` and
:class:`MotorInstances`, :class:`CanDirections` (what ``instance`` means for a unit), :class:`Registration` (unit,
type, effect class, default magnitude) and :class:`FaultRegistry` (``add_unit``, ``register``, lookups).
"""
from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Mapping, Protocol

if TYPE_CHECKING:
    from simhost.faults.effects import Effect


class InstanceRule(Protocol):
    """What ``instance`` means for a unit: its default and the refusal of a bad one."""

    default: int | None          # the instance a spec without one gets; None = it must be given

    def refusal(self, unit: str, type_: str, instance: object) -> str | None:
        """Why ``instance`` is refused (the text the CLI prints), or None if it is accepted."""


def _integer(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class SensorInstances:
    """1-based device instances; 0 (the default) is every instance, as in PX4."""

    default: int | None = 0

    def refusal(self, unit: str, type_: str, instance: object) -> str | None:
        if not _integer(instance) or instance < 0:  # type: ignore[operator]
            return f"instance must be an integer >= 0 (0 = all instances), got {instance!r}"
        return None


@dataclass(frozen=True, slots=True)
class RateGroupInstances:
    """The instance is a rate group's rate in Hz (one of ``rates_hz``), and must be given."""

    rates_hz: tuple[int, ...]
    default: int | None = None

    def refusal(self, unit: str, type_: str, instance: object) -> str | None:
        rates = ", ".join(str(r) for r in self.rates_hz)
        if instance is None:
            return (f"{unit}:{type_} needs the rate group's rate in Hz as instance "
                    f"({unit}:{type_}:RATE@T, RATE one of {rates})")
        reason = SensorInstances().refusal(unit, type_, instance)
        if reason is not None:
            return reason
        if instance not in self.rates_hz:
            return f"{unit} rate {instance} Hz is not a rate group: expected one of {rates}"
        return None


@dataclass(frozen=True, slots=True)
class MotorInstances:
    """A motor's 1-based place in the airframe's order (PX4 quad X: 1 front right, 2 rear left,
    3 front left, 4 rear right); 0 (the default) is every motor, as in PX4."""

    count: int
    default: int | None = 0

    def refusal(self, unit: str, type_: str, instance: object) -> str | None:
        reason = SensorInstances().refusal(unit, type_, instance)
        if reason is not None:
            return reason
        if instance > self.count:   # type: ignore[operator]
            return (f"{unit} instance {instance} is not a motor: expected 0 (all) or 1..{self.count} "
                    "(quad X: 1 front right, 2 rear left, 3 front left, 4 rear right)")
        return None


@dataclass(frozen=True, slots=True)
class CanDirections:
    """A CAN bus fault's instance is the direction it acts on: 0 both (the default), 1 simulator -> flight
    computer (the sensor frames), 2 flight computer -> simulator (the actuator command); the types in
    ``whole_bus`` (a babbling node, which holds the bus for everyone) take 0 only."""

    whole_bus: tuple[str, ...] = ("babble",)
    default: int | None = 0

    def refusal(self, unit: str, type_: str, instance: object) -> str | None:
        if not _integer(instance) or instance not in (0, 1, 2):
            return (f"{unit} instance {instance!r} is not a direction: expected 0 (both), 1 (simulator -> "
                    "flight computer: sensor frames) or 2 (flight computer -> simulator: actuator command)")
        if type_ in self.whole_bus and instance != 0:
            return f"{unit}:{type_} holds the whole bus, both directions: its instance is 0, not {instance}"
        return None


@dataclass(frozen=True, slots=True)
class Unit:
    """Something that can fail.

    ``px4_unit``: its MAVLink FAILURE_UNIT id (None: PX4 has none, e.g. a rate group).
    ``frame_kind``: the :class:`~fsw.interface.SensorFrames` field whose frames it produces
    (None: it is not on the sensor path). ``frame_field``: for a unit that shares its frame
    with another (accel and gyro share the IMU frame), the field that is its own.
    ``plants``: the scenario plants (``[vehicle] plant``) that have this part, None: every plant;
    ``part``: what the others lack, for the refusal (:meth:`plant_refusal`).
    """

    name: str
    px4_unit: int | None = None
    frame_kind: str | None = None
    frame_field: str | None = None
    instances: InstanceRule = SensorInstances()
    plants: tuple[str, ...] | None = None
    part: str = ""

    def plant_refusal(self, plant: str) -> str | None:
        """Why a fault of this unit cannot fly on ``plant`` (a scenario plant's name), or None."""
        if self.plants is None or plant in self.plants:
            return None
        needs = " or ".join(f'plant = "{p}"' for p in self.plants)
        return f"the {plant} plant has no {self.part or self.name} ({self.name} faults need {needs})"


@dataclass(frozen=True, slots=True)
class Registration:
    """``effect`` serves ``unit:type``; ``default_magnitude`` (in the effect's magnitude unit)
    is what a spec of an effect that takes a magnitude gets when it names none."""

    unit: str
    type: str
    effect: type[Effect]
    default_magnitude: float | None = None


class FaultRegistry:
    """Units and the effect classes registered against them, in registration order."""

    def __init__(self, px4_type_ids: Mapping[str, int]) -> None:
        """``px4_type_ids``: PX4's FAILURE_TYPE id of each type name that has one (``off`` 1, ...),
        which orders :attr:`types` as PX4 numbers them, our own types after."""
        self._px4_type_ids = dict(px4_type_ids)
        self._units: dict[str, Unit] = {}
        self._registrations: dict[tuple[str, str], Registration] = {}

    def add_unit(self, unit: Unit) -> Unit:
        if unit.name in self._units:
            raise ValueError(f"unit {unit.name!r} is registered twice")
        self._units[unit.name] = unit
        return unit

    def register(self, effect: type[Effect], *units: str, magnitude: float | None = None) -> None:
        """Register ``effect`` (its ``type`` class attribute names the type) for each of ``units``.

        ``magnitude``: the default magnitude, required for an effect that takes one
        (``effect.magnitude_unit`` set) and refused for one that does not."""
        takes = effect.magnitude_unit is not None
        if takes != (magnitude is not None):
            raise ValueError(f"{effect.__name__}: a default magnitude is {'required' if takes else 'refused'}")
        if takes and not effect.magnitude_range.contains(magnitude):
            raise ValueError(f"{effect.__name__}: default magnitude {magnitude!r} is out of range")
        for name in units:
            if name not in self._units:
                raise ValueError(f"{effect.__name__}: unknown unit {name!r}: add_unit it first")
            refusal = effect.serves(self._units[name])
            if refusal is not None:
                raise ValueError(f"{effect.__name__} cannot serve {name}: {refusal}")
            key = (name, effect.type)
            if key in self._registrations:
                raise ValueError(f"{name}:{effect.type} is served twice "
                                 f"({self._registrations[key].effect.__name__}, {effect.__name__})")
            self._registrations[key] = Registration(name, effect.type, effect, magnitude)

    # -- lookups ---------------------------------------------------------------------------------

    @property
    def units(self) -> tuple[str, ...]:
        """Every unit's name, in the order they were added."""
        return tuple(self._units)

    @property
    def types(self) -> tuple[str, ...]:
        """Every registered type: PX4's in its FAILURE_TYPE order, then ours in registration order."""
        seen = list(dict.fromkeys(t for _, t in self._registrations))
        return tuple(sorted(seen, key=lambda t: (self._px4_type_ids.get(t, len(self._px4_type_ids)),
                                                 seen.index(t))))

    def unit(self, name: str) -> Unit:
        return self._units[name]

    def has_unit(self, name: object) -> bool:
        return isinstance(name, str) and name in self._units

    def lookup(self, unit: str, type_: str) -> Registration | None:
        """The registration serving ``unit:type``, or None if the unit does not support it."""
        return self._registrations.get((unit, type_))

    def supported(self) -> Mapping[str, tuple[str, ...]]:
        """Each unit's types, in registration order."""
        table: dict[str, list[str]] = {name: [] for name in self._units}
        for unit, type_ in self._registrations:
            table[unit].append(type_)
        return MappingProxyType({unit: tuple(types) for unit, types in table.items()})

    def registrations(self) -> tuple[Registration, ...]:
        return tuple(self._registrations.values())

    def magnitude_types(self) -> tuple[str, ...]:
        """The types whose effects take a magnitude."""
        return tuple(dict.fromkeys(r.type for r in self._registrations.values()
                                   if r.effect.magnitude_unit is not None))

    def px4_unit(self, px4_unit_id: int) -> Unit | None:
        """The unit simulated for PX4's FAILURE_UNIT id, or None."""
        return next((u for u in self._units.values() if u.px4_unit == px4_unit_id), None)

    def px4_type_id(self, type_: str) -> int | None:
        return self._px4_type_ids.get(type_)
