"""Diagnostics: S, M, the variance budget, the curvature method, tau_m."""

import numpy as np
import pytest
from scipy.optimize import brentq

from granmix import (
    Grid,
    Parameters,
    SegregationModel,
    Solver,
    degree_of_mixing,
    degree_of_segregation,
    initial_profile,
    mixing_layer,
    simulate,
    tau_max_mixing,
    theory,
    variance_budget,
)
from granmix.diagnostics import hermite, hermite_eval, power_law_fit, tau_segregation
from granmix.runs.batch import simulate_batch


def test_segregation_of_extreme_states():
    g = Grid(100)
    assert degree_of_segregation(initial_profile("stable", g)) == pytest.approx(1.0)
    assert degree_of_segregation(initial_profile("unstable", g, 0.3), 0.3) == pytest.approx(1.0)
    assert degree_of_segregation(initial_profile("mixed", g, 0.3)) == pytest.approx(0.0)
    assert degree_of_mixing(initial_profile("mixed", g)) == pytest.approx(1.0)


def test_segregation_is_batched_over_leading_axes(rng):
    phi = rng.uniform(0, 1, (3, 4, 50))
    s = degree_of_segregation(phi)
    assert s.shape == (3, 4)
    assert s[1, 2] == pytest.approx(degree_of_segregation(phi[1, 2]))


def test_segregation_of_logistic_is_eq_spe():
    pe = 12.0
    n = 4000
    z = (np.arange(n) + 0.5) / n
    s = degree_of_segregation(theory.logistic_profile(z, pe))
    assert s == pytest.approx(float(theory.segregation_steady(pe)), abs=1e-6)


@pytest.mark.parametrize("size_ratio, k", [(2.0, 0.5), (3.0, 0.3), (1.0, 0.5)])
def test_discrete_budget_is_exact(size_ratio, k, rng):
    # production + dissipation equals dS/dt_D of the semi-discrete system to round-off
    model = SegregationModel(Parameters(size_ratio=size_ratio, small_fraction=k), Grid(200))
    phi = np.clip(initial_profile("unstable", model.grid, k) + 0.05 * rng.normal(size=200), 0, 1)
    prod, diss = variance_budget(model, phi)
    rate = model.rhs(phi)
    ds = 2 * np.mean((phi - phi.mean()) * rate) / (phi.mean() * (1 - phi.mean()))
    assert prod + diss == pytest.approx(ds, rel=1e-10, abs=1e-12)
    assert diss <= 0.0


@pytest.mark.parametrize("ic", ["stable", "unstable"])
def test_run_budget_matches_ds_dt(ic):
    # dS/dt from the run's S(t) samples (2nd-order differences on a fine uniform output grid)
    # against the two terms of eq. (evolution-eq-seg-2) evaluated on the sampled profiles
    p = Parameters(size_ratio=2.0)
    model = SegregationModel(p)
    t_end = 3.0 / model.t_hat_per_t_diff * model.seconds_per_t_diff  # t_hat = 3
    r = simulate(p, ic=ic, t_end=t_end, solver=Solver(n_out=3001, rtol=1e-9, atol=1e-12))
    dsdt = np.gradient(r.S, r.t, edge_order=2)
    total = r.production + r.dissipation
    late = slice(30, None)  # skip the t^(-1/2) layer of the initial discontinuity
    assert np.abs(dsdt[late] - total[late]).max() < 1e-3 * np.abs(total[late]).max()
    assert np.all(r.dissipation <= 0)  # diffusion only ever destroys variance
    if ic == "stable":
        assert np.all(r.production >= 0)  # segregation sharpens a stable stratification
    else:
        assert r.production[1] < 0  # ... and overturns an unstable one, mixing it first


def test_mixing_layer_of_logistic_matches_eq_delta_m():
    for pe in (5.0, 15.0, 60.0):
        n = 4000
        z = (np.arange(n) + 0.5) / n
        z1, z2, d = mixing_layer(theory.logistic_profile(z, pe))
        # sampling error ~ (Pe dz)^2 / 5 (measured), plus the sub-cell vertex error
        assert d == pytest.approx(theory.PE_CRITICAL / pe, rel=0.3 * (pe / n) ** 2 + 1e-5)
        assert z1 == pytest.approx(0.5 - theory.PE_CRITICAL / (2 * pe), abs=1e-5)


