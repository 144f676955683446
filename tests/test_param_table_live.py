"""Every parameter of the table either takes effect on the flight software's next tick, or is declared
launch-only and answered, over MAVLink, with its PARAM_VALUE and a STATUSTEXT saying so (issue 8, defect 2).

The walk covers the whole table: each live parameter is set, on a launched FlightSoftware, to a valid
value different from its current one; after one tick the setting it is meant to change is read from
the component that uses it and compared with what the new value should make of it. Where a component
reads a parameter from the table at every use (the guidance laws, the land detector, the limit
thresholds), the setting read is the component's own view of the table (the threshold the limit
checker used in that tick, the store the law reads), which is what a launch-time copy would break.
"""
from __future__ import annotations

import math
import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fsw.control.lqr import GRAVITY_MPS2, design_lqr
from fsw.control.params import PARAMS as CONTROL_PARAMS
from fsw.control.quad_actuate import RateLoopDesign
from fsw.estimation.attitude import AttitudeEstimatorConfig
from fsw.estimation.attitude_component import AccelCompensation
from fsw.estimation.baro_check import BaroCheckConfig
from fsw.estimation.imu_check import ImuCheckConfig
from fsw.estimation.mag_check import MagCheckConfig
from fsw.estimation.navigator import NavigatorConfig
from fsw.fdir.fault import Fault
from fsw.fdir.limits import persistence_samples
from fsw.fdir.recovery import ActionKind
from fsw.interface import FswInputs, NeighborMsg, VehicleConfig
from fsw.launch import launch
from fsw.mavlink.endpoint import MavlinkEndpoint, VehicleSnapshot
from fsw.params import LAUNCH_ONLY, PARAM_TABLE, ParamStore
from fsw.recovery_policy import GF_ACTIONS

RATE_HZ = 100.0
_DLL = {0: ActionKind.NONE, 2: ActionKind.RTL, 3: ActionKind.LAND}
_GCS_LOST = Fault("HB_TIMEOUT", "heartbeat", "gcs", 0.0, "GCS silent")
_LIMIT_WATCHPOINT = {"BAT_LOW_THR": "BAT_LOW", "BAT_CRIT_THR": "BAT_CRIT", "GF_MAX_VER_DIST": "ALT_MAX",
                     "FD_ALT_MIN": "ALT_MIN", "FD_TILT_MAX": "TILT", "FD_SPD_MAX": "SPEED",
                     "GF_MAX_HOR_DIST": "GEOFENCE", "GF_FENCE_MARGIN": "FENCE"}
_FENCE_BREACH = Fault("LIMIT_FENCE", "limit", "fence", 0.0, "Geofence violation")


def _lqr_k(sw):
    return sw.actuate.lqr.design.K.ravel().tolist()


def _lqr_k_expected(sw):
    p = sw.params
    return design_lqr(p["VEH_MASS"], p["VEH_DRAG"], p["LQR_Q_POS"], p["LQR_Q_VEL"], p["LQR_R"]).K.ravel().tolist()


def _store_view(component_params):
    """A parameter a component reads from the table at every use: the value its own view gives."""
    return lambda name: (lambda sw: component_params(sw)[name], lambda sw, v: v)


_GUIDANCE = _store_view(lambda sw: sw.guidance.phase_guidance.p)
_LAW = _store_view(lambda sw: sw.mission_flight.law.p)
_MISSION = _store_view(lambda sw: sw.mission_flight.params)
_LAND = _store_view(lambda sw: sw.actuate.detector.p)

