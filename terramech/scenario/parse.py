r"""Scenarios from TOML: a deterministic car run, and optionally a study of it.

Every key is optional (the defaults are docs/model.md's), values are SI, and
an unknown key is refused with a did-you-mean suggestion. Tables:

- ``[vehicle]``: the fields of :class:`terramech.vehicle.params.Vehicle`.
- ``[tire]``: ``radius``, ``width``, ``ground_pressure`` (p_agp, Pa),
  ``slip``, ``rebound_ratio``.
- ``[soil]``: ``name`` (``"michigan-sandy-loam"``, a literature soil of
  :data:`terramech.SOIL_NAMES`, ``"custom"`` with ``kc``, ``kphi``, ``n``,
  ``cohesion``, ``friction_angle_deg``, ``shear_modulus``, or ``"rigid"``:
  hard ground, the tire spring alone), ``moisture`` [%].
- ``[terrain]``: ``kind`` (``"flat"``, ``"sinusoidal"``, ``"bump"``,
  ``"stochastic"``), ``amplitude``, ``wavelength_x``, ``wavelength_y``,
  ``bumps`` (a list of tables with ``x``, ``y``, ``height``, ``length``,
  ``width``), ``level`` (flat), and for a stochastic terrain ``mean`` (the
  kind of its mean, which takes the keys above), ``std``,
  ``correlation_x``, ``correlation_y``, ``kl_terms`` and ``field`` (the KL
  coordinates xi, default zeros) or ``seed`` (draw them); ``resolution``
  (heightfield grid spacing [m]). ``kl_terms`` is at most
  :data:`terramech.vehicle.terrain.MAX_KL_TERMS` and at most the terms the
  run's grid resolves, which is checked here, before anything runs.
- ``[run]``: ``speed`` [m/s], ``duration`` [s], ``timestep`` [s],
  ``start_x`` [m], ``integrator`` (``"euler"``, the default, or ``"rk4"``:
  see :class:`terramech.vehicle.run.Run`; a study runs RK4 with numba, on a
  soil without ruts, its nodes stepping in C).
- ``[uncertainty]``: uncertain inputs and the method (collocation or Monte
  Carlo); see :mod:`terramech.scenario.uncertainty`. Every node is built as
  a scenario while parsing (:func:`terramech.scenario.nodes.check_nodes`).

:func:`terramech.scenario.keys.key_reference` (``terramech scenarios
--keys``) lists every key with its units, default, range and whether it may
be uncertain.

>>> s = parse_scenario('[vehicle]\ncargo_mass = 2000\n[run]\nspeed = 20')
>>> s.vehicle.cargo_mass, s.run.speed, type(s.terrain).__name__
(2000.0, 20.0, 'Sinusoidal')
"""

from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path

from terramech.errors import InputError, suggest
from terramech.scenario.builtin import BUILTIN_SCENARIOS
from terramech.scenario.document import Scenario, ScenarioError
from terramech.scenario.nodes import check_nodes
from terramech.scenario.tables import build
from terramech.scenario.uncertainty import (
    Uncertainty,
    UncertaintyError,
    parse_uncertainty,
)
from terramech.vehicle.run import Run, run_grid
from terramech.vehicle.terrain import Stochastic, karhunen_loeve
from terramech.wheel import lookup

__all__ = ["load_scenario", "parse_scenario"]


