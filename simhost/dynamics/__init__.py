"""Plants, vectorised over the N vehicles of a run.

Interface (every plant): :class:`~simhost.dynamics.plant.Plant` — its ``state_layout`` (the named
columns of its N×S ``state``) and ``actuator_layout`` (the kind, labels and unit of its N×M
command), ``pos`` and ``vel`` (N×3 views of the state, ENU, m and m/s), ``step(dt_s, command,
wind_mps)`` with ``command`` N×M and ``wind_mps`` N×3 (the air's velocity, ENU, m/s) held constant
over the step (zero-order hold), ``imu_truth(dt_s)`` (the specific force and body rates an ideal
IMU reads over the base tick just ended, body FLU) and ``rotor_thrust_n(command)`` (N, for the
battery).

- :class:`~simhost.dynamics.point_mass.PointMassPlant`: seed §2, command = total
  thrust vector (N, ENU, gravity modelled), RK4; no attitude (body = ENU, body rates zero).
- :class:`~simhost.dynamics.kinematic.KinematicPlant`: an ideal velocity loop,
  command = velocity (m/s); the seed's 2-D corridor.

A rigid-body plant (state [p, v, q, ω], four motor commands) slots in beside them: the world loop
(:mod:`simhost.loop`) reads only this interface.
"""