def test_mixing_layer_wall_rule():
    z = (np.arange(250) + 0.5) / 250
    assert mixing_layer(theory.logistic_profile(z, 1.5)) == (0.0, 1.0, 1.0)  # Pe < Pe_c
    assert mixing_layer(np.full(250, 0.5)) == (0.0, 1.0, 1.0)  # flat: fully mixed
    # a layer whose lower edge is inside but whose upper edge is beyond the top wall
    z1, z2, d = mixing_layer(theory.logistic_profile(z, 6.0, 0.8))
    assert 0 < z1 < 0.8 and z2 == 1.0 and d == 1.0 - z1


def test_mixing_layer_increasing_profile():
    z = (np.arange(500) + 0.5) / 500
    a = mixing_layer(theory.logistic_profile(z, 20.0))
    b = mixing_layer(1.0 - theory.logistic_profile(1 - z, 20.0))  # mirrored, increasing in z
    assert b[2] == pytest.approx(a[2], rel=1e-9)


def test_hermite_is_exact_for_cubics():
    c = np.polynomial.Polynomial([0.3, -1.0, 2.0, -0.7])
    dc = c.deriv()
    f = hermite(1.0, 3.0, c(1.0), c(3.0), dc(1.0), dc(3.0))
    t = np.linspace(1.0, 3.0, 9)
    np.testing.assert_allclose(f(t), c(t), rtol=1e-13, atol=1e-13)


def test_tau_m_on_a_known_curve():
    # S(t) = 1 - 2 t e^{1 - t}: minimum at t = 1 exactly
    t = np.linspace(0, 6, 25)
    s = 1 - 2 * t * np.exp(1 - t) / 2.0
    ds = -(1 - t) * np.exp(1 - t)
    assert tau_max_mixing(t, s, ds, "unstable") == pytest.approx(1.0, abs=1e-3)
    # stable: S = exp(-t) towards S_inf = 0; M >= 0.99 at t = ln 100
    s = np.exp(-t)
    assert tau_max_mixing(t, s, -s, "stable", 0.0) == pytest.approx(np.log(100), rel=1e-3)
    assert np.isnan(tau_max_mixing(t, s, -s, "mixed", 0.0))
    assert np.isnan(tau_max_mixing(t, s, -s, "unstable"))  # no transient minimum
    assert np.isnan(tau_max_mixing(t, s, -s, "stable", None))


def test_tau_m_refines_beyond_the_record():
    r = simulate(Parameters(size_ratio=2.0), ic="unstable")
    tr = r.trajectory
    s = tr.S_steps
    # the refined minimum lies inside one of the two steps around the recorded argmin
    k = int(np.argmin(s))
    assert tr.t_steps[k - 1] <= r.tau_m_diff <= tr.t_steps[k + 1]


# ---------------------------------------------------------------------- tau_seg
def _bump(t, s_inf, depth, t0):
    """S = S_inf - depth x e^(1 - x), x = t/t0: a transient minimum S_inf - depth at t = t0."""
    x = t / t0
    e = np.exp(1 - x)
    return s_inf - depth * x * e, -depth / t0 * (1 - x) * e, -depth / t0**2 * (x - 2) * e


def test_tau_seg_on_a_synthetic_restratification():
    s_inf, depth, t0 = 0.6, 0.45, 0.8
    t = np.concatenate([[0.0], np.geomspace(1e-3, 60.0, 400)])
    s, ds, dds = _bump(t, s_inf, depth, t0)
    # independently: S - S_min = 0.99 (S_inf - S_min) <=> x e^(1 - x) = 0.01, x > 1
    x99 = brentq(lambda x: x * np.exp(1 - x) - 0.01, 1.0, 50.0, xtol=1e-15)
    expect = t0 * (x99 - 1.0)
    # cubic dense output (S, dS/dt), and quintic with d2S/dt2: interpolation error only
    assert tau_segregation(t, s, ds, "unstable", s_inf) == pytest.approx(expect, rel=1e-6)
    quintic = tau_segregation(t, s, ds, "user", s_inf, d2S_dt2=dds)
    assert quintic == pytest.approx(expect, rel=1e-8)
    # a looser fraction gives the matching level: x e^(1 - x) = 0.1
    x90 = brentq(lambda x: x * np.exp(1 - x) - 0.1, 1.0, 50.0, xtol=1e-15)
    got = tau_segregation(t, s, ds, "unstable", s_inf, fraction=0.9, d2S_dt2=dds)
    assert got == pytest.approx(t0 * (x90 - 1.0), rel=1e-8)


