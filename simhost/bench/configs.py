"""What ``fsil bench`` flies and the target each one is held to (issue 13: in-process lockstep, the default
of ``fsil run`` and of campaigns, with the whole stack).

:data:`CONFIGS`: the :class:`FlightConfig` flights, each named; a target is either a real-time factor
(``realtime``: simulated s per wall s, at least) or a share of another flight's factor (``of``: this one's
factor over that one's, at least: what the bus or the processes cost). ``memory`` is held to a peak RSS
(MB, at most). The campaign pool's target (2 workers against 1, throughput) is :data:`CAMPAIGN_TARGET`.
Paths are relative to the repository (``fsil bench`` runs from its root).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FlightConfig:
    """One benchmark flight: a scenario, how the flight software is reached (``direct`` in memory,
    ``virtual`` the CAN lockstep over python-can virtual buses, ``process`` one ``python -m fsw`` per
    vehicle), MAVLink endpoints open, a rerun recording kept, a fixed duration (s; the end conditions off)
    and its target."""

    name: str
    scenario: str
    transport: str = "direct"
    mavlink: bool = False
    recording: bool = False
    duration_s: float | None = None
    realtime: float | None = None          # target: at least this real-time factor
    of: tuple[str, float] | None = None    # target: at least this share of another flight's factor
    max_rss_mb: float | None = None        # target: a peak RSS of at most this (MB)
    note: str = ""

    @property
    def target_text(self) -> str:
        if self.realtime is not None:
            return f">= {self.realtime:g}x"
        if self.of is not None:
            return f">= {self.of[1]:g} of {self.of[0]}"
        if self.max_rss_mb is not None:
            return f"<= {self.max_rss_mb:g} MB RSS"
        return "-"


CONFIGS: tuple[FlightConfig, ...] = (
    FlightConfig("mission_single", "scenarios/mission_single.toml", realtime=300.0,
                 note="1 vehicle, point mass"),
    FlightConfig("mission_6dof", "scenarios/mission_6dof.toml", realtime=100.0, note="1 vehicle, 6-DOF"),
    FlightConfig("debris3d", "scenarios/debris3d.toml", realtime=50.0, note="7 vehicles, point mass"),
    FlightConfig("debris3d_6dof", "scenarios/debris3d_6dof.toml", realtime=30.0, note="7 vehicles, 6-DOF"),
    FlightConfig("debris3d_virtual", "scenarios/debris3d.toml", transport="virtual", of=("debris3d", 0.5),
                 note="CAN encode and decode included"),
    FlightConfig("debris3d_process", "scenarios/debris3d.toml", transport="process", of=("debris3d", 0.4),
                 note="one python -m fsw per vehicle"),
    FlightConfig("mission_single_mavlink", "scenarios/mission_single.toml", mavlink=True,
                 note="MAVLink endpoint open and streaming (no target: what the edge costs)"),
)

# The memory target: a 10-minute simulated debris3d flight with its rerun recording on (flown once).
MEMORY = FlightConfig("debris3d_10min_recording", "scenarios/debris3d.toml", recording=True, duration_s=600.0,
                      max_rss_mb=500.0, note="10 simulated minutes, rerun recording on")

CAMPAIGN_TARGET = 1.8          # campaign throughput, 2 workers against 1: at least this
