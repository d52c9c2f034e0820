"""Labelled datasets (xarray) with units, and atomic NetCDF writing.

The dataset of a run is the file contract of ``granmix run --out FILE.nc``: coordinates ``t`` [s],
``t_hat``, ``t_diff``, ``z`` [m], ``z_hat``; variables ``phi_s(t, z)``, ``S(t)``, ``M(t)``,
``production(t)``, ``dissipation(t)``, ``phi_s_exact(z)``, ``pressure(z)`` [Pa] and
``shear_rate(z)`` [s-1] (the profiles of ``Parameters.pressure`` and ``Parameters.shear``);
scalars ``Pe``, ``S_inf``, ``S_inf_theory``, ``S_inf_exact``, ``delta_m``, ``delta_m_theory``,
``delta_m_exact``, ``tau_m``, ``tau_m_hat``, ``tau_m_diff``; every
parameter, the start, the grid, the method, the solver status and counts and the granmix version
as attributes (with ``pressure``, ``shear``, ``shear_band_width``, the number of upwind-blended
faces ``upwind_faces`` and of static base cells ``static_cells``, and for ``shear=mu_i`` the shear
stress ``mu_i_tau`` [Pa], yield height ``mu_i_z_yield`` and top inertial number ``mu_i_I_top``).
A run from a user-supplied initial profile has ``ic = "user"``.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from .._version import __version__

if TYPE_CHECKING:
    from ..runs.single import Run

__all__ = ["SCALAR_VARIABLES", "run_to_dataset", "write_netcdf", "open_dataset"]

#: The scalar results of a run, in file-contract order (also the columns of ``summary.csv``).
SCALAR_VARIABLES = (
    "Pe",
    "S_inf",
    "S_inf_theory",
    "S_inf_exact",
    "delta_m",
    "delta_m_theory",
    "delta_m_exact",
    "tau_m",
    "tau_m_hat",
    "tau_m_diff",
)


def _var(dims, data, units: str, long_name: str, **attrs) -> xr.Variable:
    return xr.Variable(
        dims, np.asarray(data, dtype=float), {"units": units, "long_name": long_name, **attrs}
    )


def run_to_dataset(run: Run) -> xr.Dataset:
    """The :class:`~granmix.runs.single.Run` as a dataset with units and long names everywhere."""
    z1, z2, _ = run.mixing_layer
    z1e, z2e, _ = run.mixing_layer_exact
    exact = run.exact.profile(run.z_hat) if run.exact is not None else np.full(run.grid.nz, np.nan)
    coords = {
        "t": _var("t", run.t, "s", "time"),
        "t_hat": _var("t", run.t_hat, "1", "segregation time t f_sl(K)/h"),
        "t_diff": _var("t", run.t_diff, "1", "diffusive time t D_sl(K)/h^2"),
        "z": _var("z", run.z, "m", "height above the base (cell centres)"),
        "z_hat": _var("z", run.z_hat, "1", "nondimensional height z/h"),
    }
    data = {
        "phi_s": _var(("t", "z"), run.phi, "1", "small-grain concentration (cell average)"),
        "S": _var("t", run.S, "1", "degree of segregation Var(phi_s)/(K(1-K))"),
        "M": _var("t", run.M, "1", "degree of mixing 1 - S"),
        "production": _var(
            "t", run.production, "s-1", "production of S by segregation (eq. evolution-eq-seg-2)"
        ),
        "dissipation": _var(
            "t",
            run.dissipation,
            "s-1",
            "destruction of S by diffusive remixing (eq. evolution-eq-seg-2), <= 0",
        ),
        "phi_s_exact": _var("z", exact, "1", "exact steady phi_s of the closure at cell centres"),
        "pressure": _var(
            "z",
            run.model.closure.pressure(run.z_hat),
            "Pa",
            f"pressure p(z) ({run.params.pressure})",
        ),
        "shear_rate": _var(
            "z",
            run.model.closure.shear_rate(run.z_hat),
            "s-1",
            f"shear rate gdot(z) ({run.params.shear}); int gdot dz = u0",
        ),
        "Pe": _var((), run.Pe, "1", "Peclet number h f_sl/D_sl at phi_s = K (eq. Peclet)"),
        "S_inf": _var((), run.S_inf, "1", "steady degree of segregation of the run"),
        "S_inf_theory": _var((), run.S_inf_theory, "1", "S_inf of eq. (SPe) at Pe(K)"),
        "S_inf_exact": _var((), run.S_inf_exact, "1", "S_inf of the exact steady state"),
        "delta_m": _var(
            (),
            run.mixing_layer[2],
            "1",
            "mixing-layer thickness / h, curvature method on the final profile",
            z1=z1,
            z2=z2,
        ),
        "delta_m_theory": _var(
            (), run.delta_m_theory, "1", "mixing-layer thickness / h, 2 ln(2+sqrt3)/Pe capped at 1"
        ),
        "delta_m_exact": _var(
            (),
            run.delta_m_exact,
            "1",
            "mixing-layer thickness / h of the exact steady state",
            z1=z1e,
            z2=z2e,
        ),
        "tau_m": _var((), run.tau_m, "s", "time to maximum mixing"),
        "tau_m_hat": _var((), run.tau_m_hat, "1", "time to maximum mixing in t_hat units"),
        "tau_m_diff": _var((), run.tau_m_diff, "1", "time to maximum mixing in t_D units"),
    }
    tr = run.trajectory
    sec = run.model.seconds_per_t_diff
    data["t_step"] = _var("step", tr.t_steps * sec, "s", "time at the end of each solver step")
    data["S_step"] = _var("step", tr.S_steps, "1", "S at the end of each solver step")
    data["dS_dt_step"] = _var(
        "step",
        tr.dS_steps / sec,
        "s-1",
        "exact dS/dt at the end of each solver step (with S_step: a cubic Hermite dense output)",
    )
    if tr.d2S_steps is not None:
        data["d2S_dt2_step"] = _var(
            "step",
            tr.d2S_steps / sec**2,
            "s-2",
            "exact d2S/dt2 at the end of each solver step (quintic Hermite dense output)",
        )
    attrs = {
        "title": "granmix run",
        "granmix_version": __version__,
        "ic": run.ic,
        "nz": run.grid.nz,
        "method": run.solver.method,
        "rtol": run.solver.rtol,
        "atol": run.solver.atol,
        "steady_tol": run.solver.steady_tol,
        "solver_status": tr.status,
        "solver_message": tr.message,
        "n_steps": tr.n_steps,
        "n_rhs": tr.n_rhs,
        "n_jac": tr.n_jac,
        "n_lu": tr.n_lu,
        "wall_time_s": tr.wall_time,
        "layer_height_m": run.params.layer_height,
        "shear_rate_per_s": run.params.shear_rate,  # the mean u0/h (reference scale)
        "upwind_faces": run.model.upwind_faces,
        "static_cells": run.static_cells,
        "exact_steady_state": run.exact_reason,  # "none: why" where the exact values are NaN
        "d_small_m": run.params.d_small,
        "mass_drift": run.mass_drift,
        "t_hat_per_s": run.model.t_hat_per_t_diff / run.model.seconds_per_t_diff,
        "t_diff_per_s": 1.0 / run.model.seconds_per_t_diff,
        "time_units_note": (
            "t_hat = t f_sl(phi=K)/h (paper Figs 2-3); t_diff = t D_sl(phi=K)/h^2 = t_hat/Pe "
            "(paper Section 5)"
        ),
    }
    for name, value in run.params.to_dict().items():
        attrs[name] = value
    attrs.update(run.model.closure.shear_profile.describe())
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _local_io():
    """Plain local file I/O even while a dask.distributed client is active: otherwise xarray
    takes a *distributed* lock (a round trip to the scheduler) for every file it writes."""
    try:
        import dask
    except ImportError:  # pragma: no cover
        return contextlib.nullcontext()
    return dask.config.set(scheduler="synchronous")


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write ``ds`` to NetCDF-4 atomically: a temporary file in the same folder, then os.replace.

    A reader never sees half a file, and an interrupted write leaves no file at ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        encoding = {
            name: {"zlib": True, "complevel": 4}
            for name, var in ds.data_vars.items()
            if var.ndim >= 1 and var.dtype.kind == "f"
        }
        with _local_io():
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def open_dataset(path: str | os.PathLike) -> xr.Dataset:
    """Read a granmix NetCDF file (loaded into memory, file closed)."""
    with _local_io(), xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()
