"""IMU model: accelerometer and gyroscope with white noise and a wandering bias.

Interface: ``Imu(config, seed, vehicle_id, instance).sample(t_s, specific_force_mps2, body_rate_rps=None)
-> ImuSample``, one call per IMU sample (``config.rate_hz``, 100 Hz by default), with the true specific
force and body rate the plant gives (:meth:`simhost.dynamics.plant.Plant.imu_truth`, body FLU).

Measurement (body FLU; the point-mass plant has no attitude, so its body frame is ENU):

    f = f_true + b_a + w_a,          f_true = a_true − g, g = (0, 0, −9.80665) m/s² (the plant's)
    ω = ω_true + b_g + w_g           (ω_true = 0 if not given)

w are white, per axis σ_d = N·√f_s (N the noise density, f_s the sample rate: the
Kalibr / rotors_simulator convention, noise bandwidth f_s); b are first-order
Gauss-Markov biases (exact discretisation, :class:`simhost.sensors.GaussMarkov`)
starting in their stationary distribution (the residual turn-on bias after
calibration).

Defaults, an MPU-6000-class MEMS IMU (InvenSense PS-MPU-6000A-00 rev 3.4):

- accelerometer noise density 400 µg/√Hz = 3.92e-3 (m/s²)/√Hz -> σ_d = 0.039 m/s² at 100 Hz;
- gyroscope rate noise density 0.005 °/s/√Hz = 8.73e-5 (rad/s)/√Hz -> σ_d = 8.7e-4 rad/s at 100 Hz;
- accelerometer bias σ 0.05 m/s² (≈ 5 mg: the datasheet's ±35 mg zero-g change over 0–70 °C,
  for the ~10 °C swing of a flight after the boot calibration), τ 300 s;
- gyroscope bias σ 0.002 rad/s (≈ 0.11 °/s residual after the boot gyro calibration), τ 1000 s
  (rotors_simulator's bias correlation times are 300 s and 1000 s).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from fsw.interface import ImuSample
from fsw.paramdef import ParamDef
from simhost.rng import stream
from simhost.sensors import BlockSource, GaussMarkov

STANDARD_GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True, slots=True)
class ImuConfig:
    """IMU noise. Densities in (m/s²)/√Hz and (rad/s)/√Hz; bias σ in m/s² and rad/s; τ in s; rate in Hz."""

    rate_hz: float = 100.0
    accel_noise_density: float = 400e-6 * STANDARD_GRAVITY_MPS2
    accel_bias_sigma_mps2: float = 0.05
    accel_bias_tau_s: float = 300.0
    gyro_noise_density: float = math.radians(0.005)
    gyro_bias_sigma_rps: float = 0.002
    gyro_bias_tau_s: float = 1000.0

    @property
    def accel_white_sigma_mps2(self) -> float:
        """Per-sample, per-axis σ of the accelerometer's white noise (m/s²)."""
        return self.accel_noise_density * math.sqrt(self.rate_hz)

    @property
    def gyro_white_sigma_rps(self) -> float:
        """Per-sample, per-axis σ of the gyroscope's white noise (rad/s)."""
        return self.gyro_noise_density * math.sqrt(self.rate_hz)

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> ImuConfig:
        return cls(accel_noise_density=float(params["SIM_ACC_ND"]),
                   accel_bias_sigma_mps2=float(params["SIM_ACC_BIAS"]),
                   gyro_noise_density=float(params["SIM_GYR_ND"]),
                   gyro_bias_sigma_rps=float(params["SIM_GYR_BIAS"]))


_D = ImuConfig()
PARAMS: tuple[ParamDef, ...] = (
    ParamDef("SIM_ACC_ND", _D.accel_noise_density, "m/s^2/sqrt(Hz)", 0.0, 1.0,
             "Simulated accelerometer white-noise density"),
    ParamDef("SIM_ACC_BIAS", _D.accel_bias_sigma_mps2, "m/s^2", 0.0, 5.0,
             "Simulated accelerometer bias sigma (Gauss-Markov)"),
    ParamDef("SIM_GYR_ND", _D.gyro_noise_density, "rad/s/sqrt(Hz)", 0.0, 0.1,
             "Simulated gyroscope white-noise density"),
    ParamDef("SIM_GYR_BIAS", _D.gyro_bias_sigma_rps, "rad/s", 0.0, 1.0,
             "Simulated gyroscope bias sigma (Gauss-Markov)"),
)


class Imu:
    """One IMU instance (1-based) of one vehicle; draws from stream ``"imu<instance>"``."""

    def __init__(self, config: ImuConfig, seed: int, vehicle_id: int, instance: int) -> None:
        self.config = config
        self.instance = instance
        self.counter = 0
        rng = stream(seed, f"imu{instance}", vehicle_id)
        c = config
        self._white_sigma = np.repeat([c.accel_white_sigma_mps2, c.gyro_white_sigma_rps], 3)
        self._bias = GaussMarkov(rng, np.repeat([c.accel_bias_sigma_mps2, c.gyro_bias_sigma_rps], 3),
                                 np.repeat([c.accel_bias_tau_s, c.gyro_bias_tau_s], 3), 1.0 / c.rate_hz)
        self._rng = rng
        self._errors = BlockSource(self._error_block)

    def _error_block(self, n: int) -> np.ndarray:
        """n×6 additive errors: accelerometer (0:3) then gyroscope (3:6), bias plus white."""
        bias = self._bias.path(n)
        return bias + self._rng.standard_normal((n, 6)) * self._white_sigma

    def sample(self, t_s: float, specific_force_mps2: np.ndarray, body_rate_rps: np.ndarray | None = None) -> ImuSample:
        """The frame valid at ``t_s`` for the true specific force (body, m/s²) and body rate (body, rad/s)."""
        e = self._errors.next_values()      # plain floats: the sums are numpy's, element by element
        f0, f1, f2 = _floats(specific_force_mps2)
        accel = (f0 + e[0], f1 + e[1], f2 + e[2])
        if body_rate_rps is None:
            gyro = (e[3], e[4], e[5])
        else:
            w0, w1, w2 = _floats(body_rate_rps)
            gyro = (w0 + e[3], w1 + e[4], w2 + e[5])
        frame = ImuSample(self.instance, t_s, self.counter, accel, gyro)
        self.counter += 1
        return frame


def _floats(vector) -> list[float]:
    """A 3-vector (an array row or a sequence) as Python floats."""
    return vector.tolist() if isinstance(vector, np.ndarray) else [float(x) for x in vector]
