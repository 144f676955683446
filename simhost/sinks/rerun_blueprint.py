"""The default blueprint of an fsil recording: how it opens in the rerun viewer.

Interface: :func:`default_blueprint` ``(rrb, record) -> rrb.Blueprint`` (``rrb`` is ``rerun.blueprint``,
passed in so that this module never imports rerun itself).

Layout (docs/rerun.md): on the left the 3-D world (ENU) above the event logs, in tabs — the faults first
(warnings and worse only: the first injected fault, the first FDIR fault and the recovery are its first
lines), then every flight-phase and FDIR event, then the MAVLink acks; on the right one time-series panel
per concern: position error (estimate − truth), formation error (three vehicles or more), thrust or motor
commands, their saturation, battery, NIS over its χ² threshold, and the rig (scheduler slips, longest
cycle, CAN bus load) in tabs. The time panel opens on the ``sim_time`` timeline; the blueprint and
selection panels start collapsed.
"""
from __future__ import annotations

from typing import Any

from simhost.record import FlightRecord

FAULT_LEVELS = ["WARN", "ERROR", "CRITICAL"]


def default_blueprint(rrb: Any, record: FlightRecord) -> Any:
    """The blueprint sent with every recording (see the module docstring)."""
    logs = rrb.Tabs(
        rrb.TextLogView(origin="/events", name="Faults (warnings and worse)",
                        rows=rrb.TextLogRows(filter_by_log_level=FAULT_LEVELS)),
        rrb.TextLogView(origin="/events", name="Flight phases and FDIR"),
        rrb.TextLogView(origin="/rig/mavlink", name="MAVLink commands and acks"),
    )
    left = rrb.Vertical(rrb.Spatial3DView(origin="/world", name="World (ENU, m)"), logs, row_shares=[3, 2])
    plots = [rrb.TimeSeriesView(origin="/plots/position_error", name="Position error, estimate − truth (m)")]
    if len(record.vehicle_ids) >= 3:
        plots.append(rrb.TimeSeriesView(origin="/plots/formation_error", name="Formation error (m)"))
    kind = record.plant_layout.get("actuator", {}).get("kind", "thrust")
    unit = record.plant_layout.get("actuator", {}).get("unit", "")
    plots.append(rrb.TimeSeriesView(origin="/plots/actuator", name=f"Actuator commands: {kind} ({unit})"))
    if kind in ("thrust", "motors"):
        plots.append(rrb.TimeSeriesView(origin="/plots/saturation", name="Saturation (1 = at the limit)"))
    plots.append(rrb.TimeSeriesView(origin="/plots/battery", name="Battery remaining (0..1)"))
    plots.append(rrb.TimeSeriesView(origin="/plots/nis", name="NIS / χ² threshold (fires above 1)"))
    plots.append(rrb.Tabs(
        rrb.TimeSeriesView(origin="/plots/rig/scheduler_slips", name="Scheduler slips"),
        rrb.TimeSeriesView(origin="/plots/rig/cycle_time_max_ms", name="Longest cycle (ms, wall)"),
        rrb.TimeSeriesView(origin="/plots/rig/can_load", name="CAN bus load (of 1 Mbit/s)"),
    ))
    # The blueprint tree and the selection panel start collapsed (the views get the width); the time panel
    # stays open on sim_time, where a run is scrubbed.
    return rrb.Blueprint(rrb.Horizontal(left, rrb.Vertical(*plots), column_shares=[3, 2]),
                         rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline="sim_time", state="expanded"))
