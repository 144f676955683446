"""The parameter table: every gain and threshold of the flight software, declared once.

Each :class:`ParamDef` carries its name (at most 16 characters, the MAVLink
``param_id`` limit), default, unit, range and description, and whether it is
``launch_only``; the same table feeds the MAVLink parameter protocol. A parameter
that is not launch-only takes effect on the flight software's next tick after a
set (see :mod:`fsw.param_watch`); the launch-only ones (the estimators' EKF*_ and ATT_*) are
listed in :data:`LAUNCH_ONLY`. PX4's names are used where PX4 has the
concept (``MPC_XY_CRUISE``, ``NAV_ACC_RAD``); the rest use a prefix per
component (APF_, FORM_, LQR_, VEH_).

Each component declares its own ``PARAMS`` (fsw.estimation, fsw.estimation.attitude,
fsw.control.params — the 6-DOF quad's MC_*, CA_*, MPC_THR_MIN and vehicle model —, fsw.fdir, fsw.fsm,
fsw.mode.offboard (COM_OF_LOSS_T, COM_OBL_RC_ACT), fsw.mode.manual (COM_RC_LOSS_T, NAV_RCL_ACT, the sticks' MPC_*),
fsw.mode.orbit (MC_ORBIT_*), fsw.mode.follow (FLW_TGT_*),
fsw.power); this module gathers them, with the guidance, formation and control gains
of the seed design (§8), into one table and refuses a name declared twice. A :class:`ParamStore` holds one vehicle's
current values and refuses unknown names, out-of-range values and, for an enumeration
(``ParamDef.values``), a value it does not list.
"""
from __future__ import annotations

import math

from types import MappingProxyType
from typing import Mapping

from fsw.control.params import PARAMS as _CONTROL
from fsw.estimation.attitude import PARAMS as _ATTITUDE
from fsw.estimation.attitude_component import PARAMS as _ATTITUDE_COMP
from fsw.estimation.baro_check import PARAMS as _BARO_CHECK
from fsw.estimation.imu_check import PARAMS as _IMU_CHECK
from fsw.estimation.mag_check import PARAMS as _MAG_CHECK
from fsw.estimation.params import PARAMS as _ESTIMATION
from fsw.fdir.motor import PARAMS as _FDIR_MOTOR
from fsw.fdir.params import PARAMS as _FDIR
from fsw.fdir.thrust import PARAMS as _FDIR_THRUST
from fsw.fsm.params import PARAMS as _FSM
from fsw.mode.follow import PARAMS as _FOLLOW
from fsw.mode.manual import PARAMS as _MANUAL
from fsw.mode.offboard import PARAMS as _OFFBOARD
from fsw.mode.orbit import PARAMS as _ORBIT
from fsw.paramdef import ParamDef
from fsw.power.params import PARAMS as _POWER

PARAM_ID_MAX_LEN = 16


