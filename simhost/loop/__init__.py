"""The one world loop: a world, a transport to the flight software, and a clock policy.

- :mod:`~simhost.loop.world`: :class:`~simhost.loop.world.World`, everything physical of a run
  (plant, wind, geometry and monitors, sensors, fault injectors, radio, operator) and its flight
  record, stepped one base tick at a time; ``sense``, ``tick_inputs``, ``take``, ``record_row``,
  ``step_plant``, ``advance``, ``finish``.
- :mod:`~simhost.loop.transport`: the :class:`~simhost.loop.transport.Transport` protocol
  (``start``, ``fly(k, TickInputs) -> FleetTick``, ``finish``, ``close``); the transports are in
  :mod:`simhost.fleet` (in memory, virtual CAN, processes: lockstep) and :mod:`simhost.freerun`
  (processes, free-running).
- :mod:`~simhost.loop.clock`: the :class:`~simhost.loop.clock.ClockPolicy` protocol and its three
  policies, :class:`~simhost.loop.clock.Lockstep`, :class:`~simhost.loop.clock.Paced` and
  :class:`~simhost.loop.clock.FreeRunning`, each stating its late-tick rule.
- :mod:`~simhost.loop.loop`: :class:`~simhost.loop.loop.Loop`, the loop itself.

``simhost.runner.LockstepRunner``, ``simhost.freerun.FreeRunner`` and ``simhost.serve.serve`` are
thin names over it: which transport, which clock policy.
"""
