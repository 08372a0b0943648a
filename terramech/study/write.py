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
    study_summary,
    summary,
    to_dataset,
    to_study_dataset,
)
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
    dataset=None,
) -> dict[str, Path]:
    """Write a run's ``results.nc`` and ``summary.json`` into ``out``.

    Args:
        out: the output folder (made if missing).
        result: the run.
        scenario: its scenario.
        wall_time_s: the simulation's wall-clock time [s].
        terrain: the terrain as driven (``terrain_info``), or None.
        dataset: the run's :func:`~terramech.study.datasets.to_dataset`,
            where the caller has it already (the plots read it too), or
            None to build it.

    Returns:
        The paths written, by kind (``results``, ``summary``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"results": out / "results.nc", "summary": out / "summary.json"}
    ds = dataset
    if ds is None:
        ds = to_dataset(result, scenario, wall_time_s=wall_time_s)
    with atomic_path(paths["results"]) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=_encoding(ds, set()))
    text = summary(result, scenario, wall_time_s=wall_time_s, terrain=terrain)
    write_text(paths["summary"], json.dumps(text, indent=2) + "\n")
    return paths


def _encoding(ds, compressed: set[str]) -> dict[str, dict]:
    """Fletcher-32 checksums on every numeric variable; zlib on ``compressed``.

    With a checksum, netCDF refuses to read a variable whose bytes changed
    on disk (a bit flip, a partial copy) instead of returning wrong numbers.
    Strings (the messages) are variable-length and take no filter.
    """
    encoding: dict[str, dict] = {}
    for name, var in {**ds.coords, **ds.data_vars}.items():
        if var.dtype.kind not in "biufc" or var.ndim == 0:
            continue  # HDF5 filters need chunked, non-scalar, fixed-size data
        entry: dict = {"fletcher32": True}
        if name in compressed:
            entry.update(zlib=True, complevel=1, shuffle=True)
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
