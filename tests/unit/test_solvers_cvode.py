"""CVODE (SUNDIALS, through scikit-sundae) as a cross-check of EXTRAP and scipy's BDF."""

import sys

import numpy as np
import pytest

from granmix import (
    METHODS,
    Grid,
    ParameterError,
    Parameters,
    SegregationModel,
    Solver,
    SolverError,
    initial_profile,
    integrate,
    simulate,
)

pytest.importorskip("sksundae")

P = Parameters(size_ratio=2.0)


@pytest.fixture(scope="module", params=["unstable", "stable"])
def runs(request):
    ic = request.param
    ref = simulate(P, ic=ic, solver=Solver(rtol=1e-11, atol=1e-14))
    return ic, ref, {m: simulate(P, ic=ic, method=m) for m in ("CVODE", "BDF", "EXTRAP")}


def test_cvode_agrees_with_extrap_and_bdf(runs):
    # rtol = 1e-6, against EXTRAP at rtol 1e-11 and against each other: tau_m to 30 rtol, S_inf
    # and the steady profile to 0.2 rtol (measured: tau_m 2.6e-7 and 8.4e-6 relative, S_inf
    # 1e-8 and 4e-9 for CVODE; over the paper's 62 runs its worst S_inf is 2.5e-7)
    ic, ref, by_method = runs
    rtol = Solver().rtol
    for m, r in by_method.items():
        assert r.status == "steady", (m, r.trajectory.message)
        assert abs(r.S_inf - ref.S_inf) < 0.2 * rtol, m
        assert np.abs(r.phi_final - ref.phi_final).max() < 0.2 * rtol, m
        assert abs(r.tau_m / ref.tau_m - 1) < 30 * rtol, (m, r.tau_m, ref.tau_m)
    cv, bdf, ex = by_method["CVODE"], by_method["BDF"], by_method["EXTRAP"]
    for other in (bdf, ex):
        assert abs(cv.tau_m / other.tau_m - 1) < 60 * rtol
        assert abs(cv.S_inf - other.S_inf) < 0.4 * rtol
        assert np.abs(cv.phi_final - other.phi_final).max() < 0.4 * rtol


def test_cvode_error_follows_its_tolerance():
    # the transient to t_hat = 1 (unstable start, fixed output grid): the error of the profile
    # falls with rtol, roughly in proportion (measured slope ~0.9)
    model = SegregationModel(P)
    t_end = model.seconds_per_t_diff / model.t_hat_per_t_diff
    ref = simulate(P, ic="unstable", t_end=t_end, solver=Solver(rtol=1e-12, atol=1e-15))
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        r = simulate(
            P, ic="unstable", t_end=t_end, solver=Solver("CVODE", rtol=rtol, atol=rtol * 1e-3)
        )
        np.testing.assert_allclose(r.t, ref.t, rtol=1e-12)
        errs.append(np.abs(r.phi - ref.phi).max())
    slope = np.polyfit(np.log10([1e-5, 1e-7, 1e-9]), np.log10(errs), 1)[0]
    assert 0.7 < slope < 1.3, errs
    assert errs[-1] < 1e-6, errs


def test_cvode_records_and_counts():
    model = SegregationModel(P, Grid(250))
    phi0 = initial_profile("unstable", model.grid, 0.5)
    tr = integrate(model, phi0, Solver("CVODE"), None, lambda t, y, d: (y.min(), y.max(), y.mean()))
    assert tr.status == "steady", tr.message
    assert tr.t_steps.size == tr.n_steps + 1 == tr.S_steps.size == tr.dS_steps.size
    assert tr.observed.shape == (tr.n_steps + 1, 3)
    lo, hi, mean = tr.observed.T
    assert lo.min() >= -1e-9 and hi.max() <= 1 + 1e-9
    assert np.abs(mean - 0.5).max() < 1e-12
    # dS/dt at the steps is the exact rate: it matches the slope of S between close steps
    mid = np.gradient(tr.S_steps, tr.t_steps)
    k = slice(tr.n_steps // 2, tr.n_steps // 2 + 20)
    np.testing.assert_allclose(mid[k], tr.dS_steps[k], rtol=0.05, atol=1e-9)
    # one extra rhs per step for dS/dt, plus CVODE's own; Jacobians are the analytic ones
    assert tr.n_rhs > tr.n_steps and 0 < tr.n_jac < tr.n_steps


def test_cvode_t_end_gives_the_exact_output_grid():
    r0 = simulate(P, ic="stable")
    t_end = r0.t[-1] / 10
    r = simulate(P, ic="stable", t_end=t_end, method="CVODE")
    assert r.status == "t_end" and r.t.size == 201
    assert r.t[-1] == pytest.approx(t_end, rel=1e-12)
    assert r.trajectory.t_steps[-1] * r.model.seconds_per_t_diff == pytest.approx(t_end, rel=1e-12)
    assert np.isnan(r.S_inf)


def test_cvode_failures_are_reported():
    with pytest.raises(SolverError, match="maximum number of steps"):
        simulate(P, solver=Solver("CVODE", max_steps=5))
    with pytest.raises(SolverError, match="no steady state by"):
        simulate(P, solver=Solver("CVODE", t_max_diff=1e-3))
    # a non-finite rhs: test_solvers.py::test_nonfinite_state_is_reported


def test_cvode_declares_what_it_is():
    m = METHODS["CVODE"]
    assert (m.engine, m.order, m.implicit, m.uses_jacobian, m.fixed_order) == (
        "cvode",
        5,
        True,
        True,
        False,
    )
    assert m.missing() is None


def test_missing_extra_is_a_parameter_error_naming_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "sksundae", None)  # import sksundae now fails
    with pytest.raises(ParameterError, match=r"pip install 'granmix\[cvode\]'"):
        Solver(method="CVODE")
    Solver(method="BDF")  # the others are unaffected
