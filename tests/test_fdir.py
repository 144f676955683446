"""FDIR (seed §9.2): the four detectors, the primary-fault latch and the recovery policy."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from fsw.fdir import (ActionKind, Fault, FdirManager, HeartbeatConfig, HeartbeatMonitor,
                      KalmanConfig, KalmanDetector, LimitChecker, LimitConfig, RecoveryAction,
                      RecoveryPolicy, RecoveryRule, Watchdog, WatchdogConfig, WatchPoint,
                      WpResult, WpState, default_watchpoints, instance_number, source_instance,
                      source_kind)
from fsw.fdir.params import PARAMS

DEFAULTS = {p.name: float(p.default) for p in PARAMS}
FAILOVER, ISOLATE = ActionKind.FAILOVER, ActionKind.ISOLATE
RTL, LAND, EMERGENCY, NONE = ActionKind.RTL, ActionKind.LAND, ActionKind.EMERGENCY, ActionKind.NONE


def manager(rate_hz: float = 10.0, **overrides: float) -> FdirManager:
    return FdirManager.from_params({**DEFAULTS, **overrides}, check_rate_hz=rate_hz)


def kinds(report) -> list[tuple[ActionKind, str | None]]:
    return [(a.kind, a.target) for a in report.actions]


# -- names and parameters -----------------------------------------------------------------

def test_source_names_parse_into_instance_and_kind():
    """Channels belong to their 1-based instance; links without a number are their own instance."""
    assert source_instance("gps1:pos") == "gps1" and source_kind("gps1:pos") == "gps"
    assert source_instance("radio:v3") == "radio:v3" and source_kind("radio:v3") == "radio"
    assert source_kind("rg50") == "rg" and source_kind("gcs") == "gcs"
    assert instance_number("imu2") == 2 and instance_number("gcs") == 0


def test_params_fit_mavlink_and_their_ranges():
    """Every name fits a 16-character param_id, every default is in range, names are unique."""
    names = [p.name for p in PARAMS]
    assert len(names) == len(set(names))
    for p in PARAMS:
        assert len(p.name) <= 16 and p.min <= p.default <= p.max, p.name
    assert DEFAULTS["BAT_LOW_THR"] == 0.15 and DEFAULTS["BAT_CRIT_THR"] == 0.07
    assert DEFAULTS["COM_DL_LOSS_T"] == 10.0 and DEFAULTS["NAV_DLL_ACT"] == 2


# -- Kalman detector ----------------------------------------------------------------------

@pytest.mark.parametrize("window,dof,p_fa", [(20, 1, 1e-7), (20, 3, 1e-7), (10, 2, 1e-3), (50, 3, 1e-5)])
def test_kalman_threshold_is_the_chi2_quantile_of_window_times_dof(window, dof, p_fa):
    """threshold = chi2.ppf(1 − p_fa, N·dof)."""
    kd = KalmanDetector(KalmanConfig(window, p_fa))
    kd.update("gps1:pos", 0.0, 1.0, dof)
    assert kd.threshold("gps1:pos") == pytest.approx(chi2.ppf(1.0 - p_fa, window * dof), rel=1e-9)


def test_kalman_false_alarm_rate_matches_p_fa():
    """20 000 independent windows of true χ²(3) NIS fire at p_fa = 1e-2 within ±4.5 σ (binomial)."""
    n_windows, window, dof, p_fa = 20_000, 20, 3, 1e-2
    config = KalmanConfig(window, p_fa)
    samples = np.random.default_rng(2026).chisquare(dof, (n_windows, window))
    fires = 0
    for row in samples:
        kd = KalmanDetector(config)                  # a fresh window and an armed channel each time
        results = [kd.update("gps1:pos", 0.0, float(x), dof) for x in row]
        fires += results[-1] is not None
        assert all(r is None for r in results[:-1])  # the test starts only once the window is full
    sigma = math.sqrt(n_windows * p_fa * (1.0 - p_fa))
    assert abs(fires - n_windows * p_fa) < 4.5 * sigma


def test_kalman_biased_stream_fires_after_the_expected_number_of_samples():
    """NIS scaled by 5 after a full nominal window: the median delay is the mean-crossing count
    k* = ⌈(threshold − N·dof) / (4·dof)⌉ ± 1, every trial fires within one window, none early."""
    window, dof = 20, 3
    config = KalmanConfig(window, 1e-7)
    threshold = chi2.ppf(1.0 - config.p_fa, window * dof)
    k_star = math.ceil((threshold - window * dof) / (4 * dof))
    rng = np.random.default_rng(11)
    delays = []
    for _ in range(300):
        kd = KalmanDetector(config)
        assert all(kd.update("gps1:pos", 0.0, x, dof) is None for x in rng.chisquare(dof, window))
        k = 1
        while kd.update("gps1:pos", 0.0, 5.0 * rng.chisquare(dof), dof) is None:
            k += 1
        delays.append(k)
    assert abs(np.median(delays) - k_star) <= 1
    assert max(delays) <= window


def test_kalman_fault_names_the_instance_and_latches_per_channel():
    """One NIS_GPS_POS fault from gps1 per channel, latched for the flight; another channel is independent."""
    kd = KalmanDetector(KalmanConfig(5, 1e-3))
    faults = [kd.update("gps1:pos", 0.1 * i, 100.0, 3) for i in range(10)]
    raised = [f for f in faults if f is not None]
    assert len(raised) == 1 and raised[0].fault_id == "NIS_GPS_POS" and raised[0].source == "gps1"
    assert raised[0].detector == "kalman" and raised[0].t_s == pytest.approx(0.4)
    baro = [kd.update("baro1", 0.0, 100.0, 1) for _ in range(5)]
    assert baro[-1] is not None and baro[-1].fault_id == "NIS_BARO"
    assert all(kd.update("gps1:pos", 2.0, 100.0, 3) is None for _ in range(5))   # still latched


def test_kalman_max_ratio_is_the_largest_window_sum_over_threshold():
    """max_ratio = max over full windows of Σ NIS / threshold."""
    kd = KalmanDetector(KalmanConfig(3, 1e-3))
    stream = [1.0, 2.0, 6.0, 1.0, 1.0]
    for x in stream:
        kd.update("baro1", 0.0, x, 1)
    best = max(sum(stream[i:i + 3]) for i in range(3))
    assert kd.max_ratio("baro1") == pytest.approx(best / kd.threshold("baro1"))
    assert kd.max_ratios() == {"baro1": kd.max_ratio("baro1")}


def test_kalman_non_finite_nis_fires_at_once():
    """A NaN NIS (a diverged filter) fires on its first sample, before the window fills."""
    kd = KalmanDetector(KalmanConfig(20, 1e-7))
    assert kd.update("gps1:vel", 0.0, float("nan"), 3) is not None


# -- heartbeat monitor ---------------------------------------------------------------------

def test_heartbeat_fires_exactly_when_the_gap_exceeds_period_plus_jitter():
    """Period 0.10 s + jitter 0.15 s: silent 0.25 s − 1 µs is fine, 0.25 s + 1 µs is a fault."""
    hb = HeartbeatMonitor(HeartbeatConfig(grace_s=0.0))
    hb.register("gps1", 0.10, 0.15, 0.0)
    hb.beat("gps1", 1.0, counter=1)
    assert hb.check(1.25 - 1e-6) == []
    [fault] = hb.check(1.25 + 1e-6)
    assert (fault.fault_id, fault.detector, fault.source) == ("HB_TIMEOUT", "heartbeat", "gps1")
    assert "0.250 s" in fault.reason and "period 0.100 s + jitter 0.150 s" in fault.reason


def test_heartbeat_repeated_counter_is_not_a_beat():
    """Frames whose counter does not change (a stuck sender) do not hold off the timeout."""
    hb = HeartbeatMonitor(HeartbeatConfig(grace_s=0.0))
    hb.register("imu1", 0.1, 0.1, 0.0)
    assert hb.beat("imu1", 0.0, counter=7)
    assert not any(hb.beat("imu1", 0.1 * i, counter=7) for i in range(1, 4))
    assert hb.repeats("imu1") == 3 and hb.last_fresh_s("imu1") == 0.0
    assert [f.source for f in hb.check(0.3)] == ["imu1"]


def test_heartbeat_one_fault_per_outage_and_rearmed_on_return():
    """A silent source faults once; a fresh beat ends the outage and a later outage faults again."""
    hb = HeartbeatMonitor(HeartbeatConfig(grace_s=0.0))
    hb.register("gps1", 0.1, 0.1, 0.0)
    hb.beat("gps1", 0.0)
    assert len(hb.check(0.3)) == 1 and hb.check(0.4) == [] and hb.in_outage("gps1")
    hb.beat("gps1", 0.5)
    assert not hb.in_outage("gps1") and hb.check(0.6) == []
    assert len(hb.check(0.71)) == 1


def test_heartbeat_sensor_gets_a_grace_and_a_link_arms_on_first_beat():
    """A never-heard sensor faults after grace + period + jitter; a never-heard link never does."""
    hb = HeartbeatMonitor(HeartbeatConfig(grace_s=2.0))
    hb.register("baro1", 0.1, 0.1, 0.0)
    hb.register("gcs", 1.0, 9.0, 0.0, arm_on_first_beat=True)
    assert hb.check(2.2 - 1e-6) == []
    assert [f.source for f in hb.check(2.2 + 1e-6)] == ["baro1"]
    assert hb.check(100.0) == []
    hb.beat("gcs", 100.0)
    assert [f.source for f in hb.check(110.0 + 1e-6)] == ["gcs"]


def _beats_at(hb: HeartbeatMonitor, source: str, times) -> list:
    """Beat at each time (counter = index) and check on the 100 Hz grid up to it; every fault raised."""
    faults = []
    for k, t in enumerate(times):
        hb.beat(source, t, k)
        faults += hb.check(t)
    return faults


def test_a_sensor_at_a_fifth_of_its_rate_is_rate_low_after_0_625_windows():
    """An IMU due at 100 Hz (FD_RATE_WIN 1 s, FD_RATE_MIN 0.5) delivers every frame for 2 s, then one in
    five (20 Hz: every gap, 50 ms, under its 60 ms timeout, so no HB_TIMEOUT): HB_RATE_LOW once the window
    holds fewer than 50 frames, i.e. when 0.8·x > 0.5 s, x = 0.625 s after the change; once only."""
    hb = HeartbeatMonitor(HeartbeatConfig(grace_s=0.0, rate_window_s=1.0, rate_min_frac=0.5))
    hb.register("imu1", 0.01, 0.05, 0.0)
    times = [k * 0.01 for k in range(200)] + [2.0 + k * 0.05 for k in range(40)]
    faults = _beats_at(hb, "imu1", times)
    assert [(f.fault_id, f.detector, f.source) for f in faults] == [("HB_RATE_LOW", "heartbeat", "imu1")]
    assert faults[0].t_s == pytest.approx(2.65)     # the first 20 Hz beat after 2.625 s


def test_the_rate_check_needs_a_whole_window_and_spares_slow_sensors_and_links():
    """No rate fault in the first window after the first beat (no history), nor for a 1 Hz sensor (due
    fewer than FD_RATE_FRAMES times a window), nor for a link; a sensor at its full rate raises nothing."""
    def monitor(source: str, period_s: float, jitter_s: float, link: bool = False) -> HeartbeatMonitor:
        hb = HeartbeatMonitor(HeartbeatConfig(grace_s=0.0, rate_window_s=1.0, rate_min_frac=0.5))
        hb.register(source, period_s, jitter_s, 0.0, arm_on_first_beat=link)
        return hb

    assert _beats_at(monitor("gps1", 0.1, 0.15), "gps1", [k * 0.1 for k in range(100)]) == []
    # 1 Hz, then one beat every 1.4 s (under its 2.5 s timeout): a third fewer, but due too few times to judge
    assert _beats_at(monitor("battery1", 1.0, 1.5), "battery1", [1.0 * k for k in range(5)] + [5.4, 6.8, 8.2]) == []
    # a link at a quarter of its rate, under its timeout: links are not rate-checked
    assert _beats_at(monitor("radio:v2", 0.02, 0.1, link=True), "radio:v2", [k * 0.08 for k in range(30)]) == []
    # an IMU slow from its first frame on: under a window of history it is not judged yet
    assert _beats_at(monitor("imu1", 0.01, 0.05), "imu1", [k * 0.05 for k in range(20)]) == []


# -- watchdog ------------------------------------------------------------------------------

def test_watchdog_fires_after_exactly_n_missed_deadlines_and_names_the_group():
    """FD_WDG_MISSES = 3 at 50 Hz: nothing at 3 periods after the last stroke, a fault just past."""
    wd = Watchdog(WatchdogConfig(misses=3))
    wd.register("rg50", 0.02, 0.0)
    wd.register("rg10", 0.1, 0.0)
    for k in range(51):
        wd.stroke("rg50", 0.02 * k)
        wd.stroke("rg10", 0.02 * k)
    assert wd.missed("rg50", 1.0 + 0.06) == 2 and wd.check(1.0 + 0.06) == []
    [fault] = wd.check(1.0 + 0.06 + 1e-6)
    assert (fault.fault_id, fault.detector, fault.source) == ("WDG_MISSED", "watchdog", "rg50")


def test_watchdog_does_not_repeat_and_rearms_on_stroke():
    """A hang raises one fault however long it lasts; after a stroke a new hang raises another."""
    wd = Watchdog(WatchdogConfig(misses=2))
    wd.register("rg50", 0.02, 0.0)
    assert len(wd.check(0.05)) == 1
    assert all(wd.check(0.05 + 0.02 * k) == [] for k in range(1, 50))
    wd.stroke("rg50", 2.0)
    assert wd.check(2.04) == [] and len(wd.check(2.041)) == 1


# -- limit checker -------------------------------------------------------------------------

def _checker(state: WpState = WpState.ACTIVE, persistence: int = 3) -> LimitChecker:
    wp = WatchPoint("BAT_LOW", "battery_remaining", "<", "BAT_LOW_THR", persistence, state,
                    "LIMIT_BAT_LOW", "battery low", "battery1")
    return LimitChecker([wp])


def test_limit_fires_on_the_nth_consecutive_true_and_false_resets():
    """Persistence 3: TRUE TRUE FALSE TRUE TRUE raises nothing; the third TRUE in a row fires once."""
    lc = _checker()
    seq = [0.1, 0.1, 0.5, 0.1, 0.1]
    assert all(lc.evaluate(float(i), {"battery_remaining": v}, DEFAULTS) == [] for i, v in enumerate(seq))
    [fault] = lc.evaluate(5.0, {"battery_remaining": 0.1}, DEFAULTS)
    assert (fault.fault_id, fault.detector, fault.source) == ("LIMIT_BAT_LOW", "limit", "battery1")
    assert lc.evaluate(6.0, {"battery_remaining": 0.1}, DEFAULTS) == []


def test_limit_stale_holds_the_count_and_never_fires():
    """Missing or None values are STALE: the run of TRUE results is kept, not extended."""
    lc = _checker()
    lc.evaluate(0.0, {"battery_remaining": 0.1}, DEFAULTS)
    lc.evaluate(1.0, {"battery_remaining": 0.1}, DEFAULTS)
    for t, values in ((2.0, {}), (3.0, {"battery_remaining": None})):
        assert lc.evaluate(t, values, DEFAULTS) == []
        assert lc.status("BAT_LOW").result is WpResult.STALE
        assert lc.status("BAT_LOW").consecutive_true == 2
    assert len(lc.evaluate(4.0, {"battery_remaining": 0.1}, DEFAULTS)) == 1


def test_limit_passive_records_without_a_fault_and_disabled_is_skipped():
    """PASSIVE evaluates (TRUE, fired) but raises nothing; DISABLED keeps no result."""
    passive, disabled = _checker(WpState.PASSIVE, 1), _checker(WpState.DISABLED, 1)
    for lc in (passive, disabled):
        assert lc.evaluate(0.0, {"battery_remaining": 0.01}, DEFAULTS) == []
    assert passive.status("BAT_LOW").result is WpResult.TRUE and passive.status("BAT_LOW").fired
    assert disabled.status("BAT_LOW").result is None
    passive.set_state("BAT_LOW", WpState.ACTIVE)
    assert len(passive.evaluate(1.0, {"battery_remaining": 0.01}, DEFAULTS)) == 1


def test_default_table_reads_thresholds_and_scales_persistence_with_rate():
    """Tilt persists 0.3 s (3 samples at 10 Hz, 15 at 50 Hz); thresholds come from the parameters."""
    at_10 = {wp.wp_id: wp for wp in default_watchpoints(LimitConfig(0.3, 1.0), 10.0)}
    at_50 = {wp.wp_id: wp for wp in default_watchpoints(LimitConfig(0.3, 1.0), 50.0)}
    assert at_10["TILT"].persistence == 3 and at_50["TILT"].persistence == 15
    assert at_10["BAT_LOW"].persistence == 10
    lc = LimitChecker(at_10.values())
    values = {"tilt_deg": 61.0, "alt_m": 121.0, "battery_remaining": 0.5, "flight_alt_m": None}
    fired = [f.fault_id for t in range(10) for f in lc.evaluate(0.1 * t, values, DEFAULTS)]
    assert fired == ["LIMIT_TILT", "LIMIT_ALT_MAX"]
    assert lc.status("ALT_MIN").result is WpResult.STALE


# -- manager: the latch --------------------------------------------------------------------

def test_manager_latches_the_first_fault_as_primary():
    """A gps1 timeout is primary; a later battery fault joins the history but is not primary."""
    fm = manager()
    fm.register_sensor("gps1", 0.1, 0.0)
    fm.beat("gps1", 0.0, 1)
    first = fm.check(2.5, {})
    assert first.new_primary is not None and first.new_primary.source == "gps1"
    later = [fm.check(2.6 + 0.1 * k, {"battery_remaining": 0.1}) for k in range(10)]
    assert later[-1].faults[0].fault_id == "LIMIT_BAT_LOW" and later[-1].new_primary is None
    assert fm.primary_fault == first.faults[0]
    assert [f.fault_id for f in fm.history] == ["HB_TIMEOUT", "LIMIT_BAT_LOW"]


_faults = st.builds(
    Fault,
    fault_id=st.sampled_from(["HB_TIMEOUT", "WDG_MISSED", "LIMIT_BAT_LOW", "LIMIT_BAT_CRIT", "NIS_GPS_POS"]),
    detector=st.sampled_from(["watchdog", "heartbeat", "limit", "kalman"]),
    source=st.sampled_from(["gps1", "gps2", "imu1", "imu2", "baro1", "battery1", "gcs", "rg50"]),
    t_s=st.floats(0.0, 1e3, allow_nan=False),
    reason=st.just("injected"),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(_faults, min_size=1, max_size=30))
def test_primary_never_changes_once_set(faults):
    """Over any fault sequence, primary_fault is the first fault and history is the sequence."""
    fm = manager()
    for fault in faults:
        report = fm.report(fault)
        assert fm.primary_fault is faults[0]
        assert (report.new_primary is not None) == (fault is faults[0])
    assert fm.history == tuple(faults)


# -- manager: recovery ---------------------------------------------------------------------

def test_gps1_loss_fails_over_and_gps2_loss_isolates_gps_and_declares_emergency():
    """gps1 silent → FAILOVER to gps2; gps2 silent too → ISOLATE gps + EMERGENCY."""
    fm = manager()
    for gps in ("gps1", "gps2"):
        fm.register_sensor(gps, 0.1, 0.0)
        fm.beat(gps, 2.4, 1)
    assert kinds(fm.check(2.5, {})) == []
    fm.beat("gps2", 2.6, 2)
    assert kinds(fm.check(2.7, {})) == [(FAILOVER, "gps2")]
    assert fm.health.active("gps") == "gps2"
    assert kinds(fm.check(3.0, {})) == [(ISOLATE, "gps"), (EMERGENCY, None)]
    assert fm.health.is_isolated("gps") and fm.primary_fault.source == "gps1"


def test_nis_fault_fails_over_and_a_later_fault_of_the_same_instance_is_already_handled():
    """gps1:pos NIS fault → FAILOVER gps2; the gps1 heartbeat fault that follows adds no action."""
    fm = manager(FD_NIS_WIN=5)
    for gps in ("gps1", "gps2"):
        fm.register_sensor(gps, 0.1, 0.0)
    reports = [fm.nis("gps1:pos", 0.1 * i, 500.0, 3) for i in range(5)]
    assert kinds(reports[-1]) == [(FAILOVER, "gps2")]
    fm.beat("gps2", 2.5, 1)
    late = fm.check(2.6, {})
    assert [f.source for f in late.faults] == ["gps1"] and late.actions == ()


def test_standby_loss_isolates_only_that_instance():
    """gps2 (standby) silent → ISOLATE gps2; then gps1 has no alternate → ISOLATE gps + EMERGENCY."""
    fm = manager()
    for gps in ("gps1", "gps2"):
        fm.register_sensor(gps, 0.1, 0.0)
    fm.beat("gps1", 2.5, 1)
    assert kinds(fm.check(2.6, {})) == [(ISOLATE, "gps2")]
    assert kinds(fm.check(3.0, {})) == [(ISOLATE, "gps"), (EMERGENCY, None)]


def test_losing_every_imu_declares_emergency():
    """imu1 silent → FAILOVER imu2; imu2 silent → ISOLATE every IMU (the navigator coasts on GPS and baro)
    and EMERGENCY: SAFE_MODE descends on that coast."""
    fm = manager()
    for imu in ("imu1", "imu2"):
        fm.register_sensor(imu, 0.004, 0.0)
    fm.beat("imu2", 2.08, 1)
    assert kinds(fm.check(2.1, {})) == [(FAILOVER, "imu2")]
    assert kinds(fm.check(2.2, {})) == [(ISOLATE, "imu"), (EMERGENCY, None)]


def test_battery_low_returns_and_critical_lands():
    """remaining < BAT_LOW_THR for FD_LIM_TTRI → RTL; < BAT_CRIT_THR → LAND."""
    fm = manager(rate_hz=10.0)
    actions = []
    for k, remaining in enumerate([0.14] * 10 + [0.06] * 10):
        actions += kinds(fm.check(0.1 * k, {"battery_remaining": remaining}))
    assert actions == [(RTL, None), (LAND, None)]


@pytest.mark.parametrize("code,expected", [(2, RTL), (3, LAND), (0, NONE)])
def test_gcs_loss_takes_nav_dll_act_after_com_dl_loss_t(code, expected):
    """GCS heard at 5 s: silent COM_DL_LOSS_T (10 s) is fine, just past it the NAV_DLL_ACT action."""
    fm = manager(NAV_DLL_ACT=code)
    fm.register_gcs(0.0)
    assert fm.check(60.0, {}).faults == ()  # never heard: not yet a link to lose
    fm.beat("gcs", 60.0)
    assert fm.check(70.0, {}).faults == ()
    assert kinds(fm.check(70.0 + 1e-6, {})) == [(expected, None)]


def test_watchdog_fault_declares_emergency():
    """A rate group missing FD_WDG_MISSES deadlines (a software hang) → EMERGENCY."""
    fm = manager()
    fm.register_rate_group("rg50", 0.02, 0.0)
    report = fm.check(0.061, {})
    assert [f.source for f in report.faults] == ["rg50"] and kinds(report) == [(EMERGENCY, None)]


def test_a_replaced_policy_is_used():
    """A scenario's policy replaces the default: here a GPS loss only lands."""
    policy = RecoveryPolicy((RecoveryRule(None, None, "gps", (ActionKind.LAND,)),))
    fm = FdirManager.from_params(DEFAULTS, check_rate_hz=10.0, policy=policy)
    fm.register_sensor("gps1", 0.1, 0.0)
    assert fm.check(2.5, {}).actions == (RecoveryAction(ActionKind.LAND),)
    assert kinds(fm.report(Fault("X", "limit", "nav", 3.0, "unmatched"))) == [(NONE, None)]


