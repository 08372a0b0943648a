"""Results of a car run: ``results.nc``, ``summary.json`` and plots.

``results.nc`` is NetCDF (xarray with the netCDF4 engine) with dimensions
``time`` and ``wheel`` (labels FL, FR, RL, RR), ``units`` attributes on every
variable, the wheel mode as integers with CF ``flag_values`` and
``flag_meanings``, and the scenario's TOML text as the ``scenario_toml``
attribute. Every file is written atomically: after a crash a result is
either whole or absent.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from terramech._io import atomic_path, write_text
from terramech.car import CarResult
from terramech.scenario import Scenario
from terramech.vehicle import WHEELS as _WHEEL_NAMES
from terramech.wheel import Mode

__all__ = ["WHEEL_LABELS", "summary", "to_dataset", "write_results"]

#: Wheel labels of the ``wheel`` dimension, in the order of every (..., 4) array.
WHEEL_LABELS = tuple(name.upper() for name in _WHEEL_NAMES)

# name in the dataset -> (field of CarResult.wheel, units, long name)
_WHEEL_VARIABLES = {
    "wheel_load": ("load", "N", "tire load W on the unsprung mass"),
    "normal_load": ("normal_load", "N", "normal load N from the contact integrals"),
    "sinkage": ("sinkage", "m", "sinkage z0"),
    "deflection": ("deflection", "m", "tire deflection delta"),
    "critical_pressure": ("critical_pressure", "Pa", "critical pressure p_cr"),
    "tractive_force": ("tractive_force", "N", "tractive force F"),
    "drawbar_pull": ("drawbar_pull", "N", "drawbar pull Fd"),
    "torque": ("torque", "N m", "tractive torque T"),
    "resistance": ("resistance", "N", "compaction resistance Rc"),
}


def to_dataset(result: CarResult, scenario: Scenario, *, wall_time_s: float = 0.0):
    """The run as a labelled ``xarray.Dataset``.

    Args:
        result: the time series of a run.
        scenario: the scenario it ran.
        wall_time_s: wall-clock time of the run [s].

    Returns:
        The dataset (dimensions time (T,) and wheel (4,)).
    """
    import xarray as xr

    tw = ("time", "wheel")
    t = ("time",)
    data = {
        "heave": (t, result.heave, "m", "sprung-mass heave z2 (centre of mass)"),
        "pitch": (t, result.pitch, "rad", "sprung-mass pitch, positive nose down"),
        "roll": (t, result.roll, "rad", "sprung-mass roll, positive left side up"),
        "travel": (t, result.travel, "m", "x of the centre of mass, x0 + v t"),
        "bounce": (tw, result.bounce, "m", "unsprung-mass (wheel-centre) height Z"),
        "compression": (tw, result.compression, "m", "suspension compression"),
        "terrain_height": (
            tw,
            result.terrain_height,
            "m",
            "terrain height under wheel",
        ),
    }
    for name, (field, units, long_name) in _WHEEL_VARIABLES.items():
        data[name] = (tw, getattr(result.wheel, field), units, long_name)
    variables = {
        name: xr.Variable(dims, np.asarray(values), {"units": units, "long_name": long})
        for name, (dims, values, units, long) in data.items()
    }
    variables["mode"] = xr.Variable(
        tw,
        np.asarray(result.wheel.mode, dtype=np.int8),
        {
            "long_name": "wheel model in use",
            "flag_values": np.array([m.value for m in Mode], dtype=np.int8),
            "flag_meanings": " ".join(m.name.lower() for m in Mode),
            "units": "1",
        },
    )
    variables["converged"] = xr.Variable(
        tw,
        np.asarray(result.wheel.converged, dtype=np.int8),
        {"long_name": "root finds converged (1) or not (0)", "units": "1"},
    )
    ds = xr.Dataset(
        variables,
        coords={
            "time": ("time", result.time, {"units": "s", "long_name": "time"}),
            "wheel": ("wheel", list(WHEEL_LABELS), {"long_name": "wheel"}),
        },
        attrs={
            "title": f"terramech run: {scenario.name}",
            "Conventions": "CF-1.8",
            "scenario_name": scenario.name,
            "scenario_toml": scenario.text,
            "complete": int(result.complete),
            "message": result.message,
            "wall_time_s": float(wall_time_s),
            "source": "terramech (MuJoCo 7-DOF car on Bekker/Janosi-Hanamoto soil)",
        },
    )
    return ds


def summary(
    result: CarResult,
    scenario: Scenario,
    *,
    wall_time_s: float,
    terrain: dict | None = None,
) -> dict:
    """The run in a few numbers (``summary.json``).

    Keys: ``scenario``, ``complete``, ``message``, ``wall_time_s``, ``steps``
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
    load = np.asarray(result.wheel.load)
    sinkage = np.asarray(result.wheel.sinkage)
    return {
        "scenario": scenario.name,
        "complete": bool(result.complete),
        "message": result.message,
        "wall_time_s": float(wall_time_s),
        "steps": int(max(mode.shape[0] - 1, 0)),
        "duration_s": float(result.time[-1]) if result.time.size else 0.0,
        "mode_fraction": fractions,
        "peak_wheel_load_N": _per_wheel(load),
        "peak_sinkage_m": _per_wheel(sinkage),
        "terrain": terrain or {},
    }


def _per_wheel(values: np.ndarray) -> dict[str, float]:
    return {
        w: float(np.max(values[:, i], initial=0.0)) for i, w in enumerate(WHEEL_LABELS)
    }


def write_results(
    out: str | os.PathLike,
    result: CarResult,
    scenario: Scenario,
    *,
    wall_time_s: float,
    terrain: dict | None = None,
) -> dict[str, Path]:
    """Write ``results.nc``, ``summary.json`` and the plots into ``out``.

    Each file is written to a temporary name and moved into place.

    Returns:
        The paths written, by kind.
    """
    from terramech.plots import plot_chassis, plot_wheel

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = to_dataset(result, scenario, wall_time_s=wall_time_s)
    paths = {
        "results": out / "results.nc",
        "summary": out / "summary.json",
        "chassis": out / "chassis.png",
        "wheel": out / "wheel_fl.png",
    }
    with atomic_path(paths["results"]) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")
    write_text(
        paths["summary"],
        json.dumps(
            summary(result, scenario, wall_time_s=wall_time_s, terrain=terrain),
            indent=2,
        )
        + "\n",
    )
    plot_chassis(ds, paths["chassis"])
    plot_wheel(ds, paths["wheel"], wheel="FL")
    return paths
