"""The peer flown beside fsil in the same benchmark run: RotorPy (spencerfolk/rotorpy, the ``bench`` extra),
one quad on its 6-DOF multirotor model with its own SE3 controller, no flight software.

:func:`fly_rotorpy` ``(sim_s) -> PeerResult | str``: RotorPy's ``Environment`` with its Hummingbird
parameters, ``SE3Control``, a circle of 2 m radius at 0.2 Hz (``ThreeDCircularTraj``), no wind, its default
IMU, at 100 Hz (fsil's base tick), flown for ``sim_s`` simulated seconds; the wall time of
``Environment.run``. A string says why it could not fly (RotorPy not installed: ``pip install .[bench]``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

SIM_RATE_HZ = 100


@dataclass(frozen=True)
class PeerResult:
    name: str
    sim_s: float
    wall_s: float

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s


def fly_rotorpy(sim_s: float = 20.0) -> PeerResult | str:
    """See the module docstring."""
    try:
        import numpy as np
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
        from rotorpy.vehicles.hummingbird_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
        from rotorpy.wind.default_winds import NoWind
        from importlib.metadata import version
    except ImportError as exc:
        return f"RotorPy is not installed ({exc.name}): pip install '.[bench]'"
    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=ThreeDCircularTraj(radius=np.array([2.0, 2.0, 0.0])), wind_profile=NoWind(),
                      sim_rate=SIM_RATE_HZ)
    started = time.perf_counter()
    result = env.run(t_final=sim_s, plot=False, verbose=False)
    wall_s = time.perf_counter() - started
    return PeerResult(f"RotorPy {version('rotorpy')} (1 quad, SE3Control, {SIM_RATE_HZ} Hz)",
                      float(result["time"][-1]), wall_s)