def test_reconfigure_takes_new_thresholds_at_once_and_keeps_history():
    """After FD_WDG_MISSES 3 -> 5 the watchdog waits five missed deadlines; after FD_NIS_PFA 1e-7 -> 1e-3
    an existing channel's threshold is chi2.isf(1e-3, window * dof); a sensor's heartbeat allowance
    follows FD_SNS_JIT_MIN; nothing latched or recorded is lost."""
    from scipy.stats import chi2

    from fsw.fdir.manager import FdirManager
    from fsw.params import ParamStore

    params = ParamStore()
    fdir = FdirManager.from_params(params, check_rate_hz=100.0)
    fdir.register_rate_group("rg_50hz", 0.02, 0.0)
    fdir.register_sensor("gps1", 0.1, 0.0)
    fdir.nis("gps1:pos", 0.0, 1.0, 3)
    window = fdir.config.kalman.window
    params.set("FD_WDG_MISSES", 5)
    params.set("FD_NIS_PFA", 1e-3)
    params.set("FD_SNS_JIT_MIN", 0.4)
    fdir.reconfigure(params)
    assert fdir.watchdog.config.misses == 5
    assert fdir.kalman.threshold("gps1:pos") == pytest.approx(chi2.isf(1e-3, window * 3))
    assert fdir.kalman.window_samples("gps1:pos") == (1.0,)
    assert fdir.heartbeat.jitter_s("gps1") == pytest.approx(fdir.config.heartbeat.sensor_jitter_s(0.1))
    assert fdir.heartbeat.jitter_s("gps1") >= 0.4


