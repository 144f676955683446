"""One vehicle's sensors on the 100 Hz base tick.

Interface: ``SensorSuite(vehicle_id, seed, config=None)``;
``sample(t_s, pos_m, vel_mps, specific_force_mps2, thrust_total_n, dt_s, body_rate_rps=None, attitude_q=None,
rotor_speed_rps=None) -> SensorFrames`` is called on every base tick, t_s = k / BASE_RATE_HZ, with the true state at t_s
(ENU: position m, velocity m/s; ``attitude_q`` the true attitude w, x, y, z, body FLU → ENU, needed
when the vehicle carries a magnetometer; ``rotor_speed_rps`` the true rotor speeds, rad/s, needed when it
carries ESCs), what an ideal IMU reads over the tick just ended (body
FLU: specific force m/s², (0, 0, +9.80665) at rest; body rate rad/s, zero if omitted;
both from :meth:`simhost.dynamics.plant.Plant.imu_truth`), the total rotor thrust (N,
:meth:`~simhost.dynamics.plant.Plant.rotor_thrust_n`) and the tick length ``dt_s`` (s),
over which the battery carries this tick's load. It returns only
the frames due or delivered at this tick:

- IMU ×2 every tick (100 Hz);
- baro every 2nd tick (50 Hz);
- GPS ×2 sampled every 10th tick (10 Hz) and delivered ``latency_s`` later, rounded up
  to a tick;
- battery every 10th tick (10 Hz), after the tick's load is applied;
- magnetometer ×``mag_count`` every 2nd tick (50 Hz): none by default (the point mass has no
  attitude to see the field with), one on a vehicle with an attitude (the world sets it);
- ESC telemetry ×``esc_count`` every 2nd tick (50 Hz), after the battery's step (its current is at
  the battery's terminal voltage): none by default (the point mass has no rotors), four on the
  rigid-body quad (the world sets it).

Each instance counts its own frames (0, 1, 2, ...). ``battery`` is exposed for fault
injection (:meth:`~simhost.sensors.battery.Battery.apply_capacity_loss`).

Design note for the runner: call it once per vehicle per tick. Each instance pre-draws
its errors in blocks, so a tick costs a handful of small numpy operations per frame; a
version vectorised over N vehicles would stack those blocks (N×block×d), keeping one
stream per (sensor, vehicle) as the wind model does, and build the frames per vehicle.

``PARAMS`` gathers the sensors' simulator parameters (SIM_*, ArduPilot-style);
:meth:`SensorSuiteConfig.from_params` reads them by name.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from fsw.interface import SensorFrames
from fsw.paramdef import ParamDef
from simhost.sensors import baro, battery, gps, imu, mag
from simhost.sensors.baro import Baro, BaroConfig
from simhost.sensors.esc import Esc, EscConfig
from simhost.sensors.battery import Battery, BatteryConfig
from simhost.sensors.gps import Gps, GpsAtmosphere, GpsConfig
from simhost.sensors.imu import Imu, ImuConfig
from simhost.sensors.mag import Mag, MagConfig

BASE_RATE_HZ = 100.0
_GRID_TOL = 1e-6  # how far (in ticks) t_s may sit from the base grid

PARAMS: tuple[ParamDef, ...] = imu.PARAMS + gps.PARAMS + baro.PARAMS + battery.PARAMS + mag.PARAMS


@dataclass(frozen=True, slots=True)
class SensorSuiteConfig:
    """Every sensor's config and how many IMUs, GPS receivers, magnetometers and ESCs the vehicle carries."""

    imu: ImuConfig = field(default_factory=ImuConfig)
    gps: GpsConfig = field(default_factory=GpsConfig)
    baro: BaroConfig = field(default_factory=BaroConfig)
    battery: BatteryConfig = field(default_factory=BatteryConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    esc: EscConfig = field(default_factory=EscConfig)
    imu_count: int = 2
    gps_count: int = 2
    mag_count: int = 0
    esc_count: int = 0

    @classmethod
    def with_overrides(cls, overrides: Mapping[str, float]) -> SensorSuiteConfig:
        """The defaults with some SIM_* parameters changed (a scenario's ``[sensors]``)."""
        return cls.from_params({**{p.name: p.default for p in PARAMS}, **overrides})

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> SensorSuiteConfig:
        return cls(imu=ImuConfig.from_params(params), gps=GpsConfig.from_params(params),
                   baro=BaroConfig.from_params(params), battery=BatteryConfig.from_params(params),
                   mag=MagConfig.from_params(params))


def _ticks_per_sample(rate_hz: float) -> int:
    """Base ticks between samples of a sensor at ``rate_hz``; the rate must divide the base rate."""
    ratio = BASE_RATE_HZ / rate_hz
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
        raise ValueError(f"sensor rate {rate_hz} Hz does not divide the {BASE_RATE_HZ} Hz base tick")
    return int(round(ratio))


class SensorSuite:
    """IMU ×2, GPS ×2, baro, battery and (``mag_count``) magnetometers of one vehicle."""

    def __init__(self, vehicle_id: int, seed: int, config: SensorSuiteConfig | None = None,
                 atmosphere: GpsAtmosphere | None = None) -> None:
        """``atmosphere``: the GPS error shared by every receiver of the run (one per run)."""
        c = config if config is not None else SensorSuiteConfig()
        atmosphere = atmosphere if atmosphere is not None else GpsAtmosphere(c.gps, seed)
        self.vehicle_id = vehicle_id
        self.config = c
        self.imus = tuple(Imu(c.imu, seed, vehicle_id, i) for i in range(1, c.imu_count + 1))
        self.gps = tuple(Gps(c.gps, seed, vehicle_id, i, atmosphere) for i in range(1, c.gps_count + 1))
        self.baro = Baro(c.baro, seed, vehicle_id)
        self.battery = Battery(c.battery, seed, vehicle_id)
        self._imu_every = _ticks_per_sample(c.imu.rate_hz)
        self._gps_every = _ticks_per_sample(c.gps.rate_hz)
        self._baro_every = _ticks_per_sample(c.baro.rate_hz)
        self._battery_every = _ticks_per_sample(c.battery.rate_hz)
        self.mags = tuple(Mag(c.mag, seed, vehicle_id, i) for i in range(1, c.mag_count + 1))
        self._mag_every = _ticks_per_sample(c.mag.rate_hz)
        self.escs = tuple(Esc(c.esc, i) for i in range(1, c.esc_count + 1))
        self._esc_every = _ticks_per_sample(c.esc.rate_hz)

    @staticmethod
    def _tick(t_s: float) -> int:
        k = round(t_s * BASE_RATE_HZ)
        if abs(t_s * BASE_RATE_HZ - k) > _GRID_TOL:
            raise ValueError(f"t_s = {t_s} is not on the {BASE_RATE_HZ} Hz base tick")
        return k

    def sample(self, t_s: float, pos_m: np.ndarray, vel_mps: np.ndarray, specific_force_mps2: np.ndarray,
               thrust_total_n: float, dt_s: float, body_rate_rps: np.ndarray | None = None,
               attitude_q: np.ndarray | None = None, rotor_speed_rps: np.ndarray | None = None) -> SensorFrames:
        """The frames due or delivered at base tick ``t_s`` (see the module docstring)."""
        k = self._tick(t_s)
        self.battery.step(dt_s, thrust_total_n)
        imu_frames = (tuple(u.sample(t_s, specific_force_mps2, body_rate_rps) for u in self.imus)
                      if k % self._imu_every == 0 else ())
        if k % self._gps_every == 0:
            for receiver in self.gps:
                receiver.sample(t_s, pos_m, vel_mps)
        gps_frames = tuple(fix for receiver in self.gps for fix in receiver.deliver(t_s))
        baro_frames = (self.baro.sample(t_s, pos_m[2]),) if k % self._baro_every == 0 else ()
        battery_frames = (self.battery.sample(t_s),) if k % self._battery_every == 0 else ()
        mag_frames: tuple = ()
        if self.mags and k % self._mag_every == 0:
            if attitude_q is None:
                raise ValueError(f"vehicle {self.vehicle_id} carries a magnetometer: sample needs its attitude_q")
            mag_frames = tuple(m.sample(t_s, attitude_q) for m in self.mags)
        esc_frames: tuple = ()
        if self.escs and k % self._esc_every == 0:
            if rotor_speed_rps is None or len(rotor_speed_rps) != len(self.escs):
                raise ValueError(f"vehicle {self.vehicle_id} carries {len(self.escs)} ESCs: sample needs as many "
                                 f"rotor speeds (rotor_speed_rps), got {rotor_speed_rps!r}")
            voltage_v = self.battery.terminal_voltage_v
            esc_frames = tuple(e.sample(t_s, w, voltage_v) for e, w in zip(self.escs, rotor_speed_rps))
        return SensorFrames(imu=imu_frames, gps=gps_frames, baro=baro_frames, battery=battery_frames,
                            mag=mag_frames, esc=esc_frames)
