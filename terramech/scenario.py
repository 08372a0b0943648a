r"""Scenarios: a deterministic car run described in TOML.

Every key is optional (the defaults are MODEL.md's), values are SI, and an
unknown key is refused with a did-you-mean suggestion. Tables:

- ``[vehicle]``: the fields of :class:`terramech.vehicle.Vehicle`.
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
  (heightfield grid spacing [m]).
- ``[run]``: ``speed`` [m/s], ``duration`` [s], ``timestep`` [s],
  ``start_x`` [m], ``integrator`` (``"euler"``, the default, or ``"rk4"``
  for single runs: see :class:`terramech.car.Run`).

- ``[uncertainty]``: uncertain inputs and the method (collocation or Monte
  Carlo); see :mod:`terramech.uncertainty`. Every node is built as a
  scenario while parsing, so a node outside a parameter's valid range
  (moisture outside [0, 30] %, a stiffness <= 0, ...) is refused before
  anything runs, naming the entry. :func:`scenarios_at` gives the nodes'
  deterministic scenarios.

>>> s = parse_scenario('[vehicle]\ncargo_mass = 2000\n[run]\nspeed = 20')
>>> s.vehicle.cargo_mass, s.run.speed, type(s.terrain).__name__
(2000.0, 20.0, 'Sinusoidal')
"""

from __future__ import annotations

import copy
import difflib
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pc import Normal as Normal_
from terramech._validation import check_range
from terramech.car import INTEGRATORS, Run
from terramech.soil import SOIL_NAMES, Soil
from terramech.terrain import (
    DEFAULT_RESOLUTION,
    Bump,
    Bumps,
    Flat,
    Sinusoidal,
    Stochastic,
)
from terramech.tire import Tire
from terramech.uncertainty import Uncertainty, UncertaintyError, parse_uncertainty
from terramech.vehicle import Vehicle

__all__ = [
    "BUILTIN_SCENARIOS",
    "MAX_TIMESTEP",
    "Scenario",
    "ScenarioError",
    "SoilSpec",
    "load_scenario",
    "nominal",
    "parse_scenario",
    "scenario_at",
    "scenarios_at",
]

#: Largest time step accepted [s].
MAX_TIMESTEP = 0.01

