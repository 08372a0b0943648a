"""Run a scenario: build the ground, the heightfield and the car, then drive."""

from __future__ import annotations

import time

from terramech.car import CarResult, RigidGround, SoilGround, run_heightfield, simulate
from terramech.scenario import Scenario

__all__ = ["ground_of", "run_scenario"]


def ground_of(scenario: Scenario) -> SoilGround | RigidGround:
    """The ground a scenario's wheels stand on (soil, or hard ground)."""
    if scenario.soil.is_rigid:
        return RigidGround(tire=scenario.tire)
    return SoilGround(soil=scenario.soil.soil(), tire=scenario.tire)


def run_scenario(scenario: Scenario) -> tuple[CarResult, float]:
    """Simulate a scenario with MuJoCo.

    A run that stops early (a non-finite state, a root find that failed) is
    returned with ``complete`` False and its ``message``; nothing raises.

    Returns:
        The time series and the wall-clock time of the simulation [s].
    """
    ground = ground_of(scenario)
    hf = run_heightfield(
        scenario.terrain,
        scenario.vehicle,
        scenario.run,
        radius=float(scenario.tire.radius),
        resolution=scenario.resolution,
    )
    start = time.perf_counter()
    result = simulate(
        hf,
        vehicle=scenario.vehicle,
        ground=ground,
        run=scenario.run,
        raise_on_failure=False,
    )
    return result, time.perf_counter() - start