# name -> (read the effective setting from the launched software, what it should be for value v)
LIVE = {
    "VEH_MASS": (lambda sw: [sw.actuate.hover_thrust_n, *_lqr_k(sw)],
                 lambda sw, v: [v * GRAVITY_MPS2, *_lqr_k_expected(sw)]),
    **{name: (lambda sw: _lqr_k(sw), lambda sw, v: _lqr_k_expected(sw))
       for name in ("VEH_DRAG", "LQR_Q_POS", "LQR_Q_VEL", "LQR_R")},
    "LQR_T_MAX": (lambda sw: sw.actuate.lqr.t_max_n, lambda sw, v: v),
    "MPC_TILTMAX_AIR": (lambda sw: sw.actuate.lqr.tilt_max_deg, lambda sw, v: v),
    "MPC_XY_CRUISE": _GUIDANCE("MPC_XY_CRUISE"),
    "MPC_XY_VEL_MAX": _LAW("MPC_XY_VEL_MAX"),
    "NAV_ACC_RAD": (lambda sw: sw.mission_flight.sequencer.acceptance_m, lambda sw, v: v),
    **{name: _LAW(name) for name in ("APF_ETA", "APF_K_AVOID_2D", "APF_RHO0", "APF_CLIP", "APF_K_ATT",
                                     "APF_K_WALL", "APF_WALL_MRG", "FORM_K_FOLLOW")},
    "FORM_K_CONS": _MISSION("FORM_K_CONS"),
    "FORM_SEP_DIST": _MISSION("FORM_SEP_DIST"),
    "FORM_SEP_LEAD": _MISSION("FORM_SEP_LEAD"),
    "FORM_LPF_ALPHA": (lambda sw: sw.mission_flight.frame.alpha, lambda sw, v: v),
    "FORM_VERT_COS": (lambda sw: sw.mission_flight.frame.vertical_cos, lambda sw, v: v),
    "FORM_V_MIN": (lambda sw: sw.mission_flight.frame.v_min, lambda sw, v: v),
    "FORM_NBR_TOUT": (lambda sw: (sw.neighbors.timeout_s, sw.fdir.heartbeat.jitter_s("radio:v1")),
                      lambda sw, v: (v, v)),
    **{name: _GUIDANCE(name) for name in ("MPC_TKO_SPEED", "MPC_XY_P", "MPC_Z_P")},
    **{name: _LAND(name) for name in ("LNDMC_Z_VEL_MAX", "LNDMC_XY_VEL_MAX", "LNDMC_TRIG_TIME", "LNDMC_ROT_MAX")},
    "LNDMC_THR_FRAC": (lambda sw: sw.actuate.params["LNDMC_THR_FRAC"], lambda sw, v: v),
    "SYS_FAILURE_EN": (lambda sw: sw.params["SYS_FAILURE_EN"], lambda sw, v: v),   # the MAVLink link's store
    # FDIR
    "FD_WDG_MISSES": (lambda sw: sw.fdir.watchdog.config.misses, lambda sw, v: int(v)),
    "FD_HB_GRACE": (lambda sw: sw.fdir.heartbeat.config.grace_s, lambda sw, v: v),
    "FD_RATE_WIN": (lambda sw: sw.fdir.heartbeat.config.rate_window_s, lambda sw, v: v),
    "FD_RATE_MIN": (lambda sw: sw.fdir.heartbeat.config.rate_min_frac, lambda sw, v: v),
    "FD_RATE_FRAMES": (lambda sw: sw.fdir.heartbeat.config.rate_min_frames, lambda sw, v: v),
    "FD_CM_SIL": (lambda sw: sw.fdir.heartbeat.config.common_silence_s, lambda sw, v: v),
    "FD_CM_TOUT": (lambda sw: sw.fdir.heartbeat.config.common_timeout_s, lambda sw, v: v),
    "FD_SNS_LAT": (lambda sw: sw.fdir.heartbeat.config.latency_s, lambda sw, v: v),
    "FD_BUS_ERR": (lambda sw: sw.fdir.bus.config.limit, lambda sw, v: int(v)),
    "FD_BUS_WIN": (lambda sw: sw.fdir.bus.config.window_s, lambda sw, v: v),
    # the point mass's thrust-loss check (fsw.fdir.thrust)
    "FD_THR_FRAC": (lambda sw: sw.thrust_check.check.config.frac, lambda sw, v: v),
    "FD_THR_TTRI": (lambda sw: sw.thrust_check.check.config.persistence_s, lambda sw, v: v),
    "FD_THR_MIN": (lambda sw: sw.thrust_check.check.config.accel_min_mps2, lambda sw, v: v),
    # a follower's formation link (this vehicle leads: ingest reads it when a follower registers the link)
    "FORM_LDR_TOUT": (lambda sw: sw.ingest.params["FORM_LDR_TOUT"], lambda sw, v: v),
    **{name: (lambda sw: sw.fdir.heartbeat.jitter_s("gps1"),
              lambda sw, v: max(sw.params["FD_SNS_JIT_K"] * 0.1, sw.params["FD_SNS_JIT_MIN"]))
       for name in ("FD_SNS_JIT_K", "FD_SNS_JIT_MIN")},
    "COM_DL_LOSS_T": (lambda sw: (sw.fdir.heartbeat.config.gcs_timeout_s, sw.fdir.heartbeat.jitter_s("gcs")),
                      lambda sw, v: (v, v - 1.0)),
    "NAV_DLL_ACT": (lambda sw: sw.fdir.policy.rule_for(_GCS_LOST).escalation, lambda sw, v: (_DLL[int(v)],)),
    "GF_ACTION": (lambda sw: sw.fdir.policy.rule_for(_FENCE_BREACH).escalation,
                  lambda sw, v: (ActionKind(GF_ACTIONS[int(v)]),)),
    # the return's destination: the rally store reads RTL_TYPE when a return begins
    "RTL_TYPE": (lambda sw: sw.rally.params["RTL_TYPE"], lambda sw, v: v),
    # offboard: the commander reads both at every use (its loss check and its switch-in rule)
    "COM_OF_LOSS_T": (lambda sw: sw.commander.params["COM_OF_LOSS_T"], lambda sw, v: v),
    "COM_OBL_RC_ACT": (lambda sw: sw.commander.params["COM_OBL_RC_ACT"], lambda sw, v: v),
    # manual control: the commander reads the loss figures at every use, guidance's stick laws the rest
    **{name: (lambda sw, name=name: sw.commander.params[name], lambda sw, v: v) for name in ("COM_RC_LOSS_T", "NAV_RCL_ACT")},
    **{name: (lambda sw, name=name: sw.guidance.params[name], lambda sw, v: v)
       for name in ("MPC_VEL_MANUAL", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "MPC_MAN_Y_MAX", "MPC_HOLD_DZ",
                    "MPC_XY_MAN_EXPO", "MPC_Z_MAN_EXPO", "MPC_YAW_EXPO")},
    "MC_ORBIT_RAD_MAX": (lambda sw: sw.commander.guided.params["MC_ORBIT_RAD_MAX"], lambda sw, v: v),   # read at every use
    "MC_ORBIT_YAW_MOD": (lambda sw: sw.commander.guided.params["MC_ORBIT_YAW_MOD"], lambda sw, v: v),   # read at every use
    "FLW_TGT_HT": (lambda sw: sw.commander.guided.params["FLW_TGT_HT"], lambda sw, v: v),   # read at every use
    "FLW_TGT_DST": (lambda sw: sw.commander.guided.params["FLW_TGT_DST"], lambda sw, v: v),   # read at every use
    "FLW_TGT_FA": (lambda sw: sw.commander.guided.params["FLW_TGT_FA"], lambda sw, v: v),   # read at every use
    "FLW_TGT_RS": (lambda sw: sw.commander.guided.params["FLW_TGT_RS"], lambda sw, v: v),   # read at every use
    "FLW_TGT_ALT_M": (lambda sw: sw.commander.guided.params["FLW_TGT_ALT_M"], lambda sw, v: v),   # read at every use
    "FLW_TGT_MAX_VEL": (lambda sw: sw.commander.guided.params["FLW_TGT_MAX_VEL"], lambda sw, v: v),   # read at every use
    "FD_NIS_WIN": (lambda sw: sw.fdir.kalman.config.window, lambda sw, v: int(v)),
    "FD_NIS_PFA": (lambda sw: sw.fdir.kalman.config.p_fa, lambda sw, v: v),
    **{name: (lambda sw, wp=wp: sw.fdir.limits.status(wp).threshold, lambda sw, v: v)
       for name, wp in _LIMIT_WATCHPOINT.items()},
    "FD_TILT_TTRI": (lambda sw: {wp.wp_id: wp.persistence for wp in sw.fdir.limits.watchpoints}["TILT"],
                     lambda sw, v: persistence_samples(v, RATE_HZ)),
    "FD_LIM_TTRI": (lambda sw: sorted({wp.persistence for wp in sw.fdir.limits.watchpoints if wp.wp_id != "TILT"}),
                    lambda sw, v: [persistence_samples(v, RATE_HZ)]),
    # flight phases and power
    "MIS_TAKEOFF_ALT": (lambda sw: sw.guidance.phases.takeoff_alt_m, lambda sw, v: v),
    "RTL_RETURN_ALT": (lambda sw: sw.guidance.phases.rtl_return_alt_m, lambda sw, v: v),
    "MPC_LAND_SPEED": (lambda sw: sw.guidance.phases.land_speed_mps, lambda sw, v: v),
    "FS_DESC_SPEED": (lambda sw: sw.actuate.safe_descent_speed_mps, lambda sw, v: v),
    "BAT1_N_CELLS": (lambda sw: sw.battery.config.cells, lambda sw, v: int(v)),
    "BAT1_R_INTERNAL": (lambda sw: sw.battery.config.r_internal_ohm, lambda sw, v: v),
}