#: Longest run accepted [s].
MAX_DURATION = 3600.0


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the key path."""


@dataclass(frozen=True)
class SoilSpec:
    """The ``[soil]`` table.

    Attributes:
        name: ``"michigan-sandy-loam"``, a literature soil, ``"custom"`` or
            ``"rigid"`` (hard ground: no sinkage, no soil forces).
        moisture: moisture content [%] of Michigan sandy loam, in [0, 30].
        custom: for ``"custom"``, the :class:`Soil` fields in SI units.
    """

    name: str = "michigan-sandy-loam"
    moisture: float = 15.0
    custom: dict[str, float] = field(default_factory=dict)

    @property
    def is_rigid(self) -> bool:
        """Hard ground: the tire spring alone, no soil."""
        return self.name == "rigid"

    def soil(self, moisture: float | np.ndarray | None = None) -> Soil | None:
        """The soil (None for rigid ground); ``moisture`` overrides the table's."""
        if self.is_rigid:
            return None
        if self.name == "custom":
            return Soil(name="custom", **self.custom)
        if self.name == "michigan-sandy-loam":
            return Soil.michigan_sandy_loam(
                self.moisture if moisture is None else moisture
            )
        return Soil.named(self.name)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A deterministic car run.

    Attributes:
        name: a label (the file stem or the built-in name).
        vehicle: the car.
        tire: the tires (all four alike).
        soil: the soil table.
        terrain: the terrain (a :mod:`terramech.terrain` dataclass).
        resolution: heightfield grid spacing [m].
        run: speed, duration, time step, start (:class:`terramech.car.Run`).
        text: the TOML source.
        uncertainty: the ``[uncertainty]`` table, or None for a
            deterministic run. The other fields are the nominal case.
    """

    name: str
    vehicle: Vehicle
    tire: Tire
    soil: SoilSpec
    terrain: object
    resolution: float
    run: Run
    text: str = ""
    uncertainty: Uncertainty | None = None


# --------------------------------------------------------------------------
# Parsing.

_VEHICLE_KEYS = (
    "sprung_mass", "cargo_mass", "pitch_inertia", "roll_inertia", "unsprung_mass",
    "cg_to_front_axle", "cg_to_rear_axle", "track_width", "tire_stiffness",
    "spring_stiffness", "spring_cubic", "damping", "damper", "mr_yield_force",
    "mr_velocity",
)  # fmt: skip
_TIRE_KEYS = ("radius", "width", "ground_pressure", "slip", "rebound_ratio")
_CUSTOM_SOIL = ("kc", "kphi", "n", "cohesion", "friction_angle_deg", "shear_modulus")
_SOIL_KEYS = ("name", "moisture", *_CUSTOM_SOIL)
_TERRAIN_KINDS = ("flat", "sinusoidal", "bump", "stochastic")
_TERRAIN_KEYS = (
    "kind", "level", "amplitude", "wavelength_x", "wavelength_y", "bumps", "mean",
    "std", "correlation_x", "correlation_y", "kl_terms", "field", "seed", "resolution",
)  # fmt: skip
_BUMP_KEYS = ("x", "y", "height", "length", "width")
_RUN_KEYS = ("speed", "duration", "timestep", "start_x", "integrator")
_TABLES = {
    "vehicle": _VEHICLE_KEYS,
    "tire": _TIRE_KEYS,
    "soil": _SOIL_KEYS,
    "terrain": _TERRAIN_KEYS,
    "run": _RUN_KEYS,
    "uncertainty": (),
}


def _suggest(key: str, allowed) -> str:
    close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
    return f" Did you mean {close[0]!r}?" if close else ""


def _check_keys(where: str, table: dict, allowed) -> None:
    for key in table:
        if key not in allowed:
            path = f"{where}.{key}" if where else key
            raise ScenarioError(
                f"unknown key {path!r}.{_suggest(key, allowed)} "
                f"Allowed in [{where}]: {', '.join(allowed)}."
                if where
                else f"unknown table [{key}].{_suggest(key, allowed)} "
                f"Allowed tables: {', '.join(allowed)}."
            )


def _number(path: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(
            f"{path} must be a number; got {value!r}. Write it in SI units."
        )
    return float(value)


def _string(path: str, value, allowed) -> str:
    if not isinstance(value, str) or value not in allowed:
        hint = _suggest(value, allowed) if isinstance(value, str) else ""
        raise ScenarioError(
            f"{path} must be one of {', '.join(map(repr, allowed))}; "
            f"got {value!r}.{hint}"
        )
    return value


def _with_path(table: str, error: ValueError) -> ScenarioError:
    """Prefix the library's input name with its table (``slip`` -> ``tire.slip``)."""
    text = str(error)
    name, sep, rest = text.partition(" must ")
    if sep and "." not in name and " " not in name:
        text = f"{table}.{name}{sep}{rest}"
    elif sep and name.split(".")[0] in ("bump", "terrain") and table == "terrain":
        text = (
            f"terrain.{name.split('.', 1)[1]}{sep}{rest}"
            if name.startswith("terrain.")
            else text
        )
    return ScenarioError(text)


def _vehicle(table: dict) -> Vehicle:
    _check_keys("vehicle", table, _VEHICLE_KEYS)
    values = {}
    for key, value in table.items():
        if key == "damper":
            values[key] = _string("vehicle.damper", value, ("linear", "mr"))
        else:
            values[key] = _number(f"vehicle.{key}", value)
    try:
        return Vehicle(**values)
    except ValueError as error:
        raise _with_path("vehicle", error) from None


def _tire(table: dict) -> Tire:
    _check_keys("tire", table, _TIRE_KEYS)
    values = {k: _number(f"tire.{k}", v) for k, v in table.items()}
    try:
        return Tire(**values)
    except ValueError as error:
        raise _with_path("tire", error) from None


