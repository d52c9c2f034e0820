"""Temporal accuracy of every integrator, measured: order, tolerance proportionality, cost.

What is asserted, and why:

- EXTRAP, driven with fixed steps H (``fixed_step_solution``: the engine's own step, no error
  control), converges at its declared order 5 in the non-stiff regime, H rho(J) <~ 1
  (rho(J): the spectral radius of the Jacobian). In the stiff regime where the adaptive engine
  actually works (H rho(J) ~ 10-1000 at nz = 100..250), extrapolated linearly implicit Euler
  shows the well-known order reduction: the measured order is ~3, asserted in [2.5, 4.5] (an
  inexact or lagged Jacobian would drop it towards 1).
- Adaptive methods (all five) control a local error per step, so what they promise is
  tolerance proportionality: the global error at a fixed t_end is err ~ C rtol^p with p close
  to 1 (error per step control gives p = q/(q+1) for an order-q method in the asymptotic
  regime, 0.8-0.85 for q = 4-5; Radau over-delivers at tight tolerances). Asserted:
  0.7 <= p <= 1.35 and err <= 3 rtol over rtol = 1e-4 .. 1e-8 (atol = 1e-3 rtol).
- Cost of a standard run (R_d = 2, unstable start, nz = 250, default tolerances, to steady
  state; RK45, stability-limited at ~10^5 steps, only to t_hat = 0.25): accepted steps and rhs
  calls below bounds ~20 % above today's counts, as scipy's own ``nfev < N`` tests do, with the
  result checked too (a cheaper but wrong run must not pass).
"""

from __future__ import annotations

import numpy as np
import pytest

from granmix import METHODS, Grid, Parameters, SegregationModel, Solver, initial_profile, simulate
from granmix.solvers import integrate
from granmix.solvers.extrap import fixed_step_solution

P = Parameters(size_ratio=2.0)


def fitted_order(x, err):
    """Slope of log(err) against log(x)."""
    return float(np.polyfit(np.log(x), np.log(err), 1)[0])


def extrap_fixed_step_errors(nz, phi0, t_end, steps, n_ref=4096):
    model = SegregationModel(P, Grid(nz))
    form = model.fast_form()
    ref = fixed_step_solution(phi0, form, t_end / n_ref, n_ref)
    errs = [np.abs(fixed_step_solution(phi0, form, t_end / n, n) - ref).max() for n in steps]
    rho = np.abs(np.linalg.eigvals(model.jacobian(phi0).toarray())).max()
    return np.asarray(errs), rho * t_end / np.asarray(steps, dtype=float)


def test_extrap_has_its_declared_order_in_the_non_stiff_regime():
    # nz = 16, unstable start, to t_D = 0.05 with H rho(J) = 1.2, 0.6, 0.3: measured 5.16
    nz, steps = 16, [64, 128, 256]
    phi0 = initial_profile("unstable", Grid(nz), 0.5)
    errs, h_rho = extrap_fixed_step_errors(nz, phi0, 0.05, steps)
    assert h_rho[0] < 1.5 and np.all(errs > 1e-12), (errs, h_rho)  # above round-off
    order = -fitted_order(steps, errs)
    assert abs(order - METHODS["EXTRAP"].order) < 0.5, (order, errs)


def test_extrap_order_in_the_stiff_regime():
    # nz = 100, smooth start, to t_hat = 0.5 with H rho(J) = 111 .. 14: measured 3.37
    nz, steps = 100, [16, 32, 64, 128]
    z = Grid(nz).centres
    model = SegregationModel(P, Grid(nz))
    errs, h_rho = extrap_fixed_step_errors(
        nz, 0.5 + 0.3 * np.cos(np.pi * z), 0.5 / model.t_hat_per_t_diff, steps
    )
    assert h_rho[-1] > 10, h_rho  # stiff all along
    order = -fitted_order(steps, errs)
    assert 2.5 <= order <= 4.5, (order, errs)


@pytest.fixture(scope="module")
def transient():
    """R_d = 2, unstable start, nz = 100, to t_hat = 1, and a reference (EXTRAP, rtol 1e-13;
    Radau at rtol 1e-12 agrees to 1.2e-13)."""
    model = SegregationModel(P, Grid(100))
    phi0 = initial_profile("unstable", model.grid, 0.5)
    t_end = 1.0 / model.t_hat_per_t_diff
    ref = integrate(model, phi0, Solver(rtol=1e-13, atol=1e-16), t_end).phi[-1]
    return model, phi0, t_end, ref


RTOLS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8]


@pytest.mark.parametrize("method", list(METHODS))
def test_global_error_is_proportional_to_the_tolerance(method, transient):
    # measured p (max err/rtol): EXTRAP 0.85 (0.10), BDF 0.82 (0.25), Radau 1.26 (0.017),
    # RK45 1.11 (0.042; its steps are stability-limited, so its error is far below rtol and
    # irregular), CVODE 0.85 (1.13)
    if METHODS[method].missing():
        pytest.skip(METHODS[method].missing())
    model, phi0, t_end, ref = transient
    errs = []
    for rtol in RTOLS:
        tr = integrate(model, phi0, Solver(method, rtol=rtol, atol=1e-3 * rtol), t_end)
        assert tr.status == "t_end", tr.message
        errs.append(np.abs(tr.phi[-1] - ref).max())
    errs = np.asarray(errs)
    p = fitted_order(RTOLS, errs)
    assert 0.7 <= p <= 1.35, (method, p, errs)
    assert np.all(errs <= 3 * np.asarray(RTOLS)), (method, errs / RTOLS)


#: accepted steps and rhs calls of the standard run: (bound, measured 2026-12 with scipy 1.17.1,
#: scikit-sundae 1.2.0) for each; RK45 to t_hat = 0.25 only
COST = {
    "EXTRAP": ((210, 173), (2300, 1904)),
    "BDF": ((550, 453), (2000, 1643)),
    "Radau": ((360, 298), (3100, 2567)),
    "CVODE": ((980, 818), (2400, 1975)),
    "RK45": ((2400, 1989), (16500, 13731)),
}


@pytest.mark.parametrize("method", list(METHODS))
def test_cost_of_a_standard_run(method):
    if METHODS[method].missing():
        pytest.skip(METHODS[method].missing())
    (max_steps, _), (max_rhs, _) = COST[method]
    if method == "RK45":
        model = SegregationModel(P)
        t_end = 0.25 * model.seconds_per_t_diff / model.t_hat_per_t_diff
        run = simulate(P, ic="unstable", nz=250, method=method, t_end=t_end)
        assert run.status == "t_end"
    else:
        run = simulate(P, ic="unstable", nz=250, method=method)
        assert run.status == "steady"
        assert abs(run.S_inf - run.S_inf_exact) < 1e-4  # the nz = 250 spatial error is 1e-5
        assert run.tau_m_hat == pytest.approx(0.62539, rel=1e-4)
    tr = run.trajectory
    assert tr.n_steps <= max_steps, (method, tr.n_steps)
    assert tr.n_rhs <= max_rhs, (method, tr.n_rhs)
