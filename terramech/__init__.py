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

# The car, the terrain and the scenarios import MuJoCo; they load on first
# use so that ``import terramech`` stays light and MUJOCO_GL can still be set
# before MuJoCo is imported (PEP 562 module __getattr__).
_LAZY = {
    "terramech.vehicle": ("DAMPERS", "GRAVITY", "WHEELS", "Vehicle", "apply_vehicle"),
    "terramech.terrain": (
        "DEFAULT_RESOLUTION", "Bump", "Bumps", "Flat", "Heightfield", "KarhunenLoeve",
        "Sinusoidal", "Stochastic", "apply_heightfield", "heightfield",
        "karhunen_loeve", "sample", "write_heightfield",
    ),
    "terramech.car": (
        "CarResult", "Coupling", "Ground", "RigidGround", "Run", "SimulationError",
        "SoilGround", "coupled_control", "coupling_forces", "load_model", "place_car",
        "rest_pose", "rest_state", "run_heightfield", "run_inputs", "simulate",
        "wheel_terrain_heights",
    ),
    "terramech.ode": ("ODE_METHODS", "mass_stiffness", "simulate_ode"),
    "terramech.scenario": (
        "BUILTIN_SCENARIOS", "Scenario", "ScenarioError", "SoilSpec", "load_scenario",
        "nominal", "parse_scenario", "scenario_at", "scenarios_at",
    ),
    "terramech.uncertainty": (
        "MAX_NODES", "Nodes", "UncertainParameter", "Uncertainty", "UncertaintyError",
        "parse_uncertainty",
    ),
    "terramech.batch": ("CopiesResult", "Copy", "simulate_copies"),
    "terramech.study": (
        "StudyResult", "node_copies", "run_nodes", "run_study", "study_summary",
        "to_study_dataset", "write_study",
    ),
    "terramech.executors": (
        "DaskExecutor", "Executor", "InProcessExecutor", "ProcessExecutor",
        "make_executor",
    ),
    "terramech.study_plots": ("plot_bands", "plot_modes", "plot_pdfs", "plot_study"),
    "terramech.paper": ("run_paper", "set_a", "set_b", "set_c", "set_d"),
    "terramech.runner": ("ground_of", "run_scenario", "scenario_heightfield"),
    "terramech.results": ("WHEEL_LABELS", "summary", "to_dataset", "write_results"),
    "terramech.compare": ("compare_ode", "dof_errors", "write_comparison"),
    "terramech.wheel_table": ("WheelTable",),
    "terramech.render": ("Renderer", "render_file", "render_frames"),
    "terramech.replay": ("Recording", "Replay", "load_recording"),
}  # fmt: skip
_LAZY_NAMES = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str):
    """Load the MuJoCo-backed parts of the API on first use."""
    module = _LAZY_NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'terramech' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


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
    *_LAZY_NAMES,
]
