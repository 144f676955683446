"""Magnetometer model: the Earth's field at home, seen in the body frame, with white noise and a fixed bias.

Interface: ``Mag(config, seed, vehicle_id, instance=1).sample(t_s, attitude_q) -> MagSample``, one call
per sample (``config.rate_hz``, 50 Hz by default); stream ``"mag<instance>"``. ``attitude_q`` is the
true attitude (w, x, y, z), body FLU → world ENU, as the rigid-body plant's state holds it.

    m = R(q)ᵀ·B_enu + b + σ·n[k]        (gauss, body FLU)

B_enu is :data:`EARTH_FIELD_ENU_GAUSS`, constant over the flight (a few hundred metres change it by
well under a nanotesla per metre); b is a per-instance bias drawn once from the seed (σ_b per axis:
the hard-iron residual after calibration) and n ~ N(0, 1) white per axis.

The field: WMM2025 (NOAA/BGS World Magnetic Model, 2025-2030; evaluated with pygeomag 1.1.0's
WMM_2025.COF) at PX4 SITL's default home, 47.397742 N, 8.545594 E, 488 m, epoch 2026.0:
north X = 21 523 nT, east Y = 1 334 nT, down Z = 43 290 nT, i.e. total 48 364 nT = 0.4836 gauss,
inclination 63.52° down, declination +3.55° east. In ENU (gauss): (0.01334, 0.21523, −0.43290).
Scenarios elsewhere on Earth still fly this field (the origin does not move it; a small error for a
simulator, where only its direction and size matter to the estimator).

Noise defaults, a LIS3MDL-class MEMS magnetometer (ST's LIS3MDL datasheet: RMS noise 3.2 mgauss on
x/y, 4.1 mgauss on z in ultra-high-performance mode at ±4 gauss): σ = 0.004 gauss per axis and
sample. Bias σ 0.005 gauss per axis: what is left of the hard-iron offset after a compass
calibration (about 1 % of the field; a heading error of about 1.3° on a level vehicle).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from fsw.interface import MagSample
from fsw.paramdef import ParamDef
from simhost.rng import stream

# WMM2025 at PX4 SITL's home (47.397742 N, 8.545594 E, 488 m), 2026.0, in ENU (gauss): see the module docstring.
EARTH_FIELD_ENU_GAUSS = np.array([0.013340, 0.215231, -0.432900])


@dataclass(frozen=True, slots=True)
class MagConfig:
    """Magnetometer errors: σ in gauss (white, per axis and sample; bias, per axis), rate in Hz."""

    rate_hz: float = 50.0
    white_sigma_gauss: float = 0.004
    bias_sigma_gauss: float = 0.005

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> MagConfig:
        return cls(white_sigma_gauss=float(params["SIM_MAG_RND"]), bias_sigma_gauss=float(params["SIM_MAG_BIAS"]))


_D = MagConfig()
PARAMS: tuple[ParamDef, ...] = (
    ParamDef("SIM_MAG_RND", _D.white_sigma_gauss, "gauss", 0.0, 1.0, "Simulated magnetometer white-noise sigma"),
    ParamDef("SIM_MAG_BIAS", _D.bias_sigma_gauss, "gauss", 0.0, 1.0,
             "Simulated magnetometer fixed-bias sigma (per instance, drawn from the seed)"),
)


def body_field_gauss(attitude_q: np.ndarray, field_enu_gauss: np.ndarray = EARTH_FIELD_ENU_GAUSS) -> np.ndarray:
    """R(q)ᵀ·B: the world field (ENU) in the body frame (FLU) of attitude q = (w, x, y, z), body → ENU."""
    w, x, y, z = (float(c) for c in attitude_q)
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return rotation.T @ field_enu_gauss


class Mag:
    """One magnetometer instance (1-based) of one vehicle."""

    def __init__(self, config: MagConfig, seed: int, vehicle_id: int, instance: int = 1) -> None:
        self.config = config
        self.instance = instance
        self.counter = 0
        self._rng = stream(seed, f"mag{instance}", vehicle_id)
        self.bias_gauss = config.bias_sigma_gauss * self._rng.standard_normal(3)   # fixed for the flight

    def sample(self, t_s: float, attitude_q: np.ndarray) -> MagSample:
        """The frame valid at ``t_s`` for the true attitude ``attitude_q`` (w, x, y, z; body FLU → ENU)."""
        noise = self.config.white_sigma_gauss * self._rng.standard_normal(3)
        field = body_field_gauss(attitude_q) + self.bias_gauss + noise
        frame = MagSample(self.instance, t_s, self.counter, tuple(float(v) for v in field))
        self.counter += 1
        return frame