# -- common outage, latency, bus errors, thrust loss ------------------------------------------------

def _two_sensors(**overrides) -> HeartbeatMonitor:
    hb = HeartbeatMonitor(HeartbeatConfig(grace_s=0.0, **overrides))
    hb.register("imu1", 0.01, 0.05, 0.0)      # times out after 0.06 s
    hb.register("baro1", 0.02, 0.05, 0.0)     # after 0.07 s
    return hb


def test_a_silence_common_to_every_sensor_is_held_and_then_forgiven():
    """Both sensors silent for 0.10 s from 1.00 (a stalled bus): no timeout during it, and once frames return
    each sensor's silence is counted without the outage, so neither times out afterwards either."""
    hb = _two_sensors()
    hb.beat("imu1", 1.0, 1), hb.beat("baro1", 1.0, 1)
    assert [hb.check(round(1.0 + 0.01 * k, 2)) for k in range(1, 11)] == [[]] * 10
    hb.beat("imu1", 1.11, 2)
    assert hb.check(1.11) == [] and hb.check(1.13) == []     # baro1 last heard 1.00, moved on to 1.10
    hb.beat("imu1", 1.14, 3)
    hb.beat("baro1", 1.14, 2)
    assert hb.check(1.15) == []


def test_a_common_outage_past_its_timeout_is_one_fault_then_the_sensors_time_out():
    """Silent from 1.00: HB_ALL_SILENT (source "sensors") once the outage exceeds FD_CM_TOUT (0.3 s), and on the
    next check every sensor's own HB_TIMEOUT; one sensor silent alone times out at its own limit."""
    hb = _two_sensors(common_timeout_s=0.3)
    hb.beat("imu1", 1.0, 1), hb.beat("baro1", 1.0, 1)
    faults = [f for k in range(1, 40) for f in hb.check(round(1.0 + 0.01 * k, 2))]
    assert [(f.fault_id, f.source) for f in faults] == [("HB_ALL_SILENT", "sensors"), ("HB_TIMEOUT", "imu1"),
                                                        ("HB_TIMEOUT", "baro1")]
    assert faults[0].t_s == pytest.approx(1.30, abs=0.011)
    alone = _two_sensors()
    alone.beat("imu1", 1.0, 1)
    faults = []
    for k in range(1, 9):
        t = round(1.0 + 0.01 * k, 2)
        alone.beat("baro1", t, k)
        faults += alone.check(t)
    assert [(f.fault_id, f.source) for f in faults] == [("HB_TIMEOUT", "imu1")]
    assert faults[0].t_s == pytest.approx(1.065, abs=0.006)       # 0.06 s + the tick it is seen on


