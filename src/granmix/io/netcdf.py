"""NetCDF files: atomic writing and reading of granmix datasets.

This module only reads and writes files. The datasets themselves are built below it: a run's by
:func:`granmix.runs.dataset.run_to_dataset` (the file contract of a run, re-exported here with
:data:`SCALAR_VARIABLES` for existing callers), with the units and long names of
:data:`granmix.variables.VARIABLES`.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import xarray as xr

from .._signals import deferred_termination
from ..params import ParameterError
from ..runs.dataset import run_to_dataset
from ..variables import SCALAR_VARIABLES
from .atomic import atomic_path, check_file_path

__all__ = ["SCALAR_VARIABLES", "run_to_dataset", "write_netcdf", "open_dataset", "variable_names"]


def _local_io():
    """Plain local file I/O even while a dask.distributed client is active: otherwise xarray
    takes a *distributed* lock (a round trip to the scheduler) for every file it writes."""
    try:
        import dask
    except ImportError:  # pragma: no cover
        return contextlib.nullcontext()
    return dask.config.set(scheduler="synchronous")


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write ``ds`` to NetCDF-4 atomically (:func:`granmix.io.atomic.atomic_path`).

    A reader never sees half a file, and an interrupted write leaves no file at ``path``. A
    failed write (a full disk, a folder made read-only) raises OSError naming the file; the
    netCDF library reports those as a RuntimeError ("NetCDF: HDF error"), which is converted.
    Missing folders are created.

    Parameters
    ----------
    ds : xarray.Dataset
        The dataset (a run's, a study's, a sweep's): for a run, ``run.to_dataset()``.
    path : str or os.PathLike
        The file to write.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    granmix.ParameterError
        ``ds`` is not an :class:`xarray.Dataset`, or ``path`` cannot name a file (empty, a NUL
        byte, a final separator, an existing folder: :func:`~granmix.io.atomic.check_file_path`).
    NotADirectoryError
        A folder of ``path`` is a regular file ("cannot write 'afile/x.nc': 'afile' is not a
        folder").
    OSError
        The file could not be written.
    """
    if not isinstance(ds, xr.Dataset):
        hint = "; for a run use run.to_dataset()" if hasattr(ds, "to_dataset") else ""
        raise ParameterError(f"ds must be an xarray.Dataset, got {type(ds).__name__}{hint}")
    target = check_file_path(path, "path", "run.nc")
    encoding = {
        name: {"zlib": True, "complevel": 4}
        for name, var in ds.data_vars.items()
        if var.ndim >= 1 and var.dtype.kind == "f"
    }
    try:
        with atomic_path(target) as tmp, _local_io():
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {str(target)!r}: {exc.strerror or exc}") from exc
    except RuntimeError as exc:  # netCDF4's HDF5 errors
        raise OSError(f"cannot write {str(target)!r}: {exc}") from exc
    return target


def open_dataset(path: str | os.PathLike) -> xr.Dataset:
    """Read a granmix NetCDF file (loaded into memory, file closed).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    xarray.Dataset
        Its contents, with units and long names as written.
    """
    with deferred_termination(), _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


def variable_names(path: str | os.PathLike) -> set[str]:
    """The names of the variables (and coordinates) in a NetCDF file, without reading data."""
    with _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
        return {str(name) for name in ds.variables}  # NetCDF names are strings
