"""Telemetry: what the flight software reports about itself after each tick."""
