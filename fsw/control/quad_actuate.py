"""Quad actuate: the ``quad_actuate`` member of rg_100hz, the 6-DOF quad's motor commands.

Interface: :class:`QuadActuate` ``(params, force_sp, attitude, out)``.

- ``run(t_s)``, right after ``actuate`` in the same 100 Hz group: the LQR's total-thrust command
  (``force_sp``, an :class:`~fsw.ports.ActuatorPort` in thrust mode, ENU N, written by
  :class:`~fsw.control.component.Actuate`) goes through the :class:`~fsw.control.attitude.ControlChain`
  — thrust mapping to a collective and a desired attitude, attitude loop, rate loop on the
  estimated bias-corrected body rates, :class:`~fsw.control.mixer.QuadMixer` — with the attitude
  estimate of the :class:`~fsw.ports.AttitudePort`, and writes ``ActuatorCmd("motors", four
  commands in [0, 1], seq)`` (PX4 quad-X order) to ``out``. ``seq`` is the force set-point's: actuate
  advances it each run, and a hung 100 Hz group stops both, so the ESCs see the same freshness
  as for the point mass's thrust. While the force set-point is not a flight command (``flying``
  False: on the ground, disarmed, a phase that does not fly), or before there is an attitude
  estimate, the motors are off (all zero) and the rate integrators emptied.
- Yaw set-point: the estimated heading when the motors start (the transition to flying), held
  for the flight; PX4 holds the heading of the moment a position mode takes over in the same way.
- Offboard (``offboard``, an :class:`~fsw.mode.offboard.OffboardLatch`, active in one of its phases on the
  ``phase`` port): the yaw set-point is the latch's steered heading (a yaw set-point's, or integrated from
  a yaw rate, which also feeds the attitude loop forward); an attitude set-point (SET_ATTITUDE_TARGET)
  replaces the thrust mapping: its quaternion is the desired attitude and its thrust the collective
  (:meth:`~fsw.control.attitude.ControlChain.step_attitude`). When offboard ends the heading it left is held.
- Manual control (``manual``, a :class:`~fsw.mode.manual.ManualLatch` engaged in those phases): the yaw
  set-point is the latch's heading, turned by the yaw stick, whose rate feeds the attitude loop forward.
- Orbit and follow-me (``guided``, a :class:`~fsw.guidance.guided.GuidedSources`): the yaw set-point is the
  heading their law steers (ORBIT_YAW_BEHAVIOUR; toward the target), with its rate fed forward; none
  (uncontrolled) keeps the last.
- ``reconfigure(params)``: the chain is built again from MC_*, MPC_THR_MIN, MPC_TILTMAX_AIR, CA_*,
  MOT_W_MAX, THR_MDL_FAC, MC_AIRMODE (its integrators start empty), and the design figures below
  follow (``design``, from the VEH_* model too).
- ``last``: the chain's output of the latest flight tick (None while the motors are off);
  ``yaw_sp_rad``; ``design``: the :class:`RateLoopDesign` the current gains give on the declared
  vehicle model (a report for the operator: no control law reads it). Units: SI; frames body
  FLU, world ENU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fsw.control.attitude import BASE_TICK_S, ControlChain, ControlChainOutput
from fsw.control.mixer import QuadGeometry
from fsw.interface import ActuatorCmd
from fsw.params import ParamStore
from fsw.mode.manual import MANUAL_PHASES, ManualLatch
from fsw.mode.offboard import OFFBOARD_PHASES, OffboardLatch
from fsw.ports import ActuatorPort, AttitudePort, PhasePort

_MOTORS_OFF = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class RateLoopDesign:
    """What the current rate gains give on the declared vehicle model, per axis (roll, pitch, yaw):
    ``bandwidth_rps``: the sampled rate loop's closed-loop pole −ln(1 − (P·b + k_ω/I)·dt)/dt (rad/s;
    inf at or past the sampled limit), b = τ_max/I the angular acceleration per unit normalised
    torque (CA_ROTOR_*, VEH_IXX/IYY/IZZ), k_ω/I the rotors' damping (VEH_ANG_DAMP);
    ``d_motor_cancel``: the D gain P·τ_m (VEH_TAU_MOT) that cancels the motor pole, to compare
    with MC_*RATE_D. At the defaults: 26.4, 26.4 and 7.6 rad/s (25, 25 and 6.6 from the gains, the
    damping adding 1.4 and 1.0), and D 0.00375 on roll and pitch (yaw has no D, as in PX4)."""

    bandwidth_rps: tuple[float, float, float]
    d_motor_cancel: tuple[float, float, float]

    @classmethod
    def from_params(cls, p: ParamStore, dt_s: float = BASE_TICK_S) -> RateLoopDesign:
        torque = QuadGeometry.from_params(p).torque_max_nm
        inertia = (p["VEH_IXX"], p["VEH_IYY"], p["VEH_IZZ"])
        gains = (p["MC_ROLLRATE_P"], p["MC_PITCHRATE_P"], p["MC_YAWRATE_P"])
        bandwidth = []
        for k, tau, i in zip(gains, torque, inertia):
            z = 1.0 - (k * tau / i + p["VEH_ANG_DAMP"] / i) * dt_s
            bandwidth.append(-math.log(z) / dt_s if z > 0.0 else math.inf)
        return cls(tuple(bandwidth), tuple(k * p["VEH_TAU_MOT"] for k in gains))


class QuadActuate:
    """The 100 Hz motor commands of one 6-DOF quad; see the module docstring."""

    def __init__(self, params: ParamStore, force_sp: ActuatorPort, attitude: AttitudePort, out: ActuatorPort,
                 dt_s: float = BASE_TICK_S, offboard: OffboardLatch | None = None,
                 phase: PhasePort | None = None, manual: ManualLatch | None = None, guided=None) -> None:
        self.offboard = offboard
        self.manual = manual
        self.guided = guided        # fsw.guidance.guided.GuidedSources
        self.phase = phase
        self.force_sp = force_sp
        self.attitude = attitude
        self.out = out
        self.dt_s = dt_s
        self.last: ControlChainOutput | None = None
        self.yaw_sp_rad: float | None = None
        self.reconfigure(params)
        self.out.cmd = ActuatorCmd("motors", np.zeros(4), 0)

    def reconfigure(self, p: ParamStore) -> None:
        self.chain = ControlChain.from_params(p, self.dt_s)
        self.design = RateLoopDesign.from_params(p, self.dt_s)

    def run(self, t_s: float) -> None:
        sp = self.force_sp
        est = self.attitude.estimate
        if not sp.flying or est is None:
            self._motors_off(sp.cmd.seq)
            return
        if self.yaw_sp_rad is None:          # the motors start: hold the heading they start at
            self.yaw_sp_rad = est.euler_enu[2]
        force = sp.cmd.value
        ob, mc = self.offboard, self.manual
        if mc is not None and mc.active and self.phase is not None and self.phase.state in MANUAL_PHASES:
            self.yaw_sp_rad = mc.heading_rad
            self.last = out = self.chain.step((float(force[0]), float(force[1]), float(force[2])), self.yaw_sp_rad,
                                              est.q, est.rate_rps, mc.yaw_rate_rps)
        elif ob is not None and ob.active and self.phase is not None and self.phase.state in OFFBOARD_PHASES:
            self.last = out = self._offboard_step(ob, force, est)
        elif self.guided is not None and self.phase is not None and self.guided.flies(self.phase.state):
            yaw = self.guided.yaw_setpoint(self.phase.state)
            if yaw is not None:
                self.yaw_sp_rad = yaw[0]
            self.last = out = self.chain.step((float(force[0]), float(force[1]), float(force[2])), self.yaw_sp_rad,
                                              est.q, est.rate_rps, yaw[1] if yaw is not None else 0.0)
        else:
            self.last = out = self.chain.step((float(force[0]), float(force[1]), float(force[2])), self.yaw_sp_rad,
                                              est.q, est.rate_rps)
        self.out.cmd = ActuatorCmd("motors", np.array(out.mixer.commands), sp.cmd.seq)
        self.out.flying = True

    def _offboard_step(self, ob: OffboardLatch, force, est):
        """One chain step on the offboard set-point: its heading, or its attitude and thrust."""
        self.yaw_sp_rad = ob.heading_rad
        sp = ob.setpoint
        yaw_rate = sp.yaw_rate_rps if sp is not None and sp.yaw_rad is None and sp.yaw_rate_rps is not None else 0.0
        if sp is not None and sp.attitude_q is not None:
            rate_ff = sp.body_rates_rps[2] if sp.body_rates_rps is not None else 0.0
            return self.chain.step_attitude(sp.attitude_q, sp.thrust if sp.thrust is not None else 0.0, est.q,
                                            est.rate_rps, rate_ff)
        return self.chain.step((float(force[0]), float(force[1]), float(force[2])), self.yaw_sp_rad, est.q,
                               est.rate_rps, yaw_rate)

    def _motors_off(self, seq: int) -> None:
        if self.last is not None or self.yaw_sp_rad is not None:
            self.chain.reset()
        self.last = None
        self.yaw_sp_rad = None
        self.out.cmd = ActuatorCmd("motors", np.array(_MOTORS_OFF), seq)
        self.out.flying = False
