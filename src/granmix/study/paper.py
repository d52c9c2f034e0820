"""The paper's study: its 62 runs as a sweep, assembled into one labelled dataset.

The paper runs Table 1 with nz = 250 from a stable start for R_d = 1.1, 1.2, ..., 5.0 (40 runs) and
from an unstable start for R_d = 1.1, ..., 3.2 (22 runs). :func:`paper_cases` lists them;
:func:`convergence_cases` adds the same runs on a grid twice as fine, which the report uses to
extrapolate tau_m (Richardson) and to show where nz = 250 is under-resolved. :func:`assemble_study`
turns the finished runs into ``study.nc`` (dimensions ``ic`` x ``size_ratio``, NaN where the paper
has no run).

Beyond the paper's runs, :func:`lithostatic_cases` simulates the stable start under lithostatic
pressure (p = rho_* Phi g h (1 - z_hat), ``pressure=lithostatic``) for every R_d, on
``LITHOSTATIC_NZ_FACTOR`` x nz cells (the faces near the p = 0 top are upwind-blended, and the
blended band is kappa_max dz/(2 beta) thick: at R_d = 5 it is 43 % of the layer on 250 cells, 11 %
on 1000), so that Fig. 4C and the report can set the simulated lithostatic delta_m beside the
paper's estimate eq. (delta_m_Pe_eff).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xarray as xr

from .. import theory
from .._version import __version__
from ..diagnostics import hermite_eval
from ..params import Parameters
from ..solvers import Solver
from ..study.cases import Case
from ..variables import SCALAR_VARIABLES, Dims, variable

__all__ = [
    "PAPER_SIZE_RATIOS",
    "paper_cases",
    "convergence_cases",
    "lithostatic_cases",
    "LITHOSTATIC_NZ_FACTOR",
    "assemble_study",
    "study_key",
]

#: R_d of the paper's runs for each start.
PAPER_SIZE_RATIOS: dict[str, np.ndarray] = {
    "stable": np.round(np.arange(11, 51) / 10.0, 1),
    "unstable": np.round(np.arange(11, 33) / 10.0, 1),
}
ICS = ("stable", "unstable")
ALL_RD = PAPER_SIZE_RATIOS["stable"]


def paper_cases(
    nz: int = 250, solver: Solver | None = None, base: Parameters | None = None
) -> list[Case]:
    """The paper's 62 runs (Table 1, nz = 250 by default), to steady state."""
    base = base or Parameters()
    solver = solver or Solver()
    return [
        Case(base.replace(size_ratio=float(r)), ic, nz, solver)
        for ic in ICS
        for r in PAPER_SIZE_RATIOS[ic]
    ]


def convergence_cases(
    nz: int = 250, solver: Solver | None = None, base: Parameters | None = None
) -> list[Case]:
    """The same 62 runs on 2 nz cells (for the grid-convergence appendix)."""
    return paper_cases(2 * nz, solver, base)


#: the lithostatic runs use this many times the study's nz
LITHOSTATIC_NZ_FACTOR = 4


def lithostatic_cases(
    nz: int = 250, solver: Solver | None = None, base: Parameters | None = None
) -> list[Case]:
    """The stable-start runs under lithostatic pressure, one per R_d, on 4 nz cells."""
    base = (base or Parameters()).replace(pressure="lithostatic")
    solver = solver or Solver()
    return [
        Case(base.replace(size_ratio=float(r)), "stable", LITHOSTATIC_NZ_FACTOR * nz, solver)
        for r in PAPER_SIZE_RATIOS["stable"]
    ]


def study_key(ds: xr.Dataset) -> tuple[str, float, int]:
    """(ic, R_d rounded to 1e-9, nz) of a run dataset."""
    return ds.attrs["ic"], round(float(ds.attrs["size_ratio"]), 9), int(ds.attrs["nz"])