def parse_scenario(text: str, name: str = "scenario") -> Scenario:
    """Build a scenario from TOML text.

    Args:
        text: the TOML document.
        name: a label for results and plots.

    Returns:
        The scenario.

    Raises:
        ScenarioError: for invalid TOML, an unknown table or key (with a
            did-you-mean suggestion), a value of the wrong type, or a value
            outside its range; the message names the key path.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(None, f"the scenario is not valid TOML: {error}.") from None
    scenario = build(doc, name, text)
    _check_kl_grid(scenario)
    if "uncertainty" not in doc:
        return scenario
    stochastic = isinstance(scenario.terrain, Stochastic)
    try:
        spec = parse_uncertainty(
            doc["uncertainty"], scenario.terrain.n_terms if stochastic else None
        )
    except UncertaintyError as error:
        raise error.as_type(ScenarioError) from None
    _check_integrator(scenario)
    _check_every(scenario.run, spec)
    scenario = replace(scenario, uncertainty=spec)
    check_nodes(scenario, doc, spec)
    return scenario


#: The names the terrain's grid check raises under, and their scenario keys.
_GRID_KEYS = {"terrain.n_terms": "terrain.kl_terms", "resolution": "terrain.resolution"}


def _check_kl_grid(scenario: Scenario) -> None:
    """A random field's terms must be resolved by the grid the run samples it on.

    The grid is known from the vehicle, the run and the resolution without
    sampling anything; the modes computed here are cached for the run.
    """
    terrain = scenario.terrain
    if not isinstance(terrain, Stochastic):
        return
    try:
        x, y = run_grid(
            scenario.vehicle,
            scenario.run,
            radius=float(scenario.tire.radius),
            resolution=scenario.resolution,
        )
        karhunen_loeve(terrain, (x[0], x[-1]), (y[0], y[-1]))
    except InputError as error:
        key = _GRID_KEYS.get(error.parameter or "")
        if key is None:
            raise
        raise error.as_type(ScenarioError, key) from None


def _check_integrator(scenario: Scenario) -> None:
    """RK4 in a study: its nodes step in C, with the coupling at every stage."""
    if scenario.run.integrator == "euler":
        return
    why = None
    # What terramech.vehicle.callback_run.AVAILABLE says, without loading
    # MuJoCo here: the compiled callback is there where the compiled lookup is.
    if lookup.IMPLEMENTATION != "numba":
        why = (
            "needs numba (the 'fast' extra: pip install 'terramech[fast]'; and "
            "not TERRAMECH_NUMBA=0)"
        )
    elif scenario.soil.is_rigid:
        why = "needs a soil: hard ground ('rigid') has no wheel table"
    elif scenario.soil.ruts:
        why = "cannot keep soil.ruts (their memory is kept in Python)"
    if why is not None:
        raise ScenarioError(
            "run.integrator",
            f"= {scenario.run.integrator!r} in a study {why}: a study's nodes "
            "step RK4 in lock step only with the coupling compiled into MuJoCo's "
            "step (its control callback at every stage). Set run.integrator = "
            "'euler', or run single scenarios with RK4.",
        )


def _check_every(run: Run, spec: Uncertainty) -> None:
    every = spec.output_interval / run.timestep
    if abs(every - round(every)) > 1e-6 * every or round(every) < 1:
        raise ScenarioError(
            "uncertainty.output_interval",
            f"must be a whole number of time steps (run.timestep = "
            f"{run.timestep:g} s); got {spec.output_interval:g} s.",
        )


def load_scenario(source: str | Path) -> Scenario:
    """A scenario from a TOML file or ``builtin:NAME``.

    Raises:
        ScenarioError: for an unknown built-in, a missing or unreadable file,
            or an invalid scenario.
    """
    source = str(source)
    if source.startswith("builtin:"):
        name = source.removeprefix("builtin:")
        if name not in BUILTIN_SCENARIOS:
            raise ScenarioError(
                "scenario",
                f"unknown built-in scenario {name!r}."
                f"{suggest(name, BUILTIN_SCENARIOS)} "
                f"Built-ins: {', '.join(BUILTIN_SCENARIOS)} (terramech scenarios).",
                label="",
            )
        return parse_scenario(BUILTIN_SCENARIOS[name][1], name=name)
    path = Path(source)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) else str(error)
        raise ScenarioError(
            "scenario",
            f"cannot read scenario file {str(path)!r}: {reason}. Give a TOML file or "
            "builtin:NAME (terramech scenarios lists them).",
            label="",
        ) from None
    return parse_scenario(text, name=path.stem)
