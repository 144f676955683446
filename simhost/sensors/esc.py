"""ESC telemetry: each motor controller's rotor speed and motor current, from the plant's rotor speeds.

Interface: ``Esc(config, instance).sample(t_s, rotor_speed_rps, battery_voltage_v) -> EscSample``, one
call per sample (``config.rate_hz``, 50 Hz by default); ``instance`` is the motor (1-based, PX4's quad-X
order). ``rotor_speed_rps`` is that rotor's true speed (rad/s; the rigid-body plant's
``rotor_speed_rps``), ``battery_voltage_v`` the pack's terminal voltage now (V).

    rpm = ω·60/(2π)                                   (the true rotor speed: no error)
    I   = k_m·ω³ / (η·V)                              (A, drawn from the battery)

The current model: the rotor's aerodynamic torque is k_m·ω² (the plant's reaction-torque
coefficient, :class:`simhost.dynamics.quadx.QuadParams`), so the shaft power is k_m·ω³; the motor and
ESC turn battery power into it with efficiency η; at the battery voltage V that is the current. Not
modelled: the power that spins the rotor up (J·ω·ω̇, a fraction of a watt averaged over a flight),
regenerative braking (negative current), the no-load current (≈ 0.5 A for a 2205 motor), the ESC's
measurement noise and its temperature. With the defaults (k_m 9.8e-9 N·m/(rad/s)², η = 0.80: a
2205-class motor near its best ≈ 0.85 times an ESC's ≈ 0.95) the 1.2 kg quad hovers at
ω = 1818 rad/s (17 362 rpm), 58.9 W of shaft power per rotor, 73.6 W electrical: 4.5 A per motor at
16.3 V, 18 A and 295 W for the vehicle, i.e. 4.0 g/W, the usual figure for 5-inch props (3-5 g/W).
The battery model (:mod:`simhost.sensors.battery`, SIM_HOVER_PWR 170 W) is the point mass's older
10-inch-rotor figure and does not read these currents: the two disagree by that much (left for
the battery's own 6-DOF step).

Rate: 50 Hz per ESC, the upper end of what PX4's ESC telemetry gives (10-50 Hz per ESC over DShot's
telemetry wire or DroneCAN esc.Status), so a stopped motor shows within a few samples.

Deterministic: no noise, so no random stream (adding the ESCs changes no other sensor's draws).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from fsw.interface import EscSample
from simhost.dynamics.quadx import QuadParams

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True, slots=True)
class EscConfig:
    """ESC telemetry: rate (Hz), the rotor's reaction-torque coefficient k_m (N·m/(rad/s)²) and the
    motor-and-ESC efficiency η (0..1)."""

    rate_hz: float = 50.0
    k_m: float = QuadParams().k_m
    efficiency: float = 0.80

    def __post_init__(self) -> None:
        if not 0.0 < self.efficiency <= 1.0:
            raise ValueError(f"EscConfig.efficiency = {self.efficiency}: must lie in (0, 1]")
        if not self.k_m >= 0.0:
            raise ValueError(f"EscConfig.k_m = {self.k_m}: must be >= 0")

    def current_a(self, rotor_speed_rps: float, battery_voltage_v: float) -> float:
        """I = k_m·|ω|³ / (η·V) (A); zero at a voltage of zero or below (a dead pack delivers nothing)."""
        if battery_voltage_v <= 0.0:
            return 0.0
        omega = abs(rotor_speed_rps)
        return self.k_m * omega * omega * omega / (self.efficiency * battery_voltage_v)


class Esc:
    """One motor's ESC (``instance`` 1-based, PX4's quad-X order)."""

    def __init__(self, config: EscConfig, instance: int) -> None:
        self.config = config
        self.instance = instance
        self.counter = 0

    def sample(self, t_s: float, rotor_speed_rps: float, battery_voltage_v: float) -> EscSample:
        """The frame valid at ``t_s`` for the true rotor speed (rad/s) and the battery voltage (V)."""
        omega = float(rotor_speed_rps)
        frame = EscSample(self.instance, t_s, self.counter, abs(omega) * RPM_PER_RAD_S,
                          self.config.current_a(omega, float(battery_voltage_v)))
        self.counter += 1
        return frame
