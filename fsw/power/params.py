"""The battery monitor's parameters (PX4's BAT1_* names where PX4 has them)."""
from fsw.paramdef import ParamDef

PARAMS: tuple[ParamDef, ...] = (
    ParamDef("BAT1_N_CELLS", 4, "-", 1, 14, "Cells in series in the pack", integer=True),
    ParamDef("BAT1_R_INTERNAL", 0.025, "Ohm", 0.0, 1.0, "Pack internal resistance, for load compensation"),
)
