"""A study's nodes as deterministic scenarios.

A node sets some key paths of the scenario (``soil.moisture = 12.5``,
``terrain.bumps[1].x = 20.3``, ``terrain.field`` = the KL coordinates) and
is built like any scenario, so a node outside a parameter's valid range is
refused before anything runs, naming the ``[[uncertainty.parameter]]``
entry it comes from.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import replace

import pc
from terramech.scenario.document import NodeRangeError, Scenario, ScenarioError
from terramech.scenario.tables import build
from terramech.scenario.uncertainty import Uncertainty

__all__ = ["check_nodes", "nominal", "scenario_at", "scenarios_at"]

_BUMP_PATH = re.compile(r"^terrain\.bumps\[(\d+)\]\.(\w+)$")


def _set_path(doc: dict, path: str, value) -> None:
    """Write one key path (``vehicle.damping``, ``terrain.bumps[1].x``) into doc."""
    bump = _BUMP_PATH.match(path)
    if bump:
        index, key = int(bump.group(1)), bump.group(2)
        bumps = doc.get("terrain", {}).get("bumps")
        if not isinstance(bumps, list) or index >= len(bumps):
            have = len(bumps) if isinstance(bumps, list) else 0
            raise ScenarioError(
                path,
                f"names bump {index}, but the scenario lists {have} [[terrain.bumps]]. "
                "Write the bumps out to make one uncertain.",
            )
        bumps[index][key] = value
        return
    table, key = path.split(".", 1)
    target = doc.setdefault(table, {})
    if path == "terrain.field":
        target.pop("seed", None)
        target["field"] = list(value)
    else:
        target[key] = value


def _apply(doc: dict, values: Mapping[str, object], name: str, text: str) -> Scenario:
    node = copy.deepcopy(doc)
    node.pop("uncertainty", None)
    for path, value in values.items():
        _set_path(node, path, value)
    return build(node, name, text)


def scenario_at(scenario: Scenario, values: Mapping[str, object]) -> Scenario:
    r"""The deterministic scenario with some key paths set, e.g. at a node.

    Args:
        scenario: a scenario parsed from TOML (its ``text`` is rebuilt).
        values: key path -> value (``terrain.field``: the KL coordinates).

    Returns:
        The scenario without ``[uncertainty]``, validated like any other.

    >>> from terramech.scenario import parse_scenario
    >>> s = parse_scenario('[soil]\nmoisture = 10')
    >>> scenario_at(s, {"soil.moisture": 20.0}).soil.moisture
    20.0
    """
    return scenarios_at(scenario, [values])[0]


def scenarios_at(
    scenario: Scenario, values: Sequence[Mapping[str, object]]
) -> list[Scenario]:
    """:func:`scenario_at` for many nodes (the TOML text is parsed once)."""
    doc = tomllib.loads(scenario.text)
    return [_apply(doc, v, scenario.name, scenario.text) for v in values]


def nominal(scenario: Scenario) -> Scenario:
    """The deterministic run: the scenario as written, without ``[uncertainty]``."""
    return replace(scenario, uncertainty=None)


def _which(spec: Uncertainty, error: ScenarioError) -> str:
    """The entries a node's error is about: the one setting the key it names."""
    named = [p for p in spec.parameters if p.name == error.label]
    return ", ".join(p.entry for p in named or spec.parameters)


def check_nodes(scenario: Scenario, doc: dict, spec: Uncertainty) -> None:
    """Build every node (and a uniform's ends) as a scenario; refuse a bad one.

    Args:
        scenario: the deterministic scenario of ``doc``.
        doc: the parsed document.
        spec: its ``[uncertainty]``.

    Raises:
        terramech.scenario.document.NodeRangeError: naming the entry, the node
            and the valid range.
    """
    for p in spec.parameters:
        if isinstance(p.distribution, pc.Normal):
            continue
        for end, value in (("low", p.distribution.low), ("high", p.distribution.high)):
            v = (value,) * p.size if p.name == "terrain.field" else value
            try:
                _apply(doc, {p.name: v}, scenario.name, "")
            except ScenarioError as error:
                raise NodeRangeError(
                    p.name,
                    f"{p.entry}: its {end} end {value:g} leaves the valid range: "
                    f"{error} Keep the distribution inside the parameter's range.",
                    label="",
                ) from None
    nodes = spec.nodes()
    fix = (
        "Narrow the distribution or lower uncertainty.order."
        if spec.method == "collocation"
        else "Narrow the distribution (a normal's tails reach any value)."
    )
    for i in range(nodes.n_nodes):
        values = nodes.values(i)
        try:
            _apply(doc, values, scenario.name, "")
        except ScenarioError as error:
            shown = ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items())
            raise NodeRangeError(
                error.label,
                f"{_which(spec, error)}: node {i} of {nodes.n_nodes} ({shown}) "
                f"leaves the valid range: {error} {fix}",
                label="",
            ) from None


def _fmt(value) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:.4g}" for v in value) + "]"
    return f"{value:.6g}"
