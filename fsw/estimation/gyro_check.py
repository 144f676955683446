"""The frozen-gyro check: a gyro whose values stop changing while its frames keep coming.

Interface: :class:`GyroFreezeCheck` ``(samples=GYRO_FROZEN_SAMPLES)``; ``book(t_s, sample) -> Fault | None``
for each fresh IMU frame (its counter moved); the fault (``IMU_GYRO_FROZEN`` on ``imu<i>``) is returned
once per instance, when ``samples`` consecutive fresh frames of that instance carried bit-identical
gyro values (rad/s, body FLU) on all three axes.

Why bit-identity is a fault: a real MEMS gyro's white noise (here 8.7e-4 rad/s per sample and axis at
100 Hz, SIM_GYR_ND) is far above its quantisation (1e-4 rad/s on the CAN ICD, none in memory). Two
consecutive samples equal on one axis after a 1e-4 rad/s quantisation have probability about
q / (σ·√2·√(2π)) ≈ 0.03; on three axes 3·10⁻⁵; nine times in a row (ten identical samples) below 10⁻⁴⁰.
A gyro that repeats itself with a live counter is a frozen ADC or a driver re-sending its last
register contents, not a sensor at rest. A heartbeat cannot see it (the counter moves), and the
attitude filter's innovations see it only once the attitude it integrates from the frozen rate has
drifted (seconds, at the small rates of a hover).

The exact zero vector is exempt: a noiseless simulated gyro at rest reads (0, 0, 0) exactly, which a
real gyro (bias and noise) never does, so nothing real is missed by exempting it.

Latency: ``samples`` frames after the last good one, 0.10 s at 100 Hz with the default 10.
The fault is reported on the instance (``imu1``) under the ``kalman`` detector (a consistency check of
the estimator's input, as the navigator's IMU range check is), so the default imu rule applies (FAILOVER to the
other IMU, then ISOLATE, EMERGENCY).
"""
from __future__ import annotations

from fsw.fdir.fault import Fault
from fsw.interface import ImuSample

# Ten identical fresh samples (0.1 s at 100 Hz): the false-alarm probability (module docstring) is
# negligible already at three; ten keeps the latency far below the attitude loop's time to diverge.
GYRO_FROZEN_SAMPLES = 10
GYRO_FROZEN_FAULT_ID = "IMU_GYRO_FROZEN"


class GyroFreezeCheck:
    """Counts consecutive bit-identical gyro values per IMU instance; see the module docstring."""

    def __init__(self, samples: int = GYRO_FROZEN_SAMPLES) -> None:
        if samples < 2:
            raise ValueError(f"GyroFreezeCheck: samples must be at least 2, got {samples}")
        self.samples = samples
        self._last: dict[int, tuple[float, float, float]] = {}
        self._repeats: dict[int, int] = {}
        self._reported: set[int] = set()

    def book(self, t_s: float, sample: ImuSample) -> Fault | None:
        """Book one fresh frame (the caller has checked that its counter moved)."""
        instance = sample.instance
        gyro = tuple(sample.gyro_rps)
        last = self._last.get(instance)
        self._last[instance] = gyro
        if last is None or gyro != last or not any(gyro):
            self._repeats[instance] = 1
            return None
        self._repeats[instance] = n = self._repeats.get(instance, 1) + 1
        if n < self.samples or instance in self._reported:
            return None
        self._reported.add(instance)
        return Fault(GYRO_FROZEN_FAULT_ID, "kalman", f"imu{instance}", t_s,
                     f"imu{instance} gyro frozen: {n} consecutive fresh samples bit-identical "
                     f"({gyro[0]:.6g}, {gyro[1]:.6g}, {gyro[2]:.6g}) rad/s with the counter moving")
