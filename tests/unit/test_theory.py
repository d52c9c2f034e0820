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
