"""Figures of a user's sweep, drawn from a sweep dataset built here (no simulation)."""

from __future__ import annotations

import itertools

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from granmix.figures.sweep import make_sweep_figures, sweep_figure, swept_parameters
from granmix.params import Parameters


def _sweep(grid: dict[str, list], ics=("stable", "unstable")) -> xr.Dataset:
    names = list(grid)
    rows = [(*values, ic) for values in itertools.product(*grid.values()) for ic in ics]
    n = len(rows)
    coords = {"case": [f"c{i}" for i in range(n)], "ic": ("case", [r[-1] for r in rows])}
    base = Parameters()
    for name in Parameters.field_names():
        if name in names:
            coords[name] = ("case", [r[names.index(name)] for r in rows])
        else:
            coords[name] = ("case", [getattr(base, name)] * n)
    coords["nz"] = ("case", [250] * n)
    rng = np.random.default_rng(1)
    data = {v: ("case", rng.random(n)) for v in ("S_inf", "delta_m", "tau_m_hat")}
    return xr.Dataset(data, coords=coords)


def test_swept_parameters_are_the_numeric_ones_that_vary():
    ds = _sweep({"size_ratio": [1.5, 2.0], "p0": [500.0, 1000.0]})
    numeric, groups = swept_parameters(ds)
    assert numeric == ["size_ratio", "p0"] and groups == ["ic"]


def test_one_swept_parameter_gives_lines_of_the_results_per_start():
    ds = _sweep({"size_ratio": [3.0, 1.5, 2.0]})
    fig = sweep_figure(ds)
    assert fig is not None and len(fig.axes) == 3
    for ax, var in zip(fig.axes, ("S_inf", "delta_m", "tau_m_hat"), strict=True):
        assert len(ax.lines) == 2  # stable and unstable
        for line, ic in zip(ax.lines, ("stable", "unstable"), strict=True):
            sel = ds.where(ds["ic"] == ic, drop=True).sortby("size_ratio")
            assert np.allclose(line.get_xdata(), sel["size_ratio"].values)
            assert np.allclose(line.get_ydata(), sel[var].values)
    plt.close(fig)


def test_two_swept_parameters_give_maps_that_hold_the_results():
    ds = _sweep({"size_ratio": [1.5, 2.0, 3.0], "p0": [500.0, 1000.0]})
    fig = sweep_figure(ds)
    assert fig is not None
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    meshes = [ax.collections[0] for ax in panels]
    assert len(meshes) == 6  # 2 starts x 3 results
    stable = ds.where(ds["ic"] == "stable", drop=True)
    shown = np.sort(np.asarray(meshes[0].get_array()).ravel())
    assert np.allclose(shown, np.sort(stable["S_inf"].values))
    plt.close(fig)


def test_three_swept_parameters_draw_nothing_unless_two_are_chosen(tmp_path):
    ds = _sweep({"size_ratio": [1.5, 2.0], "p0": [500.0, 1000.0], "E": [1.0, 2.0]})
    assert sweep_figure(ds) is None
    assert make_sweep_figures(ds, tmp_path) == []
    fig = sweep_figure(ds, axes=["size_ratio", "p0"])
    assert fig is not None
    titles = {ax.get_title() for ax in fig.axes}
    assert "ic=stable, E=1.0" in titles  # the parameter not drawn splits the cases
    plt.close(fig)


def test_figures_are_written_as_png_and_pdf(tmp_path):
    files = make_sweep_figures(_sweep({"size_ratio": [1.5, 2.0]}), tmp_path)
    assert [f.name for f in files] == ["sweep.png", "sweep.pdf"]
    assert all(f.stat().st_size > 1000 for f in files)
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("flag, expect", [([], True), (["--no-figures"], False)])
def test_granmix_sweep_writes_the_figure_unless_told_not_to(flag, expect, tmp_path):
    from granmix.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text("[sweep.grid]\nsize_ratio = [1.5, 2.0]\n")
    out = tmp_path / "res"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--config", str(cfg), "--out", str(out), "--quiet", "--workers", "1", *flag])
    assert exc.value.code == 0
    assert (out / "sweep.png").exists() is expect