# The 6-DOF quad's control parameters, checked on a launched quad_x (the point mass has no chain).
def _chain(part):
    return lambda sw: part(sw.quad_actuate.chain)


_AXES = ("ROLL", "PITCH", "YAW")
QUAD_LIVE = {
    "MPC_THR_MIN": (_chain(lambda c: c.mapper.config.collective_min_n),
                    lambda sw, v: v * 4 * sw.params["CA_ROTOR_CT"]),
    **{f"MC_{a}_P": (_chain(lambda c, i=i: c.attitude.gains.p[i]), lambda sw, v: v) for i, a in enumerate(_AXES)},
    "MC_YAW_WEIGHT": (_chain(lambda c: c.attitude.gains.yaw_weight), lambda sw, v: v),
    **{f"MC_{a}RATE_MAX": (_chain(lambda c, i=i: math.degrees(c.attitude.gains.rate_max_rps[i])), lambda sw, v: v)
       for i, a in enumerate(_AXES)},
    **{f"MC_{a}RATE_P": (lambda sw, i=i: (sw.quad_actuate.chain.rate.gains.p[i],
                                           sw.quad_actuate.design.bandwidth_rps[i]),
                         lambda sw, v, i=i: (v, RateLoopDesign.from_params(sw.params).bandwidth_rps[i]))
       for i, a in enumerate(_AXES)},
    **{f"MC_{a}RATE_{g}": (_chain(lambda c, i=i, g=g: getattr(c.rate.gains, g.lower())[i]), lambda sw, v: v)
       for i, a in enumerate(_AXES) for g in ("I", "D")},
    **{f"MC_{a}_INT_LIM": (_chain(lambda c, i=i: c.rate.gains.int_lim[i]), lambda sw, v: v)
       for i, a in enumerate(("RR", "PR", "YR"))},
    "MC_AIRMODE": (_chain(lambda c: c.mixer.geometry.airmode), lambda sw, v: int(v)),
    "THR_MDL_FAC": (_chain(lambda c: c.mixer.geometry.thrust_model_factor), lambda sw, v: v),
    "CA_ROTOR_PX": (_chain(lambda c: c.mixer.geometry.arm_x_m), lambda sw, v: v),
    "CA_ROTOR_PY": (_chain(lambda c: c.mixer.geometry.arm_y_m), lambda sw, v: v),
    "CA_ROTOR_CT": (_chain(lambda c: (c.mixer.geometry.thrust_max_n, c.mapper.config.collective_max_n)),
                    lambda sw, v: (v, 4 * v)),
    "CA_ROTOR_KM": (_chain(lambda c: c.mixer.geometry.km_m), lambda sw, v: v),
    "MOT_W_MAX": (_chain(lambda c: c.mixer.geometry.omega_max_rps), lambda sw, v: v),
    **{name: (lambda sw, i=i: sw.quad_actuate.design.bandwidth_rps[i],
              lambda sw, v, i=i: RateLoopDesign.from_params(sw.params).bandwidth_rps[i])
       for i, name in enumerate(("VEH_IXX", "VEH_IYY", "VEH_IZZ"))},
    "VEH_TAU_MOT": (lambda sw: sw.quad_actuate.design.d_motor_cancel,
                    lambda sw, v: tuple(k * v for k in sw.quad_actuate.chain.rate.gains.p)),
    "VEH_ANG_DAMP": (lambda sw: sw.quad_actuate.design.bandwidth_rps,
                     lambda sw, v: RateLoopDesign.from_params(sw.params).bandwidth_rps),
}
# The motor-failure check's parameters (fsw.fdir.motor), on the quad that has the check.
MOTOR_LIVE = {
    "FD_ESC_RPM_FRAC": (lambda sw: sw.motor_check.check.config.rpm_frac, lambda sw, v: v),
    "FD_ESC_TTRI": (lambda sw: sw.motor_check.check.config.persistence_s, lambda sw, v: v),
    "FD_ESC_CMD_MIN": (lambda sw: sw.motor_check.check.config.cmd_min, lambda sw, v: v),
}
LIVE.update(QUAD_LIVE)
LIVE.update(MOTOR_LIVE)


