"""Actuate: the ``actuate`` member of rg_100hz, the actuator command and the land detector.

Interface: :class:`Actuate` ``(config, params, nav, phase, guidance, land, out, events, machine_events,
termination=None, inputs=None, attitude=None)``.

- ``run(t_s)``: once the :class:`~fsw.mode.termination.TerminationLatch` is set (flight termination),
  the motors-off zero command on every tick, whatever the phase; the vehicle is landed (event ``touchdown``,
  TOUCHDOWN, and the LandPort) once the IMU frames of ``inputs`` say it lies still
  (:class:`~fsw.mode.termination.RestDetector`, LNDMC_TRIG_TIME), not on the navigation solution, which a
  fall and a crash leave untrustworthy. Otherwise motors idle (zero command) unless the estimate is initialised, the motors are armed
  and the phase flies; else the velocity command is the :class:`~fsw.ports.GuidancePort`'s
  ``v_cmd`` (ENU m/s), or in SAFE_MODE a vertical descent at FS_DESC_SPEED computed here, so a
  hung 50 Hz group cannot stop it, plus the repulsion of the vehicle's known obstacle map
  (``VehicleConfig.obstacles``, the APF terms of :mod:`fsw.guidance.apf` with the mission law's
  gain: APF_K_AVOID_2D for apf2d, else APF_ETA; APF_RHO0, APF_CLIP) at the estimated position,
  so the descent does not land on an obstacle below it (PX4's collision prevention in position
  modes). Outside APF_RHO0 of every obstacle the repulsion is zero and the descent is vertical. ``control == "velocity"`` passes it on as a velocity
  command; otherwise the LQR turns it into a thrust (ENU N). While climbing or descending the
  land detector runs (on the 6-DOF vehicle with the ``attitude`` estimate's body rates:
  :mod:`fsw.guidance.land`); its touchdown in a descent raises the ``touchdown`` event and TOUCHDOWN.
  Writes the :class:`~fsw.ports.ActuatorPort` and the :class:`~fsw.ports.LandPort`. Every run
  stamps its command with the next freshness sequence (``ActuatorCmd.seq``, 1 on the first run):
  the ESCs take a command whose sequence has stopped advancing for a hung flight software. The
  port's ``flying`` says whether the command is a flight command (False for the motors-off zero).
  For the 6-DOF quad (``airframe == "quad_x"``) this thrust is the force set-point that
  :class:`fsw.control.quad_actuate.QuadActuate` turns into motor commands.
- ``reconfigure(params)``: the LQR is designed again (VEH_MASS, VEH_DRAG, LQR_*, MPC_TILTMAX_AIR),
  hover thrust and FS_DESC_SPEED follow; the land detector reads LNDMC_* at every use.
- ``lqr``, ``hover_thrust_n`` (N), ``safe_descent_speed_mps``, ``detector``: the effective settings.
"""
from __future__ import annotations

import numpy as np

from fsw.control.lqr import GRAVITY_MPS2, LqrVelocityController, design_lqr
from fsw.guidance import apf
from fsw.fsm import Event, GuidanceDirective, PhaseConfig, behavior_for, motors_armed
from fsw.guidance.land import LandDetector
from fsw.interface import ActuatorCmd, FswEvent, VehicleConfig
from fsw.mode.termination import RestDetector, TerminationLatch
from fsw.params import ParamStore
from fsw.ports import (ActuatorPort, AttitudePort, EventLog, GuidancePort, InputPort, LandPort, MachineEvents, NavPort,
                       PhasePort)

_DESCENDING_DIRECTIVES = (GuidanceDirective.VERTICAL_DESCENT, GuidanceDirective.SAFE_DESCENT)


def lqr_from_params(p: ParamStore) -> LqrVelocityController:
    design = design_lqr(p["VEH_MASS"], p["VEH_DRAG"], p["LQR_Q_POS"], p["LQR_Q_VEL"], p["LQR_R"])
    return LqrVelocityController(design, p["LQR_T_MAX"], p["VEH_MASS"], p["MPC_TILTMAX_AIR"])