def test_a_late_sample_raises_one_latency_fault_per_late_spell():
    """A sample 0.1 s old on arrival (past FD_SNS_LAT, 0.05 s) raises HB_LATENCY once; a timely one re-arms it."""
    hb = _two_sensors()
    hb.beat("baro1", 1.0, 1, t_valid_s=1.0)
    hb.beat("imu1", 1.0, 1, t_valid_s=0.9)
    hb.beat("imu1", 1.01, 2, t_valid_s=0.91)
    [fault] = hb.check(1.01)
    assert (fault.fault_id, fault.source) == ("HB_LATENCY", "imu1") and "0.100 s old" in fault.reason
    hb.beat("imu1", 1.02, 3, t_valid_s=1.02)
    hb.beat("imu1", 1.03, 4, t_valid_s=0.93)
    assert [f.fault_id for f in hb.check(1.03)] == ["HB_LATENCY"]


def test_bus_errors_raise_one_fault_at_their_sustained_rate():
    """Four dropped frames in a second are nothing, the fifth within FD_BUS_WIN is BUS_FRAME_ERR (bus, can), once;
    frames spread wider than the window never add up."""
    from fsw.fdir.bus import BusErrorConfig, BusErrorMonitor
    mon = BusErrorMonitor(BusErrorConfig(window_s=1.0, limit=5))
    for t in (0.0, 0.5, 1.2, 1.9):
        mon.add(t, 1)
        assert mon.check(t) == []
    mon.add(2.0, 3)                        # with 1.2 and 1.9: five within (1.0, 2.0]
    [fault] = mon.check(2.0)
    assert (fault.fault_id, fault.detector, fault.source) == ("BUS_FRAME_ERR", "bus", "can")
    mon.add(2.1, 9)
    assert mon.check(2.1) == []
    fm = manager()
    fm.bus.add(1.0, 5)
    assert [(a.kind, a.target) for a in fm.check(1.0, {}).actions] == [(ActionKind.NONE, None)]