def other_value(name: str) -> float:
    """A valid value of ``name`` different from its default (an enumeration: another value it lists)."""
    spec = PARAM_TABLE[name]
    if spec.values:
        return float(next(v for v in spec.values if v != spec.default))
    if spec.integer:
        return spec.default + 1 if spec.default + 1 <= spec.max else spec.default - 1
    high = spec.max if math.isfinite(spec.max) else spec.default * 2 + 1
    return (spec.default + high) / 2 if high > spec.default else (spec.default + spec.min) / 2


def launched(airframe: str = "point_mass"):
    """A leader on the ground that has heard a neighbour and a ground station (so their links exist)."""
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),),
                              formation_offsets_m=((0, (0.0, 0.0, 0.0)), (1, (-3.0, 0.0, 0.0))),
                              airframe=airframe))
    sw.tick(FswInputs(0.0, radio_rx=(NeighborMsg(1, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0),),
                      gcs_heartbeats=1))
    return sw


def test_the_walk_covers_the_whole_table():
    """Each parameter of the table is either live (checked below) or declared launch-only, never both."""
    assert set(LIVE) | set(LAUNCH_ONLY) == set(PARAM_TABLE)
    assert not set(LIVE) & set(LAUNCH_ONLY)


def test_the_estimator_parameters_are_the_launch_only_ones():
    """The EKF*_ noise, gates, horizon and timeouts (the magnetometer checks' EKF2_MAG_CHK_* among them) and
    the attitude filter's ATT_* are launch-only (the navigator, the attitude estimator and its field check
    take them when built), and so are the checks of the estimator's inputs built beside them: the IMU
    cross-check's FD_IMU_* and the baro rate check's FD_BARO_*."""
    assert LAUNCH_ONLY == {name for name in PARAM_TABLE if name.startswith(("EKF", "ATT_", "FD_IMU_", "FD_BARO_"))}


