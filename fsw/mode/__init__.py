"""Mode: the operator's commands, the hold latch, home, and the one path into the flight-phase machine.

Modules:

- :mod:`fsw.mode.commander`: :class:`~fsw.mode.commander.Commander`, the ``mode`` member of
  rg_100hz: decides the operator's commands, hands the machine its queued events and its TICK,
  takes every recovery action that concerns the flight phase (``recover``), and logs the
  machine's transitions to the components that follow them.
- :mod:`fsw.mode.hold`: :class:`~fsw.mode.hold.HoldLatch`, the pause in place (PX4's AUTO.LOITER).
- :mod:`fsw.mode.home`: :class:`~fsw.mode.home.Home`, the one place home is written.
"""