def _soil(table: dict) -> SoilSpec:
    _check_keys("soil", table, _SOIL_KEYS)
    names = (*SOIL_NAMES, "custom", "rigid")
    name = _string("soil.name", table.get("name", "michigan-sandy-loam"), names)
    if "moisture" in table and name != "michigan-sandy-loam":
        raise ScenarioError(
            f"soil.moisture applies only to soil.name = 'michigan-sandy-loam'; got "
            f"soil.name = {name!r}. Drop soil.moisture or change the soil."
        )
    moisture = _number("soil.moisture", table.get("moisture", 15.0))
    try:
        check_range(
            "soil.moisture", moisture, 0.0, 30.0, unit="%",
            fix="The Michigan sandy loam fit (eqs. 9-13) holds for 0 to 30 percent.",
        )  # fmt: skip
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    given = [k for k in _CUSTOM_SOIL if k in table]
    if name != "custom" and given:
        raise ScenarioError(
            f"soil.{given[0]} applies only to soil.name = 'custom'; got soil.name = "
            f"{name!r}. Set soil.name = 'custom' or drop soil.{given[0]}."
        )
    custom: dict[str, float] = {}
    if name == "custom":
        missing = [k for k in _CUSTOM_SOIL if k not in table]
        if missing:
            raise ScenarioError(
                f"soil.name = 'custom' needs soil.{', soil.'.join(missing)}. "
                "Give every Bekker and shear parameter in SI units."
            )
        for key in _CUSTOM_SOIL:
            value = _number(f"soil.{key}", table[key])
            if key == "friction_angle_deg":
                custom["friction_angle"] = math.radians(value)
            else:
                custom[key] = value
        try:
            Soil(name="custom", **custom)
        except ValueError as error:
            text = str(error).replace(
                "soil.friction_angle ", "soil.friction_angle_deg "
            )
            raise ScenarioError(text) from None
    return SoilSpec(name=name, moisture=moisture, custom=custom)


def _deterministic_terrain(kind: str, table: dict, path: str):
    def num(key):
        return _number(f"{path}.{key}", table[key])

    allowed = {
        "flat": ("level",),
        "sinusoidal": ("amplitude", "wavelength_x", "wavelength_y"),
        "bump": ("bumps",),
    }[kind]
    used = [
        k
        for k in ("level", "amplitude", "wavelength_x", "wavelength_y", "bumps")
        if k in table
    ]
    for key in used:
        if key not in allowed:
            raise ScenarioError(
                f"{path}.{key} does not apply to a {kind!r} terrain; it takes "
                f"{', '.join(allowed)}. Drop it or change terrain.kind."
            )
    if kind == "flat":
        return Flat(**{k: num(k) for k in used})
    if kind == "sinusoidal":
        return Sinusoidal(**{k: num(k) for k in used})
    if "bumps" not in table:
        return Bumps()
    bumps = table["bumps"]
    if not isinstance(bumps, list) or not all(isinstance(b, dict) for b in bumps):
        raise ScenarioError(
            f"{path}.bumps must be a list of tables ([[terrain.bumps]]); got {bumps!r}."
        )
    out = []
    for i, bump in enumerate(bumps):
        where = f"{path}.bumps[{i}]"
        for key in bump:
            if key not in _BUMP_KEYS:
                raise ScenarioError(
                    f"unknown key '{where}.{key}'.{_suggest(key, _BUMP_KEYS)} "
                    f"Allowed: {', '.join(_BUMP_KEYS)}."
                )
        try:
            out.append(Bump(**{k: _number(f"{where}.{k}", v) for k, v in bump.items()}))
        except ValueError as error:
            raise ScenarioError(str(error).replace("bump.", f"{where}.", 1)) from None
    return Bumps(bumps=tuple(out))


