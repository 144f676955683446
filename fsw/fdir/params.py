"""FDIR parameters, for the lead to merge into :mod:`fsw.params`.

PX4 names where PX4 has the concept (BAT_LOW_THR, BAT_CRIT_THR, COM_DL_LOSS_T, NAV_DLL_ACT,
GF_MAX_HOR_DIST, GF_MAX_VER_DIST); FD_ for the rest. FD_TILT_MAX and FD_TILT_TTRI stand for
PX4's FD_FAIL_R / FD_FAIL_P and FD_FAIL_R_TTRI, folded into one tilt angle. PX4's defaults
of 0 for GF_MAX_HOR_DIST / GF_MAX_VER_DIST disable its fence; here the fence is always on
(300 m suits missions of ~120 m; the 120 m ceiling is the usual regulatory limit). GF_ACTION is PX4's
(0 none, 1 warning, 2 hold, 3 return, 4 terminate, 5 land), answering all three fences; its default here
is 3 (return), which fsil flew before the parameter existed, where PX4's is 2 (hold). GF_FENCE_MARGIN is
fsil's (PX4 has none): the uploaded zones' breach distance, 0 = any.
"""
from __future__ import annotations

from fsw.paramdef import ParamDef

PARAMS: tuple[ParamDef, ...] = (
    # Watchdog and heartbeat.
    ParamDef("FD_WDG_MISSES", 3, "-", 1, 100, "Consecutive missed rate-group deadlines that raise a watchdog fault",
             integer=True),
    ParamDef("FD_HB_GRACE", 2.0, "s", 0.0, 60.0, "Start-up grace before a sensor that was never heard times out"),
    ParamDef("FD_SNS_JIT_K", 1.5, "-", 0.0, 20.0, "Sensor heartbeat jitter allowance, in sensor periods"),
    ParamDef("FD_SNS_JIT_MIN", 0.05, "s", 0.0, 10.0, "Minimum sensor heartbeat jitter allowance"),
    ParamDef("FD_RATE_WIN", 1.0, "s", 0.1, 60.0, "Sensor update-rate check: the window its fresh frames are counted over"),
    ParamDef("FD_RATE_MIN", 0.5, "-", 0.0, 1.0,
             "Sensor update-rate check: fraction of the frames due in the window below which the rate is low"),
    ParamDef("FD_RATE_FRAMES", 5, "-", 1, 1000,
             "Sensor update-rate check: sensors due fewer frames than this in a window are not checked", integer=True),
    ParamDef("FD_CM_SIL", 0.025, "s", 0.005, 1.0,
             "Every sensor silent this long at once: a common outage (their bus), sensor timeouts held"),
    ParamDef("FD_CM_TOUT", 0.3, "s", 0.01, 10.0, "A common outage of every sensor longer than this is a fault"),
    ParamDef("FD_SNS_LAT", 0.05, "s", 0.0, 10.0,
             "A sample older than this on arrival (its time of validity; GPS fixes excepted) is late"),
    ParamDef("FD_BUS_ERR", 5, "-", 1, 10000, "Frames dropped by the bus node within FD_BUS_WIN that make a bus fault",
             integer=True),
    ParamDef("FD_BUS_WIN", 1.0, "s", 0.01, 60.0, "The window the bus node's dropped frames are counted over"),
    ParamDef("COM_DL_LOSS_T", 10.0, "s", 1.0, 300.0, "GCS heartbeat silence after which the data link is lost"),
    ParamDef("NAV_DLL_ACT", 2, "-", 0, 3, "Action on GCS link loss: 0 none, 2 return (RTL), 3 land", integer=True,
             values=(0, 2, 3)),   # PX4's 1 (hold), 5 (terminate) and 6 (lockdown) have no flight phase here
    # Kalman (innovation) detector.
    ParamDef("FD_NIS_WIN", 20, "samples", 1, 1000, "NIS sliding-window length per measurement channel",
             integer=True),
    ParamDef("FD_NIS_PFA", 1e-7, "-", 1e-12, 0.5, "False-alarm probability per full NIS window"),
    # Limit checker.
    ParamDef("BAT_LOW_THR", 0.15, "-", 0.12, 0.5, "Battery remaining fraction below which it is low (RTL)"),
    ParamDef("BAT_CRIT_THR", 0.07, "-", 0.05, 0.5, "Battery remaining fraction below which it is critical (land)"),
    ParamDef("GF_MAX_VER_DIST", 120.0, "m", 1.0, 10000.0, "Geofence ceiling: maximum altitude above home"),
    ParamDef("GF_MAX_HOR_DIST", 300.0, "m", 1.0, 10000.0, "Geofence: maximum horizontal distance from home"),
    ParamDef("GF_ACTION", 3, "-", 0, 5,
             "Geofence violation action: 0 none, 1 warning, 2 hold, 3 return (RTL), 4 terminate, 5 land",
             integer=True),   # PX4's values; PX4's default is 2 (hold), fsil's 3 keeps the return it always flew
    ParamDef("GF_FENCE_MARGIN", 0.0, "m", 0.0, 100.0,
             "Geofence: how far beyond an uploaded zone's edge the position may be before the breach"),
    ParamDef("FD_ALT_MIN", 2.0, "m", 0.0, 1000.0, "Minimum altitude above home while in flight"),
    ParamDef("FD_TILT_MAX", 60.0, "deg", 1.0, 180.0, "Tilt angle beyond which attitude control is lost"),
    ParamDef("FD_TILT_TTRI", 0.3, "s", 0.0, 10.0, "Time the tilt must stay beyond FD_TILT_MAX to trigger"),
    ParamDef("FD_SPD_MAX", 15.0, "m/s", 0.1, 100.0, "Maximum horizontal ground speed"),
    ParamDef("FD_LIM_TTRI", 1.0, "s", 0.0, 60.0, "Time a battery, altitude, speed or fence limit must persist"),
)
