"""Run figures of degenerate and unusual runs: no segregation (R_d = 1, identical species), a run
kept after a solver failure, a run stopped at once, an N-species dataset given to ``plot_run``,
and the arguments ``plot_run`` / ``plot_mixture`` refuse with one ParameterError."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import QuadMesh

import granmix as gm
from granmix.figures.mixture import mixture_figure, plot_mixture
from granmix.figures.run import plot_run, run_figure
from granmix.io.paths import plot_suffixes

P = gm.Parameters()
THREE = gm.Mixture([1e-4, 2e-4, 3e-4], [0.3, 0.3, 0.4])


@pytest.fixture(scope="module")
def no_segregation():
    """R_d = 1: the segregation time scale is infinite, t_hat = 0 at every sample."""
    ds = gm.simulate(P.replace(size_ratio=1), ic="mixed", nz=50).to_dataset()
    assert float(ds["Pe"]) == 0 and not np.any(ds["t_hat"].values > 0)
    return ds


@pytest.fixture(scope="module")
def failed():
    run = gm.simulate(P, nz=50, solver=gm.Solver(max_steps=1), throw=False)
    assert run.trajectory.status == "failed"
    return run.to_dataset()


@pytest.fixture(scope="module")
def three():
    return gm.simulate_mixture(P, THREE, nz=50).to_dataset()


def panel(fig, title_start):
    return next(ax for ax in fig.axes if ax.get_title().startswith(title_start))


def _written(path):
    return path.is_file() and path.stat().st_size > 5_000


def test_a_run_without_segregation_is_drawn_against_the_diffusive_time(no_segregation, tmp_path):
    ds = no_segregation
    fig = run_figure(ds)
    try:
        t = ds["t_diff"].values
        for ax in (panel(fig, "R_d = 1"), panel(fig, "degree of segregation")):
            assert "D_{sl}" in ax.get_xlabel() and "no segregation" in ax.get_xlabel()
            assert ax.get_xscale() == "linear"  # two samples, from t = 0
            assert ax.get_xlim() == pytest.approx((t[0], t[-1]))
        series = panel(fig, "degree of segregation").lines[0]
        np.testing.assert_allclose(series.get_xdata(), t)  # every sample drawn
    finally:
        plt.close(fig)
    plot_run(ds, tmp_path / "r.png")
    assert _written(tmp_path / "r.png")


def test_a_failed_run_is_drawn_up_to_where_it_stopped(failed, tmp_path):
    fig = run_figure(failed)
    try:
        assert fig.get_suptitle().startswith("solver failed: maximum number of steps")
        series = panel(fig, "degree of segregation").lines[0]
        np.testing.assert_allclose(series.get_xdata(), failed["t_hat"].values)
        assert series.get_marker() == "o"  # two samples: markers, not a bare line
    finally:
        plt.close(fig)
    plot_run(failed, tmp_path / "f.png")
    assert _written(tmp_path / "f.png")


def test_one_instant_is_drawn_one_cell_wide(tmp_path):
    ds = gm.simulate(P, nz=50).to_dataset().isel(t=slice(0, 1))
    fig = run_figure(ds)
    try:
        lo, hi = panel(fig, "R_d = 2").get_xlim()
        assert lo < 0 < hi
    finally:
        plt.close(fig)
    plot_run(ds, tmp_path / "one.png")
    assert _written(tmp_path / "one.png")


def test_plot_run_draws_an_n_species_run_as_plot_mixture_does(three, tmp_path):
    fig = run_figure(three)
    try:
        assert fig.get_suptitle().startswith("3 species")
    finally:
        plt.close(fig)
    plot_run(three, tmp_path / "m.png")
    plot_mixture(three, tmp_path / "m2.png")
    assert _written(tmp_path / "m.png")
    assert (tmp_path / "m.png").read_bytes() == (tmp_path / "m2.png").read_bytes()
    # a run file read back is dispatched the same way
    gm.write_netcdf(three, tmp_path / "m.nc")
    plot_run(gm.open_dataset(tmp_path / "m.nc"), tmp_path / "m3.png")
    assert _written(tmp_path / "m3.png")


def _image_axis(fig):
    return next(ax for ax in fig.axes if any(isinstance(c, QuadMesh) for c in ax.collections))


def test_identical_species_are_drawn_against_the_diffusive_time(tmp_path):
    ds = gm.simulate_mixture(P, gm.Mixture([1e-4, 1e-4], [0.5, 0.5]), nz=50).to_dataset()
    assert not np.any(ds["t_hat"].values > 0) and np.isnan(ds["delta_m_pair"].values).all()
    fig = mixture_figure(ds)
    try:
        image = _image_axis(fig)
        assert "D/h^2" in image.get_xlabel() and "no segregation" in image.get_xlabel()
        t = ds["t_diff"].values
        assert image.get_xlim() == pytest.approx((t[t > 0][0], t[-1]))
        assert image.get_xscale() == "log"
    finally:
        plt.close(fig)
    plot_mixture(ds, tmp_path / "same.png")
    assert _written(tmp_path / "same.png")


def test_a_mixture_run_stopped_at_once_has_no_negative_times(tmp_path):
    ds = gm.simulate_mixture(P, THREE, nz=50, t_end=1e-6).to_dataset()
    assert ds.sizes["t"] == 2
    fig = mixture_figure(ds)
    try:
        image = _image_axis(fig)
        assert image.get_xlim() == pytest.approx((0.0, float(ds["t_hat"][-1])))
    finally:
        plt.close(fig)
    plot_mixture(ds, tmp_path / "short.png")
    assert _written(tmp_path / "short.png")


@pytest.mark.parametrize("plot", [plot_run, plot_mixture])
@pytest.mark.parametrize("name", ["x.xyz", "figure", "out.d/figure"])
def test_an_unknown_figure_suffix_is_refused_with_the_known_ones(three, plot, name, tmp_path):
    with pytest.raises(gm.ParameterError, match="choose one of: ") as info:
        plot(three, tmp_path / name)
    message = str(info.value)
    assert all(suffix in message for suffix in plot_suffixes()) and ".png" in message
    assert list(tmp_path.iterdir()) == []


def test_the_suffix_is_read_in_any_case(three, tmp_path):
    plot_run(three, tmp_path / "M.PNG")
    assert (tmp_path / "M.PNG").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("plot", [plot_run, plot_mixture])
def test_a_figure_under_a_regular_file_is_refused_as_not_a_folder(three, plot, tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("keep")
    with pytest.raises(NotADirectoryError, match="is not a folder") as info:
        plot(three, blocker / "sub" / "x.png")
    assert "afile" in str(info.value) and "x.png" in str(info.value)
    assert blocker.read_text() == "keep"


@pytest.mark.parametrize(
    "ds, match",
    [
        (gm.Parameters(), "must be an xarray.Dataset, got Parameters"),
        (xr.Dataset({"x": ("n", np.arange(3.0))}), "is not a run dataset.*lacks t, t_hat"),
    ],
)
def test_what_is_not_a_run_dataset_is_refused(ds, match, tmp_path):
    with pytest.raises(gm.ParameterError, match=match):
        plot_run(ds, tmp_path / "x.png")


def test_a_run_object_is_refused_with_the_way_to_its_dataset(tmp_path):
    run = gm.simulate(P.replace(size_ratio=1), ic="mixed", nz=50)
    with pytest.raises(gm.ParameterError, match=r"got Run; for a run use run.to_dataset\(\)"):
        plot_run(run, tmp_path / "x.png")


def test_plot_mixture_refuses_a_two_species_run(failed, tmp_path):
    with pytest.raises(gm.ParameterError, match="not an N-species one.*plot_run"):
        plot_mixture(failed, tmp_path / "x.png")


def test_a_run_without_output_times_is_refused(failed, tmp_path):
    with pytest.raises(gm.ParameterError, match="no output times"):
        plot_run(failed.isel(t=slice(0, 0)), tmp_path / "x.png")


def test_a_run_without_a_finite_time_is_refused(failed, tmp_path):
    for name in ("t", "t_hat", "t_diff"):
        failed = failed.assign_coords({name: ("t", np.full(failed.sizes["t"], np.nan))})
    with pytest.raises(gm.ParameterError, match="no output times"):
        plot_run(failed, tmp_path / "x.png")
