"""Fault injection: specifications, the registry of effects, and the per-vehicle injector.

Faults act in simhost on the sensors, the bus and the plant, never inside fsw's memory;
the one exception, ``task:hang``, is described here and applied by the harness to an fsw
rate group.

Rooms:

- :mod:`simhost.faults.effects`: one class per fault effect (:class:`Off`, :class:`Stuck`,
  the garbage, bias and drift classes (the magnetometer's :class:`MagGarbage`, :class:`MagBias`),
  :class:`Slow`, :class:`Delayed`, :class:`Intermittent`, :class:`Clear`, :class:`CellFailure`,
  :class:`RateGroupHang`, the motors' :class:`MotorOff` and :class:`MotorThrustLoss`),
  each stating what it does to what, in what units; :mod:`simhost.faults.can`: the CAN bus's
  (:class:`CanBusOff`, :class:`CanDrop`, :class:`CanCorrupt`, :class:`CanDelay`, :class:`CanBabble`),
  applied by the lockstep through ``FaultInjector.can_frames``.
- :mod:`simhost.faults.registry` and :mod:`simhost.faults.catalog`: the units that can fail
  and :data:`CATALOG`, which registers each effect class against the units it serves.
  Everything below reads it.
- :mod:`simhost.faults.spec`: :class:`FaultSpec` (vehicle, unit, type, instance,
  t_start_s [s], duration_s [s] | None, magnitude | None) from :func:`parse_fault`
  (CLI ``[vN/]UNIT:TYPE[:INSTANCE]@T[+D]``), :func:`from_table` (a scenario
  ``[[faults]]`` entry) or :func:`from_px4` (MAV_CMD_INJECT_FAILURE ids); the
  :data:`SUPPORTED` (unit, type) table; errors :class:`FaultSpecError` and
  :class:`FaultTableError` (also a ScenarioError); :class:`Px4Unsupported`.
- :mod:`simhost.faults.injectors`: :class:`FaultInjector` with ``filter(t_s, frames)``,
  ``plant_faults(t_s)``, ``motor_health(t_s)``, ``task_faults(t_s)`` (or ``apply(t_s, frames, target)`` on a
  :class:`FaultTarget`), ``log`` and ``injected``.
"""
from simhost.faults.can import CanBabble, CanBusOff, CanCorrupt, CanDelay, CanDrop, CanEffect
from simhost.faults.catalog import CATALOG
from simhost.faults.effects import (
    AccelBias,
    AccelGarbage,
    BaroDrift,
    BaroGarbage,
    CellFailure,
    Clear,
    ClearEffect,
    Delayed,
    Effect,
    EffectContext,
    FrameEffect,
    GpsDrift,
    GpsGarbage,
    GyroBias,
    GyroGarbage,
    Intermittent,
    MagBias,
    MagGarbage,
    MotorEffect,
    MotorHealth,
    MotorOff,
    MotorThrustLoss,
    Off,
    PlantEffect,
    RateGroupHang,
    Slow,
    Stuck,
    TaskEffect,
)
from simhost.faults.injectors import FaultInjector, FaultTarget, FaultTransition, InjectorConfig, PlantFault, TaskFault
from simhost.faults.registry import (FaultRegistry, MotorInstances, RateGroupInstances, Registration, SensorInstances,
                                     Unit)
from simhost.faults.spec import (
    DEFAULT_MAGNITUDE,
    SUPPORTED,
    TASK_RATES_HZ,
    TYPES,
    UNITS,
    FaultSpec,
    FaultSpecError,
    FaultTableError,
    Px4FailureType,
    Px4FailureUnit,
    Px4Unsupported,
    check_plant,
    check_vehicle,
    from_px4,
    from_table,
    parse_fault,
    to_px4,
)

__all__ = [
    "CATALOG", "DEFAULT_MAGNITUDE", "SUPPORTED", "TASK_RATES_HZ", "TYPES", "UNITS",
    "CanBabble", "CanBusOff", "CanCorrupt", "CanDelay", "CanDrop", "CanEffect",
    "AccelBias", "AccelGarbage", "BaroDrift", "BaroGarbage", "CellFailure", "Clear", "ClearEffect", "Delayed",
    "Effect", "EffectContext", "FrameEffect", "GpsDrift", "GpsGarbage", "GyroBias", "GyroGarbage", "Intermittent",
    "MagBias", "MagGarbage", "MotorEffect", "MotorHealth", "MotorInstances", "MotorOff", "MotorThrustLoss", "Off",
    "PlantEffect", "RateGroupHang", "Slow", "Stuck", "TaskEffect",
    "FaultInjector", "FaultRegistry", "FaultSpec", "FaultSpecError", "FaultTableError", "FaultTarget",
    "FaultTransition", "InjectorConfig", "PlantFault", "Px4FailureType", "Px4FailureUnit", "Px4Unsupported",
    "RateGroupInstances", "Registration", "SensorInstances", "TaskFault", "Unit",
    "check_plant", "check_vehicle", "from_px4", "from_table", "parse_fault", "to_px4",
]