def _terrain(table: dict) -> tuple[object, float]:
    _check_keys("terrain", table, _TERRAIN_KEYS)
    kind = _string("terrain.kind", table.get("kind", "sinusoidal"), _TERRAIN_KINDS)
    resolution = _number(
        "terrain.resolution", table.get("resolution", DEFAULT_RESOLUTION)
    )
    try:
        check_range(
            "terrain.resolution", resolution, 0.0, 0.2, low_open=True, unit="m",
            fix="Give the heightfield grid spacing in metres (default 0.05).",
        )  # fmt: skip
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    stochastic_keys = ("mean", "std", "correlation_x", "correlation_y", "kl_terms")
    stochastic_keys += ("field", "seed")
    if kind != "stochastic":
        for key in stochastic_keys:
            if key in table:
                raise ScenarioError(
                    f"terrain.{key} applies only to terrain.kind = 'stochastic'; got "
                    f"terrain.kind = {kind!r}. Drop it or change the kind."
                )
        rest = {k: v for k, v in table.items() if k not in ("kind", "resolution")}
        return _deterministic_terrain(kind, rest, "terrain"), resolution

    mean_kind = _string(
        "terrain.mean", table.get("mean", "flat"), ("flat", "sinusoidal", "bump")
    )
    rest = {
        k: v
        for k, v in table.items()
        if k not in ("kind", "resolution", *stochastic_keys)
    }
    mean = _deterministic_terrain(mean_kind, rest, "terrain")
    n_terms = table.get("kl_terms", 4)
    if isinstance(n_terms, bool) or not isinstance(n_terms, int) or n_terms < 1:
        raise ScenarioError(
            f"terrain.kl_terms must be an integer >= 1; got {n_terms!r}. "
            "The default is 4 Karhunen-Loeve terms."
        )
    if "field" in table and "seed" in table:
        raise ScenarioError(
            "terrain.field and terrain.seed exclude each other; got both. Give the "
            "KL coordinates (field) or a seed to draw them, not both."
        )
    if "field" in table:
        xi = table["field"]
        if not isinstance(xi, list) or len(xi) != n_terms:
            raise ScenarioError(
                f"terrain.field must be a list of kl_terms = {n_terms} numbers; got "
                f"{xi!r}. Give one standard-normal coordinate per KL term."
            )
        xi = tuple(_number(f"terrain.field[{i}]", v) for i, v in enumerate(xi))
    elif "seed" in table:
        seed = table["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ScenarioError(f"terrain.seed must be an integer >= 0; got {seed!r}.")
        xi = tuple(np.random.default_rng(seed).standard_normal(n_terms).tolist())
    else:
        xi = (0.0,) * n_terms
    values = {
        "sigma": _number("terrain.std", table.get("std", 0.03)),
        "correlation_x": _number(
            "terrain.correlation_x", table.get("correlation_x", 2.0)
        ),
        "correlation_y": _number(
            "terrain.correlation_y", table.get("correlation_y", 1.0)
        ),
    }
    try:
        terrain = Stochastic(mean=mean, n_terms=n_terms, xi=xi, **values)
    except ValueError as error:
        raise ScenarioError(
            str(error).replace("terrain.sigma", "terrain.std")
        ) from None
    return terrain, resolution


def _run(table: dict) -> Run:
    _check_keys("run", table, _RUN_KEYS)
    values = {
        k: _string("run.integrator", v, INTEGRATORS)
        if k == "integrator"
        else _number(f"run.{k}", v)
        for k, v in table.items()
    }
    try:
        run = Run(**values)
        check_range(
            "run.duration", run.duration, 0.0, MAX_DURATION, low_open=True, unit="s",
            fix="Split longer studies into several runs.",
        )  # fmt: skip
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    return run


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
        raise ScenarioError(f"the scenario is not valid TOML: {error}.") from None
    _check_keys("", doc, tuple(_TABLES))
    for table, value in doc.items():
        if not isinstance(value, dict):
            raise ScenarioError(f"{table} must be a table ([{table}]); got {value!r}.")
    scenario = _build(doc, name, text)
    if "uncertainty" not in doc:
        return scenario
    stochastic = isinstance(scenario.terrain, Stochastic)
    try:
        spec = parse_uncertainty(
            doc["uncertainty"], scenario.terrain.n_terms if stochastic else None
        )
    except UncertaintyError as error:
        raise ScenarioError(str(error)) from None
    _check_every(scenario.run, spec)
    scenario = replace(scenario, uncertainty=spec)
    _check_nodes(scenario, doc, spec)
    return scenario


def _build(doc: dict, name: str, text: str) -> Scenario:
    """The deterministic scenario of a parsed document ([uncertainty] ignored)."""
    terrain, resolution = _terrain(doc.get("terrain", {}))
    return Scenario(
        name=name,
        vehicle=_vehicle(doc.get("vehicle", {})),
        tire=_tire(doc.get("tire", {})),
        soil=_soil(doc.get("soil", {})),
        terrain=terrain,
        resolution=resolution,
        run=_run(doc.get("run", {})),
        text=text,
    )


def _check_every(run: Run, spec: Uncertainty) -> None:
    if run.integrator != "euler":
        raise ScenarioError(
            f"run.integrator = {run.integrator!r} cannot be used with [uncertainty]: "
            "a study steps its nodes in lock step with mujoco.batch, which runs "
            "the coupling between MuJoCo's half steps (semi-implicit Euler). "
            "Remove run.integrator (or set it to 'euler') for studies."
        )
    every = spec.output_interval / run.timestep
    if abs(every - round(every)) > 1e-6 * every or round(every) < 1:
        raise ScenarioError(
            f"uncertainty.output_interval must be a whole number of time steps "
            f"(run.timestep = {run.timestep:g} s); got {spec.output_interval:g} s."
        )


# --------------------------------------------------------------------------
# Nodes as scenarios.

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
                f"{path} names bump {index}, but the scenario lists {have} "
                "[[terrain.bumps]]. Write the bumps out to make one uncertain."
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
    return _build(node, name, text)


def scenario_at(scenario: Scenario, values: Mapping[str, object]) -> Scenario:
    r"""The deterministic scenario with some key paths set, e.g. at a node.

    Args:
        scenario: a scenario parsed from TOML (its ``text`` is rebuilt).
        values: key path -> value (``terrain.field``: the KL coordinates).

    Returns:
        The scenario without ``[uncertainty]``, validated like any other.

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


def _which(spec: Uncertainty, message: str) -> str:
    """The entries a node's error is about (by the key path the message names)."""
    named = [p for p in spec.parameters if p.name in message]
    if not named and "terrain.xi" in message:
        named = [p for p in spec.parameters if p.name == "terrain.field"]
    chosen = named or list(spec.parameters)
    return ", ".join(p.entry for p in chosen)


def _check_nodes(scenario: Scenario, doc: dict, spec: Uncertainty) -> None:
    """Build every node (and a uniform's ends) as a scenario; refuse a bad one."""
    for p in spec.parameters:
        if isinstance(p.distribution, Normal_):
            continue
        for end, value in (("low", p.distribution.low), ("high", p.distribution.high)):
            v = (value,) * p.size if p.name == "terrain.field" else value
            try:
                _apply(doc, {p.name: v}, scenario.name, "")
            except ScenarioError as error:
                raise ScenarioError(
                    f"{p.entry}: its {end} end {value:g} leaves the valid range: "
                    f"{error} Keep the distribution inside the parameter's range."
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
            raise ScenarioError(
                f"{_which(spec, str(error))}: node {i} of {nodes.n_nodes} ({shown}) "
                f"leaves the valid range: {error} {fix}"
            ) from None


def _fmt(value) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:.4g}" for v in value) + "]"
    return f"{value:.6g}"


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
                f"unknown built-in scenario {name!r}."
                f"{_suggest(name, BUILTIN_SCENARIOS)} "
                f"Built-ins: {', '.join(BUILTIN_SCENARIOS)} (terramech scenarios)."
            )
        return parse_scenario(BUILTIN_SCENARIOS[name][1], name=name)
    path = Path(source)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) else str(error)
        raise ScenarioError(
            f"cannot read scenario file {str(path)!r}: {reason}. "
            "Give a TOML file or builtin:NAME (terramech scenarios lists them)."
        ) from None
    return parse_scenario(text, name=path.stem)


