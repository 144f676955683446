"""A matplotlib figure of a run: trajectories, obstacles and waypoints (and the corridor in 2-D).

Interface: :func:`write_plot` ``(record, path)``; :class:`PlotSink` ``(path)``, the sink that draws it
from the finished record (simhost.sinks.base).
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from simhost.record import FlightRecord  # noqa: E402
from simhost.sinks.base import Output, RecordSink  # noqa: E402


def _sphere(ax, center, radius, color="0.45"):
    u, v = np.mgrid[0:2 * np.pi:16j, 0:np.pi:9j]
    ax.plot_wireframe(center[0] + radius * np.cos(u) * np.sin(v), center[1] + radius * np.sin(u) * np.sin(v),
                      center[2] + radius * np.cos(v), color=color, linewidth=0.4)


def write_plot(rec: FlightRecord, path: str | Path) -> None:
    sc = rec.scenario
    pos = rec["pos_m"]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(12, 6))
    if sc.guidance == "apf2d":
        ax = fig.add_subplot(1, 2, 1)
        for o in sc.obstacles:
            ax.add_patch(plt.Circle(o.center_m[:2], o.radius_m, color="0.6"))
        c = sc.corridor
        ax.add_patch(plt.Rectangle((-c.x_half_m, -c.y_half_m), 2 * c.x_half_m, 2 * c.y_half_m,
                                   fill=False, linewidth=2))
        ax.plot(pos[:, 0, 0], pos[:, 0, 1], label="vehicle 0")
        ax.plot(*sc.waypoints_m[:, :2].T, "r*", markersize=12, label="goal")
        ax.set_aspect("equal")
        ax.set_xlabel("east (m)"); ax.set_ylabel("north (m)")
    else:
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        for o in sc.obstacles:
            _sphere(ax, o.center_m, o.radius_m)
        for i, vid in enumerate(rec.vehicle_ids):
            ax.plot(pos[:, i, 0], pos[:, i, 1], pos[:, i, 2], linewidth=1.0, label=f"vehicle {vid}")
        ax.plot(*sc.waypoints_m.T, "r*--", markersize=10, linewidth=0.6, label="waypoints")
        ax.set_xlabel("east (m)"); ax.set_ylabel("north (m)"); ax.set_zlabel("up (m)")
    ax.set_title(f"{sc.name}, seed {rec.seed}")
    ax.legend(fontsize=7, loc="upper left")
    ax2 = fig.add_subplot(1, 2, 2)
    t = rec.times
    if len(rec.vehicle_ids) > 1:
        ax2.plot(t, rec["separation_m"].min(axis=1), label="min separation (m)")
    if sc.obstacles:
        ax2.plot(t, rec["obstacle_clearance_m"].min(axis=1), label="min obstacle clearance (m)")
    if sc.corridor is not None:
        ax2.plot(t, rec["wall_clearance_m"].min(axis=1), label="min wall clearance (m)")
    ax2.axhline(0.0, color="k", linewidth=0.5)
    ax2.set_xlabel("simulated time (s)")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


class PlotSink(RecordSink):
    """The figure of the whole run, drawn at the end to ``path`` (a .png)."""

    def __init__(self, path: str | Path) -> None:
        self.path = path
        self._written = False

    def end(self, record: FlightRecord) -> None:
        write_plot(record, self.path)
        self._written = True

    def outputs(self) -> list[Output]:
        return [("plot", str(self.path))] if self._written else []
