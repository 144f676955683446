"""Which plants the CAN ICD (fsw/icd/fsil.dbc) can carry, and why the others fly in memory only.

Interface: :func:`bus_refusal` ``(plant) -> str | None``: None when a scenario's plant may fly over
the bus (``--bus virtual``, ``--fsw-process``, the free-running loop), else the reason, which the CLI
and the runners print after naming the flag. One table, so the three refuse alike.
"""
from __future__ import annotations

BUS_REFUSALS: dict[str, str] = {
    # The corridor's ideal velocity loop changes velocity in one step: its IMU readings exceed the ICD's ±16 g.
    "kinematic": "whose one-step velocity changes exceed the IMU range the CAN ICD carries",
    # The rigid body flies over the bus: ACT_CMD mode 2 carries its four motor commands, MAG1 its
    # magnetometer and ESC1-4_STATUS its ESC telemetry (docs/can-icd.md).
}


def bus_refusal(plant: str) -> str | None:
    """Why ``plant`` cannot fly over the CAN ICD (a clause: "whose ..."), or None if it can."""
    return BUS_REFUSALS.get(plant)
