"""Writing a results file's :class:`~terramech.study.datasets.Contents` with netCDF4.

The file xarray would write for :meth:`Contents.to_dataset` (NETCDF4 format,
float variables with a NaN ``_FillValue``, strings variable-length), read
back by xarray as that dataset, without importing xarray (about 0.7 s, and
dask.distributed with it when dask is installed: most of a short
``terramech run``'s start-up). The filters are :func:`filters`', the one
encoding policy of every results file (studies go through xarray with the
same policy).
"""

from __future__ import annotations

import os

import numpy as np

from terramech.study.datasets import Contents

__all__ = ["filters", "write_netcdf"]


def filters(dtype: np.dtype, ndim: int, compressed: bool = False) -> dict:
    """The HDF5 filters of one variable: a Fletcher-32 checksum, zlib if compressed.

    With a checksum, netCDF refuses to read a variable whose bytes changed on
    disk (a bit flip, a partial copy) instead of returning wrong numbers.
    Strings are variable-length and scalars unchunked: they take no filter
    (an empty dict).

    Args:
        dtype: the variable's dtype.
        ndim: its number of dimensions.
        compressed: whether it is also compressed (zlib level 1, shuffled).
    """
    if np.dtype(dtype).kind not in "biufc" or ndim == 0:
        return {}
    entry: dict = {"fletcher32": True}
    if compressed:
        entry.update(zlib=True, complevel=1, shuffle=True)
    return entry


def write_netcdf(path: str | os.PathLike, contents: Contents) -> None:
    """Write ``contents`` to ``path`` (NETCDF4), every numeric variable checksummed.

    Args:
        path: the file (overwritten; callers write to a temporary name and
            move it, :func:`terramech.files.atomic_path`).
        contents: what to write.

    Raises:
        ImportError: netCDF4 is missing (the ``results`` extra installs it).
    """
    import netCDF4

    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        for name, coord in contents.coords.items():
            nc.createDimension(name, len(coord.data))
        for name, var in {**contents.variables, **contents.coords}.items():
            data = np.asarray(var.data)
            if data.dtype.kind == "U":
                out = nc.createVariable(name, str, var.dims)
                out[:] = data.astype(object)
            else:
                fill = np.nan if data.dtype.kind == "f" else None
                out = nc.createVariable(
                    name, data.dtype, var.dims, fill_value=fill,
                    **filters(data.dtype, data.ndim),
                )  # fmt: skip
                out[...] = data
            out.setncatts(var.attrs)
        nc.setncatts(contents.attrs)
