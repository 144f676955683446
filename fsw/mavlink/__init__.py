"""fsw.mavlink — the PX4-compatible MAVLink 2 endpoint (protocol core; not yet wired to fsw.launch).

- :mod:`fsw.mavlink.endpoint`: :class:`~fsw.mavlink.endpoint.MavlinkEndpoint`, the
  :class:`~fsw.mavlink.endpoint.VehiclePort` it talks through and the
  :class:`~fsw.mavlink.endpoint.VehicleSnapshot` it reads.
- :mod:`fsw.mavlink.modes`: flight phase -> PX4 custom mode / MAV_STATE / landed state table.
- :mod:`fsw.mavlink.geo`: ENU <-> WGS-84 about the home origin, ENU -> NED.
- :mod:`fsw.mavlink.frames`: attitude and body rates ENU/FLU -> NED/FRD (quaternion, Euler angles).

Units: SI; ENU metres about home inside fsw; degE7, mm, cm/s NED only on the wire.
"""
