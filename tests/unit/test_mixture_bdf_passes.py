"""The NDF loop's passes (:mod:`granmix.solvers.mixture_bdf`): the updates exact, the norms
numpy's to round-off, the maximum with NaN and infinity kept; and its Newton iteration reports a
residual that is not finite."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import Mixture, Parameters
from granmix.runs.mixture import _prepare
from granmix.solvers import mixture_bdf as bdf
from granmix.solvers import mixture_compiled as mc
from granmix.solvers.mixture_kernels import _ev, _factor, _work_nb

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("shape", [(9, 250), (2, 7), (1, 1), (3, 5)])
def test_update_and_the_norms(shape):
    y, d, dy = RNG.normal(size=(3, *shape))
    wt = RNG.uniform(1e3, 1e9, shape)
    y0, d0 = y.copy(), d.copy()
    bdf._update(y, d, dy)
    assert np.array_equal(y, y0 + dy) and np.array_equal(d, d0 + dy)
    # the norms' sums run in the compiler's order: round-off from numpy's
    ref = np.sqrt(np.mean((dy * wt) ** 2))
    assert bdf._norm(dy, wt) == pytest.approx(ref, rel=1e-14)
    assert bdf._scaled_norm(dy, 0.3, wt) == pytest.approx(np.sqrt(np.mean((0.3 * dy * wt) ** 2)),
                                                          rel=1e-14)  # fmt: skip


@pytest.mark.parametrize("shape", [(9, 250), (2, 7), (1, 3)])
def test_error_sets_the_weights_and_is_the_norm(shape):
    y, d = RNG.normal(size=(2, *shape))
    wt = np.empty(shape)
    ec, rtol, atol = 1.0 / 6.0, 1e-6, 1e-9
    got = bdf._error(y, d, ec, rtol, atol, wt)
    # the compiled weights may fuse rtol |y| + atol into one rounding
    np.testing.assert_allclose(wt, 1.0 / (atol + rtol * np.abs(y)), rtol=4e-16)
    assert got == bdf._scaled_norm(d, ec, wt)


@pytest.mark.parametrize("special", [None, np.nan, -np.nan, np.inf, -np.inf, -0.0, 5e-324])
@pytest.mark.parametrize("at", [0, 3, 2249])
def test_max_abs_is_numpys_with_nan_and_inf_kept(special, at):
    x = RNG.normal(size=(9, 250))
    if special is not None:
        x.reshape(-1)[at] = special
    got = bdf._max_abs(x)
    ref = np.max(np.abs(x))
    assert (np.isnan(got) and np.isnan(ref)) or got == ref
    assert bdf._max_abs(np.zeros((2, 3))) == 0.0 and bdf._max_abs(-np.full((1, 1), 2.5)) == 2.5


@pytest.mark.parametrize("where", [None, 0, 5, 2249])
def test_derivative_is_the_corrector_rate_and_the_largest_change(where):
    psi, d, a, b = RNG.normal(size=(4, 9, 250))
    f, diff = np.empty((2, 9, 250))
    if where is not None:
        a.reshape(-1)[where] = np.nan
    big = bdf._derivative(psi, d, 3.0, a, b, f, diff)
    np.testing.assert_array_equal(f, (psi + d) * 3.0)
    if where is None:
        assert big == np.max(np.abs(a - b))
    else:
        assert np.isnan(big)


def test_newton_gives_up_on_a_residual_that_is_not_finite():
    mix = Mixture([50e-6, 70e-6, 100e-6, 143e-6], [0.2, 0.3, 0.3, 0.2])
    case = _prepare(Parameters(), mix, "mixed", 40, "EXTRAP", None, None, None, None)
    kern = mc._bound(case.model, case.phi0)
    y0 = np.ascontiguousarray(case.phi0[:-1])
    m, nz = y0.shape
    work = _work_nb(m, m + 1, nz)
    jac = np.empty((3, nz, m, m))
    f = np.empty((m, nz))
    _ev(y0, kern.args, True, f, jac[0], jac[1], jac[2], work)
    fac = mc._factors(m, nz)
    assert _factor(jac[0], jac[1], jac[2], 1e-3, fac[0], fac[1], fac[2], fac[3])
    wt = np.full((m, nz), 1e3)
    bufs = [np.empty((m, nz)) for _ in range(5)]
    psi = np.zeros((m, nz))
    ok, its, _ = bdf._newton(kern.args, y0, psi, 1e-3, wt, 0.01, 1.0, 1.0, 4, fac, jac, work,
                             *bufs, np.inf)  # fmt: skip
    assert ok and its >= 1
    # an absolute bound on the remaining error that round-off cannot meet: not converged
    ok, its, _ = bdf._newton(kern.args, y0, psi, 1e-3, wt, 0.01, 1.0, 1.0, 4, fac, jac, work,
                             *bufs, 1e-300)  # fmt: skip
    assert not ok and its == 4
    psi[2, 7] = np.inf
    ok, its, _ = bdf._newton(kern.args, y0, psi, 1e-3, wt, 0.01, 1.0, 1.0, 4, fac, jac, work,
                             *bufs, np.inf)  # fmt: skip
    assert not ok and its == 1