def test_every_control_parameter_is_checked_on_the_quad():
    """Each of the 6-DOF chain's parameters (fsw.control.params) is in the quad's part of the walk."""
    assert {p.name for p in CONTROL_PARAMS} == set(QUAD_LIVE)


@pytest.mark.parametrize("name", sorted(LIVE))
def test_a_live_parameter_takes_effect_on_the_next_tick(name):
    """Set to another valid value on a launched vehicle, the parameter's setting follows after one tick."""
    sw = launched("quad_x" if name in QUAD_LIVE or name in MOTOR_LIVE else "point_mass")
    read, expected = LIVE[name]
    value = other_value(name)
    before = read(sw)
    sw.params.set(name, value)
    sw.tick(FswInputs(0.01))
    after = read(sw)
    assert after == pytest.approx(expected(sw, value))
    assert after != before, f"{name}: the check cannot tell the new value from the old"


@pytest.mark.parametrize("name", sorted(LAUNCH_ONLY))
def test_a_launch_only_parameter_is_stored_but_not_applied(name):
    """A launch-only parameter's set is stored (the next launch reads it); the running navigator (or attitude
    estimator) keeps its launch-time settings."""
    if name in {"ATT_ACC_COMP", "ATT_ACC_TAU"}:   # the attitude component's compensation, on the quad
        sw = launched("quad_x")
        config, rebuild = sw.estimate_attitude.compensation, AccelCompensation.from_params
        current = lambda: sw.estimate_attitude.compensation
    elif name in {"ATT_MAG_STR", "EKF2_MAG_CHK_STR", "EKF2_MAG_CHK_INC"}:   # the magnetometer field check's
        sw = launched("quad_x")
        config, rebuild = sw.estimate_attitude.mag_check.config, MagCheckConfig.from_params
        current = lambda: sw.estimate_attitude.mag_check.config
    elif name.startswith("FD_IMU_"):  # the IMU cross-check's (the navigate member's accelerometer pair)
        sw = launched()
        config, rebuild = sw.navigate.imu_check.config, ImuCheckConfig.from_params
        current = lambda: sw.navigate.imu_check.config
    elif name.startswith("FD_BARO_"):  # the baro rate check's
        sw = launched()
        config, rebuild = sw.navigate.baro_check.config, BaroCheckConfig.from_params
        current = lambda: sw.navigate.baro_check.config
    elif name.startswith("ATT_"):     # the attitude estimator's, on the quad that has one
        sw = launched("quad_x")
        config, rebuild = sw.estimate_attitude.estimator.config, AttitudeEstimatorConfig.from_params
        current = lambda: sw.estimate_attitude.estimator.config
    else:
        sw = launched()
        config, rebuild, current = sw.navigator.config, NavigatorConfig.from_params, lambda: sw.navigator.config
    sw.params.set(name, other_value(name))
    sw.tick(FswInputs(0.01))
    assert sw.params[name] == other_value(name)
    assert current() is config
    assert rebuild(sw.params) != config


