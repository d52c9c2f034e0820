"""Figures drawn from datasets only (no physics here)."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

__all__ = ["plot_run"]


def _time_axis(ds: xr.Dataset) -> tuple[np.ndarray, str]:
    if float(ds["Pe"]) > 0 and np.any(ds["t_hat"].values > 0):
        return ds["t_hat"].values, r"$\hat t = t\,f_{sl}(K)/h$"
    return ds["t_diff"].values, r"$t\,D_{sl}(K)/h^2$"


def _profiles_panel(ax, ds: xr.Dataset) -> None:
    zh = ds["z_hat"].values
    mean_rate = ds.attrs["shear_rate_per_s"]
    ax.plot(
        ds["shear_rate"].values / mean_rate, zh, label=f"shear rate / (u0/h) ({ds.attrs['shear']})"
    )
    ax.plot(ds["pressure"].values / ds.attrs["p0"], zh, label=f"p / p0 ({ds.attrs['pressure']})")
    ax.set(xlabel="relative to the reference", ylabel=r"$\hat z$", ylim=(0, 1), title="profiles")
    ax.set_xscale("symlog", linthresh=1e-2)
    ax.set_xlim(left=0.0)
    ax.legend(fontsize=8, loc="best")


def plot_run(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Panels of one run: phi_s(t, z) map, S and M against time, final vs exact profile, and
    (when they are not uniform) the pressure and shear-rate profiles."""
    t, tlabel = _time_axis(ds)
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
    ax = axes[0]
    mesh = ax.pcolormesh(
        t,
        zh,
        ds["phi_s"].values.T,
        shading="nearest",
        cmap="viridis",
        vmin=0,
        vmax=1,
        rasterized=True,
    )
    fig.colorbar(mesh, ax=ax, label=r"$\phi_s$")
    ax.set(
        xlabel=tlabel,
        ylabel=r"$\hat z = z/h$",
        title=f"R_d = {ds.attrs['size_ratio']:g}, {ds.attrs['ic']} start, "
        f"Pe = {float(ds['Pe']):.4g}",
    )
    ax = axes[1]
    ax.plot(t, ds["S"], label="S (segregation)")
    ax.plot(t, ds["M"], label="M = 1 - S (mixing)")
    s_exact = float(ds["S_inf_exact"])
    ax.axhline(s_exact, color="k", ls=":", lw=1, label=f"exact S_inf = {s_exact:.4f}")
    tau = float(ds["tau_m_hat"]) if tlabel.startswith(r"$\hat") else float(ds["tau_m_diff"])
    if np.isfinite(tau):
        ax.axvline(tau, color="C3", ls="--", lw=1, label=f"tau_m = {tau:.3g}")
    ax.set(xlabel=tlabel, ylabel="S, M", ylim=(-0.02, 1.02), title="degree of segregation / mixing")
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
    fig.savefig(path, dpi=130)
    plt.close(fig)
