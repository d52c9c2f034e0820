"""A run as a labelled dataset: the file contract of a run.

Coordinates ``t`` [s], ``t_hat``, ``t_diff``, ``z`` [m], ``z_hat``; variables ``phi_s(t, z)``,
``S(t)``, ``M(t)``, ``production(t)``, ``dissipation(t)``, ``phi_s_exact(z)``, ``pressure(z)``
[Pa] and ``shear_rate(z)`` [s-1] (the profiles of ``Parameters.pressure`` and
``Parameters.shear``); the scalars of :data:`~granmix.variables.SCALAR_VARIABLES` (``Pe``,
``S_inf``, ``S_inf_theory``, ``S_inf_exact``, ``delta_m``, ``delta_m_theory``, ``delta_m_exact``,
``tau_m``, ``tau_m_hat``, ``tau_m_diff``, ``tau_seg``, ``tau_seg_hat``, ``tau_seg_diff``); the
solver's step record (``t_step``, ``S_step``, ``dS_dt_step``, ``d2S_dt2_step``); every
parameter, the start, the grid, the method, the solver status and counts and the granmix version
as attributes (with ``pressure``, ``shear``, ``shear_band_width``, the number of upwind-blended
faces ``upwind_faces`` and of static base cells ``static_cells``, and for ``shear=mu_i`` the shear
stress ``mu_i_tau`` [Pa], yield height ``mu_i_z_yield`` and top inertial number ``mu_i_I_top``).
A run from a user-supplied initial profile has ``ic = "user"``. Units and long names come from
:data:`granmix.variables.VARIABLES`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import xarray as xr

from .._version import __version__
from ..params import ParameterError
from ..variables import variable

if TYPE_CHECKING:
    from .single import Run

__all__ = ["run_to_dataset"]


def run_to_dataset(run: Run) -> xr.Dataset:
    """The :class:`~granmix.runs.single.Run` as a dataset with units and long names everywhere.

    Parameters
    ----------
    run : Run
        A finished run.

    Returns
    -------
    xarray.Dataset
        The file contract of ``granmix run --out`` (variables of
        :data:`granmix.variables.VARIABLES`, parameters and solver record as attributes).
    """
    from .single import Run

    if not isinstance(run, Run):
        raise ParameterError(
            f"run_to_dataset takes a granmix.Run (from simulate), got a {type(run).__name__}; "
            "every run object has its own run.to_dataset()"
        )
    z1, z2, _ = run.mixing_layer
    z1e, z2e, _ = run.mixing_layer_exact
    exact = run.exact.profile(run.z_hat) if run.exact is not None else np.full(run.grid.nz, np.nan)
    coords = {
        "t": variable("t", run.t),
        "t_hat": variable("t_hat", run.t_hat),
        "t_diff": variable("t_diff", run.t_diff),
        "z": variable("z", run.z),
        "z_hat": variable("z_hat", run.z_hat),
    }
    closure = run.model.closure
    data = {
        "phi_s": variable("phi_s", run.phi),
        "S": variable("S", run.S),
        "M": variable("M", run.M),
        "production": variable("production", run.production),
        "dissipation": variable("dissipation", run.dissipation),
        "phi_s_exact": variable("phi_s_exact", exact),
        "pressure": variable("pressure", closure.pressure(run.z_hat), model=run.params.pressure),
        "shear_rate": variable("shear_rate", closure.shear_rate(run.z_hat), model=run.params.shear),
    }
    for name in ("Pe", "S_inf", "S_inf_theory", "S_inf_exact", "delta_m_theory"):
        data[name] = variable(name, getattr(run, name))
    data["delta_m"] = variable("delta_m", run.mixing_layer[2], z1=z1, z2=z2)
    data["delta_m_exact"] = variable("delta_m_exact", run.delta_m_exact, z1=z1e, z2=z2e)
    for name in ("tau_m", "tau_m_hat", "tau_m_diff", "tau_seg", "tau_seg_hat", "tau_seg_diff"):
        data[name] = variable(name, getattr(run, name))
    tr = run.trajectory
    sec = run.model.seconds_per_t_diff
    data["t_step"] = variable("t_step", tr.t_steps * sec)
    data["S_step"] = variable("S_step", tr.S_steps)
    data["dS_dt_step"] = variable("dS_dt_step", tr.dS_steps / sec)
    if tr.d2S_steps is not None:
        data["d2S_dt2_step"] = variable("d2S_dt2_step", tr.d2S_steps / sec**2)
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
