"""terramech: traction of off-road vehicles on deformable soil, under uncertainty.

The wheel-soil model of Li & Sandu (J. Terramechanics 44, 2007): Bekker
pressure-sinkage, Janosi-Hanamoto shear, and the choice between a rigid
wheel and a flexible tire by the critical pressure. Everything is SI.

>>> from terramech import Soil, Tire, solve_load
>>> state = solve_load(5000.0, Tire(), Soil.michigan_sandy_loam(15.0))
>>> state.mode.item() == Mode.RIGID
True
"""

from terramech.bekker import (
    compaction_resistance_flexible,
    compaction_resistance_rigid,
    critical_pressure,
    flexible_sinkage,
    pressure,
    rigid_sinkage_closed_form,
    shear_stress,
)
from terramech.flexible_tire import FlexibleTire
from terramech.rigid_wheel import ContactForces, RigidWheel
from terramech.soil import MOISTURE_RANGE, SOIL_NAMES, Soil
from terramech.sweep import Sweep, sweep
from terramech.tire import Tire
from terramech.wheel import (
    DEFAULT_RTOL,
    WHEEL_MODELS,
    Mode,
    Status,
    WheelState,
    solve_gap,
    solve_load,
)

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_RTOL",
    "MOISTURE_RANGE",
    "SOIL_NAMES",
    "WHEEL_MODELS",
    "ContactForces",
    "FlexibleTire",
    "Mode",
    "RigidWheel",
    "Soil",
    "Status",
    "Sweep",
    "Tire",
    "WheelState",
    "compaction_resistance_flexible",
    "compaction_resistance_rigid",
    "critical_pressure",
    "flexible_sinkage",
    "pressure",
    "rigid_sinkage_closed_form",
    "shear_stress",
    "solve_gap",
    "solve_load",
    "sweep",
]