class _Port:
    """The least a MAVLink endpoint needs of a vehicle, with a real parameter store."""

    def __init__(self) -> None:
        self.params = ParamStore()

    def snapshot(self) -> VehicleSnapshot:
        return VehicleSnapshot(
            t_s=0.0, state="IDLE", armed=False, landed=True, pos_enu_m=(0.0, 0.0, 0.0),
            vel_enu_mps=(0.0, 0.0, 0.0), home_enu_m=(0.0, 0.0, 0.0), battery_v=16.2, battery_remaining=0.9,
            gps_fix_type=3, gps_sats=12, mission_seq=0, mission_count=0, mission_items_reached=(),
            sensors_healthy={"gps": True, "imu": True, "baro": True})


@pytest.fixture(scope="module")
def link():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = _Port()
    endpoint = MavlinkEndpoint(0, port, 47.397742, 8.545594, 488.0, gcs_port=sock.getsockname()[1], bind_port=0)
    yield sock, port, endpoint
    endpoint.close()
    sock.close()


def _param_set(link, name: str, value: float) -> list:
    sock, _, endpoint = link
    mav = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
    param_type = 6 if PARAM_TABLE[name].integer else 9
    wire = np.frombuffer(np.int32(int(value)).tobytes(), np.float32)[0] if param_type == 6 else value
    sock.sendto(mav.param_set_encode(1, 1, name.encode(), float(wire), param_type).pack(mav),
                ("127.0.0.1", endpoint.bound_port))
    endpoint.poll(0.0)
    messages, parser = [], mavlink2.MAVLink(None)
    sock.settimeout(0.05)
    while True:
        try:
            messages.extend(parser.parse_buffer(sock.recv(65535)) or [])
        except TimeoutError:
            return [m for m in messages if m.get_type() in ("PARAM_VALUE", "STATUSTEXT")]


