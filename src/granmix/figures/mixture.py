"""Figures of an N-species run file (drawn from the dataset only, no physics here): the final
profile as stacked species fractions with dbar(z)/dbar_K, a space–time image of dbar, and S(t)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..params import ParameterError  # noqa: E402
from .run import (  # noqa: E402
    _check_figure_path,
    _check_run_dataset,
    _is_mixture_dataset,
    _save_figure,
    _series_style,
    _set_time_axis,
    _solver_note,
    _time_axis,
)

__all__ = ["mixture_figure", "plot_mixture"]

#: Time axis labels of an N-species run (its reference diffusivity and segregation rate are those
#: of the mixture, not of a pair).
_LABELS = {"t_hat": r"$\hat t$", "t_diff": r"$t\,D/h^2$"}


def _check(ds: object) -> xr.Dataset:
    ds = _check_run_dataset(ds)
    if not _is_mixture_dataset(ds):
        raise ParameterError(
            "ds is a two-species run dataset, not an N-species one (no species dimension): draw "
            "it with granmix.plot_run"
        )
    return ds


def mixture_figure(ds: xr.Dataset) -> Figure:
    """The figure of an N-species run dataset, in three panels.

    (a) The final phi_i stacked bottom to top against z/h, with dbar/dbar_K; (b) dbar(t, z)/dbar_K
    against time (logarithmic from the first output time when it spans more than a decade) and
    z/h; (c) S(t) and each species' S_i(t). A run without segregation (identical diameters:
    ``t_hat = 0`` throughout) is drawn against the diffusive time, as the axis label says; a run
    kept after a solver failure (``throw=False``) up to where it stopped, as the title says.

    Parameters
    ----------
    ds : xarray.Dataset
        An N-species run's dataset (:meth:`MixtureRun.to_dataset
        <granmix.runs.mixture.MixtureRun.to_dataset>` or its run file).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (close it when done).

    Raises
    ------
    granmix.ParameterError
        ``ds`` is not an N-species run dataset.
    """
    _check(ds)
    z = ds["z_hat"].values
    phi = ds["phi"].values
    d = ds["diameter"].values
    k = ds["fraction"].values
    dbar_k = float(k @ d)
    time = _time_axis(ds, _LABELS)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), constrained_layout=True)
    ax = axes[0]
    left = np.zeros_like(z)
    colours = plt.get_cmap("viridis")(np.linspace(0.05, 0.95, d.size))
    for i in np.argsort(d, kind="stable"):
        ax.fill_betweenx(
            z, left, left + phi[-1, i], color=colours[i], label=f"{i}: {d[i] * 1e6:.3g} um"
        )
        left = left + phi[-1, i]
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel(r"stacked $\phi_i$ (final)")
    ax.set_ylabel(r"$z/h$")
    twin = ax.twiny()
    twin.plot(ds["dbar"].values[-1] / dbar_k, z, "k--", lw=1.2)
    twin.set_xlabel(r"$\bar d/\bar d_K$ (dashed)")
    ax.legend(loc="lower right", fontsize=7, title="species: diameter")
    ax = axes[1]
    mesh = ax.pcolormesh(
        time.edges,
        np.linspace(0.0, 1.0, z.size + 1),
        (ds["dbar"].values[time.keep] / dbar_k).T,
        shading="flat",
        cmap="cividis",
        rasterized=True,
    )
    _set_time_axis(ax, time)
    ax.set_ylabel(r"$z/h$")
    fig.colorbar(mesh, ax=ax, label=r"$\bar d/\bar d_K$")
    ax = axes[2]
    style = _series_style(time)
    ax.plot(time.values, ds["S"].values[time.keep], "k", lw=2, label="S", **style)
    for i in range(d.size):
        s_i = ds["S_species"].values[time.keep, i]
        ax.plot(time.values, s_i, color=colours[i], lw=1, label=f"S_{i}", **style)
    _set_time_axis(ax, time)
    ax.set_ylabel("degree of segregation")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=7)
    title = (
        f"{d.size} species, closure {ds.attrs.get('closure', '?')}, ic {ds.attrs.get('ic', '?')}"
    )
    note = _solver_note(ds)
    fig.suptitle(title if note is None else f"{title}\n{note}")
    return fig


def plot_mixture(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Draw :func:`mixture_figure` of the run dataset ``ds`` to ``path`` (atomically).

    Parameters
    ----------
    ds : xarray.Dataset
        An N-species run's dataset.
    path : str or os.PathLike
        The figure file; its suffix picks the format (``.png``, ``.pdf``, ...: those of
        :func:`granmix.io.paths.plot_suffixes`). Missing folders are created.

    Raises
    ------
    granmix.ParameterError
        ``ds`` is not an N-species run dataset, or ``path`` cannot name a figure file (an
        unknown suffix, empty, a final separator, an existing folder).
    NotADirectoryError
        A folder of ``path`` is a regular file ("... is not a folder").
    OSError
        The file could not be written.
    """
    _check(ds)
    target, fmt = _check_figure_path(path)
    _save_figure(mixture_figure(ds), target, fmt)
