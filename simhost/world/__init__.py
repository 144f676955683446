"""The world's geometry: spherical obstacles, an optional 2-D corridor, the ground, and the monitors.

Interface:
- :class:`~simhost.world.geometry.Geometry`: geometry (ENU, m) and ``enforce(pos, vel)``,
  the hard constraints (corridor clamp, ground), in place on the plant's views.
- :class:`~simhost.world.monitors.ContactMonitor`: per step, each vehicle's
  clearance to obstacles and walls and its separation from the others (m), and
  collision-onset events.
- :class:`~simhost.world.monitors.WaypointMonitor`: ground-truth mission progress.
"""
