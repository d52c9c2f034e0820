"""Closed forms at extreme but valid values: large Pe is physics, not an overflow."""

from __future__ import annotations

import math

import numpy as np
import pytest

from granmix import Parameters, make_closure, simulate, theory


@pytest.mark.parametrize("pe, k", [(0.5, 0.5), (10.0, 0.3), (40.0, 0.8)])
def test_logistic_centre_matches_the_direct_formula_where_it_is_finite(pe, k):
    direct = (math.log(math.expm1(pe * k)) - math.log(-math.expm1(-pe * (1 - k)))) / pe
    assert theory.logistic_centre(pe, k) == pytest.approx(direct, rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("pe", [1e3, 1e5, 1e8])
@pytest.mark.parametrize("k", [1e-6, 0.5, 0.999])
def test_logistic_centre_at_large_pe_is_finite_and_tends_to_k(pe, k):
    zc = theory.logistic_centre(pe, k)
    assert math.isfinite(zc) and abs(zc - k) < 50.0 / pe
    s = theory.segregation_steady_logistic(pe, k)
    assert 0.0 <= s <= 1.0


def test_size_ratio_fifteen_gives_every_output():
    # R_d >= 14 overflowed expm1(Pe K) in logistic_centre (run.S_inf_theory, to_dataset, theory)
    p = Parameters(size_ratio=15.0)
    assert make_closure(p).Pe > 700
    run = simulate(p)
    ds = run.to_dataset()
    for name in ("S_inf", "S_inf_theory", "S_inf_exact", "delta_m_exact"):
        value = float(ds[name])
        assert np.isfinite(value) and 0.0 <= value <= 1.0, name


# ---------------------------------------------------------------------- Pe -> 0
def _spe_series(pe):
    """eq. (SPe) expanded: 1 - tanh(x)/x = x^2/3 - 2x^4/15 + 17x^6/315 - 62x^8/2835, x = Pe/4
    (the tanh series), i.e. Pe^2/48 - Pe^4/1920 + 17 Pe^6/1290240 - ...: the remainder is below
    1e-16 relative for Pe <= 1e-2."""
    x = pe / 4
    return x**2 / 3 - 2 * x**4 / 15 + 17 * x**6 / 315 - 62 * x**8 / 2835


@pytest.mark.parametrize("pe", [1e-12, 1e-9, 1e-6, 1e-4, 1e-2])
def test_spe_at_small_pe_is_its_series(pe):
    # 1 - (4/Pe) tanh(Pe/4) cancels to nothing here (it was switched to Pe^2/48 below 1e-8 and
    # lost up to 8 digits above)
    assert float(theory.segregation_steady(pe)) == pytest.approx(_spe_series(pe), rel=4e-16, abs=0)
    assert theory.segregation_steady_logistic(pe) == pytest.approx(
        _spe_series(pe), rel=1e-14, abs=0
    )


def test_spe_zero_monotone_and_the_closed_form_where_it_is_well_conditioned():
    assert float(theory.segregation_steady(0.0)) == 0.0
    assert theory.segregation_steady_logistic(0.0, 0.3) == 0.0
    pe = np.geomspace(1e-15, 1e3, 200)
    s = theory.segregation_steady(pe)
    assert np.all(np.diff(s) > 0) and np.all(s < 1)
    big = pe[pe >= 8]
    np.testing.assert_allclose(
        theory.segregation_steady(big), 1 - 4 / big * np.tanh(big / 4), rtol=4e-16
    )
    logistic = [theory.segregation_steady_logistic(p, 0.3) for p in pe]
    assert np.all(np.diff(logistic) > 0)


@pytest.mark.parametrize("k", [0.5, 0.3, 0.9, 1e-6])
@pytest.mark.parametrize("pe", [1e-12, 1e-8, 1e-3])
def test_mean_k_logistic_at_small_pe(pe, k):
    # the zero-flux profile phi' = -Pe phi (1 - phi) (eq. (dphidz_mix)) about its mean K:
    # Var = g0^2/12 + g0^3 g2/240 - g0^2 g1^2/720 + O(Pe^6), g = Pe phi (1 - phi) at K
    g0, g1, g2 = pe * k * (1 - k), pe * (1 - 2 * k), -2 * pe
    want = (g0**2 / 12 + g0**3 * g2 / 240 - g0**2 * g1**2 / 720) / (k * (1 - k))
    assert theory.segregation_steady_logistic(pe, k) == pytest.approx(want, rel=1e-10, abs=0)


@pytest.mark.parametrize("k", [0.5, 0.2, 0.97])
def test_logistic_agrees_with_the_exact_steady_state_of_the_constant_closure(k):
    # two independent routes: quadrature of the variance in the logit (theory) and the closed
    # form's wall moments (exact.steady)
    from granmix import exact_steady_state

    base = Parameters(closure="constant", small_fraction=k)
    pe0 = make_closure(base).Pe
    for pe in np.geomspace(1e-14, 500, 25):
        closure = make_closure(base.replace(B=base.B * pe / pe0))
        want = exact_steady_state(closure).S_inf
        got = theory.segregation_steady_logistic(closure.Pe, k)
        assert got == pytest.approx(want, rel=2e-13, abs=0), pe


def test_logistic_centre_at_small_pe_against_the_defining_equation():
    # exp(Pe z_c) = (e^{Pe K} - 1)/(1 - e^{-Pe (1 - K)}), evaluated in 50 digits
    from decimal import Decimal, getcontext

    getcontext().prec = 50
    for pe, k in ((1e-10, 0.5 + 1e-9), (1e-6, 0.3), (1e-3, 0.8), (2.0, 0.5 + 1e-12)):
        p, kk = Decimal(pe), Decimal(k)
        zc = ((p * kk).exp() - 1) / (1 - (-p * (1 - kk)).exp())
        want = float(zc.ln() / p)
        assert theory.logistic_centre(pe, k) == pytest.approx(want, rel=1e-14, abs=0)
    z = np.linspace(0, 1, 7)
    np.testing.assert_array_equal(theory.logistic_profile(z, 0.0, 0.3), 0.3)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: theory.logistic_centre(5.0, 0.0), "small_fraction"),
        (lambda: theory.logistic_centre(5.0, 1.0), "small_fraction"),
        (lambda: theory.logistic_centre(-1.0, 0.5), "pe"),
        (lambda: theory.logistic_centre(float("nan"), 0.5), "pe"),
        (lambda: theory.segregation_steady_logistic("x"), "pe"),
        (lambda: theory.logistic_profile([0.5], 1.0, 1.5), "small_fraction"),
        (lambda: theory.segregation_steady("x"), "pe"),
        (lambda: theory.peclet(Parameters(), phi="x"), "phi"),
        (lambda: theory.peclet(Parameters(), phi=1.5), "phi"),
        (lambda: theory.peclet(Parameters(), phi=-0.1), "phi"),
    ],
)
def test_theory_arguments_are_checked(call, name):
    from granmix import ParameterError

    with pytest.raises(ParameterError, match=name):
        call()


def test_peclet_at_a_composition():
    p = Parameters()
    a, b = make_closure(p).peclet_coefficients()
    assert theory.peclet(p, phi=0.25) == pytest.approx(a + 0.75 * b, rel=1e-15)