def test_tau_seg_of_a_monotone_approach_is_the_99_percent_time():
    t = np.linspace(0.0, 20.0, 400)
    e = np.exp(-t / 2.0)
    # stable: falls from 1 to S_inf = 0.3; 99 % of the way at t = 2 ln 100
    s, ds = 0.3 + 0.7 * e, -0.35 * e
    assert tau_segregation(t, s, ds, "stable", 0.3) == pytest.approx(2 * np.log(100), rel=1e-6)
    # ... which is the paper's stable-start tau_m rule (M >= 0.99 M_inf) with S(0) = 1
    tau_m = tau_max_mixing(t, s, ds, "stable", 0.3)
    assert tau_segregation(t, s, ds, "stable", 0.3) == pytest.approx(tau_m, rel=1e-12)
    # mixed: rises from 0 to S_inf = 0.3
    s, ds = 0.3 * (1 - e), 0.15 * e
    assert tau_segregation(t, s, ds, "mixed", 0.3) == pytest.approx(2 * np.log(100), rel=1e-6)


def test_tau_seg_is_nan_where_not_defined():
    t = np.linspace(0.0, 20.0, 200)
    s, ds, _ = _bump(t, 0.6, 0.45, 0.8)
    assert np.isnan(tau_segregation(t, s, ds, "unstable", float("nan")))  # not steady
    assert np.isnan(tau_segregation(t, s, ds, "unstable", None))
    e = np.exp(-t)
    assert np.isnan(tau_segregation(t, e, -e, "unstable", 0.0))  # no transient minimum
    flat = np.full_like(t, 0.4)
    assert np.isnan(tau_segregation(t, flat, 0 * t, "stable", 0.4))  # nothing to approach
    short = t < 2.0  # the record ends before 99 % is reached
    assert np.isnan(tau_segregation(t[short], s[short], ds[short], "unstable", 0.6))


def test_tau_seg_of_a_real_unstable_run_lies_between_tau_m_and_steady():
    r = simulate(Parameters(size_ratio=2.0), ic="unstable")
    t_steady = r.t_diff[-1]
    assert 0 < r.tau_m_diff < r.tau_m_diff + r.tau_seg_diff < t_steady
    # at tau_m + tau_seg the dense output of S is at 99 % of the recovery S_min -> S_inf
    tr = r.trajectory
    dense = lambda x: hermite_eval(tr.t_steps, tr.S_steps, tr.dS_steps, x, tr.d2S_steps)  # noqa: E731
    s_min = float(dense(r.tau_m_diff))
    assert s_min <= tr.S_steps.min()  # the minimum of the dense output, refined between steps
    level = float(dense(r.tau_m_diff + r.tau_seg_diff))
    assert level == pytest.approx(s_min + 0.99 * (r.S_inf - s_min), abs=1e-10)
    # the three time units agree
    assert r.tau_seg == pytest.approx(r.tau_seg_diff * r.model.seconds_per_t_diff, rel=1e-14)
    assert r.tau_seg_hat == pytest.approx(r.tau_seg_diff * r.model.t_hat_per_t_diff, rel=1e-14)
    # the stable start: tau_seg is its tau_m
    st = simulate(Parameters(size_ratio=2.0), ic="stable")
    assert st.tau_seg_diff == pytest.approx(st.tau_m_diff, rel=1e-12)


def test_tau_seg_is_nan_for_a_run_stopped_before_steady_state():
    r = simulate(Parameters(size_ratio=2.0), ic="unstable", t_end=2e4)
    assert r.status != "steady" and np.isnan(r.tau_seg) and np.isnan(r.tau_seg_hat)


def test_batch_tau_seg_agrees_with_single_runs():
    cases = [("unstable", 1.5), ("unstable", 3.0), ("stable", 2.0), ("mixed", 2.5)]
    ds = simulate_batch([Parameters(size_ratio=r) for _, r in cases], [ic for ic, _ in cases])
    for i, (ic, r) in enumerate(cases):
        run = simulate(Parameters(size_ratio=r), ic=ic)
        for name in ("tau_seg", "tau_seg_hat", "tau_seg_diff"):
            assert float(ds[name][i]) == pytest.approx(getattr(run, name), rel=1e-9), (ic, name)


def test_power_law_fit_recovers_an_exponent():
    x = np.geomspace(1.0, 100.0, 12)
    y = 3.0 * x**-0.6
    a, b, n = power_law_fit(x, y, 2.0, 50.0)
    assert a == pytest.approx(-0.6, abs=1e-12) and np.exp(b) == pytest.approx(3.0)
    assert n == int(np.sum((x > 2.0) & (x < 50.0)))
    assert power_law_fit(x, y, 60.0) is None  # fewer than 3 points
