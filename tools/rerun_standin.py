"""A small stand-in recording for developing tools/rerun_screenshot.py without a flight.

Usage: python tools/rerun_standin.py OUT.rrd

It logs what the real sink logs in shape only (no flight software runs): a world with two
ellipsoid obstacles, waypoints and home; one drone on a circle with its trail and velocity
arrow; position error and battery as time series; flight-phase and FDIR events as a TextLog;
and a default blueprint (3-D view, one time-series panel per concern, the text log). Units:
metres (ENU), seconds of sim_time, volts. Deterministic: no random numbers, no wall time.
"""
import math
import sys

import numpy as np
import rerun as rr
import rerun.blueprint as rrb


def blueprint() -> rrb.Blueprint:
    """3-D view on the left; time series and the event log stacked on the right."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world", origin="/world"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="position error [m]", origin="/series/position_error"),
                rrb.TimeSeriesView(name="battery [V]", origin="/series/battery"),
                rrb.TextLogView(name="events", origin="/events"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="sim_time", play_state="following", state="collapsed"),
        collapse_panels=True,
    )


def main(out: str) -> None:
    rec = rr.RecordingStream("fsil-standin", recording_id="standin")
    rec.save(out, default_blueprint=blueprint())
    rec.log("/world/obstacles", rr.Ellipsoids3D(centers=[[20, 5, 8], [-10, 15, 6]],
                                                half_sizes=[[3, 3, 3], [2, 4, 2]],
                                                fill_mode="solid", colors=[[200, 80, 60], [200, 140, 60]]),
            static=True)
    rec.log("/world/waypoints", rr.Points3D([[30, 0, 10], [0, 30, 10], [-30, 0, 10], [0, -30, 10]],
                                            radii=0.8, colors=[60, 160, 220]), static=True)
    rec.log("/world/home", rr.Points3D([[0, 0, 0]], radii=1.2, colors=[80, 200, 80]), static=True)
    n, dt = 600, 0.1
    t = np.arange(n) * dt
    pos = np.stack([30 * np.cos(t / 10), 30 * np.sin(t / 10), 10 - 10 * np.exp(-t / 5)], axis=1)
    vel = np.gradient(pos, dt, axis=0)
    times = [rr.TimeColumn("sim_time", duration=t), rr.TimeColumn("tick", sequence=np.arange(n))]
    rec.send_columns("/world/drone0/position", indexes=times,
                     columns=rr.Points3D.columns(positions=pos).partition([1] * n))
    rec.send_columns("/world/drone0/velocity", indexes=times,
                     columns=rr.Arrows3D.columns(origins=pos, vectors=vel).partition([1] * n))
    for k in range(0, n, 10):
        rec.set_time("sim_time", duration=float(t[k]))
        rec.set_time("tick", sequence=k)
        rec.log("/world/drone0/trail", rr.LineStrips3D([pos[: k + 1]], colors=[250, 250, 250]))
    rec.send_columns("/series/position_error", indexes=times,
                     columns=rr.Scalars.columns(scalars=0.3 + 0.2 * np.sin(t) + (t > 26.5) * 1.5))
    rec.send_columns("/series/battery", indexes=times, columns=rr.Scalars.columns(scalars=16.8 - 0.02 * t))
    events = [(0.0, "phase TAKEOFF", rr.TextLogLevel.INFO), (8.0, "phase MISSION", rr.TextLogLevel.INFO),
              (26.5, "fault injected gps:off:0", rr.TextLogLevel.CRITICAL),
              (27.1, "FDIR gps lost -> SAFE_MODE", rr.TextLogLevel.ERROR),
              (27.2, "phase SAFE_MODE", rr.TextLogLevel.WARN), (55.0, "touchdown", rr.TextLogLevel.INFO)]
    for ts, text, level in events:
        rec.set_time("sim_time", duration=ts)
        rec.set_time("tick", sequence=int(math.floor(ts / dt)))
        rec.log("/events", rr.TextLog(text, level=level))
    rec.disconnect()


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: rerun_standin.py OUT.rrd")
    main(sys.argv[1])
