"""The declaration of one parameter. Components declare their own ``PARAMS`` tuples with it;
:mod:`fsw.params` gathers them into the one table."""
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