def test_thrust_loss_when_the_accelerometer_says_free_fall_under_a_hover_command():
    """Point mass, 1.2 kg commanded 11.8 N up: the IMU reading 0.3 m/s² (motors cut) for FD_THR_TTRI (0.1 s) is a
    THRUST_LOSS (motor, thrust), once; reading 9.8 is not, nor is a ground idle command (below FD_THR_MIN)."""
    from fsw.fdir.thrust import ThrustCheckConfig, ThrustLossCheck
    from fsw.interface import ImuSample
    check = ThrustLossCheck(ThrustCheckConfig(frac=0.3, persistence_s=0.1, accel_min_mps2=4.9, mass_kg=1.2))
    hover = np.array([0.0, 0.0, 11.77])

    def imu(t, up):
        return (ImuSample(1, t, 0, (0.0, 0.0, up), (0.0, 0.0, 0.0)),)
    assert check.update(0.0, hover, True, imu(0.0, 9.8)) == []
    assert check.update(0.01, np.array([0.0, 0.0, 1.0]), True, imu(0.01, 0.3)) == []     # idle: not judged
    faults = [f for k in range(2, 14) for f in check.update(k * 0.01, hover, True, imu(k * 0.01, 0.3))]
    assert [(f.fault_id, f.detector, f.source, f.t_s) for f in faults] == [("THRUST_LOSS", "motor", "thrust", 0.12)]
