"""The one-run figure (``granmix run --plot``): logarithmic time axes, readable profile axes."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from granmix import Parameters, simulate
from granmix.figures.run import plot_run, run_figure


@pytest.fixture(scope="module")
def rd3():
    return simulate(Parameters(size_ratio=3.0), ic="unstable").to_dataset()


def panel(fig, title_start):
    return next(ax for ax in fig.axes if ax.get_title().startswith(title_start))


def test_time_axes_are_logarithmic_from_the_first_output_time(rd3, tmp_path):
    fig = run_figure(rd3)
    try:
        space_time, series = panel(fig, "R_d = 3"), panel(fig, "degree of segregation")
        t1, t_end = float(rd3["t_hat"][1]), float(rd3["t_hat"][-1])
        for ax in (space_time, series):
            assert ax.get_xscale() == "log"
            assert ax.get_xlim() == pytest.approx((t1, t_end))
        # the transient (max mixing at t_hat ~ 0.74 of a run ending at ~68) takes a good part of
        # the axis, not a sliver: at least a third of its width lies before t_hat = 1
        share = np.log(1.0 / t1) / np.log(t_end / t1)
        assert share > 1 / 3
    finally:
        plt.close(fig)
    plot_run(rd3, tmp_path / "r.png")
    assert (tmp_path / "r.png").stat().st_size > 10_000


def _profile_axis(ds):
    fig = run_figure(ds)
    ax = panel(fig, "profiles")
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    scale = ax.get_xscale()
    plt.close(fig)
    return scale, labels


def test_profiles_axis_reads_naturally():
    # a shear band spans four decades: a logarithmic axis with decade labels, no "0" on it
    ds = simulate(
        Parameters(size_ratio=2.0, pressure="lithostatic", shear="band"), ic="stable", nz=250
    ).to_dataset()
    scale, labels = _profile_axis(ds)
    assert scale == "log"
    assert labels and not any(lab.strip("$") in ("0", "0.0") for lab in labels), labels
    # overburden pressure (1 .. 2.3 p0) and mu(I) shear (zero on a static base): linear from 0
    ds = simulate(
        Parameters(size_ratio=2.0, pressure="overburden", shear="mu_i"), ic="mixed"
    ).to_dataset()
    scale, labels = _profile_axis(ds)
    assert scale == "linear" and labels[0].strip("$").replace("−", "-") in ("0", "0.0")