def assemble_study(
    runs: Mapping[tuple[str, float, int], xr.Dataset],
    nz: int = 250,
    n_time: int = 400,
    params: Parameters | None = None,
    lithostatic: Mapping[float, xr.Dataset] | None = None,
) -> xr.Dataset:
    """Build ``study.nc`` from the finished run datasets (keyed by :func:`study_key`).

    Runs on 2 nz cells, when present, fill the ``*_fine`` variables of the convergence appendix;
    ``lithostatic`` (R_d -> run of :func:`lithostatic_cases`) fills ``delta_m_lithostatic``,
    ``delta_m_lithostatic_exact``, ``S_inf_lithostatic`` and ``S_inf_lithostatic_exact``.
    """
    params = params or Parameters()
    shape = (len(ICS), ALL_RD.size)
    scal = {name: np.full(shape, np.nan) for name in SCALAR_VARIABLES}
    extra = {
        name: np.full(shape, np.nan)
        for name in (
            "t_steady",
            "z1",
            "z2",
            "z1_exact",
            "z2_exact",
            "n_steps",
            "wall_time",
            "tau_m_hat_fine",
            "tau_m_diff_fine",
            "S_inf_fine",
            "delta_m_fine",
        )
    }
    lith = np.full(shape, np.nan)
    t_hat_max = 0.0
    for (_, _, n), ds in runs.items():
        if n == nz:
            t_hat_max = max(t_hat_max, float(ds["t_hat"][-1]))
    t_hat = np.concatenate([[0.0], np.geomspace(1e-3, max(t_hat_max, 1e-2), n_time - 1)])
    S = np.full(shape + (t_hat.size,), np.nan)
    z_hat = (np.arange(nz) + 0.5) / nz
    phi_final = np.full(shape + (nz,), np.nan)
    phi_exact = np.full((ALL_RD.size, nz), np.nan)
    rd2: dict[str, xr.Dataset] = {}
    for (ic, r, n), ds in runs.items():
        i = ICS.index(ic)
        matches = np.flatnonzero(np.isclose(ALL_RD, r))
        if matches.size != 1:
            continue
        j = int(matches[0])
        if n == 2 * nz:
            extra["tau_m_hat_fine"][i, j] = float(ds["tau_m_hat"])
            extra["tau_m_diff_fine"][i, j] = float(ds["tau_m_diff"])
            extra["S_inf_fine"][i, j] = float(ds["S_inf"])
            extra["delta_m_fine"][i, j] = float(ds["delta_m"])
            continue
        if n != nz:
            continue
        for name in SCALAR_VARIABLES:
            scal[name][i, j] = float(ds[name])
        extra["t_steady"][i, j] = float(ds["t"][-1])
        extra["z1"][i, j] = ds["delta_m"].attrs["z1"]
        extra["z2"][i, j] = ds["delta_m"].attrs["z2"]
        extra["z1_exact"][i, j] = ds["delta_m_exact"].attrs["z1"]
        extra["z2_exact"][i, j] = ds["delta_m_exact"].attrs["z2"]
        extra["n_steps"][i, j] = ds.attrs["n_steps"]
        extra["wall_time"][i, j] = ds.attrs["wall_time_s"]
        lith[i, j] = theory.delta_m_lithostatic(
            Parameters.from_mapping({k: ds.attrs[k] for k in Parameters.field_names()})
        )
        per_s = ds.attrs["t_hat_per_s"]
        dd = ds["d2S_dt2_step"].values / per_s**2 if "d2S_dt2_step" in ds else None
        S[i, j] = hermite_eval(
            ds["t_step"].values * per_s,
            ds["S_step"].values,
            ds["dS_dt_step"].values / per_s,
            t_hat,
            dd,
        )
        phi_final[i, j] = ds["phi_s"].values[-1]
        phi_exact[j] = ds["phi_s_exact"].values
        if abs(r - 2.0) < 1e-9:
            rd2[ic] = ds
    case: Dims = {"over": ("ic", "size_ratio"), "time": "t_hat", "height": "z_hat"}
    data = {name: variable(name, scal[name], **case) for name in SCALAR_VARIABLES}
    data["delta_m_lithostatic_estimate"] = variable("delta_m_lithostatic_estimate", lith, **case)
    for name, values in extra.items():
        data[name] = variable(name, values, **case)
    held = "on a common t_hat grid, held at S_inf after steady state"
    data["S"] = variable("S", S, **case, comment=held)
    data["M"] = variable("M", 1.0 - S, **case, comment=held)
    data["phi_s_final"] = variable("phi_s_final", phi_final, **case)
    data["phi_s_exact"] = variable(
        "phi_s_exact", phi_exact, over=("size_ratio",), height="z_hat"
    )
    curv = np.full(shape + (nz,), np.nan)
    dz = 1.0 / nz
    curv[..., 1:-1] = (phi_final[..., :-2] - 2 * phi_final[..., 1:-1] + phi_final[..., 2:]) / dz**2
    data["d2phi_dz2_final"] = variable("d2phi_dz2_final", curv, **case)
    coords = {
        "ic": variable("ic", list(ICS), over=("ic",), dtype=None),
        "size_ratio": variable("size_ratio", ALL_RD, over=("size_ratio",)),
        "t_hat": variable("t_hat", t_hat, time="t_hat"),
        "z_hat": variable("z_hat", z_hat, height="z_hat"),
    }
    if len(rd2) == 2:
        # the runs' own sample times (dense in the early transient), both fields on all of them
        t2 = np.unique(np.concatenate([d["t_hat"].values for d in rd2.values()]))
        fields = []
        for ic in ICS:
            d = rd2[ic]
            th, ph = d["t_hat"].values, d["phi_s"].values
            fields.append(np.array([np.interp(t2, th, ph[:, k]) for k in range(nz)]).T)
        coords["t_hat_rd2"] = variable("t_hat_rd2", t2, time="t_hat_rd2")
        data["phi_s_rd2"] = variable(
            "phi_s_rd2", np.array(fields), over=("ic",), time="t_hat_rd2", height="z_hat"
        )
    source = {
        "delta_m_lithostatic": "delta_m",
        "delta_m_lithostatic_exact": "delta_m_exact",
        "S_inf_lithostatic": "S_inf",
        "S_inf_lithostatic_exact": "S_inf_exact",
    }
    lith_nz = set()
    for name in source:
        per_rd = np.full(ALL_RD.size, np.nan)
        for r, ds in (lithostatic or {}).items():
            matches = np.flatnonzero(np.isclose(ALL_RD, r))
            if matches.size == 1:
                per_rd[matches[0]] = float(ds[source[name]])
                lith_nz.add(int(ds.attrs["nz"]))
        data[name] = variable(name, per_rd, over=("size_ratio",))
    attrs = {
        "title": "granmix: the paper's 62-run study",
        "granmix_version": __version__,
        "nz": nz,
        "Pe_c": theory.PE_CRITICAL,
        "method": ",".join(sorted({str(ds.attrs["method"]) for ds in runs.values()})),
        "lithostatic_nz": ",".join(str(n) for n in sorted(lith_nz)),
    }
    rc, rneg = theory.critical_size_ratio(params)
    attrs["R_c"], attrs["R_c_negative"] = rc, rneg
    for k, v in params.to_dict().items():
        if k != "size_ratio":
            attrs[k] = v
    return xr.Dataset(data, coords=coords, attrs=attrs)
