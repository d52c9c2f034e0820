"""Figures of a user's sweep: S_inf, delta_m and tau_m against the swept parameters.

Drawn from a sweep dataset (``sweep.nc``: a ``case`` dimension with the parameters as
coordinates). The swept parameters are the numeric canonical parameters (and ``nz``) that take
more than one value; the other coordinates that vary (the start ``ic``, ``method``, a closure or
pressure name) split the cases into groups, drawn as separate lines (one swept parameter) or
separate rows of maps (two). With three or more swept parameters no figure is drawn: which two to
show is the user's choice (:func:`sweep_figure` takes them as ``axes``).
"""

from __future__ import annotations

import os
import pathlib
import textwrap
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..params import Parameters  # noqa: E402
from .files import save_png_pdf  # noqa: E402

__all__ = ["METRICS", "swept_parameters", "sweep_figure", "make_sweep_figures"]

#: the results drawn, in panel order: (variable, axis label)
METRICS = (
    ("S_inf", r"steady segregation $\mathscr{S}_\infty$"),
    ("delta_m", r"mixing layer $\hat\delta_m = \delta_m/h$"),
    ("tau_m_hat", r"time to max. mixing $\hat\tau_m$ [h/f_sl]"),
)
_NUMERIC = tuple(
    name for name in Parameters.field_names() if isinstance(getattr(Parameters(), name), float)
) + ("nz",)


def swept_parameters(ds: xr.Dataset) -> tuple[list[str], list[str]]:
    """(numeric parameters that vary, other coordinates that vary) over the sweep's cases."""
    numeric: list[str] = []
    groups: list[str] = []
    for name, coord in ds.coords.items():
        if name in ("case", "z_hat") or coord.dims != ("case",):
            continue
        if np.unique(coord.values).size < 2:
            continue
        (numeric if name in _NUMERIC else groups).append(str(name))
    return numeric, groups


def _group_labels(ds: xr.Dataset, groups: Sequence[str]) -> np.ndarray:
    if not groups:
        return np.full(ds.sizes["case"], "")
    cols = [ds[g].values.astype(str) for g in groups]
    return np.array(
        [
            ", ".join(f"{g}={v}" for g, v in zip(groups, row, strict=True))
            for row in zip(*cols, strict=True)
        ]
    )


def _log_scale(values: np.ndarray) -> bool:
    v = values[np.isfinite(values)]
    return bool(v.size and v.min() > 0 and v.max() / v.min() >= 10)


def sweep_figure(ds: xr.Dataset, axes: Sequence[str] | None = None) -> Figure | None:
    """The figure of a sweep over one or two parameters (``axes``; default: the swept ones).

    Returns ``None`` when the sweep varies no numeric parameter, or more than two and ``axes``
    does not choose.
    """
    numeric, groups = swept_parameters(ds)
    axes = list(axes) if axes is not None else numeric
    if not _metrics(ds):
        return None
    if not 1 <= len(axes) <= 2:
        return None
    # parameters swept but not drawn on an axis split the cases too
    groups = groups + [n for n in numeric if n not in axes]
    labels = _group_labels(ds, groups)
    kinds = list(dict.fromkeys(labels))
    if len(axes) == 1:
        return _lines(ds, axes[0], labels, kinds)
    return _maps(ds, axes[0], axes[1], labels, kinds)


def _metrics(ds: xr.Dataset) -> list[tuple[str, str]]:
    """The METRICS the dataset holds: each result, or its exact steady counterpart
    (``S_inf_exact`` in a steady-only sweep); tau_m only where runs were time-stepped."""
    out = []
    for var, label in METRICS:
        for name in (var, f"{var}_exact"):
            if name in ds:
                out.append((name, label + (" (exact)" if name != var else "")))
                break
    return out


def _undefined(ds: xr.Dataset, var: str, missing: np.ndarray) -> str:
    """Why ``var`` is NaN for the cases ``missing`` (a boolean mask over the cases), in words
    for the panel: runs stopped at t_end before steady state (with that time where the dataset
    holds it), failed runs, or simply no value."""
    n, total = int(missing.sum()), missing.size
    which = "no case" if n == total else f"{n} of {total} cases"
    status = ds["status"].values.astype(str)[missing] if "status" in ds else np.array([])
    if status.size and (status == "t_end").all():
        when = "each run stopped at its t_end"
        if "t_steady" in ds:  # the run's end: t_end for a run that stopped there
            ends = np.unique(ds["t_steady"].values.astype(float)[missing])
            if ends.size == 1 and np.isfinite(ends[0]):
                when = f"t_end = {ends[0]:g} s"
        reached = "reached" if n == total else "did not reach"
        head = f"{which} {reached} steady state ({when})"
        tail = "is undefined" if n == total else "is undefined there: not drawn"
        return f"{head}:\n{var} {tail}"
    if status.size and (status == "failed").all():
        return f"{which} {'failed' if n == total else 'failed: not drawn'}"
    if n == total:
        return f"{var} is undefined (NaN) for every case"
    return f"{var} is undefined (NaN) for {n} of {total} cases: not drawn"


