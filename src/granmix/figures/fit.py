"""Figures of a fit, drawn from its dataset (``FitResult.to_dataset()``, ``fit.nc``) only.

:func:`plot_fit` draws the data with error bars against the best-fit model at the data points
(one colour per measured profile: an experiment at one time) and the normalised residuals
against height; with posterior samples (``--method mcmc``) also a corner plot
(``<name>_corner.<suffix>``, the ``corner`` package of the ``mcmc`` extra). A posterior whose
chain did not converge (``mcmc_converged = 0``) says so in the title of both figures.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..io.atomic import atomic_path  # noqa: E402

__all__ = ["fit_figure", "plot_fit", "corner_path"]


def _label(exp: str, t: float) -> str:
    when = "steady" if np.isinf(t) else f"t = {t:.4g} s"
    return f"{exp}: {when}" if exp else when


def fit_figure(ds: xr.Dataset) -> Figure:
    """Profiles (data and model) and residuals of a fit dataset."""
    fig, (ax, res) = plt.subplots(1, 2, figsize=(10, 4.8), sharey=True, width_ratios=[2, 1])
    t, z = ds["t_data"].values, ds["z_data"].values
    exp = ds["experiment"].values.astype(str)
    y, m, s = ds["phi_s_data"].values, ds["phi_s_model"].values, ds["sigma_data"].values
    keys = list(dict.fromkeys(zip(exp.tolist(), t.tolist(), strict=True)))
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, max(len(keys), 1)))
    for (e, tk), colour in zip(keys, colours, strict=True):
        rows = np.flatnonzero((exp == e) & (t == tk))
        rows = rows[np.argsort(z[rows])]
        ax.errorbar(y[rows], z[rows], xerr=s[rows], fmt="o", ms=3, color=colour, alpha=0.6, lw=0.8)
        ax.plot(m[rows], z[rows], "-", color=colour, lw=1.6, label=_label(e, tk))
        res.plot((y[rows] - m[rows]) / s[rows], z[rows], "o", ms=3, color=colour)
    ax.set_xlabel(r"$\phi_s$ (points: data $\pm\sigma$; lines: best fit)")
    ax.set_ylabel("z [m]")
    ax.legend(fontsize=8, loc="best")
    res.axvline(0.0, color="k", lw=0.8)
    for v in (-2.0, 2.0):
        res.axvline(v, color="k", lw=0.5, ls=":")
    res.set_xlabel(r"residual / $\sigma$")
    text = [
        f"{p} = {e:.4g}" + ("" if ok else " (not identifiable)")
        for p, e, ok in zip(
            ds["parameter"].values, ds["estimate"].values, ds["identifiable"].values, strict=True
        )
    ]
    unconverged = int(ds.attrs.get("mcmc_converged", 1)) == 0
    fig.suptitle(
        f"{ds.attrs['method']}"
        + (" (chain NOT CONVERGED: numbers not reliable)" if unconverged else "")
        + ": "
        + ", ".join(text)
        + f"; chi2/dof = {ds.attrs['chi2_per_dof']:.3g}",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def corner_path(path: str | os.PathLike) -> Path:
    """Where :func:`plot_fit` writes the corner plot next to ``path``."""
    p = Path(path)
    return p.with_name(f"{p.stem}_corner{p.suffix}")


def _save(fig: Figure, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix[1:].lower(), dpi=150)
    plt.close(fig)


def plot_fit(ds: xr.Dataset, path: str | os.PathLike) -> list[Path]:
    """Write the fit figure to ``path`` (PNG/PDF), and the corner plot of the posterior when the
    dataset holds one; returns the paths written."""
    path = Path(path)
    _save(fit_figure(ds), path)
    written = [path]
    if "posterior" in ds:
        import corner

        names = [str(n) for n in ds["fitted"].values]
        fig = corner.corner(ds["posterior"].values, labels=names, quantiles=[0.025, 0.5, 0.975])
        if int(ds.attrs.get("mcmc_converged", 1)) == 0:
            fig.suptitle("chain NOT CONVERGED: these samples are not the posterior", fontsize=9)
        out = corner_path(path)
        _save(fig, out)
        written.append(out)
    return written
