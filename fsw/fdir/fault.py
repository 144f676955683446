"""The fault record every detector emits, and how a fault's source names its instance and kind.

Interface:

- :class:`Fault`: ``fault_id`` (a stable code such as ``"HB_TIMEOUT"``), ``detector``
  (``"watchdog" | "heartbeat" | "limit" | "kalman" | "motor"``; the last is
  :class:`fsw.fdir.motor.MotorFailureCheck`, on the 6-DOF quad), ``source`` (what failed), ``t_s``
  (simulated seconds at detection) and ``reason`` (a sentence with the numbers).
- :func:`source_instance`, :func:`source_kind`, :func:`instance_number`: parse a source name.

Source names: sensor instances are 1-based, kind then number (``gps1``, ``gps2``, ``imu1``,
``baro1``, ``battery1``), as in PX4's failure injection where instance 0 means "all". A
measurement channel of an instance adds a suffix after a colon (``gps1:pos``, ``gps1:vel``).
Other sources: ``gcs`` (the ground-station link), ``radio:v3`` (radio neighbour vehicle 3),
``rg_50hz`` (the 50 Hz rate group), ``nav`` (the navigation solution, for limits), ``motor1`` ..
``motor4`` (a motor, by the motor check) and ``esc1`` .. ``esc4`` (an ESC's telemetry, by the heartbeat).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from fsw.recovery_policy import source_instance, source_kind   # published: the harness names sources alike

__all__ = ["DETECTORS", "Detector", "Fault", "instance_number", "source_instance", "source_kind"]

Detector = Literal["watchdog", "heartbeat", "limit", "kalman", "motor"]
DETECTORS: tuple[Detector, ...] = ("watchdog", "heartbeat", "limit", "kalman", "motor")


@dataclass(frozen=True, slots=True)
class Fault:
    """One detected fault. ``t_s`` is simulated seconds; ``reason`` is for humans and logs."""

    fault_id: str
    detector: Detector
    source: str
    t_s: float
    reason: str


def instance_number(instance: str) -> int:
    """The 1-based number of an instance (``"gps2"`` → 2); 0 when it has none."""
    head = instance.split(":", 1)[0]
    digits = head[len(head.rstrip("0123456789")):]
    return int(digits) if digits else 0