def _texts(ax) -> str:
    """The panel's notes as one line (they are wrapped to the panel's width)."""
    return " ".join(" ".join(t.get_text().split()) for t in ax.texts)


def _not_steady(ds: xr.Dataset, mask: np.ndarray, t_end: float | None = 10.0) -> xr.Dataset:
    """``ds`` with the results of the cases ``mask`` NaN, as runs stopped at t_end leave them
    (an N-species sweep.nc holds ``t_steady``, the run's end; a bidisperse one does not)."""
    ds = ds.copy()
    for var in ("S_inf", "delta_m", "tau_m_hat"):
        ds[var] = ds[var].where(~xr.DataArray(mask, dims="case"))
    ds["status"] = ("case", np.where(mask, "t_end", "steady"))
    if t_end is not None:
        ds["t_steady"] = ("case", np.where(mask, t_end, 5.0))
    return ds


@pytest.mark.parametrize("t_end, when", [(10.0, "(t_end = 10 s)"), (None, "its t_end")])
def test_a_line_panel_without_results_keeps_its_axis_and_says_why(t_end, when):
    ds = _sweep({"E": [1.0, 2.0, 4.0]})
    ds = _not_steady(ds, np.ones(ds.sizes["case"], bool), t_end)
    fig = sweep_figure(ds)
    assert fig is not None
    for ax, var in zip(fig.axes, ("S_inf", "delta_m", "tau_m_hat"), strict=True):
        lo, hi = ax.get_xlim()
        assert 0.8 < lo < 1.0 and 4.0 < hi < 4.2  # the swept E, not -0.04..0.04
        text = _texts(ax)
        assert "no case reached steady state" in text and when in text and var in text
    plt.close(fig)


def test_a_line_panel_draws_the_finite_results_and_counts_the_others():
    ds = _sweep({"E": [1.0, 2.0, 4.0]}, ics=("stable",))
    ds = _not_steady(ds, ds["E"].values == 4.0)  # the largest E did not reach steady state
    fig = sweep_figure(ds)
    assert fig is not None
    ax = fig.axes[0]
    (line,) = ax.lines
    np.testing.assert_array_equal(line.get_xdata(), [1.0, 2.0])
    np.testing.assert_allclose(line.get_ydata(), ds["S_inf"].values[:2])
    assert ax.get_xlim()[1] > 4.0  # the case without a result keeps its place on the axis
    assert "1 of 3 cases did not reach steady state (t_end = 10 s)" in _texts(ax)
    plt.close(fig)


def test_a_map_without_results_keeps_both_axes_and_says_why():
    ds = _sweep({"size_ratio": [1.5, 2.0], "p0": [500.0, 1000.0]}, ics=("stable",))
    ds = _not_steady(ds, np.ones(ds.sizes["case"], bool))
    fig = sweep_figure(ds)
    assert fig is not None
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(panels) == 3
    for ax in panels:
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        assert x0 < 1.5 and x1 > 2.0 and y0 < 500.0 and y1 > 1000.0
        assert "no case reached steady state (t_end = 10 s)" in _texts(ax)
    plt.close(fig)


def test_a_map_with_some_results_draws_the_finite_ones():
    ds = _sweep({"size_ratio": [1.5, 2.0], "p0": [500.0, 1000.0]}, ics=("stable",))
    mask = (ds["size_ratio"].values == 2.0) & (ds["p0"].values == 1000.0)
    ds = _not_steady(ds, mask)
    fig = sweep_figure(ds)
    assert fig is not None
    ax = fig.axes[0]
    dots = ax.collections[0]
    assert len(dots.get_offsets()) == 3
    np.testing.assert_allclose(np.asarray(dots.get_array()), ds["S_inf"].values[~mask])
    assert ax.get_xlim()[1] > 2.0 and ax.get_ylim()[1] > 1000.0
    assert "1 of 4 cases did not reach steady state" in _texts(ax)
    plt.close(fig)
