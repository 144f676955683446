"""Estimation: the navigation filter that turns sensor frames into position and velocity, and the
6-DOF quad's attitude filter.

Interface:

- :mod:`fsw.estimation.navigator`: :class:`~fsw.estimation.navigator.Navigator` takes the
  :class:`~fsw.interface.SensorFrames` of each control tick (``step(t_s, frames)``) and
  returns a :class:`~fsw.estimation.navigator.NavSolution`: position (ENU, m), velocity
  (ENU, m/s), their variances (m², m²/s²), the innovations of every GPS and baro instance
  this tick, the EKF-health flag and the sources being fused. It runs one lane per GPS
  receiver, each fusing only its own receiver (and the baro), and judges each receiver
  in its own lane; the solution is the selected receiver's lane. ``enable("gps1", False)``
  is FDIR's isolation and failover handle.
- :mod:`fsw.estimation.kalman`: the six-state [p; v] linear Kalman filter (accelerometer as
  control input, Joseph-form updates), run as three exactly independent per-axis 2×2
  filters, with exact fusion of delayed measurements by rewind and replay, and the
  :class:`~fsw.estimation.kalman.Innovation` record.
- :mod:`fsw.estimation.params`: ``PARAMS``, the estimator's parameter declarations.
- :mod:`fsw.estimation.attitude`: the 6-DOF quad's attitude filter (complementary, gyro bias,
  accel and mag corrections; attitude body FLU → ENU, bias-corrected rates, innovations) and its
  ATT_* ``PARAMS``; :mod:`fsw.estimation.attitude_component`: the ``estimate_attitude`` member, whose
  estimate the navigator uses to rotate the IMU's specific force into ENU (``body_to_enu``).

Times are simulated seconds; the filter runs on the IMU samples' clock.
"""
