"""The results files' contents: ``results.nc`` as a dataset, ``summary.json`` as a dict.

Every recorded output and its attributes (units, long name, per wheel or
not) come from the catalogue (:data:`terramech.vehicle.outputs.OUTPUTS`).
``results.nc`` is CF-1.8 NetCDF (netCDF4/HDF5): dimensions
``time`` and ``wheel`` (labels FL, FR, RL, RR), and for a study ``node``;
the wheel mode as integers with CF ``flag_values`` and ``flag_meanings``;
the scenario's TOML text as the ``scenario_toml`` attribute.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

import pc
from terramech.scenario.document import Scenario
from terramech.vehicle.mobility import run_mobility
from terramech.vehicle.outputs import OUTPUTS, STATISTICS, WHEEL_LABELS
from terramech.vehicle.result import CarResult
from terramech.wheel.state import Mode, Status

if TYPE_CHECKING:
    from terramech.study.runner import StudyResult

__all__ = [
    "WHEEL_LABELS",
    "Contents",
    "Variable",
    "run_contents",
    "study_summary",
    "summary",
    "to_dataset",
    "to_study_dataset",
]

_SOURCE = "terramech (MuJoCo 7-DOF car on Bekker/Janosi-Hanamoto soil)"


def _status_flags() -> dict:
    return {
        "flag_values": np.array([s.value for s in Status], dtype=np.int8),
        "flag_meanings": " ".join(s.name.lower() for s in Status),
        "units": "1",
    }


def _flags() -> dict:
    return {
        "flag_values": np.array([m.value for m in Mode], dtype=np.int8),
        "flag_meanings": " ".join(m.name.lower() for m in Mode),
        "units": "1",
    }


def _dims(output) -> tuple[str, ...]:
    return ("time", "wheel") if output.per_wheel else ("time",)


def _attrs(output) -> dict:
    return {"units": output.units, "long_name": output.long_name}


class Variable(NamedTuple):
    """One variable of a results file: its dimensions, values and attributes."""

    dims: tuple[str, ...]
    data: np.ndarray
    attrs: dict


@dataclass(frozen=True)
class Contents:
    """A results file's contents as plain arrays (no xarray needed).

    What :func:`run_contents` builds and :func:`~terramech.study.netcdf.write_netcdf`
    writes; :meth:`to_dataset` is the same as an ``xarray.Dataset``.
    Indexing by name gives a variable's or coordinate's values, as
    ``np.asarray(dataset[name])`` does for the dataset (the plots read either).

    Attributes:
        coords: the dimension coordinates, by name (each along its own dimension).
        variables: the data variables, by name.
        attrs: the file's global attributes.
    """

    coords: dict[str, Variable]
    variables: dict[str, Variable]
    attrs: dict

    def __getitem__(self, name: str) -> np.ndarray:
        found = self.variables.get(name) or self.coords.get(name)
        if found is None:
            raise KeyError(name)
        return found.data

    def to_dataset(self):
        """The contents as a labelled ``xarray.Dataset``."""
        import xarray as xr

        return xr.Dataset(
            {n: xr.Variable(*v) for n, v in self.variables.items()},
            coords={n: tuple(v) for n, v in self.coords.items()},
            attrs=dict(self.attrs),
        )


def run_contents(
    result: CarResult, scenario: Scenario, *, wall_time_s: float = 0.0
) -> Contents:
    """A run's ``results.nc``: dimensions time (T,) and wheel (4,).

    Args:
        result: the time series of a run.
        scenario: the scenario it ran.
        wall_time_s: wall-clock time of the run [s].
    """
    car = set(CarResult.car_fields())
    variables = {}
    for name, output in OUTPUTS.items():
        holder = result if output.field in car else result.wheel
        variables[name] = Variable(
            _dims(output), np.asarray(getattr(holder, output.field)), _attrs(output)
        )
    tw = ("time", "wheel")
    wheel = result.wheel
    variables["mode"] = Variable(
        tw,
        np.asarray(wheel.mode, dtype=np.int8),
        {"long_name": "wheel model in use", **_flags()},
    )
    variables["converged"] = Variable(
        tw,
        np.asarray(wheel.converged, dtype=np.int8),
        {"long_name": "root finds converged (1) or not (0)", "units": "1"},
    )
    variables["status"] = Variable(
        tw,
        np.asarray(wheel.status, dtype=np.int8),
        {"long_name": "wheel solve status", **_status_flags()},
    )
    coords = {
        "time": Variable(
            ("time",), np.asarray(result.time), {"units": "s", "long_name": "time"}
        ),
        "wheel": Variable(("wheel",), np.array(WHEEL_LABELS), {"long_name": "wheel"}),
    }
    attrs = {
        "title": f"terramech run: {scenario.name}",
        "Conventions": "CF-1.8",
        "scenario_name": scenario.name,
        "scenario_toml": scenario.text,
        "complete": int(result.complete),
        "message": result.message,
        "wall_time_s": float(wall_time_s),
        "source": _SOURCE,
    }
    return Contents(coords, variables, attrs)


def to_dataset(result: CarResult, scenario: Scenario, *, wall_time_s: float = 0.0):
    """A run as a labelled ``xarray.Dataset`` (dimensions time (T,) and wheel (4,)).

    :func:`run_contents` as a dataset: what ``results.nc`` reads back as.

    Args:
        result: the time series of a run.
        scenario: the scenario it ran.
        wall_time_s: wall-clock time of the run [s].
    """
    return run_contents(result, scenario, wall_time_s=wall_time_s).to_dataset()


def summary(
    result: CarResult,
    scenario: Scenario,
    *,
    wall_time_s: float,
    terrain: dict | None = None,
) -> dict:
    """A run in a few numbers (``summary.json``).

    Keys: ``scenario``, ``soil_model`` (the rigid wheel's model,
    ``"bekker-wong"`` or ``"wong-reece"``), ``ruts`` (whether the rear
    wheels ran in the front wheels' ruts), ``drive`` (``run.drive``),
    ``mobility`` (:meth:`~terramech.vehicle.mobility.Mobility.record`: ``go``,
    ``mean_speed``, ``final_speed``, ``stop_time``, ``stop_x``,
    ``reason``), ``complete``, ``message``,
    ``wall_time_s``, ``steps``
    (time steps simulated), ``duration_s``, ``mode_fraction`` (per wheel, the
    share of recorded steps in each mode), per wheel the peak tire load
    and sinkage, and ``terrain`` (as given: for a random field it holds the
    share of variance its KL terms keep).
    """
    mode = np.asarray(result.wheel.mode)
    n = max(mode.shape[0], 1)
    fractions = {
        wheel: {
            m.name.lower(): float(np.count_nonzero(mode[:, i] == m) / n) for m in Mode
        }
        for i, wheel in enumerate(WHEEL_LABELS)
    }
    return {
        "scenario": scenario.name,
        "soil_model": scenario.soil.model,
        "ruts": bool(scenario.soil.ruts),
        "drive": scenario.run.drive,
        "mobility": run_mobility(result).record(),
        "complete": bool(result.complete),
        "message": result.message,
        "wall_time_s": float(wall_time_s),
        "steps": int(max(mode.shape[0] - 1, 0)),
        "duration_s": float(result.time[-1]) if result.time.size else 0.0,
        "mode_fraction": fractions,
        "peak_wheel_load_N": _per_wheel(np.asarray(result.wheel.load)),
        "peak_sinkage_m": _per_wheel(np.asarray(result.wheel.sinkage)),
        "terrain": terrain or {},
    }


def _per_wheel(values: np.ndarray) -> dict[str, float]:
    return {
        w: float(np.max(values[:, i], initial=0.0)) for i, w in enumerate(WHEEL_LABELS)
    }


def to_study_dataset(result: StudyResult):
    """A study as a labelled ``xarray.Dataset`` (dimensions node, time, wheel).

    Variables: the raw runs (``heave (node, time)``, ``sinkage (node, time,
    wheel)``, ..., ``mode``, ``converged``), the nodes (``node_value`` and
    ``node_standard`` (node, parameter), ``node_weight``, ``node_complete``,
    ``node_go`` and ``node_mean_speed``: each node's mobility,
    :func:`~terramech.study.mobility.node_mobility`),
    for every output with statistics (:data:`~terramech.vehicle.outputs.STATISTICS`)
    ``<name>_mean``, ``<name>_std``, ``<name>_deterministic`` and
    ``<name>_std_error`` (collocation) or ``<name>_mean_error`` (Monte Carlo),
    ``<name>_q05``, ``<name>_q50`` and ``<name>_q95`` (the 5, 50 and 95 %
    quantiles: of the surrogate, or of the runs),
    ``travel``, ``travel_mean`` and ``travel_deterministic``, and
    ``<mode>_probability`` (time, wheel) for each wheel mode.
    """
    import xarray as xr

    from terramech.study.mobility import node_mobility
    from terramech.study.moments import ERROR_ESTIMATES
    from terramech.study.runner import QUANTILE_NAMES, QUANTILES

    spec = result.uncertainty
    ds = xr.Dataset(
        coords={
            "node": ("node", np.arange(result.nodes.n_nodes), {"long_name": "node"}),
            "time": ("time", result.time, {"units": "s", "long_name": "time"}),
            "wheel": ("wheel", list(WHEEL_LABELS), {"long_name": "wheel"}),
            "parameter": (
                "parameter",
                list(result.nodes.labels),
                {"long_name": "uncertain input (scenario key path)"},
            ),
        }
    )
    ds["node_value"] = xr.Variable(
        ("node", "parameter"),
        result.nodes.points,
        {"long_name": "uncertain inputs at the node, in the scenario's SI units"},
    )
    ds["node_standard"] = xr.Variable(
        ("node", "parameter"),
        result.nodes.standard,
        {"long_name": "the node in pc's standard variables (U(-1, 1) or N(0, 1))"},
    )
    ds["node_weight"] = xr.Variable(
        ("node",),
        result.nodes.weights,
        {"long_name": "quadrature weight (collocation) or 1/n (Monte Carlo)"},
    )
    ds["node_complete"] = xr.Variable(
        ("node",),
        result.raw["complete"].astype(np.int8),
        {"long_name": "the node's run reached the end (1) or stopped (0)"},
    )
    mobility = node_mobility(result)
    ds["node_go"] = xr.Variable(
        ("node",),
        np.array([m.go for m in mobility], dtype=np.int8),
        {"long_name": "the node's car got through (1) or was immobilised (0)",
         "units": "1"},
    )  # fmt: skip
    ds["node_mean_speed"] = xr.Variable(
        ("node",),
        np.array([m.mean_speed for m in mobility], dtype=float),
        {"long_name": "the node's speed made good", "units": "m/s"},
    )
    for name, output in OUTPUTS.items():
        if output.statistics:
            continue  # the prescribed motion: its weighted mean, no spread
        attrs = _attrs(output)
        dims = _dims(output)
        ds[name] = xr.Variable(("node", *dims), result.raw[name], attrs)
        ds[f"{name}_mean"] = xr.Variable(
            dims, np.tensordot(result.nodes.weights, result.raw[name], 1), attrs
        )
        ds[f"{name}_deterministic"] = xr.Variable(
            dims, result.deterministic[name], attrs
        )
    error_kind = "std_error" if result.method == "collocation" else "mean_error"
    error_text = ERROR_ESTIMATES[
        spec.rule if result.method == "collocation" else "montecarlo"
    ]
    for name, output in STATISTICS.items():
        dims = _dims(output)
        mean, std, error = result.moments(name)
        attrs = _attrs(output)
        long_name = output.long_name
        ds[name] = xr.Variable(("node", *dims), result.raw[name], attrs)
        ds[f"{name}_mean"] = xr.Variable(
            dims, mean, {**attrs, "long_name": f"mean of {long_name}"}
        )
        accuracy = result.accuracy(name)
        ds[f"{name}_std"] = xr.Variable(
            dims,
            std,
            {
                **attrs,
                "long_name": f"standard deviation of {long_name}",
                "relative_accuracy": np.nan if accuracy is None else accuracy,
            },
        )
        ds[f"{name}_{error_kind}"] = xr.Variable(
            dims, error, {**attrs, "long_name": f"{error_text}: {long_name}"}
        )
        source = "of the runs" if result.method == "montecarlo" else (
            "of the surrogate"
        )  # fmt: skip
        for q, suffix, value in zip(QUANTILES, QUANTILE_NAMES, result.quantiles(name),
                                    strict=True):  # fmt: skip
            ds[f"{name}_{suffix}"] = xr.Variable(
                dims, value,
                {**attrs, "long_name": f"{q:.0%} quantile {source}: {long_name}"},
            )  # fmt: skip
        ds[f"{name}_deterministic"] = xr.Variable(
            dims,
            result.deterministic[name],
            {**attrs, "long_name": f"{long_name}, deterministic run"},
        )
    ds["mode"] = xr.Variable(
        ("node", "time", "wheel"),
        result.raw["mode"],
        {"long_name": "wheel model in use", **_flags()},
    )
    ds["mode_deterministic"] = xr.Variable(
        ("time", "wheel"),
        result.deterministic["mode"],
        {"long_name": "wheel model in use, deterministic run", **_flags()},
    )
    ds["converged"] = xr.Variable(
        ("node", "time", "wheel"),
        result.raw["converged"].astype(np.int8),
        {"long_name": "root finds converged (1) or not (0)", "units": "1"},
    )
    for mode in Mode:
        ds[f"{mode.name.lower()}_probability"] = xr.Variable(
            ("time", "wheel"),
            result.mode_probability(mode),
            {"units": "1", "long_name": f"probability of the {mode.name.lower()} mode"},
        )
    attrs = {
        "title": f"terramech study: {result.scenario.name}",
        "Conventions": "CF-1.8",
        "scenario_name": result.scenario.name,
        "scenario_toml": result.scenario.text,
        "method": spec.method,
        "nodes_total": result.nodes.n_nodes,
        "nodes_resumed": result.nodes_resumed,
        "wall_time_s": float(result.wall_time_s),
        "complete": int(result.complete),
        "source": _SOURCE,
    }
    attrs.update(_method_attrs(spec))
    ds.attrs.update(attrs)
    return ds


def _method_attrs(spec) -> dict:
    """The method's settings, as results.nc and summary.json name them."""
    if spec.method == "montecarlo":
        return {"samples": spec.samples, "seed": spec.seed, "sampling": spec.sampling}
    if spec.rule == "adaptive":
        return {"rule": spec.rule, "tolerance": spec.tolerance,
                "max_nodes": spec.max_nodes}  # fmt: skip
    return {"rule": spec.rule, "order": spec.order}


def study_summary(result: StudyResult) -> dict:
    """A study in a few numbers (``summary.json``).

    Keys: ``scenario``, ``soil_model``, ``ruts``, ``method`` (and ``rule``, ``order``
    or ``samples``, ``seed``, ``sampling``), ``parameters``, ``nodes_total``,
    ``nodes_resumed``, ``nodes_failed``, ``complete``, ``failures`` (up to 10
    node ids and messages; with failures also ``statistics``, saying how
    they are treated, and ``statistics_valid_until_s``, the last time at
    which every node has a value), ``wall_time_s``, ``compute_time_s``,
    ``accuracy`` (per output: see :meth:`StudyResult.accuracy`),
    ``accuracy_kind``, ``flexible_fraction`` (per wheel, the mean share of
    time in the flexible mode over the nodes, and in the deterministic run)
    ``drive`` and ``mobility`` (:func:`~terramech.study.mobility.mobility_summary`:
    ``go_probability`` with its accuracy, the speeds' statistics) and
    ``terrain``.
    """
    from terramech.study.mobility import mobility_summary
    from terramech.study.moments import ERROR_ESTIMATES

    spec = result.uncertainty
    failures = result.failures()
    out: dict = {
        "scenario": result.scenario.name,
        "soil_model": result.scenario.soil.model,
        "ruts": bool(result.scenario.soil.ruts),
        "method": spec.method,
    }
    out.update(_method_attrs(spec))
    out.update(
        parameters=[
            {"name": p.name, **_distribution(p.distribution), "inputs": p.size}
            for p in spec.parameters
        ],
        nodes_total=result.nodes.n_nodes,
        nodes_resumed=result.nodes_resumed,
        nodes_failed=sum(1 for i in failures if i >= 0),
        complete=result.complete,
        failures={str(i): m for i, m in list(failures.items())[:10]},
        wall_time_s=float(result.wall_time_s),
        compute_time_s=float(result.compute_time_s),
        accuracy_kind=(
            f"relative {ERROR_ESTIMATES[spec.rule]} (rms over time and wheels, "
            "over the std's)"
            if spec.method == "collocation"
            else "relative standard error of the mean, 1 / sqrt(n)"
        ),
        accuracy={name: result.accuracy(name) for name in STATISTICS},
    )
    if failures:
        n_valid = int(np.min(result.raw["n_valid"]))
        if not result.deterministic["complete"]:
            n_valid = min(n_valid, int(result.deterministic["n_valid"]))
        out["statistics"] = (
            "over all nodes; null (NaN in results.nc) from the first time a node has "
            "no value: failed nodes are not dropped, as dropping them would bias the "
            "moments towards the inputs that do not fail"
        )
        out["statistics_valid_until_s"] = (
            float(result.time[n_valid - 1]) if n_valid > 0 else None
        )
    flexible = result.mode_probability(Mode.FLEXIBLE).mean(axis=0)
    det = (result.deterministic["mode"] == Mode.FLEXIBLE).mean(axis=0)
    out["flexible_fraction"] = {
        w: {"expected": float(flexible[i]), "deterministic": float(det[i])}
        for i, w in enumerate(WHEEL_LABELS)
    }
    if result.refinement is not None:
        out["refinement"] = result.refinement.as_dict()
    out["drive"] = result.scenario.run.drive
    out["mobility"] = mobility_summary(result)
    out["terrain"] = result.terrain
    return _finite_json(out)


def _distribution(d) -> dict:
    if isinstance(d, pc.Uniform):
        return {"distribution": "uniform", "low": d.low, "high": d.high}
    return {"distribution": "normal", "mean": d.mean, "std": d.std}


def _finite_json(value):
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_json(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
