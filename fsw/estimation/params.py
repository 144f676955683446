"""The navigation estimator's parameters (declared here, merged into :mod:`fsw.params` by the lead).

PX4 EKF2 names are used where EKF2 has the concept. Two differ in unit from PX4 and say so:
``EKF2_ACC_NOISE`` is a noise *density* here (m/s²/√Hz), and ``EKF2_NOAID_TOUT`` is in
seconds (PX4: microseconds), because every time in fsw is simulated seconds.
Every one is launch-only (``ParamDef.launch_only``): the navigator takes them when it is built,
and a set over MAVLink is answered with a STATUSTEXT saying it applies at the next launch.
The ``EKF2_*_NOISE`` measurement parameters are floors under the receiver's reported
1-σ accuracies, as in EKF2; the baro reports no accuracy, so ``EKF2_BARO_NOISE`` is its σ.

Why the GPS noise values are what they are. Each GPS has a lane of its own (see
:mod:`fsw.estimation.navigator`), and FDIR's windowed NIS test on that lane's innovations must
show a receiver whose position drifts slowly (its velocity still honest) within 10 s, while a
healthy receiver's never crosses the threshold. The noise a lane assumes is therefore the part
of the receiver's error that its innovations actually show:

- ``EKF2_GPS_V_NOISE`` 0.05 m/s (PX4: 0.3): below a u-blox receiver's honest s_acc (≈ 0.07),
  so the reported value is used. A lane's position follows a drift only as far as its
  velocity noise lets it: behind a drift of rate r its lag settles at r·σ_p/σ_v and its
  position NIS rises by r²/σ_v² per fix. With 0.3 m/s a 0.3 m/s drift adds 1 per fix and
  is never detected.
- ``EKF_GPS_HACC_SC`` 0.5 with ``EKF2_GPS_P_NOISE`` 0.4 m (PX4: 0.5 and no factor): h_acc is
  the absolute error, most of it slow (atmosphere, multipath: σ ≈ 0.7 of 0.79 m), and the lane
  follows that part horizontally; its innovations show mainly the fast part (≈ 0.3 m). Told
  the whole h_acc, a lane averages positions as if they were white, follows a drift with a
  time constant σ_p/σ_v ≈ 11 s and shows a 0.3 m/s drift only 10–17 s after it starts; with
  about half of it, ≈ 6 s, and 4–10 s (median 5.4 s over 30 simulated flights).
- ``EKF_GPS_VACC_SC`` 2: vertically it is the other way round. The baro holds the height, so
  the GPS height's offset from the baro (σ ≈ v_acc, slow, and the atmospheric part shared by
  both receivers) shows in every innovation of a window: told only v_acc, a 2–3 σ excursion
  of that offset pushed both receivers' NIS over the threshold at once. Twice v_acc keeps a
  4 σ excursion under it and keeps the height on the baro (≈ 0.5 m offset) rather than on the
  GPS height (≈ 1.3 m). Raising ``EKF2_BARO_NOISE`` instead would do the first but not the
  second.
"""
from __future__ import annotations

from dataclasses import replace

from fsw.paramdef import ParamDef

_PARAMS: tuple[ParamDef, ...] = (
    # Process model.
    ParamDef("EKF2_ACC_NOISE", 0.1, "m/s^2/sqrt(Hz)", 0.0, 10.0,
             "Accelerometer white-noise density (per-sample sigma = density/sqrt(dt))"),
    ParamDef("EKF_ACC_BIAS_ALW", 0.05, "m/s^2/sqrt(Hz)", 0.0, 10.0,
             "Extra white acceleration density allowed for unmodelled accelerometer bias"),
    # Measurement noise floors and innovation gates.
    ParamDef("EKF2_GPS_P_NOISE", 0.4, "m", 0.01, 10.0, "Floor under the GPS position noise (scaled h_acc, v_acc)"),
    ParamDef("EKF_GPS_HACC_SC", 0.5, "-", 0.1, 1.0,
             "Fraction of the GPS reported horizontal accuracy taken as its sample-to-sample noise"),
    ParamDef("EKF_GPS_VACC_SC", 2.0, "-", 0.1, 5.0,
             "Factor on the GPS reported vertical accuracy taken as its noise (its baro offset is slow)"),
    ParamDef("EKF2_GPS_V_NOISE", 0.05, "m/s", 0.01, 5.0, "Floor under the GPS reported speed accuracy"),
    ParamDef("EKF2_BARO_NOISE", 1.0, "m", 0.01, 15.0, "Barometric altitude measurement noise (1-sigma)"),
    ParamDef("EKF2_GPS_P_GATE", 5.0, "SD", 1.0, 100.0, "GPS position innovation gate, per axis"),
    ParamDef("EKF2_GPS_V_GATE", 5.0, "SD", 1.0, 100.0, "GPS velocity innovation gate, per axis"),
    ParamDef("EKF2_BARO_GATE", 5.0, "SD", 1.0, 100.0, "Baro altitude innovation gate"),
    ParamDef("EKF2_REQ_NSATS", 6.0, "-", 0.0, 50.0, "Satellites a 3-D GPS fix needs before it is used", integer=True),
    # Delayed fusion.
    ParamDef("EKF_HORIZON", 0.5, "s", 0.05, 5.0, "History kept for fusing delayed measurements"),
    # Initialisation.
    ParamDef("EKF_INIT_POS_SD", 1.0, "m", 0.01, 100.0, "Minimum initial position 1-sigma per axis"),
    ParamDef("EKF_INIT_VEL_SD", 0.5, "m/s", 0.01, 50.0, "Minimum initial velocity 1-sigma per axis"),
    # Health.
    ParamDef("EKF2_NOAID_TOUT", 5.0, "s", 0.1, 60.0, "Longest dead-reckoning without position aiding"),
    ParamDef("EKF_POS_SD_MAX", 10.0, "m", 0.1, 1000.0, "Position 1-sigma above which the EKF is unhealthy"),
    ParamDef("EKF_VEL_SD_MAX", 3.0, "m/s", 0.1, 100.0, "Velocity 1-sigma above which the EKF is unhealthy"),
    # IMU loss: the range check and the prediction without an IMU.
    ParamDef("EKF_IMU_ACC_MAX", 78.5, "m/s^2", 5.0, 200.0,
             "Largest specific force a healthy IMU can report on this vehicle (8 g); beyond it a sample is rejected"),
    ParamDef("EKF_CST_ACC_NSD", 3.0, "m/s^2/sqrt(Hz)", 0.1, 50.0,
             "Process-noise density of the zero-acceleration prediction used while no IMU is healthy"),
    ParamDef("EKF_IMU_TOUT", 0.05, "s", 0.005, 1.0, "An IMU silent for this long is not healthy"),
    ParamDef("EKF_GPS_TOUT", 0.5, "s", 0.1, 10.0, "A GPS without a usable fix for this long is not healthy"),
    ParamDef("EKF_BARO_TOUT", 0.2, "s", 0.02, 10.0, "A baro silent for this long is not healthy"),
)

# The navigator takes every one of its settings at launch (its lanes' noise, gates, horizon and
# timeouts are built into the filters then): each is launch-only (PX4's reboot_required).
PARAMS: tuple[ParamDef, ...] = tuple(replace(p, launch_only=True) for p in _PARAMS)