def _set_c(cargo: float, speed: float) -> tuple[str, str]:
    weight = "heavy" if cargo else "light"
    text = (
        "# Li & Sandu Set C: deterministic car, sinusoidal terrain (MODEL.md 9).\n"
        f"[vehicle]\ncargo_mass = {cargo:g}\n\n"
        '[terrain]\nkind = "sinusoidal"\n\n'
        f"[run]\nspeed = {speed:g}\nduration = 5.0\n"
    )
    return (
        f"Set C, {weight} cargo ({cargo:g} kg), {speed:g} m/s, sinusoidal terrain",
        text,
    )


_BUMP_MR = """# Two cos^2 bumps, magneto-rheological damper (MODEL.md 2, 7).
[vehicle]
damper = "mr"

[terrain]
kind = "bump"

[run]
speed = 10.0
duration = 3.0
"""

_FLAT_REST = """# Flat ground: nothing excites the car, which stays at rest.
[terrain]
kind = "flat"

[run]
speed = 10.0
duration = 2.0
"""

_STOCHASTIC = """# A stochastic terrain realisation (MODEL.md 7).
[vehicle]
cargo_mass = 2000

[terrain]
kind = "stochastic"
mean = "sinusoidal"
std = 0.03
kl_terms = 4
seed = 1

[run]
speed = 10.0
duration = 5.0
"""


