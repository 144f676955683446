"""Sensor models (simhost.sensors): rates, latency, noise statistics, honest accuracies, battery physics, seeding."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from simhost.sensors.baro import Baro, BaroConfig
from simhost.sensors.battery import OCV_CELL_V, Battery, BatteryConfig, cell_ocv_v
from simhost.sensors.gps import Gps, GpsAtmosphere, GpsConfig
from simhost.sensors.imu import STANDARD_GRAVITY_MPS2, Imu, ImuConfig
from simhost.sensors.suite import BASE_RATE_HZ, PARAMS, SensorSuite, SensorSuiteConfig

DT_S = 1.0 / BASE_RATE_HZ
HOVER_THRUST_N = 1.2 * STANDARD_GRAVITY_MPS2
ZERO3 = np.zeros(3)
AT_REST_MPS2 = np.array([0.0, 0.0, STANDARD_GRAVITY_MPS2])   # the specific force of a body at rest (FLU = ENU)


def run_suite(suite: SensorSuite, n_ticks: int, pos_m: np.ndarray = ZERO3) -> list:
    """(tick time, SensorFrames) for ticks 0..n_ticks−1 of a vehicle hovering at ``pos_m``."""
    return [(k * DT_S, suite.sample(k * DT_S, pos_m, ZERO3, AT_REST_MPS2, HOVER_THRUST_N, DT_S))
            for k in range(n_ticks)]


def frames_of(ticks: list, kind: str) -> list:
    return [f for _, frames in ticks for f in getattr(frames, kind)]


def autocorr(x: np.ndarray, lag: int) -> float:
    """Sample autocorrelation at ``lag`` samples, averaged over the columns of ``x``."""
    x = x - x.mean(axis=0)
    return float(np.mean(np.sum(x[lag:] * x[:-lag], axis=0) / np.sum(x * x, axis=0)))


def gps_errors(config: GpsConfig, n: int, seed: int = 1, vehicle_id: int = 0) -> tuple[np.ndarray, ...]:
    """n fixes of a receiver at rest at the origin: position error, velocity error (n×3) and h/v/s accuracies."""
    gps = Gps(config, seed, vehicle_id, 1)
    fixes = []
    for k in range(n):
        t = k / config.rate_hz
        gps.sample(t, ZERO3, ZERO3)
        fixes.extend(gps.deliver(t + config.latency_s))
    pos = np.array([f.pos_m for f in fixes])
    vel = np.array([f.vel_mps for f in fixes])
    acc = np.array([(f.h_acc_m, f.v_acc_m, f.s_acc_mps) for f in fixes])
    return pos, vel, acc[:, 0], acc[:, 1], acc[:, 2]


# -- rates, counters, latency -------------------------------------------------------------------


def test_frame_counts_over_ten_seconds_equal_declared_rates():
    """Over a 10 s window in steady state: 1000 frames per IMU, 100 per GPS, 500 baro, 100 battery."""
    ticks = run_suite(SensorSuite(0, 7), 1100)[100:]
    by_instance = {}
    for kind in ("imu", "gps", "baro", "battery"):
        for f in frames_of(ticks, kind):
            by_instance[(kind, f.instance)] = by_instance.get((kind, f.instance), 0) + 1
    assert by_instance == {("imu", 1): 1000, ("imu", 2): 1000, ("gps", 1): 100, ("gps", 2): 100,
                           ("baro", 1): 500, ("battery", 1): 100}


def test_counters_increment_by_one_per_frame():
    """Every instance's counters run 0, 1, 2, ... with no gap or repeat."""
    ticks = run_suite(SensorSuite(0, 7), 500)
    for kind in ("imu", "gps", "baro", "battery"):
        frames = frames_of(ticks, kind)
        for instance in {f.instance for f in frames}:
            counters = [f.counter for f in frames if f.instance == instance]
            assert counters == list(range(len(counters))), (kind, instance)


def test_gps_frames_lag_their_delivery_by_the_latency():
    """A fix valid at t_v arrives at the tick t_v + latency (0.15 s), for both receivers, and none earlier."""
    latency = SensorSuiteConfig().gps.latency_s
    ticks = run_suite(SensorSuite(0, 7), 400)
    lags = [t - fix.t_s for t, frames in ticks for fix in frames.gps]
    assert len(lags) == 2 * 39  # validity 0.0 .. 3.8 s arrive by 3.99 s
    np.testing.assert_allclose(lags, latency, atol=1e-9)
    assert all(not frames.gps for t, frames in ticks if t < latency - 1e-9)


