"""Mode: the operator's commands, the hold latch, home, and the one path into the flight-phase machine.

Modules:

- :mod:`fsw.mode.commander`: :class:`~fsw.mode.commander.Commander`, the ``mode`` member of
  rg_100hz: decides the operator's commands, hands the machine its queued events and its TICK,
  takes every recovery action that concerns the flight phase (``recover``), and logs the
  machine's transitions to the components that follow them.
- :mod:`fsw.mode.hold`: :class:`~fsw.mode.hold.HoldLatch`, the pause in place (PX4's AUTO.LOITER).
- :mod:`fsw.mode.home`: :class:`~fsw.mode.home.Home`, the one place home is written.
- :mod:`fsw.mode.offboard`, :mod:`fsw.mode.orbit`, :mod:`fsw.mode.follow`: the set-point sources beside the
  hold (PX4's OFFBOARD, POSCTL.ORBIT, AUTO.FOLLOW_TARGET); :mod:`fsw.mode.guided`: the commander's decisions for
  the orbit and follow-me.
"""
