"""The 7-DOF car on its terrain: parameters, terrain, runs, and their simulation.

Pure modules (numpy and scipy), imported here:

- :mod:`~terramech.vehicle.params`: the car's parameters (:class:`Vehicle`);
- :mod:`~terramech.vehicle.terrain`: terrains and the heightfield they are
  sampled on;
- :mod:`~terramech.vehicle.run`: how it is driven (:class:`Run`);
- :mod:`~terramech.vehicle.rest`: its rest state;
- :mod:`~terramech.vehicle.result`: what a run gives (:class:`CarResult`);
- :mod:`~terramech.vehicle.outputs`: the catalogue of recorded outputs;
- :mod:`~terramech.vehicle.ode`: the hand-coded ODE of the same car.

MuJoCo is confined to the model (:mod:`~terramech.vehicle.model`), the
wheel-soil coupling (:mod:`~terramech.vehicle.coupling`), the step loops
(:mod:`~terramech.vehicle.simulate` for one run,
:mod:`~terramech.vehicle.batch` for lock-step copies) and their
:mod:`~terramech.vehicle.recorder`; import those modules (or use
:mod:`terramech`'s names) to load it.
"""

from terramech.vehicle.outputs import OUTPUTS, WHEEL_LABELS
from terramech.vehicle.params import DAMPERS, GRAVITY, WHEELS, Vehicle
from terramech.vehicle.rest import rest_pose, rest_state
from terramech.vehicle.result import CarResult, SimulationError
from terramech.vehicle.run import (
    INTEGRATORS,
    Run,
    run_heightfield,
    run_inputs,
    wheel_terrain_heights,
)
from terramech.vehicle.terrain import (
    DEFAULT_RESOLUTION,
    Bump,
    Bumps,
    Flat,
    Heightfield,
    KarhunenLoeve,
    Sinusoidal,
    Stochastic,
    Terrain,
    heightfield,
    karhunen_loeve,
    sample,
)

__all__ = [
    "DAMPERS",
    "DEFAULT_RESOLUTION",
    "GRAVITY",
    "INTEGRATORS",
    "OUTPUTS",
    "WHEELS",
    "WHEEL_LABELS",
    "Bump",
    "Bumps",
    "CarResult",
    "Flat",
    "Heightfield",
    "KarhunenLoeve",
    "Run",
    "SimulationError",
    "Sinusoidal",
    "Stochastic",
    "Terrain",
    "Vehicle",
    "heightfield",
    "karhunen_loeve",
    "rest_pose",
    "rest_state",
    "run_heightfield",
    "run_inputs",
    "sample",
    "wheel_terrain_heights",
]
