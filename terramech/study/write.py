"""Writing results: ``results.nc`` and ``summary.json``, atomically.

Every file is written to a temporary name and moved into place, so after a
crash a result is either whole or absent. Every numeric variable of a
``results.nc`` carries a Fletcher-32 checksum: a file damaged later (a bit
flip, a truncated copy) fails to load instead of giving wrong numbers. The
figures of a run or a study are :mod:`terramech.viz`'s (``terramech run``
writes both).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from terramech.files import atomic_path, write_text
from terramech.scenario.document import Scenario
from terramech.study.datasets import (
    Contents,
    run_contents,
    study_summary,
    summary,
    to_study_dataset,
)
from terramech.study.netcdf import filters, write_netcdf
from terramech.study.runner import StudyResult
from terramech.vehicle.outputs import OUTPUTS
from terramech.vehicle.result import CarResult

__all__ = ["write_results", "write_study"]


def write_results(
    out: str | os.PathLike,
    result: CarResult,
    scenario: Scenario,
    *,
    wall_time_s: float,
    terrain: dict | None = None,
    contents: Contents | None = None,
) -> dict[str, Path]:
    """Write a run's ``results.nc`` and ``summary.json`` into ``out``.

    Args:
        out: the output folder (made if missing).
        result: the run.
        scenario: its scenario.
        wall_time_s: the simulation's wall-clock time [s].
        terrain: the terrain as driven (``terrain_info``), or None.
        contents: the run's :func:`~terramech.study.datasets.run_contents`,
            where the caller has them already (the plots read them too), or
            None to build them.

    Returns:
        The paths written, by kind (``results``, ``summary``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"results": out / "results.nc", "summary": out / "summary.json"}
    if contents is None:
        contents = run_contents(result, scenario, wall_time_s=wall_time_s)
    with atomic_path(paths["results"]) as tmp:  # netCDF4 itself: no xarray
        write_netcdf(tmp, contents)
    text = summary(result, scenario, wall_time_s=wall_time_s, terrain=terrain)
    write_text(paths["summary"], json.dumps(text, indent=2) + "\n")
    return paths


def _encoding(ds, compressed: set[str]) -> dict[str, dict]:
    """The xarray encoding of a dataset: :func:`~terramech.study.netcdf.filters`."""
    encoding: dict[str, dict] = {}
    for name, var in {**ds.coords, **ds.data_vars}.items():
        entry = filters(var.dtype, var.ndim, name in compressed)
        if entry:
            encoding[str(name)] = entry
    return encoding


def write_study(out: str | os.PathLike, result: StudyResult) -> dict[str, Path]:
    """Write a study's ``results.nc`` and ``summary.json`` into ``out``.

    The raw per-node variables are compressed (zlib, level 1); every
    numeric variable carries a Fletcher-32 checksum.

    Returns:
        The paths written, by kind (``results``, ``summary``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = to_study_dataset(result)
    paths = {"results": out / "results.nc", "summary": out / "summary.json"}
    raw = {"node", "mode", "converged", *OUTPUTS}
    compressed = {n for n in ds.data_vars if n in raw and "node" in ds[n].dims}
    with atomic_path(paths["results"]) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=_encoding(ds, compressed))
    write_text(paths["summary"], json.dumps(study_summary(result), indent=2) + "\n")
    return paths