class Actuate:
    """The 100 Hz actuator command of one vehicle; see the module docstring."""

    def __init__(self, config: VehicleConfig, params: ParamStore, nav: NavPort, phase: PhasePort,
                 guidance: GuidancePort, land: LandPort, out: ActuatorPort, events: EventLog,
                 machine_events: MachineEvents, termination: TerminationLatch | None = None,
                 inputs: InputPort | None = None, attitude: AttitudePort | None = None) -> None:
        self.termination = termination if termination is not None else TerminationLatch()
        self.velocity_control = config.control == "velocity"
        # the known obstacle map as arrays: centres K×3 (ENU, m), radii K (m)
        self.obstacle_centers_m = np.array([o.center_m for o in config.obstacles], float).reshape(-1, 3)
        self.obstacle_radii_m = np.array([o.radius_m for o in config.obstacles], float)
        self.repulsion_gain_param = "APF_K_AVOID_2D" if config.guidance == "apf2d" else "APF_ETA"
        self.params = params
        self.nav = nav
        self.phase = phase
        self.guidance = guidance
        self.land = land
        self.out = out
        self.events = events
        self.machine_events = machine_events
        self.detector = LandDetector(params)
        self.seq = 0                    # the freshness sequence of the latest command written
        self.inputs = inputs
        self.attitude = attitude        # the 6-DOF vehicle's estimate: its body rates for the land detector
        self.rest: RestDetector | None = None     # built at the termination
        self.land.landed = self.detector.landed
        self.reconfigure(params)

    def reconfigure(self, p: ParamStore) -> None:
        self.safe_descent_speed_mps = PhaseConfig.from_params(p).safe_descent_speed_mps
        self.lqr = lqr_from_params(p)
        self.hover_thrust_n = p["VEH_MASS"] * GRAVITY_MPS2

    def safe_descent_velocity(self, pos_m: np.ndarray) -> np.ndarray:
        """SAFE_MODE's set-point (ENU m/s) at the estimated position ``pos_m``: zero horizontal
        velocity and a descent at FS_DESC_SPEED, plus the known obstacles' repulsion."""
        v_cmd = np.array([0.0, 0.0, -self.safe_descent_speed_mps])
        if len(self.obstacle_radii_m) == 0:
            return v_cmd
        p = self.params
        return v_cmd + apf.sphere_repulsion(np.asarray(pos_m, float), self.obstacle_centers_m, self.obstacle_radii_m,
                                            p[self.repulsion_gain_param], p["APF_RHO0"], p["APF_CLIP"])

    def run(self, t_s: float) -> None:
        self.seq += 1
        self._step(t_s)
        self.land.landed = self.detector.landed or (self.rest is not None and self.rest.at_rest)

    def _motors_off(self) -> None:
        self.out.cmd = ActuatorCmd("velocity" if self.velocity_control else "thrust", np.zeros(3), self.seq)
        self.out.flying = False

    def _step(self, t_s: float) -> None:
        sol = self.nav.solution
        state = self.phase.state
        directive = behavior_for(state).guidance
        idle = directive in (GuidanceDirective.MOTORS_OFF, GuidanceDirective.GROUND_IDLE)
        if self.termination.terminated:
            self._motors_off()
            if self.rest is None:
                self.rest = RestDetector(self.params["LNDMC_TRIG_TIME"])
            imu = self.inputs.latest.sensors.imu if self.inputs is not None else ()
            if not self.rest.at_rest and self.rest.update(t_s, imu):
                self.events.add(FswEvent(t_s, "touchdown", "at rest after flight termination"))
                self.machine_events.push(Event.TOUCHDOWN, "at rest on the ground after flight termination")
            return
        if sol is None or not sol.initialised or idle or not motors_armed(state, self.detector.landed):
            self._motors_off()
            return
        self.out.flying = True
        if directive is GuidanceDirective.SAFE_DESCENT:
            v_cmd = self.safe_descent_velocity(sol.pos_m)
        else:
            v_cmd = self.guidance.v_cmd
        if self.velocity_control:
            self.out.cmd = ActuatorCmd("velocity", v_cmd, self.seq)
            pushing_up, pushing_down = v_cmd[2] > 0.0, v_cmd[2] < 0.0
        else:
            self.out.cmd = ActuatorCmd("thrust", self.lqr.total_thrust(sol.vel_mps, v_cmd), self.seq)
            thrust_z = self.out.cmd.value[2]
            pushing_up = thrust_z > self.hover_thrust_n
            pushing_down = thrust_z < self.params["LNDMC_THR_FRAC"] * self.hover_thrust_n
        if directive in _DESCENDING_DIRECTIVES or directive is GuidanceDirective.VERTICAL_CLIMB:
            gps_aided = any(source.startswith("gps") for source in sol.aiding)
            estimate = self.attitude.estimate if self.attitude is not None else None
            rates = estimate.rate_rps if estimate is not None else None
            touchdown = self.detector.update(t_s, sol.vel_mps, pushing_up, pushing_down, gps_aided, rates)
            if touchdown and directive in _DESCENDING_DIRECTIVES:
                self.events.add(FswEvent(t_s, "touchdown", ""))
                self.machine_events.push(Event.TOUCHDOWN, "land detector: on the ground")
