"""The declaration of one parameter. Components declare their own ``PARAMS`` tuples with it;
:mod:`fsw.params` gathers them into the one table.

Every parameter either takes effect on the flight software's next tick after a set (the default),
or is ``launch_only`` (PX4's ``reboot_required``): the value is stored at once, but the flight
software uses it only from its next launch; the MAVLink endpoint says so in a STATUSTEXT."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ParamDef:
    name: str          # at most 16 characters (MAVLink param_id)
    default: float
    unit: str
    min: float
    max: float
    description: str
    integer: bool = False   # an INT32 on MAVLink (PX4's type for it); only whole values are accepted
    launch_only: bool = False   # taken at launch only (PX4's reboot_required); a set applies at the next launch
    values: tuple[float, ...] = ()   # if given, the only values accepted within [min, max] (an enumeration)
