"""Figures drawn from datasets only (no physics here)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..io.atomic import atomic_path, check_file_path  # noqa: E402
from ..io.paths import plot_suffixes  # noqa: E402
from ..params import ParameterError  # noqa: E402

__all__ = ["plot_run", "run_figure"]


#: The time coordinates a figure may be drawn against, in the order tried: the segregation
#: time, then the diffusive time, then seconds.
_TIME_LABELS = {
    "t_hat": r"$\hat t = t\,f_{sl}(K)/h$",
    "t_diff": r"$t\,D_{sl}(K)/h^2$",
    "t": r"$t$ [s]",
}


@dataclass(frozen=True)
class _TimeAxis:
    """The time axis of a run figure: which samples are drawn against which coordinate.

    Attributes
    ----------
    name : str
        The dataset coordinate drawn (``"t_hat"``, ``"t_diff"`` or ``"t"``).
    label : str
        The axis label (it says why when the segregation time is not used).
    keep : numpy.ndarray
        Boolean mask of the dataset's samples drawn.
    values : numpy.ndarray
        Their times.
    log : bool
        A logarithmic axis (from the first positive time).
    edges : numpy.ndarray
        Cell edges of ``values`` (one more), for a space–time image.
    lim : tuple of float
        The axis limits.
    """

    name: str
    label: str
    keep: np.ndarray
    values: np.ndarray
    log: bool
    edges: np.ndarray
    lim: tuple[float, float]


def _spans(t: np.ndarray) -> bool:
    finite = t[np.isfinite(t)]
    return finite.size > 1 and float(finite.max()) > float(finite.min())


def _time_axis(ds: xr.Dataset, labels: dict[str, str] | None = None) -> _TimeAxis:
    """The time axis to draw ``ds`` against.

    The segregation time ``t_hat`` when it advances (and ``Pe > 0`` where the dataset has it);
    else the diffusive time ``t_diff`` (a run without segregation: ``R_d = 1``, identical
    species, ``t_hat = 0`` throughout), else seconds; the label says which, and why. A
    logarithmic axis from the first positive time when at least two positive samples span more
    than a decade (the paper's Figs 3 and 5: t = 0 has no place on it); else a linear one over
    all the samples (a run stopped or failed after one step). A run with one instant only (or
    none advancing) is drawn as that instant, one cell wide.

    Parameters
    ----------
    ds : xarray.Dataset
        A run dataset (two species or N), with coordinates ``t``, ``t_hat`` and ``t_diff``.
    labels : dict, optional
        Axis labels by coordinate name, replacing the two-species ones.

    Returns
    -------
    _TimeAxis
        The coordinate, label, drawn samples, scale, cell edges and limits.
    """
    names = {**_TIME_LABELS, **(labels or {})}
    segregates = "Pe" not in ds or float(ds["Pe"]) > 0
    present = [n for n in names if n in ds]
    usable = [n for n in present if _spans(ds[n].values) and (n != "t_hat" or segregates)]
    name = usable[0] if usable else present[0]
    label = names[name]
    if name != "t_hat" and "t_hat" in present:
        why = "Pe = 0" if not segregates else r"$\hat t$ = 0"
        label = f"{label} (no segregation: {why})"
    t = np.asarray(ds[name].values, dtype=float)
    positive = np.isfinite(t) & (t > 0)
    if positive.sum() >= 2:
        keep = positive
    else:
        keep = np.isfinite(t)
        if not _spans(t[keep]):  # one instant: its last sample
            keep = np.zeros_like(keep)
            keep[np.flatnonzero(np.isfinite(t))[-1:]] = True
    values = t[keep]
    log = bool(positive.sum() >= 2 and values[-1] > 10.0 * values[0])
    edges = _time_edges(values, log)
    lim = (float(values[0]), float(values[-1])) if values.size > 1 else (edges[0], edges[-1])
    return _TimeAxis(name, label, keep, values, log, edges, (float(lim[0]), float(lim[1])))


def _time_edges(t: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges of increasing sample times: midpoints on the axis's scale (geometric on a
    logarithmic one, whose samples are positive); the outer edges mirror the first and last
    gaps. One sample has a cell of its own size (or of 1 at t = 0) around it."""
    if t.size == 1:
        half = 0.5 * (abs(float(t[0])) or 1.0)
        return np.array([t[0] - half, t[0] + half])
    if log:
        mid = np.sqrt(t[1:] * t[:-1])
        return np.concatenate([[t[0] ** 2 / mid[0]], mid, [t[-1] ** 2 / mid[-1]]])
    mid = 0.5 * (t[1:] + t[:-1])
    return np.concatenate([[2 * t[0] - mid[0]], mid, [2 * t[-1] - mid[-1]]])


def _set_time_axis(ax, axis: _TimeAxis) -> None:
    """Scale, limits and label of a time axis on ``ax``."""
    if axis.log:
        ax.set_xscale("log")
    ax.set_xlim(*axis.lim)
    ax.set_xlabel(axis.label)


def _series_style(axis: _TimeAxis) -> dict[str, str]:
    """Markers on time series of fewer than three samples (a line would hide them)."""
    return {"marker": "o"} if axis.values.size < 3 else {}


def _is_mixture_dataset(ds: xr.Dataset) -> bool:
    """An N-species run's dataset (:meth:`MixtureRun.to_dataset
    <granmix.runs.mixture.MixtureRun.to_dataset>`: attribute ``n_species``, a ``species``
    dimension)."""
    return "n_species" in ds.attrs or "species" in ds.dims


#: What each figure draws from a run dataset.
_RUN_VARIABLES = (
    "t", "t_hat", "t_diff", "z_hat", "phi_s", "S", "M", "Pe", "S_inf_exact", "phi_s_exact",
    "delta_m", "delta_m_exact", "tau_m", "tau_m_hat", "tau_m_diff",
)  # fmt: skip
_MIXTURE_VARIABLES = (
    "t", "t_hat", "t_diff", "z_hat", "phi", "diameter", "fraction", "dbar", "S", "S_species",
)  # fmt: skip


def _check_run_dataset(ds: object, what: str = "ds") -> xr.Dataset:
    """``ds`` if it is a run dataset that a run figure can draw, else one ParameterError.

    Parameters
    ----------
    ds : object
        The dataset to draw: a two-species run's (``Run.to_dataset()``, a ``granmix run`` file)
        or an N-species run's.
    what : str
        The argument's name, for the message.

    Returns
    -------
    xarray.Dataset
        ``ds``.

    Raises
    ------
    granmix.ParameterError
        ``ds`` is not a dataset, lacks a variable the figure draws, or has no output time.
    """
    if not isinstance(ds, xr.Dataset):
        hint = "; for a run use run.to_dataset()" if hasattr(ds, "to_dataset") else ""
        raise ParameterError(f"{what} must be an xarray.Dataset, got {type(ds).__name__}{hint}")
    mixture = _is_mixture_dataset(ds)
    missing = [n for n in (_MIXTURE_VARIABLES if mixture else _RUN_VARIABLES) if n not in ds]
    if missing:
        kind = "an N-species run" if mixture else "a run"
        raise ParameterError(
            f"{what} is not {kind} dataset (Run.to_dataset(), a granmix run --out file): it "
            f"lacks {', '.join(missing)}"
        )
    if not np.isfinite(np.asarray(ds["t"].values, dtype=float)).any():
        raise ParameterError(f"{what} has no output times: there is nothing to draw")
    return ds


def _solver_note(ds: xr.Dataset) -> str | None:
    """A line for a run whose solver failed (kept with ``throw=False``), else None."""
    if ds.attrs.get("solver_status") != "failed":
        return None
    message = str(ds.attrs.get("solver_message", "")).strip()
    return "solver failed" + (f": {message}" if message else "") + " (the samples up to there)"


def _profiles_panel(ax, ds: xr.Dataset) -> None:
    """Pressure and shear rate relative to their references: a linear axis, or a logarithmic one
    when they span more than two decades (values below 1e-4 of the largest drawn at that floor,
    which the legend says)."""
    zh = ds["z_hat"].values
    curves = {
        f"shear rate / (u0/h) ({ds.attrs['shear']})": ds["shear_rate"].values
        / ds.attrs["shear_rate_per_s"],
        f"p / p0 ({ds.attrs['pressure']})": ds["pressure"].values / ds.attrs["p0"],
    }
    values = np.concatenate(list(curves.values()))
    top = float(values.max())
    positive = values[values > 0]
    floor = max(float(positive.min()), 1e-4 * top) if positive.size else 0.0
    log = positive.size > 0 and top / floor > 100.0
    for label, v in curves.items():
        if log and np.any(v < floor):
            v, label = np.maximum(v, floor), f"{label}; < {floor:.0e} at the left edge"
        ax.plot(v, zh, label=label)
    ax.set(xlabel="relative to the reference", ylabel=r"$\hat z$", ylim=(0, 1), title="profiles")
    if log:
        ax.set_xscale("log")
        ax.set_xlim(floor / 1.5, top * 1.5)
    else:
        ax.set_xlim(0.0, 1.05 * top)
    ax.legend(fontsize=8, loc="best")


def run_figure(ds: xr.Dataset) -> Figure:
    """The figure of one run dataset.

    For a two-species run: panels of the phi_s(t, z) map and S, M against time (logarithmic time
    axes from the first output time), final vs exact profile, and (when they are not uniform) the
    pressure and shear-rate profiles. For an N-species run (a ``species`` dimension):
    :func:`~granmix.figures.mixture.mixture_figure`. A run without segregation (``t_hat = 0``
    throughout) is drawn against the diffusive time, as the axis label says; a run kept after a
    solver failure (``throw=False``) is drawn up to where it stopped, as the title says.

    Parameters
    ----------
    ds : xarray.Dataset
        A run's dataset (:meth:`Run.to_dataset <granmix.Run.to_dataset>` or a run file).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (close it when done).

    Raises
    ------
    granmix.ParameterError
        ``ds`` is not a run dataset.
    """
    _check_run_dataset(ds)
    if _is_mixture_dataset(ds):
        from .mixture import mixture_figure

        return mixture_figure(ds)
    time = _time_axis(ds)
    t = time.values
    zh = ds["z_hat"].values
    profiles = "pressure" in ds and (
        ds.attrs.get("pressure", "uniform") != "uniform"
        or ds.attrs.get("shear", "uniform") != "uniform"
    )
    widths = [1.6, 1.1, 0.9] + ([0.9] if profiles else [])
    fig, axes = plt.subplots(
        1,
        len(widths),
        figsize=(13 + 3.5 * profiles, 4),
        constrained_layout=True,
        gridspec_kw={"width_ratios": widths},
    )
    if profiles:
        _profiles_panel(axes[3], ds)
    note = _solver_note(ds)
    if note is not None:
        fig.suptitle(note, color="C3", fontsize=10)
    # a logarithmic time axis from the first output time, as the paper's Figs 3 and 5: the
    # transient is over long before the run ends (t = 0 has no place on it)
    ax = axes[0]
    mesh = ax.pcolormesh(
        time.edges,
        np.linspace(0.0, 1.0, zh.size + 1),
        ds["phi_s"].values[time.keep].T,
        shading="flat",
        cmap="viridis",
        vmin=0,
        vmax=1,
        rasterized=True,
    )
    _set_time_axis(ax, time)
    fig.colorbar(mesh, ax=ax, label=r"$\phi_s$")
    ax.set(
        ylabel=r"$\hat z = z/h$",
        title=f"R_d = {ds.attrs.get('size_ratio', float('nan')):g}, "
        f"{ds.attrs.get('ic', '?')} start, Pe = {float(ds['Pe']):.4g}",
    )
    ax = axes[1]
    style = _series_style(time)
    ax.plot(t, ds["S"].values[time.keep], label="S (segregation)", **style)
    ax.plot(t, ds["M"].values[time.keep], label="M = 1 - S (mixing)", **style)
    s_exact = float(ds["S_inf_exact"])
    if np.isfinite(s_exact):
        ax.axhline(s_exact, color="k", ls=":", lw=1, label=f"exact S_inf = {s_exact:.4f}")
    tau = float(ds[{"t_hat": "tau_m_hat", "t_diff": "tau_m_diff", "t": "tau_m"}[time.name]])
    if np.isfinite(tau):
        ax.axvline(tau, color="C3", ls="--", lw=1, label=f"tau_m = {tau:.3g}")
    _set_time_axis(ax, time)
    ax.set(ylabel="S, M", ylim=(-0.02, 1.02), title="degree of segregation / mixing")
    ax.legend(fontsize=8, loc="best")
    ax = axes[2]
    ax.plot(ds["phi_s"].values[-1], zh, label="final (numerical)")
    ax.plot(ds["phi_s_exact"].values, zh, "k--", lw=1, label="exact steady state")
    for name, marker in (("delta_m", "o"), ("delta_m_exact", "*")):
        z1, z2 = ds[name].attrs.get("z1", np.nan), ds[name].attrs.get("z2", np.nan)
        if np.isfinite(z1):
            prof = ds["phi_s"].values[-1] if name == "delta_m" else ds["phi_s_exact"].values
            ax.plot(
                np.interp([z1, z2], zh, prof),
                [z1, z2],
                marker,
                ms=7,
                ls="none",
                label=f"{name} = {float(ds[name]):.4f}",
            )
    ax.set(
        xlabel=r"$\phi_s$",
        ylabel=r"$\hat z$",
        xlim=(-0.02, 1.02),
        ylim=(0, 1),
        title="final profile",
    )
    ax.legend(fontsize=8, loc="best")
    return fig


def _check_figure_path(path: object) -> tuple[Path, str]:
    """``path`` and its format, refused (one ParameterError) unless it names a figure file
    with a suffix matplotlib writes."""
    target = check_file_path(path, "path", "run.png")
    suffix = target.suffix.lower()
    allowed = sorted(plot_suffixes())
    if suffix not in allowed:
        what = f"suffix {suffix!r}, not a figure format" if suffix else "no suffix"
        raise ParameterError(
            f"path={str(target)!r} has {what}: the suffix picks the format; choose one of: "
            + ", ".join(allowed)
        )
    return target, suffix[1:]


def _save_figure(fig: Figure, target: Path, fmt: str) -> None:
    """Write ``fig`` to ``target`` atomically in format ``fmt`` and close it; a failed write
    raises OSError naming the file (a folder of it that is a regular file: "... is not a
    folder")."""
    try:
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, dpi=130)
    except OSError as exc:
        raise OSError(
            exc.errno, f"cannot write the figure {str(target)!r}: {exc.strerror or exc}"
        ) from exc
    finally:
        plt.close(fig)


def plot_run(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Draw :func:`run_figure` of the run dataset ``ds`` to ``path`` (atomically).

    An N-species run's dataset (a ``species`` dimension) is drawn by
    :func:`~granmix.figures.mixture.mixture_figure`, as
    :func:`~granmix.figures.mixture.plot_mixture` draws it. Missing folders of ``path`` are
    created.

    Parameters
    ----------
    ds : xarray.Dataset
        A run's dataset (:meth:`Run.to_dataset <granmix.Run.to_dataset>` or a run file).
    path : str or os.PathLike
        The figure file; its suffix picks the format (``.png``, ``.pdf``, ...: those of
        :func:`granmix.io.paths.plot_suffixes`).

    Raises
    ------
    granmix.ParameterError
        ``ds`` is not a run dataset, or ``path`` cannot name a figure file (an unknown suffix,
        empty, a final separator, an existing folder).
    NotADirectoryError
        A folder of ``path`` is a regular file ("... is not a folder").
    OSError
        The file could not be written.
    """
    _check_run_dataset(ds)
    target, fmt = _check_figure_path(path)
    _save_figure(run_figure(ds), target, fmt)
