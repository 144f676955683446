"""The catalog: every unit that can fail and every effect class, registered in one place.

This is the topology of the fault effects: read top to bottom, it says which unit
supports which fault type and which class (:mod:`simhost.faults.effects`) carries it out.
The spec checks, the CLI's and the scenario table's refusal messages, INJECT_FAILURE's
UNSUPPORTED answers and the injector all read :data:`CATALOG`. The order of registration
is the order the refusal messages list a unit's types in.

To add an effect, write its class and add one ``CATALOG.register(NewEffect, "unit", ...)``
line here (and a ``CATALOG.add_unit`` line if the unit is new); see the example in
:mod:`simhost.faults.effects`.
"""
from __future__ import annotations

from simhost.faults.effects import (
    AccelBias,
    BatterySag,
    LinkIntermittent,
    LinkOff,
    Turbulence,
    WindGust,
    AccelGarbage,
    BaroDrift,
    BaroGarbage,
    CellFailure,
    Clear,
    Delayed,
    GpsDrift,
    GpsGarbage,
    GyroBias,
    GyroGarbage,
    Intermittent,
    MagBias,
    MagGarbage,
    MotorOff,
    MotorThrustLoss,
    Off,
    RateGroupHang,
    Slow,
    Stuck,
)
from simhost.faults.px4 import Px4FailureType, Px4FailureUnit
from simhost.faults.can import CanBabble, CanBusOff, CanCorrupt, CanDelay, CanDrop
from simhost.faults.registry import CanDirections, FaultRegistry, MotorInstances, RateGroupInstances, Unit

TASK_RATES_HZ: tuple[int, ...] = (100, 50, 10, 1)     # fsw's rate groups (Hz)
MOTOR_COUNT = 4                                       # the rigid body's quad X (simhost.dynamics.quadx)

CATALOG = FaultRegistry(px4_type_ids={t.name.lower(): int(t) for t in Px4FailureType})

# -- units, in the order the refusal messages list them ------------------------------------------
CATALOG.add_unit(Unit("gps", Px4FailureUnit.SENSOR_GPS, frame_kind="gps"))
CATALOG.add_unit(Unit("accel", Px4FailureUnit.SENSOR_ACCEL, frame_kind="imu", frame_field="accel_mps2"))
CATALOG.add_unit(Unit("gyro", Px4FailureUnit.SENSOR_GYRO, frame_kind="imu", frame_field="gyro_rps"))
CATALOG.add_unit(Unit("baro", Px4FailureUnit.SENSOR_BARO, frame_kind="baro"))
CATALOG.add_unit(Unit("battery", Px4FailureUnit.SYSTEM_BATTERY, frame_kind="battery"))
# The magnetometer: only vehicles with an attitude (the rigid body) carry one; on the point mass a mag
# fault finds no frames and does nothing.
CATALOG.add_unit(Unit("mag", Px4FailureUnit.SENSOR_MAG, frame_kind="mag"))
# The motors: only the rigid body has them (its set_motor_health hook); a motor fault on another
# plant is refused before anything flies.
CATALOG.add_unit(Unit("motor", Px4FailureUnit.SYSTEM_MOTOR, instances=MotorInstances(MOTOR_COUNT),
                      plants=("rigid_body",), part="motors"))
CATALOG.add_unit(Unit("task", None, instances=RateGroupInstances(TASK_RATES_HZ)))   # PX4 has no id for it
# The links: the ground station's (PX4's MAVLINK_SIGNAL unit; simhost's ground station, see the world) and
# the swarm's radio (PX4 has no unit for it). The air: gusts and turbulence on one vehicle (no PX4 unit).
CATALOG.add_unit(Unit("gcs", Px4FailureUnit.SYSTEM_MAVLINK_SIGNAL, part="gcs link"))
CATALOG.add_unit(Unit("radio", None, part="radio link"))
CATALOG.add_unit(Unit("wind", None, part="air"))
# The vehicle's CAN bus (PX4 has no unit for it): the instance is the direction (0 both, 1 sensors to the
# flight computer, 2 its actuator command back); it exists only where a bus does (--bus virtual,
# --fsw-process: simhost.runner refuses it on the direct, in-memory transport).
CATALOG.add_unit(Unit("can", None, instances=CanDirections(), part="CAN bus"))

# -- effects: the sensor faults, PX4's types in PX4's order, then ok ------------------------------
SENSORS = ("gps", "accel", "gyro", "baro", "mag")
CATALOG.register(Off, *SENSORS, "battery")
CATALOG.register(Stuck, *SENSORS)
CATALOG.register(GpsGarbage, "gps")
CATALOG.register(AccelGarbage, "accel")
CATALOG.register(GyroGarbage, "gyro")
CATALOG.register(BaroGarbage, "baro")
CATALOG.register(MagGarbage, "mag")
CATALOG.register(GpsDrift, "gps", magnitude=0.3)          # m/s east
CATALOG.register(AccelBias, "accel", magnitude=0.5)       # m/s^2 per axis
CATALOG.register(GyroBias, "gyro", magnitude=0.05)        # rad/s per axis
CATALOG.register(BaroDrift, "baro", magnitude=0.2)        # m/s up
CATALOG.register(MagBias, "mag", magnitude=0.2)           # gauss per axis (≈ 40 % of the field)
CATALOG.register(CellFailure, "battery", magnitude=0.8)   # fraction of the remaining capacity
CATALOG.register(BatterySag, "battery", magnitude=2.4)    # V off the 4S pack (0.6 V a cell): below 5 % charge
CATALOG.register(Slow, *SENSORS)
CATALOG.register(Delayed, *SENSORS)
CATALOG.register(Intermittent, *SENSORS)
CATALOG.register(Clear, *SENSORS, "battery")

# -- the motors: PX4's FailureInjector takes ok, off and wrong for FAILURE_UNIT_SYSTEM_MOTOR (101) and
# answers the others UNSUPPORTED; here wrong is lost thrust, not PX4's scaled ESC telemetry ---------
CATALOG.register(MotorOff, "motor")
CATALOG.register(MotorThrustLoss, "motor", magnitude=0.5)   # fraction of the motor's thrust left
CATALOG.register(Clear, "motor")

# -- the flight software's rate groups -----------------------------------------------------------
CATALOG.register(RateGroupHang, "task")

# -- the links: lost (off) or in bursts (intermittent), and cleared (ok) ---------------------------
CATALOG.register(LinkOff, "gcs", "radio")
CATALOG.register(LinkIntermittent, "gcs", "radio")
CATALOG.register(Clear, "gcs", "radio")

# -- the air ----------------------------------------------------------------------------------------
CATALOG.register(WindGust, "wind", magnitude=5.0)          # m/s toward +x
CATALOG.register(Turbulence, "wind", magnitude=2.0)        # m/s σ per axis, τ 1 s
CATALOG.register(Clear, "wind")

# -- the CAN bus (simhost.faults.can): bus-off, frame loss at a rate, bit flips, a hold, a babbling node ----
CATALOG.register(CanBusOff, "can")
CATALOG.register(CanDrop, "can", magnitude=0.2)            # fraction of frames lost
CATALOG.register(CanCorrupt, "can", magnitude=0.1)         # fraction of frames with one bit flipped
CATALOG.register(CanDelay, "can", magnitude=10.0)          # ticks (0.1 s)
CATALOG.register(CanBabble, "can", magnitude=1.0)          # the babbler's share of the bus time
CATALOG.register(Clear, "can")
