"""fsw — the flight software, one instance per vehicle.

Published interface (the only names simhost may use):

- ``fsw.interface``: the typed messages that cross the vehicle boundary
  (:class:`~fsw.interface.VehicleConfig` at launch, :class:`~fsw.interface.FswInputs`
  in and :class:`~fsw.interface.FswOutputs` out on every control tick, and the
  radio :class:`~fsw.interface.NeighborMsg`).
- ``fsw.params``: the parameter table (name, default, unit, min, max,
  description, launch-only or live) and :class:`~fsw.params.ParamStore`.
- ``fsw.launch``: :func:`fsw.launch.launch` builds one vehicle's flight software.

Everything else is internal: ``fsw.topology`` (one vehicle's components, wired by their
ports, :mod:`fsw.ports`, into the rate groups), the components' rooms (``fsw.ingest``,
``fsw.estimation``, ``fsw.fdir``, ``fsw.mode``, ``fsw.control``, ``fsw.guidance``,
``fsw.formation``, ``fsw.telemetry``, ``fsw.power``, ``fsw.fsm``, ``fsw.scheduler``) and the
edges (``fsw.bus``, ``fsw.mavlink``, ``fsw.computer``). fsw never imports simhost: it must be replaceable
by someone else's flight software speaking the same interface.

Frames and units: SI throughout; world frame ENU (x east, y north, z up, metres)
with its origin at home.
"""
