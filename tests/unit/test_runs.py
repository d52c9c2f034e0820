"""What a run reports about its exact steady state: values where there is one, NaN and why where
there is none (runs/single, the file contract)."""

import math

import numpy as np
import pytest

from granmix import Grid, Parameters, SegregationModel, SolverError, simulate
from granmix.exact.steady import UniformSteadyState

H = Parameters().layer_height
#: user shear data with a still band (gdot = 0 for 0.45 h <= z <= 0.55 h): no single steady state
STILL_BAND = [
    [0.0, 1.0],
    [0.4 * H, 1.0],
    [0.45 * H, 0.0],
    [0.55 * H, 0.0],
    [0.6 * H, 1.0],
    [H, 1.0],
]


def test_no_exact_steady_state_is_nan_and_says_why():
    p = Parameters(shear="profile", small_fraction=0.3)
    run = simulate(p, ic="unstable", nz=100, shear_profile=STILL_BAND)
    assert run.steady and math.isfinite(run.S_inf)  # the run has its own steady state
    assert run.exact is None
    assert run.exact_reason.startswith("none: the shear rate vanishes inside")
    assert math.isnan(run.S_inf_exact) and math.isnan(run.delta_m_exact)
    assert all(math.isnan(x) for x in run.mixing_layer_exact)
    ds = run.to_dataset()
    assert ds.attrs["exact_steady_state"] == run.exact_reason
    assert np.all(np.isnan(ds["phi_s_exact"].values))
    assert math.isnan(float(ds["S_inf_exact"])) and math.isnan(float(ds["delta_m_exact"]))
    assert math.isnan(ds["delta_m_exact"].attrs["z1"]) and math.isnan(
        ds["delta_m_exact"].attrs["z2"]
    )


def test_stable_tau_m_before_steady_state_without_an_exact_state_is_nan():
    # gdot = 0 in the top 0.4 % of the layer (no face of the grid there): the continuum has no
    # single steady state. Stopped at t_D = 1, before steady state, S has fallen below 0.01,
    # which an M_inf = 1 (S_inf = 0) stand-in would have taken for 99 % of the mixing
    p = Parameters(size_ratio=1.02, shear="profile")
    top = [[0.0, 1.0], [0.994 * H, 1.0], [0.996 * H, 0.0], [H, 0.0]]
    model = SegregationModel(p, Grid(100), shear_profile=top)
    run = simulate(p, ic="stable", nz=100, shear_profile=top, t_end=model.seconds_per_t_diff)
    assert run.status == "t_end" and run.S[-1] < 0.01
    assert run.exact is None and math.isnan(run.S_inf_exact)
    assert math.isnan(run.tau_m_diff) and math.isnan(run.tau_m_hat) and math.isnan(run.tau_m)


def test_stable_tau_m_before_steady_state_uses_the_exact_state():
    # the same stop with an exact steady state: M_inf is the exact one
    p = Parameters(size_ratio=1.02)
    model = SegregationModel(p, Grid(100))
    run = simulate(p, ic="stable", nz=100, t_end=model.seconds_per_t_diff)
    assert run.status == "t_end" and math.isfinite(run.S_inf_exact)
    assert 0.0 < run.tau_m_diff < 1.0
    target = 1.0 - 0.99 * (1.0 - run.S_inf_exact)
    k = int(np.searchsorted(-run.trajectory.S_steps, -target))
    assert run.trajectory.t_steps[k - 1] <= run.tau_m_diff <= run.trajectory.t_steps[k]


def test_uniform_exact_state_when_nothing_segregates():
    # R_d = 1: the exact steady state exists and is phi_s = K, so 0, 1 and K are true values
    run = simulate(Parameters(size_ratio=1.0, small_fraction=0.3), ic="stable", nz=50)
    assert isinstance(run.exact, UniformSteadyState)
    assert run.S_inf_exact == 0.0 and run.delta_m_exact == 1.0
    ds = run.to_dataset()
    np.testing.assert_array_equal(ds["phi_s_exact"].values, 0.3)
    assert ds.attrs["exact_steady_state"].startswith("uniform")


@pytest.mark.parametrize(
    "changes, kind",
    [
        ({}, "closed form"),
        ({"pressure": "overburden"}, "separable"),
        ({"closure": "schlick2015", "size_ratio": 1.2, "d_large": 1e-3}, "separable"),
    ],
)
def test_file_says_which_exact_state(changes, kind):
    run = simulate(Parameters(**changes), ic="unstable", nz=100)
    assert run.to_dataset().attrs["exact_steady_state"].startswith(kind + ":")
    assert math.isfinite(run.S_inf_exact) and math.isfinite(run.delta_m_exact)


@pytest.mark.parametrize("ic", ["stable", "unstable"])
def test_a_state_that_has_not_moved_is_not_reported_steady(ic):
    # a band of h/90 under the top wall: at mid-layer the shear rate is e^-45 of its mean, the
    # interface does not move, and the rate test alone called the start "steady" after one step
    run = simulate(Parameters(shear="band", shear_band_width=0.001), ic=ic, throw=False)
    assert run.status == "failed"
    assert "from the exact steady S_inf" in run.trajectory.message
    with pytest.raises(SolverError, match="evolves far more slowly"):
        simulate(Parameters(shear="band", shear_band_width=0.001), ic=ic)


def test_a_run_started_at_its_exact_steady_state_is_steady():
    p = Parameters(size_ratio=2.0)
    start = simulate(p, nz=250).exact.cell_averages(250)
    run = simulate(p, ic=start)
    assert run.status == "steady"


def test_batch_marks_a_state_that_has_not_moved_and_gives_tau_m_in_seconds():
    from granmix import simulate_batch

    cases = [Parameters(), Parameters(shear="band", shear_band_width=0.001)]
    ds = simulate_batch(cases, ic="unstable")
    assert list(ds["status"].values) == ["steady", "stalled"]
    assert np.isnan(float(ds["S_inf"][1]))
    one = simulate(Parameters(), ic="unstable")
    assert float(ds["tau_m"][0]) == pytest.approx(one.tau_m, rel=1e-3)


@pytest.mark.parametrize(
    "s0, s1, exact, expect",
    [
        (1.0, 1.0, 0.72, True),  # nothing moved
        (1.0, 0.963, 0.9765, False),  # a coarse grid's error, but the way was covered
        (1.0, 0.7245, 0.7245, False),  # steady
        (1.0, 1.0, float("nan"), False),  # no exact state to compare with
    ],
)
def test_stalled_criterion(s0, s1, exact, expect):
    from granmix.diagnostics import stalled

    assert bool(stalled(s0, s1, exact)) is expect
