"""Run a scenario: build the ground, the heightfield and the car, then drive."""

from __future__ import annotations

import time
from typing import NamedTuple

from terramech.car import CarResult, RigidGround, SoilGround, run_heightfield, simulate
from terramech.scenario import Scenario
from terramech.terrain import Heightfield, Stochastic, karhunen_loeve

__all__ = [
    "RunOutput",
    "ground_of",
    "run_scenario",
    "scenario_heightfield",
    "terrain_info",
]


class RunOutput(NamedTuple):
    """What :func:`run_scenario` returns."""

    result: CarResult
    """The time series (``complete`` False if the run stopped early)."""
    wall_time_s: float
    """Wall-clock time of the simulation [s]."""
    terrain: dict
    """:func:`terrain_info` of the heightfield driven on."""


def terrain_info(scenario: Scenario, hf: Heightfield) -> dict:
    """The terrain as driven: kind, grid, and for a random field the KL share.

    ``kl_variance_share`` is the share of the random field's variance over
    the heightfield's rectangle that the ``kl_terms`` Karhunen-Loeve terms
    keep (MODEL.md section 7).
    """
    info = {
        "kind": type(scenario.terrain).__name__.lower(),
        "grid": [int(hf.nrow), int(hf.ncol)],
        "resolution_m": float(scenario.resolution),
        "x_range_m": [float(v) for v in hf.x_range],
        "y_range_m": [float(v) for v in hf.y_range],
    }
    if isinstance(scenario.terrain, Stochastic):
        kl = karhunen_loeve(scenario.terrain, hf.x_range, hf.y_range)
        info["kl_terms"] = int(scenario.terrain.n_terms)
        info["kl_variance_share"] = float(kl.variance_share)
    return info


def ground_of(scenario: Scenario) -> SoilGround | RigidGround:
    """The ground a scenario's wheels stand on (soil, or hard ground)."""
    if scenario.soil.is_rigid:
        return RigidGround(tire=scenario.tire)
    return SoilGround(soil=scenario.soil.soil(), tire=scenario.tire)


def scenario_heightfield(scenario: Scenario) -> Heightfield:
    """The heightfield a scenario's car drives on (covering the whole run)."""
    return run_heightfield(
        scenario.terrain,
        scenario.vehicle,
        scenario.run,
        radius=float(scenario.tire.radius),
        resolution=scenario.resolution,
    )


def run_scenario(scenario: Scenario) -> RunOutput:
    """Simulate a scenario with MuJoCo.

    A run that stops early (a non-finite state, a root find that failed) is
    returned with ``complete`` False and its ``message``; nothing raises.

    Returns:
        The time series, the wall-clock time of the simulation [s] and the
        terrain as driven.
    """
    ground = ground_of(scenario)
    hf = scenario_heightfield(scenario)
    start = time.perf_counter()
    result = simulate(
        hf,
        vehicle=scenario.vehicle,
        ground=ground,
        run=scenario.run,
        raise_on_failure=False,
    )
    return RunOutput(result, time.perf_counter() - start, terrain_info(scenario, hf))
