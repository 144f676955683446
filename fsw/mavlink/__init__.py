"""fsw.mavlink — the PX4-compatible MAVLink 2 edge of one vehicle, one module per protocol.

- :mod:`fsw.mavlink.endpoint`: :class:`~fsw.mavlink.endpoint.MavlinkEndpoint`, the protocols composed.
- :mod:`fsw.mavlink.link`: the UDP link, the encoder, the vehicle snapshot and STATUSTEXTs; the
  :class:`~fsw.mavlink.link.VehiclePort` the endpoint talks through and the
  :class:`~fsw.mavlink.link.VehicleSnapshot` it reads.
- :mod:`fsw.mavlink.streams` (PX4's mavlink_main.cpp rates), :mod:`fsw.mavlink.commands` (COMMAND_LONG /
  COMMAND_INT), :mod:`fsw.mavlink.mission` (mavlink_mission.cpp), :mod:`fsw.mavlink.parameters`
  (mavlink_parameters.cpp).
- :mod:`fsw.mavlink.bridge`: the endpoint wired to the flight software's tick.
- :mod:`fsw.mavlink.modes`: flight phase -> PX4 custom mode / MAV_STATE / landed state table.
- :mod:`fsw.mavlink.geo`: ENU <-> WGS-84 about the home origin, ENU -> NED.
- :mod:`fsw.mavlink.frames`: attitude and body rates ENU/FLU -> NED/FRD (quaternion, Euler angles).

Units: SI; ENU metres about home inside fsw; degE7, mm, cm/s NED only on the wire.
"""