@pytest.mark.parametrize("name", sorted(LAUNCH_ONLY))
def test_a_launch_only_set_is_answered_with_its_value_and_a_statustext(link, name):
    """PARAM_SET of a launch-only parameter: the PARAM_VALUE with the new value (answer and broadcast),
    then a STATUSTEXT saying it applies at the next launch."""
    value = other_value(name)
    answer = _param_set(link, name, value)
    assert [m.get_type() for m in answer] == ["PARAM_VALUE", "PARAM_VALUE", "STATUSTEXT"]
    assert answer[0].param_id == name and link[1].params[name] == pytest.approx(value, rel=1e-6)   # float32
    assert answer[2].text == f"{name}: applies at the next launch"


@pytest.mark.parametrize("name", ["MIS_TAKEOFF_ALT", "FD_LIM_TTRI", "BAT1_N_CELLS"])
def test_a_live_set_is_answered_with_its_value_only(link, name):
    """PARAM_SET of a live parameter: the PARAM_VALUE (answer and broadcast), no STATUSTEXT."""
    answer = _param_set(link, name, other_value(name))
    assert [m.get_type() for m in answer] == ["PARAM_VALUE", "PARAM_VALUE"]


def test_fd_lim_ttri_and_fd_tilt_ttri_change_the_limit_persistences_on_the_next_tick():
    """Defect 2: PARAM_SET of FD_LIM_TTRI or FD_TILT_TTRI was accepted and changed nothing. Now the limit
    checker's persistences (evaluations at 100 Hz) follow on the next tick: FD_TILT_TTRI 0.3 -> 0.8 s makes
    TILT fire after 80 evaluations, FD_LIM_TTRI 1 -> 2.5 s every other limit after 250."""
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),)))
    sw.tick(FswInputs(0.0))
    sw.params.set("FD_TILT_TTRI", 0.8)
    sw.params.set("FD_LIM_TTRI", 2.5)
    sw.tick(FswInputs(0.01))
    persistence = {wp.wp_id: wp.persistence for wp in sw.fdir.limits.watchpoints}
    assert persistence.pop("TILT") == 80
    assert set(persistence.values()) == {250}


def test_an_unsupported_nav_dll_act_is_refused_at_the_set_and_the_software_flies_on():
    """NAV_DLL_ACT 1 (PX4's hold) has no flight phase here: the store used to accept it and the next tick
    raised ValueError, stopping the flight software. The table lists the values (0, 2, 3): 1 is refused at
    the set, the value stays 2 and the next tick runs."""
    sw = launch(VehicleConfig(vehicle_id=0, leader_id=0, waypoints_m=((10.0, 0.0, 5.0),)))
    sw.tick(FswInputs(0.0))
    with pytest.raises(ValueError, match="NAV_DLL_ACT"):
        sw.params.set("NAV_DLL_ACT", 1)
    assert sw.params["NAV_DLL_ACT"] == 2
    assert sw.tick(FswInputs(0.01)).telemetry.state == "IDLE"
