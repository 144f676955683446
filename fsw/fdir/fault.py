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


def source_instance(source: str) -> str:
    """The instance a source belongs to: ``"gps1:pos"`` → ``"gps1"``; names whose head carries
    no instance number are their own instance (``"radio:v3"``, ``"gcs"``)."""
    head = source.split(":", 1)[0]
    return head if head[-1:].isdigit() else source


def source_kind(source: str) -> str:
    """The kind of a source: ``"gps1:pos"`` → ``"gps"``, ``"radio:v3"`` → ``"radio"``, ``"rg_50hz"`` (no instance number) stays ``"rg_50hz"``."""
    head = source.split(":", 1)[0]
    return head.rstrip("0123456789") or head


def instance_number(instance: str) -> int:
    """The 1-based number of an instance (``"gps2"`` → 2); 0 when it has none."""
    head = instance.split(":", 1)[0]
    digits = head[len(head.rstrip("0123456789")):]
    return int(digits) if digits else 0