def test_off_grid_time_is_refused():
    """The suite schedules by base tick, so a t_s between ticks is a caller error."""
    with pytest.raises(ValueError):
        SensorSuite(0, 7).sample(0.005, ZERO3, ZERO3, ZERO3, HOVER_THRUST_N, DT_S)


# -- IMU ------------------------------------------------------------------------------------------


def imu_series(config: ImuConfig, n: int, body_rate_rps: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    imu = Imu(config, 3, 0, 1)
    frames = [imu.sample(k / config.rate_hz, ZERO3, body_rate_rps) for k in range(n)]
    return np.array([f.accel_mps2 for f in frames]), np.array([f.gyro_rps for f in frames])


def test_imu_white_noise_sigma_follows_the_noise_density():
    """With the bias off, per-axis σ = density·√rate (0.039 m/s², 8.7e-4 rad/s at 100 Hz) within 5 %."""
    config = ImuConfig(accel_bias_sigma_mps2=0.0, gyro_bias_sigma_rps=0.0)
    accel, gyro = imu_series(config, 20_000)
    np.testing.assert_allclose(accel.std(axis=0), config.accel_white_sigma_mps2, rtol=0.05)
    np.testing.assert_allclose(gyro.std(axis=0), config.gyro_white_sigma_rps, rtol=0.05)
    assert config.accel_white_sigma_mps2 == pytest.approx(400e-6 * STANDARD_GRAVITY_MPS2 * 10.0)


def test_imu_bias_autocorrelation_at_lag_tau_is_one_over_e():
    """The Gauss-Markov bias (white noise off, τ = 0.5 s) has ρ(τ) = e⁻¹ within 0.05, accel and gyro."""
    config = ImuConfig(accel_noise_density=0.0, gyro_noise_density=0.0, accel_bias_tau_s=0.5, gyro_bias_tau_s=0.5)
    accel, gyro = imu_series(config, 100_000)
    lag = int(round(0.5 * config.rate_hz))
    assert autocorr(accel, lag) == pytest.approx(np.exp(-1.0), abs=0.05)
    assert autocorr(gyro, lag) == pytest.approx(np.exp(-1.0), abs=0.05)


def test_accelerometer_at_rest_reads_plus_gravity_on_z():
    """Given the specific force at rest, (0, 0, 9.80665), both IMUs' mean reading is it within 4σ of bias plus
    averaged noise, and the gyros' mean is zero within 4σ of their bias."""
    config = SensorSuiteConfig().imu
    ticks = run_suite(SensorSuite(0, 11), 1000)
    n = 1000
    accel_tol = 4.0 * np.hypot(config.accel_bias_sigma_mps2, config.accel_white_sigma_mps2 / np.sqrt(n))
    gyro_tol = 4.0 * np.hypot(config.gyro_bias_sigma_rps, config.gyro_white_sigma_rps / np.sqrt(n))
    for instance in (1, 2):
        frames = [f for f in frames_of(ticks, "imu") if f.instance == instance]
        accel_mean = np.mean([f.accel_mps2 for f in frames], axis=0)
        gyro_mean = np.mean([f.gyro_rps for f in frames], axis=0)
        np.testing.assert_allclose(accel_mean, [0.0, 0.0, STANDARD_GRAVITY_MPS2], atol=accel_tol)
        np.testing.assert_allclose(gyro_mean, 0.0, atol=gyro_tol)


def test_gyro_adds_the_true_body_rate():
    """Given a true body rate (the 6-DOF plant's), the gyro reads it plus its noise: the mean is it within 4σ."""
    config = ImuConfig(gyro_bias_sigma_rps=0.0)
    rate = np.array([0.1, -0.2, 0.3])
    _, gyro = imu_series(config, 2000, rate)
    np.testing.assert_allclose(gyro.mean(axis=0), rate, atol=4.0 * config.gyro_white_sigma_rps / np.sqrt(2000))


# -- GPS ------------------------------------------------------------------------------------------


def test_gps_correlated_error_autocorrelation_at_lag_tau_is_one_over_e():
    """With the white jitter and the common error off and τ = 1 s, the position error has ρ(τ) = e⁻¹ within 0.05."""
    config = GpsConfig(gm_tau_s=1.0, h_white_sigma_m=0.0, v_white_sigma_m=0.0, cm_h_sigma_m=0.0, cm_v_sigma_m=0.0)
    pos, *_ = gps_errors(config, 20_000)
    assert autocorr(pos, int(round(config.gm_tau_s * config.rate_hz))) == pytest.approx(np.exp(-1.0), abs=0.05)


def test_gps_velocity_noise_matches_reported_speed_accuracy():
    """The realised per-axis velocity σ equals the RMS of the reported s_acc within 5 % (white noise)."""
    _, vel, _, _, s_acc = gps_errors(GpsConfig(), 20_000)
    rms_s_acc = np.sqrt(np.mean(s_acc ** 2))
    np.testing.assert_allclose(np.sqrt(np.mean(vel ** 2, axis=0)), rms_s_acc, rtol=0.05)
    assert 0.05 <= rms_s_acc <= 0.1


def test_reported_accuracies_match_the_realised_position_error():
    """Over 20 receivers × 1000 s (each under its own sky), the per-axis RMS horizontal (vertical) error
    is within 20 % of the RMS reported h_acc (v_acc): the flight software's innovation test can trust them."""
    horizontal, vertical, h_acc, v_acc = [], [], [], []
    for vehicle in range(20):
        pos, _, h, v, _ = gps_errors(GpsConfig(cm_tau_s=20.0), 10_000, seed=5 + vehicle, vehicle_id=vehicle)
        horizontal.append(pos[:, :2].ravel()); vertical.append(pos[:, 2])
        h_acc.append(h); v_acc.append(v)
    rms = lambda parts: float(np.sqrt(np.mean(np.concatenate(parts) ** 2)))
    assert rms(horizontal) / rms(h_acc) == pytest.approx(1.0, abs=0.2)
    assert rms(vertical) / rms(v_acc) == pytest.approx(1.0, abs=0.2)


def test_gps_receivers_have_independent_errors():
    """The two receivers' velocity errors are uncorrelated (|ρ| < 0.05 over 10 000 fixes)."""
    config = GpsConfig()
    one, two = Gps(config, 1, 0, 1), Gps(config, 1, 0, 2)
    for k in range(10_000):
        one.sample(k * 0.1, ZERO3, ZERO3); two.sample(k * 0.1, ZERO3, ZERO3)
    far = 1e9
    v1 = np.array([f.vel_mps for f in one.deliver(far)]).ravel()
    v2 = np.array([f.vel_mps for f in two.deliver(far)]).ravel()
    assert abs(np.corrcoef(v1, v2)[0, 1]) < 0.05


def test_receivers_share_the_atmospheres_error():
    """Two receivers under one sky err together: their position difference has only the receivers' own
    errors (σ_diff² = 2·(σ_gm² + σ_w²) per axis, within 15 %), far below the common error."""
    config = GpsConfig()
    sky = GpsAtmosphere(config, 3)
    one, two = Gps(config, 3, 0, 1, sky), Gps(config, 3, 1, 1, sky)
    for k in range(20_000):
        one.sample(k * 0.1, ZERO3, ZERO3); two.sample(k * 0.1, ZERO3, ZERO3)
    p1 = np.array([f.pos_m for f in one.deliver(1e9)])
    p2 = np.array([f.pos_m for f in two.deliver(1e9)])
    expected = np.sqrt(2 * (config.h_gm_sigma_m ** 2 + config.h_white_sigma_m ** 2))   # satellites ≈ their mean
    assert np.std(p1[:, 0] - p2[:, 0]) == pytest.approx(expected, rel=0.15)
    assert np.corrcoef(p1[:, 0], p2[:, 0])[0, 1] > 0.5


def test_satellite_count_wanders_within_its_range_with_a_3d_fix():
    """Satellites stay in 10..18, take several values, average near 14; fix_type is always 3."""
    gps = Gps(GpsConfig(), 2, 0, 1)
    for k in range(6000):
        gps.sample(k * 0.1, ZERO3, ZERO3)
    fixes = gps.deliver(1e9)
    sats = np.array([f.satellites for f in fixes])
    assert sats.min() >= 10 and sats.max() <= 18
    assert len(set(sats.tolist())) >= 4
    assert 12.0 <= sats.mean() <= 16.0
    assert {f.fix_type for f in fixes} == {3}


# -- baro -----------------------------------------------------------------------------------------


def test_baro_white_noise_sigma():
    """With the drift off, the altitude error σ is the configured 0.15 m within 5 %, about the true altitude."""
    config = BaroConfig(gm_sigma_m=0.0)
    baro = Baro(config, 4, 0)
    alt = np.array([baro.sample(k * 0.02, 12.0).alt_m for k in range(10_000)])
    assert alt.std() == pytest.approx(config.white_sigma_m, rel=0.05)
    assert alt.mean() == pytest.approx(12.0, abs=4.0 * config.white_sigma_m / 100.0)


def test_baro_drift_autocorrelation_at_lag_tau_is_one_over_e():
    """With the white noise off and τ = 0.5 s, the baro offset has ρ(τ) = e⁻¹ within 0.05."""
    config = BaroConfig(white_sigma_m=0.0, gm_tau_s=0.5)
    baro = Baro(config, 4, 0)
    alt = np.array([baro.sample(k * 0.02, 0.0).alt_m for k in range(100_000)])
    assert autocorr(alt[:, None], 25) == pytest.approx(np.exp(-1.0), abs=0.05)


# -- battery --------------------------------------------------------------------------------------

QUIET_PACK = BatteryConfig(voltage_noise_v=0.0, current_noise_a=0.0)


def test_lipo_ocv_is_monotone_with_the_usual_shape():
    """OCV per cell rises strictly with SoC: 4.20 V full, 3.7–3.9 V at half, > 0.3 V lost below 10 %."""
    grid = np.linspace(0.0, 1.0, 1001)
    ocv = np.array([cell_ocv_v(s) for s in grid])
    assert np.all(np.diff(OCV_CELL_V) > 0.0) and np.all(np.diff(ocv) > 0.0)
    assert cell_ocv_v(1.0) == pytest.approx(4.20)
    assert 3.7 <= cell_ocv_v(0.5) <= 3.9
    assert cell_ocv_v(0.1) - cell_ocv_v(0.0) > 0.3


def test_voltage_sags_by_current_times_resistance():
    """The reported voltage is cells·OCV(soc) − I·R exactly, at light and heavy load."""
    pack = Battery(QUIET_PACK, 0, 0)
    for thrust in (0.0, HOVER_THRUST_N, 2.5 * HOVER_THRUST_N):
        pack.step(DT_S, thrust)
        frame = pack.sample(0.0)
        expected = QUIET_PACK.cells * cell_ocv_v(pack.soc_true) - frame.current_a * QUIET_PACK.r_internal_ohm
        assert frame.voltage_v == pytest.approx(expected, abs=1e-12)


def test_pack_delivers_the_thrust_power():
    """Electrical power is 170 W·(T/T_hover)^1.5 + 5 W, and the current solves V·I = P through the sag."""
    pack = Battery(QUIET_PACK, 0, 0)
    assert pack.electrical_power_w(HOVER_THRUST_N) == pytest.approx(175.0)
    assert pack.electrical_power_w(2.0 * HOVER_THRUST_N) == pytest.approx(170.0 * 2.0 ** 1.5 + 5.0)
    for thrust in (HOVER_THRUST_N, 2.0 * HOVER_THRUST_N):
        emf = pack.open_circuit_voltage_v
        pack.step(DT_S, thrust)
        current = pack.current_a
        delivered = (emf - current * QUIET_PACK.r_internal_ohm) * current
        assert delivered == pytest.approx(pack.electrical_power_w(thrust), rel=1e-12)


def test_state_of_charge_falls_by_charge_drawn_over_capacity():
    """After a varying load, Δsoc = ∫I dt / (3600·capacity) and the gauge's remaining agrees with it."""
    pack = Battery(QUIET_PACK, 0, 0)
    drawn_as = 0.0
    for k in range(3000):
        pack.step(DT_S, HOVER_THRUST_N * (1.0 + 0.5 * np.sin(k / 100.0)))
        drawn_as += pack.current_a * DT_S
    assert 1.0 - pack.soc_true == pytest.approx(drawn_as / (3600.0 * QUIET_PACK.capacity_ah), rel=1e-9)
    assert pack.sample(30.0).remaining == pytest.approx(pack.soc_true, abs=1e-12)


def test_hover_endurance_is_plausible():
    """The 1.2 kg quad hovering on the default 4S 4 A·h pack empties it in ≈ 20.8 min (reaches 20 % in ≈ 17 min);
    assert 8–30 min."""
    pack = Battery(QUIET_PACK, 0, 0)
    seconds = 0
    while pack.soc_true > 0.0 and seconds < 3600:
        pack.step(1.0, HOVER_THRUST_N)
        seconds += 1
    assert 8.0 <= seconds / 60.0 <= 30.0


def test_capacity_loss_lowers_true_charge_but_not_the_gauge():
    """Losing 40 % of the stored charge cuts soc_true to 0.6 and the voltage; the coulomb-counting gauge still says full."""
    pack = Battery(QUIET_PACK, 0, 0)
    pack.step(DT_S, HOVER_THRUST_N)
    soc_before, volts_before = pack.soc_true, pack.sample(0.0).voltage_v
    pack.apply_capacity_loss(0.4)
    frame = pack.sample(0.1)
    assert pack.soc_true == pytest.approx(0.6 * soc_before)
    assert frame.voltage_v < volts_before
    assert frame.remaining == pytest.approx(soc_before)
    with pytest.raises(ValueError):
        pack.apply_capacity_loss(1.5)


# -- seeding and configuration --------------------------------------------------------------------


def all_frames(ticks: list) -> list:
    return [frames for _, frames in ticks]


def test_same_seed_same_frames_other_seed_different():
    """Two suites on one seed give identical frames; another seed gives different ones."""
    a = all_frames(run_suite(SensorSuite(0, 21), 300))
    b = all_frames(run_suite(SensorSuite(0, 21), 300))
    c = all_frames(run_suite(SensorSuite(0, 22), 300))
    assert a == b
    assert a != c


def test_another_vehicle_or_sensor_changes_no_other_stream():
    """Vehicle 0's frames are the same flown alone or beside vehicle 1 (whose differ); a third IMU changes
    none of the other frames."""
    alone = all_frames(run_suite(SensorSuite(0, 21), 300))
    v0, v1 = SensorSuite(0, 21), SensorSuite(1, 21)
    beside, other = [], []
    for k in range(300):
        other.append(v1.sample(k * DT_S, ZERO3, ZERO3, AT_REST_MPS2, HOVER_THRUST_N, DT_S))
        beside.append(v0.sample(k * DT_S, ZERO3, ZERO3, AT_REST_MPS2, HOVER_THRUST_N, DT_S))
    assert beside == alone
    assert other != alone
    three = all_frames(run_suite(SensorSuite(0, 21, SensorSuiteConfig(imu_count=3)), 300))
    strip = lambda fr: dataclasses.replace(fr, imu=tuple(s for s in fr.imu if s.instance <= 2))
    assert [strip(fr) for fr in three] == alone


def test_config_from_params_reads_the_declared_names():
    """PARAMS names fit MAVLink's 16 characters; their defaults rebuild the default config; a value lands."""
    defaults = {p.name: p.default for p in PARAMS}
    assert all(len(p.name) <= 16 and p.min <= p.default <= p.max for p in PARAMS)
    assert len(defaults) == len(PARAMS)
    assert SensorSuiteConfig.from_params(defaults) == SensorSuiteConfig()
    assert SensorSuiteConfig.from_params({**defaults, "SIM_GPS_LAG": 0.2}).gps.latency_s == 0.2


@pytest.mark.parametrize("shape", [(1025,), (7, 1025)])
def test_ar1_is_scipys_first_order_filter_to_the_bit(shape):
    """simhost.rng.ar1 (the Gauss-Markov recursion, written out to spare every simulator process scipy.signal's
    import) gives exactly the doubles of scipy.signal.lfilter([1], [1, -a]) along the last axis, for any pole:
    the golden summaries were drawn with lfilter."""
    from scipy.signal import lfilter
    from simhost.rng import ar1
    rng = np.random.default_rng(7)
    for a in (0.0, 0.5, float(np.exp(-0.01 / 300.0)), 0.999999):
        drive = rng.standard_normal(shape) * 3.7
        assert np.array_equal(ar1(drive, a), lfilter([1.0], [1.0, -a], drive, axis=-1))


def test_the_cell_voltage_table_is_interpolated_as_numpy_interpolates_it():
    """cell_ocv_v is np.interp on the OCV table without the call: the same bits at 20,000 random states of
    charge (inside and beyond the table), at every breakpoint and at its ends."""
    import numpy as np

    from simhost.sensors.battery import OCV_CELL_V, OCV_SOC, cell_ocv_v
    socs = list(np.random.default_rng(5).uniform(-0.1, 1.1, 20000)) + list(OCV_SOC) + [0.0, 1.0]
    assert all(cell_ocv_v(float(s)) == float(np.interp(float(s), OCV_SOC, OCV_CELL_V)) for s in socs)
