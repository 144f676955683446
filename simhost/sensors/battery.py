"""Battery model: a LiPo pack (4S by default) with an OCV curve, internal resistance and a thrust-driven load.

Interface: ``Battery(config, seed, vehicle_id, instance=1)``;
``step(dt_s, thrust_total_n)`` draws the load of total rotor thrust ``thrust_total_n`` (N)
for ``dt_s`` seconds; ``sample(t_s) -> BatterySample`` reports the pack now (10 Hz by
default) with measurement noise; ``apply_capacity_loss(fraction)`` is the fault hook.
True state: ``soc_true`` (0..1), ``current_a``, ``terminal_voltage_v``; stream ``"battery<instance>"``.

Electrical model:

    P(T)  = P_hover·(T / T_hover)^1.5 + P_avionics          (W; momentum theory: induced power ∝ T^1.5)
    E     = cells·OCV(soc)                                   (V; OCV per cell interpolated from a table)
    V     = E − I·R                                          (V; internal-resistance sag)
    I     : V·I = P  ->  I = 2P / (E + √(E² − 4RP))          (A; the smaller root; capped at E/2R)
    soc  -= I·dt / (3600·capacity_ah)

The fuel gauge integrates the same current from the initial state of charge, so the
frame's ``remaining`` is its coulomb-counting estimate: it equals ``soc_true`` until
:meth:`Battery.apply_capacity_loss` removes charge behind its back.

Defaults: a 4S 4000 mA·h pack (≈ 0.43 kg, fitting a 1.2 kg quad) with 25 mΩ total
(≈ 5 mΩ per cell plus wiring); hover of 1.2 kg (T_hover = 11.77 N) costs 170 W of
electrical power (ideal induced power for four 10-inch rotors ≈ 57 W, over a figure of
merit ≈ 0.6 and motor-ESC efficiency ≈ 0.6) plus 5 W of avionics: 10.6 A full, 12 A
near empty, so a hover reaches 20 % in ≈ 17 min and empties the pack in ≈ 21 min. Measurement noise σ 0.02 V and 0.1 A (a hobby power module).
The per-cell OCV table is the usual resting-voltage curve for LiPo: 4.20 V full,
≈ 3.84 V at 50 % (the 3.7 V "nominal" is the mean voltage under load), a knee near 10 %
and 3.27 V empty.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from fsw.interface import BatterySample
from fsw.paramdef import ParamDef
from simhost.rng import stream
from simhost.sensors import BlockSource

STANDARD_GRAVITY_MPS2 = 9.80665
SECONDS_PER_HOUR = 3600.0

# Resting open-circuit voltage per LiPo cell (V) against state of charge, every 5 %.
OCV_SOC = tuple(i / 20.0 for i in range(21))
OCV_CELL_V = (3.27, 3.61, 3.69, 3.71, 3.73, 3.75, 3.77, 3.79, 3.80, 3.82, 3.84,
              3.85, 3.87, 3.91, 3.95, 3.98, 4.02, 4.08, 4.11, 4.15, 4.20)


def cell_ocv_v(soc: float) -> float:
    """Open-circuit voltage of one cell (V) at state of charge ``soc`` (0..1, clamped): linear between the
    table's points, as ``np.interp`` computes it (``slope·(x − x_j) + y_j``, the same bits: tests/test_sensors.py
    checks it) without its call overhead on one number, twice a tick per vehicle."""
    if not soc > OCV_SOC[0]:            # below the table, or NaN (np.interp gives NaN for NaN)
        return OCV_CELL_V[0] if soc == soc else soc
    if soc >= OCV_SOC[-1]:
        return OCV_CELL_V[-1]
    j = bisect.bisect_right(OCV_SOC, soc) - 1
    x0, y0 = OCV_SOC[j], OCV_CELL_V[j]
    slope = (OCV_CELL_V[j + 1] - y0) / (OCV_SOC[j + 1] - x0)
    return slope * (soc - x0) + y0


@dataclass(frozen=True, slots=True)
class BatteryConfig:
    """Pack and load: capacity in A·h, resistance in Ω, powers in W, thrust in N, noise σ in V and A, rate in Hz."""

    rate_hz: float = 10.0
    cells: int = 4
    capacity_ah: float = 4.0
    r_internal_ohm: float = 0.025
    initial_soc: float = 1.0
    hover_power_w: float = 170.0
    hover_thrust_n: float = 1.2 * STANDARD_GRAVITY_MPS2
    power_exponent: float = 1.5
    avionics_power_w: float = 5.0
    voltage_noise_v: float = 0.02
    current_noise_a: float = 0.1

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> BatteryConfig:
        return cls(cells=int(params["SIM_BATT_CELLS"]),
                   capacity_ah=float(params["SIM_BATT_CAP_AH"]),
                   r_internal_ohm=float(params["SIM_BATT_RES"]),
                   hover_power_w=float(params["SIM_HOVER_PWR"]),
                   avionics_power_w=float(params["SIM_AVIONICS_PWR"]))


_D = BatteryConfig()
PARAMS: tuple[ParamDef, ...] = (
    ParamDef("SIM_BATT_CELLS", float(_D.cells), "-", 1.0, 14.0, "Simulated battery cells in series"),
    ParamDef("SIM_BATT_CAP_AH", _D.capacity_ah, "A h", 0.1, 100.0, "Simulated battery capacity"),
    ParamDef("SIM_BATT_RES", _D.r_internal_ohm, "Ohm", 0.0, 1.0, "Simulated battery internal resistance (pack)"),
    ParamDef("SIM_HOVER_PWR", _D.hover_power_w, "W", 1.0, 1e4, "Simulated electrical power at hover thrust"),
    ParamDef("SIM_AVIONICS_PWR", _D.avionics_power_w, "W", 0.0, 500.0, "Simulated avionics base load"),
)


class Battery:
    """One vehicle's pack and its fuel gauge."""

    def __init__(self, config: BatteryConfig, seed: int, vehicle_id: int, instance: int = 1) -> None:
        self.config = config
        self.instance = instance
        self.counter = 0
        self.charge_ah = config.initial_soc * config.capacity_ah
        self.current_a = 0.0
        self._gauge_ah = self.charge_ah
        rng = stream(seed, f"battery{instance}", vehicle_id)
        sigma = np.array([config.voltage_noise_v, config.current_noise_a])
        self._noise = BlockSource(lambda n: rng.standard_normal((n, 2)) * sigma)

    @property
    def soc_true(self) -> float:
        """The true state of charge (0..1)."""
        return self.charge_ah / self.config.capacity_ah

    @property
    def remaining(self) -> float:
        """The fuel gauge's state of charge by coulomb counting (0..1)."""
        return min(max(self._gauge_ah / self.config.capacity_ah, 0.0), 1.0)

    @property
    def open_circuit_voltage_v(self) -> float:
        return self.config.cells * cell_ocv_v(self.soc_true)

    @property
    def terminal_voltage_v(self) -> float:
        """V = cells·OCV(soc) − I·R (V) at the present load."""
        return self.open_circuit_voltage_v - self.current_a * self.config.r_internal_ohm

    def electrical_power_w(self, thrust_total_n: float) -> float:
        """Power drawn from the pack (W) at total rotor thrust ``thrust_total_n`` (N)."""
        c = self.config
        ratio = max(thrust_total_n, 0.0) / c.hover_thrust_n
        return c.hover_power_w * ratio ** c.power_exponent + c.avionics_power_w

    def _current_for_power_a(self, power_w: float) -> float:
        """The current (A) that delivers ``power_w`` through the sag; the max-power current if it cannot."""
        emf_v, r = self.open_circuit_voltage_v, self.config.r_internal_ohm
        disc = emf_v * emf_v - 4.0 * r * power_w
        if disc < 0.0:
            return emf_v / (2.0 * r)
        return 2.0 * power_w / (emf_v + math.sqrt(disc))  # the small root, stable as R -> 0

    def step(self, dt_s: float, thrust_total_n: float) -> None:
        """Draw the load for ``dt_s`` seconds: set the current, then take ∫I dt from the pack and the gauge."""
        self.current_a = self._current_for_power_a(self.electrical_power_w(thrust_total_n))
        used_ah = self.current_a * dt_s / SECONDS_PER_HOUR
        self.charge_ah = max(self.charge_ah - used_ah, 0.0)
        self._gauge_ah -= used_ah

    def apply_capacity_loss(self, fraction: float) -> None:
        """Lose ``fraction`` (0..1) of the charge now stored, as a damaged cell would; the gauge does not notice."""
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"capacity loss fraction {fraction} is outside [0, 1]")
        self.charge_ah *= 1.0 - fraction

    def sample(self, t_s: float) -> BatterySample:
        """The frame at ``t_s``: measured voltage and current (with noise) and the gauge's remaining charge."""
        noise = self._noise.next()
        frame = BatterySample(self.instance, t_s, self.counter, self.terminal_voltage_v + float(noise[0]),
                              self.current_a + float(noise[1]), self.remaining)
        self.counter += 1
        return frame
