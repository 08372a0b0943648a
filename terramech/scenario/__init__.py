"""Scenarios: a car run described in TOML, and its uncertain inputs.

Pure (no MuJoCo, no matplotlib): :func:`parse_scenario` and
:func:`load_scenario` build a :class:`Scenario` (:mod:`~terramech.scenario.parse`),
whose tables map onto the dataclasses they describe
(:mod:`~terramech.scenario.tables`, :mod:`~terramech.scenario.keys`);
``[uncertainty]`` is :mod:`~terramech.scenario.uncertainty`; a study's nodes
are deterministic scenarios (:mod:`~terramech.scenario.nodes`); what a
scenario's car drives on is :mod:`~terramech.scenario.build`.
"""

from terramech.scenario.build import ground_of, scenario_heightfield, terrain_info
from terramech.scenario.builtin import BUILTIN_SCENARIOS
from terramech.scenario.document import Scenario, ScenarioError, SoilSpec
from terramech.scenario.keys import UNCERTAIN_KEYS, key_reference
from terramech.scenario.nodes import nominal, scenario_at, scenarios_at
from terramech.scenario.parse import load_scenario, parse_scenario
from terramech.scenario.uncertainty import (
    MAX_NODES,
    Nodes,
    UncertainParameter,
    Uncertainty,
    UncertaintyError,
    parse_uncertainty,
)

__all__ = [
    "BUILTIN_SCENARIOS",
    "MAX_NODES",
    "UNCERTAIN_KEYS",
    "Nodes",
    "Scenario",
    "ScenarioError",
    "SoilSpec",
    "UncertainParameter",
    "Uncertainty",
    "UncertaintyError",
    "ground_of",
    "key_reference",
    "load_scenario",
    "nominal",
    "parse_scenario",
    "parse_uncertainty",
    "scenario_at",
    "scenario_heightfield",
    "scenarios_at",
    "terrain_info",
]