def _set_c_study(cargo: float, speed: float, what: str) -> tuple[str, str]:
    """Set C with one uncertain soil or tire input (MODEL.md sections 3, 4, 9)."""
    weight = "heavy" if cargo else "light"
    entry = {
        "moisture": ('"soil.moisture"', 0.0, 30.0, "moisture uniform on [0, 30] %"),
        "pagp": (
            '"tire.ground_pressure"',
            150e3,
            250e3,
            "p_agp uniform on [150, 250] kPa",
        ),
    }[what]
    name, low, high, label = entry
    text = (
        f"# Li & Sandu Set C, {label}: collocation (MODEL.md 9).\n"
        f"[vehicle]\ncargo_mass = {cargo:g}\n\n"
        '[terrain]\nkind = "sinusoidal"\n\n'
        f"[run]\nspeed = {speed:g}\nduration = 5.0\n\n"
        '[uncertainty]\nmethod = "collocation"\norder = 4\nrule = "tensor"\n\n'
        f"[[uncertainty.parameter]]\nname = {name}\n"
        f'distribution = "uniform"\nlow = {low:g}\nhigh = {high:g}\n'
    )
    return (
        f"Set C study, {weight} cargo, {speed:g} m/s: {label}, collocation order 4",
        text,
    )


#: Built-in scenarios: name -> (one-line description, TOML text).
BUILTIN_SCENARIOS: dict[str, tuple[str, str]] = {
    "set-c-light-10": _set_c(0, 10),
    "set-c-light-20": _set_c(0, 20),
    "set-c-heavy-10": _set_c(2000, 10),
    "set-c-heavy-20": _set_c(2000, 20),
    "bump-mr": ("two 0.1 m bumps (left at 10 m, right at 20 m), MR damper", _BUMP_MR),
    "flat-rest": ("flat ground: the car stays at rest", _FLAT_REST),
    "stochastic-terrain": (
        "sinusoidal mean plus a random field (4 KL terms, seed 1), heavy cargo",
        _STOCHASTIC,
    ),
    "set-c-heavy-20-moisture": _set_c_study(2000, 20, "moisture"),
    "set-c-light-10-pagp": _set_c_study(0, 10, "pagp"),
}
