"""The launch entry point: build one vehicle's flight software from its config and parameters."""
from __future__ import annotations

from typing import Mapping

import can

from fsw.bus.can_node import CanNode
from fsw.interface import VehicleConfig
from fsw.mavlink.bridge import MavlinkBridge
from fsw.params import ParamStore
from fsw.topology import BASE_RATE_HZ, CONTROL_RATE_HZ, MODE_RATE_HZ, FlightSoftware

__all__ = ["launch", "serve_on_bus", "BASE_RATE_HZ", "CONTROL_RATE_HZ", "MODE_RATE_HZ", "CanNode",
           "FlightSoftware",           "MavlinkBridge", "mavlink_link"]


def launch(config: VehicleConfig, param_overrides: Mapping[str, float] | None = None) -> FlightSoftware:
    """One vehicle's flight software, ready for its first ``tick`` at t = 0.

The host calls ``FlightSoftware.tick(FswInputs) -> FswOutputs`` every 1/BASE_RATE_HZ
simulated seconds. ``FlightSoftware.hang_rate_group(rate_hz, hung)`` is the
software-hang fault hook a test harness may use; nothing else is published.
"""
    return FlightSoftware(config, ParamStore(param_overrides))


def mavlink_link(software: FlightSoftware, origin_lla: tuple[float, float, float], gcs_port: int | None = None,
                 bind_port: int | None = None, tap=None) -> MavlinkBridge:
    """The vehicle's MAVLink endpoint (PX4-compatible; see fsw.mavlink), open, with its launch
    mission downloadable and its wall-clock keepalive running: call ``before_tick(t)`` for the
    commands and GCS heartbeats to put in the tick's inputs, ``after_tick(t, outputs)`` after it,
    ``close()`` at the end. ``origin_lla`` is home (lat deg, lon deg, alt m WGS-84)."""
    bridge = MavlinkBridge(software.vid, software.params, origin_lla, gcs_port=gcs_port, bind_port=bind_port,
                           tap=tap, airframe=software.config.airframe)
    bridge.endpoint.preload_mission(software.config.waypoints_m)
    bridge.start_keepalive()
    return bridge


def serve_on_bus(software: FlightSoftware, bus: can.BusABC) -> CanNode:
    """Put a vehicle's flight software on its CAN bus (the ICD in fsw/icd): each ``serve_once``
    decodes the sensor frames up to SYNC(t), ticks the software at t, and answers with the
    actuator frame and ACK(t)."""
    return CanNode(software, bus)