_CORE: tuple[ParamDef, ...] = (
    # Vehicle model used for control design (the flight software's belief, not the truth).
    ParamDef("VEH_MASS", 1.2, "kg", 0.1, 50.0, "Vehicle mass used to design the LQR"),
    ParamDef("VEH_DRAG", 0.15, "N s/m", 0.0, 10.0, "Linear drag coefficient used to design the LQR"),
    # LQR velocity tracking (seed §5).
    ParamDef("LQR_Q_POS", 10.0, "-", 0.0, 1e6, "LQR state weight on position error"),
    ParamDef("LQR_Q_VEL", 1.0, "-", 0.0, 1e6, "LQR state weight on velocity error"),
    ParamDef("LQR_R", 0.1, "-", 1e-6, 1e6, "LQR control weight (per axis)"),
    ParamDef("LQR_T_MAX", 15.0, "N", 0.1, 200.0, "Thrust saturation per axis, about hover trim"),
    ParamDef("MPC_TILTMAX_AIR", 45.0, "deg", 5.0, 89.0, "Largest tilt of the total thrust from vertical (PX4's limit)"),
    # Mission and guidance (seed §3).
    ParamDef("MPC_XY_CRUISE", 3.0, "m/s", 0.1, 20.0, "Leader cruise speed toward the active waypoint"),
    ParamDef("MPC_XY_VEL_MAX", 12.0, "m/s", 0.1, 20.0,
             "Fastest cruise a mission, DO_CHANGE_SPEED or MPC_XY_CRUISE may set (below FD_SPD_MAX's 15 m/s)"),
    ParamDef("NAV_ACC_RAD", 1.5, "m", 0.1, 50.0, "Waypoint acceptance radius"),
    ParamDef("APF_ETA", 30.0, "m^3/s", 0.0, 1e4, "3-D obstacle repulsion gain eta"),
    ParamDef("APF_K_AVOID_2D", 4.0, "m^3/s", 0.0, 1e4, "2-D obstacle repulsion gain k_avoid"),
    ParamDef("APF_RHO0", 3.5, "m", 0.1, 50.0, "Repulsion activation distance from an obstacle surface"),
    ParamDef("APF_CLIP", 8.0, "m/s", 0.1, 50.0, "Norm limit of each obstacle's or wall's repulsion"),
    ParamDef("APF_K_ATT", 0.375, "1/s", 0.0, 10.0, "Attraction gain (2-D goal and 3-D final-waypoint arrival)"),
    ParamDef("APF_K_WALL", 3.0, "m^3/s", 0.0, 1e4, "2-D wall repulsion gain"),
    ParamDef("APF_WALL_MRG", 2.0, "m", 0.1, 20.0, "Distance from a wall at which its repulsion starts"),
    # Formation (seed §4).
    ParamDef("FORM_K_FOLLOW", 1.5, "1/s", 0.0, 20.0, "Follower gain toward its slot (m/s per m)"),
    ParamDef("FORM_K_CONS", 2.0, "1/s", 0.0, 20.0, "Consensus gain on relative-offset error (m/s per m)"),
    ParamDef("FORM_LPF_ALPHA", 0.05, "-", 0.001, 1.0, "Low-pass weight per 50 Hz tick on the leader velocity"),
    ParamDef("FORM_VERT_COS", 0.95, "-", 0.5, 0.999, "cos of the angle to vertical past which k_ref switches to +x"),
    ParamDef("FORM_V_MIN", 0.3, "m/s", 0.0, 5.0, "Filtered speed below which the formation frame is held"),
    ParamDef("FORM_NBR_TOUT", 0.5, "s", 0.02, 10.0, "A neighbour not heard for this long leaves the graph"),
    ParamDef("FORM_LDR_TOUT", 2.0, "s", 0.1, 60.0,
             "A follower that has not heard its leader for this long has lost its formation (returns home)"),
    ParamDef("FORM_SEP_DIST", 0.0, "m", 0.0, 10.0,
             "Centre distance inside which a follower is repelled from a formation member (APF_ETA, APF_CLIP); 0: off"),
    ParamDef("FORM_SEP_LEAD", 0.0, "s", 0.0, 5.0,
             "Look-ahead of the member repulsion: it acts on the closest approach within this time"),
    # Phase guidance (what TAKEOFF, RETURN_TO_HOME and LAND ask for) and the land detector.

    ParamDef("MPC_TKO_SPEED", 1.5, "m/s", 0.1, 5.0, "Climb speed in TAKEOFF"),
    ParamDef("MPC_XY_P", 0.8, "1/s", 0.0, 10.0, "Horizontal position hold gain in TAKEOFF, LAND and RTL"),
    ParamDef("MPC_Z_P", 1.0, "1/s", 0.0, 10.0, "Vertical position gain toward a target altitude"),
    ParamDef("LNDMC_Z_VEL_MAX", 0.25, "m/s", 0.01, 2.0, "Land detector: vertical speed below which the vehicle may be landed"),
    ParamDef("LNDMC_XY_VEL_MAX", 0.5, "m/s", 0.01, 5.0, "Land detector: horizontal speed below which the vehicle may be landed"),
    ParamDef("LNDMC_TRIG_TIME", 0.5, "s", 0.0, 10.0, "Land detector: how long the landed conditions must hold"),
    ParamDef("LNDMC_ROT_MAX", 20.0, "deg/s", 0.1, 360.0,
             "Land detector: estimated body rate below which the 6-DOF vehicle may be landed (PX4)"),
    ParamDef("LNDMC_THR_FRAC", 0.9, "-", 0.1, 1.0, "Land detector: commanded thrust below this fraction of hover"),
    # MAVLink edge.
    ParamDef("SYS_FAILURE_EN", 0, "-", 0, 1, "Allow MAV_CMD_INJECT_FAILURE (PX4's gate; 0 refuses every injection)",
             integer=True),
)

_TABLE: tuple[ParamDef, ...] = (_CORE + _ESTIMATION + _ATTITUDE + _ATTITUDE_COMP + _MAG_CHECK + _IMU_CHECK + _BARO_CHECK + _CONTROL
                                  + _FDIR + _FDIR_MOTOR + _FDIR_THRUST + _FSM + _OFFBOARD + _MANUAL + _ORBIT + _FOLLOW + _POWER)

PARAM_TABLE: Mapping[str, ParamDef] = MappingProxyType({p.name: p for p in _TABLE})
if len(PARAM_TABLE) != len(_TABLE):
    raise RuntimeError("a parameter is declared twice")
LAUNCH_ONLY: frozenset[str] = frozenset(p.name for p in _TABLE if p.launch_only)


class ParamError(ValueError):
    """An unknown parameter or a value outside its declared range."""


class ParamStore:
    """One vehicle's current parameter values, validated against :data:`PARAM_TABLE`."""

    def __init__(self, overrides: Mapping[str, float] | None = None) -> None:
        self._values = {name: p.default for name, p in PARAM_TABLE.items()}
        self.version = 0          # counts accepted sets, so a reader can tell a value changed
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def set(self, name: str, value: float) -> None:
        """Set one value; unknown names and out-of-range values raise ParamError and change nothing."""
        spec = PARAM_TABLE.get(name)
        if spec is None:
            raise ParamError(f"unknown parameter {name!r}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParamError(f"{name}: {value!r} is not a number") from None
        if spec.integer and not (math.isfinite(value) and value == int(value)):
            raise ParamError(f"{name}: {value} is not a whole number (an INT32 parameter)")
        if not spec.min <= value <= spec.max:
            raise ParamError(f"{name}: {value} {spec.unit} is outside [{spec.min}, {spec.max}]")
        if spec.values and value not in spec.values:
            raise ParamError(f"{name}: {value:g} is not one of {', '.join(f'{v:g}' for v in spec.values)}")
        self._values[name] = value
        self.version += 1

    def as_dict(self) -> dict[str, float]:
        return dict(self._values)
