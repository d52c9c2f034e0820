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