def _note(ax: Axes, text: str, empty: bool) -> None:
    """``text`` on the panel: in its middle when it has no data, else small, in a corner
    (wrapped to the panel's width)."""
    width = 34 if empty else 48
    text = "\n".join(textwrap.fill(part, width) for part in text.split("\n"))
    if empty:
        ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=8)
    else:
        ax.text(
            0.02, 0.98, text, transform=ax.transAxes, ha="left", va="top", fontsize=6.5,
            color="0.3",
        )  # fmt: skip


def _span(ax: Axes, values: np.ndarray, axis: str) -> None:
    """Keep the range of the swept ``values`` on ``axis`` ("x" or "y"), as autoscaling would
    with every case drawn (it shows nothing useful for NaN results: -0.04..0.04)."""
    v = values[np.isfinite(values)]
    if not v.size:
        return
    lo, hi = float(v.min()), float(v.max())
    scale = ax.get_xscale() if axis == "x" else ax.get_yscale()
    if scale == "log" and lo > 0:
        f = (hi / lo) ** 0.05 if hi > lo else 1.5
        lo, hi = lo / f, hi * f
    else:
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo) * 0.05, 0.5)
        lo, hi = lo - pad, hi + pad
    (ax.set_xlim if axis == "x" else ax.set_ylim)(lo, hi)


def _lines(ds: xr.Dataset, x_name: str, labels: np.ndarray, kinds: list[str]) -> Figure:
    metrics = _metrics(ds)
    fig, panels = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.6), squeeze=False)
    x_all = ds[x_name].values.astype(float)
    for ax, (var, label) in zip(panels[0], metrics, strict=True):
        y_all = ds[var].values.astype(float)
        finite = np.isfinite(y_all) & np.isfinite(x_all)
        for kind in kinds:
            pick = (labels == kind) & finite  # NaN results are not drawn (nor bridged)
            order = np.argsort(x_all[pick])
            x, y = x_all[pick][order], y_all[pick][order]
            ax.plot(x, y, "o-", ms=3.5, lw=1.2, label=kind or None)
        if _log_scale(x_all):
            ax.set_xscale("log")
        _span(ax, x_all, "x")
        if var == "tau_m_hat" and _log_scale(y_all):
            ax.set_yscale("log")
        if not finite.all():
            _note(ax, _undefined(ds, var, ~np.isfinite(y_all)), empty=not finite.any())
        if not finite.any():
            ax.set_yticks([])  # no values: the default -0.04..0.04 would mean nothing
        ax.set_xlabel(x_name)
        ax.set_ylabel(label)
    if any(kinds):
        panels[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _maps(ds: xr.Dataset, x_name: str, y_name: str, labels: np.ndarray, kinds: list[str]) -> Figure:
    rows = len(kinds)
    metrics = _metrics(ds)
    fig, panels = plt.subplots(
        rows, len(metrics), figsize=(4.4 * len(metrics), 3.4 * rows), squeeze=False
    )
    x_all, y_all = ds[x_name].values.astype(float), ds[y_name].values.astype(float)
    for r, kind in enumerate(kinds):
        pick = labels == kind
        xs, ys = np.unique(x_all[pick]), np.unique(y_all[pick])
        for c, (var, label) in enumerate(metrics):
            ax = panels[r][c]
            values = ds[var].values[pick].astype(float)
            finite = np.isfinite(values)
            grid = np.full((ys.size, xs.size), np.nan)
            ix = np.searchsorted(xs, x_all[pick])
            iy = np.searchsorted(ys, y_all[pick])
            grid[iy, ix] = values
            if _log_scale(x_all):
                ax.set_xscale("log")
            if _log_scale(y_all):
                ax.set_yscale("log")
            if np.isfinite(grid).all() and xs.size > 1 and ys.size > 1:
                mesh = ax.pcolormesh(xs, ys, grid, shading="nearest", rasterized=True)
                fig.colorbar(mesh, ax=ax, label=label)
            else:  # not a full product of the two axes, or NaN results: the finite as dots
                xp, yp = x_all[pick][finite], y_all[pick][finite]
                if finite.any():
                    mesh = ax.scatter(xp, yp, c=values[finite], s=30, rasterized=True)
                    fig.colorbar(mesh, ax=ax, label=label)
                _span(ax, x_all[pick], "x")
                _span(ax, y_all[pick], "y")
                if not finite.all():
                    why = _undefined(ds.isel(case=np.flatnonzero(pick)), var, ~finite)
                    _note(ax, why, empty=not finite.any())
            ax.set_xlabel(x_name)
            ax.set_ylabel(y_name)
            # no colorbar names the result of a panel without values: its title does
            title = [kind] if kind else []
            title += [] if finite.any() else [label]
            if title:
                ax.set_title("\n".join(title), fontsize=9)
    fig.tight_layout()
    return fig


def make_sweep_figures(ds: xr.Dataset, out_dir: str | os.PathLike) -> list[pathlib.Path]:
    """Write ``sweep.png`` and ``sweep.pdf`` into ``out_dir``; none when :func:`sweep_figure`
    has nothing to draw (no swept numeric parameter, or more than two)."""
    fig = sweep_figure(ds)
    if fig is None:
        return []
    return save_png_pdf(fig, pathlib.Path(out_dir), "sweep")
