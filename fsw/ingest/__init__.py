"""Ingest: what arrives on each tick, handed to the monitors and queues that use it."""
