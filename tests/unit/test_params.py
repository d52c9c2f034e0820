"""Parameters: Table 1 defaults, derived quantities, the paper's numbers, validation."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from granmix import ParameterError, Parameters, make_closure, theory
from granmix.closures import CLOSURE_REGISTRY
from granmix.params import CLOSURES

CHOICES = ("closure", "pressure", "shear")


def test_table1_defaults():
    p = Parameters()
    assert (p.mu1, p.mu2, p.I0, p.mu_w) == (0.342, 0.557, 0.069, 0.8)
    assert (p.p0, p.u0, p.d_large, p.phi_solid, p.rho_grain) == (1000.0, 1.0, 143e-6, 0.6, 2500.0)
    assert (p.A, p.B, p.E, p.small_fraction) == (0.108, 0.374, 2.096, 0.5)


def test_layer_height_matches_paper():
    # h = (mu_w/mu1 - 1) p0 / (rho g Phi) = 0.0910 m
    h = Parameters().layer_height
    assert round(h, 4) == 0.0910
    assert h == pytest.approx((0.8 / 0.342 - 1) * 1000 / (2500 * 9.81 * 0.6), rel=1e-15)


def test_derived_quantities():
    p = Parameters(size_ratio=2.5)
    assert p.d_small == pytest.approx(143e-6 / 2.5)  # d_s = d_l / R_d (the table's slip)
    assert p.shear_rate == pytest.approx(1.0 / p.layer_height)
    assert p.chi_d == pytest.approx(1.5 / 2.5)


def test_peclet_at_rd2():
    # Table 1 exactly gives Pe(R_d = 2, phi = 1/2) = 15.8295. The paper prints 15.85, which is
    # what E rounded to 2.1 gives (15.845): P0 = B (mu_w/mu1 - 1)/(A Phi) = 7.7292 and
    # Pe = P0 (1 + E/2). We test the value Table 1 implies, not the printed one.
    pe = make_closure(Parameters(size_ratio=2.0)).Pe
    assert pe == pytest.approx(15.8295, abs=5e-5)
    assert make_closure(Parameters(size_ratio=2.0, E=2.1)).Pe == pytest.approx(15.845, abs=5e-4)


def test_peclet_closed_form_equals_closure_ratio():
    for r in (1.1, 2.0, 3.7, 5.0):
        p = Parameters(size_ratio=r)
        c = make_closure(p)
        p0 = p.B * p.rho_grain * p.g * p.layer_height / (p.A * p.p0)
        for phi in (0.0, 0.3, 1.0):
            expect = p0 * ((r - 1) + p.E * (1 - phi) * (r - 1) ** 2)
            assert float(c.peclet(np.array([phi]))[0]) == pytest.approx(expect, rel=1e-13)


def test_critical_size_ratio_and_peclet():
    assert theory.PE_CRITICAL == pytest.approx(2.634, abs=5e-4)
    rc, rneg = theory.critical_size_ratio(Parameters())
    assert rc == pytest.approx(1.2664, abs=5e-5)
    assert rneg == pytest.approx(-0.2206, abs=5e-5)
    # R_c is where Pe(K) = Pe_c
    assert make_closure(Parameters(size_ratio=rc)).Pe == pytest.approx(theory.PE_CRITICAL)


def test_study_peclet_range():
    # "0.8 <= Pe <= 200" over R_d = 1.1 ... 5.0
    pes = [make_closure(Parameters(size_ratio=r)).Pe for r in np.arange(1.1, 5.01, 0.1)]
    assert 0.8 <= min(pes) < 0.9 and 150 < max(pes) <= 200


def test_monodisperse_is_valid():
    c = make_closure(Parameters(size_ratio=1.0))
    assert c.Pe == 0.0 and c.f_ref == 0.0 and c.D_ref > 0


def test_frozen_and_replace():
    p = Parameters()
    with pytest.raises(AttributeError):
        p.size_ratio = 3.0
    q = p.replace(size_ratio=3.0)
    assert q.size_ratio == 3.0 and p.size_ratio == 2.0


def test_closure_names_match_registry():
    assert set(CLOSURES) == set(CLOSURE_REGISTRY)


def test_from_mapping():
    p = Parameters.from_mapping({"p0": "500", "size_ratio": 3, "closure": "constant"})
    assert p.p0 == 500.0 and p.size_ratio == 3.0 and p.closure == "constant"
    with pytest.raises(ParameterError, match="unknown parameter 'P0'"):
        Parameters.from_mapping({"P0": 1})
    with pytest.raises(ParameterError, match="p0 must be a real number"):
        Parameters.from_mapping({"p0": "abc"})


BAD = [
    ({"size_ratio": 0.99}, r"size_ratio=0.99 is outside the accepted range \[1, inf\)"),
    ({"size_ratio": float("nan")}, "size_ratio must be finite"),
    ({"d_large": 0.0}, r"d_large=0 is outside the accepted range \(0, inf\)"),
    ({"d_large": -1e-4}, "d_large=-0.0001 is outside"),
    ({"rho_grain": -2500}, "rho_grain=-2500 is outside"),
    ({"g": 0}, r"g=0 is outside the accepted range \(0, inf\)"),
    ({"p0": float("inf")}, "p0 must be finite"),
    ({"u0": 0}, "u0=0 is outside"),
    ({"A": 0}, "A=0 is outside"),
    ({"B": -0.1}, "B=-0.1 is outside"),
    ({"E": -0.5}, r"E=-0.5 is outside the accepted range \[0, inf\)"),
    ({"phi_solid": 0.0}, r"phi_solid=0 is outside the accepted range \(0, 1\]"),
    ({"phi_solid": 1.2}, "phi_solid=1.2 is outside"),
    ({"mu_w": 0.3}, "mu_w=0.3 must exceed mu1=0.342"),
    ({"mu_w": 0.342}, "no flowing layer"),
    ({"small_fraction": 0.0}, r"small_fraction=0 is outside the accepted range \(0, 1\)"),
    ({"small_fraction": 1.0}, "small_fraction=1 is outside"),
    ({"closure": "magic"}, "closure='magic' is not known"),
    ({"size_ratio": "2"}, "size_ratio must be a real number"),
    ({"size_ratio": True}, "size_ratio must be a real number"),
    ({"mu2": 0.3}, "mu2=0.3 must exceed mu1"),
]


@pytest.mark.parametrize("kwargs, message", BAD)
def test_bad_parameters_rejected(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        Parameters(**kwargs)


@given(st.floats(max_value=1.0, exclude_max=True, allow_nan=False))
def test_size_ratio_below_one_rejected(r):
    with pytest.raises(ParameterError, match="size_ratio"):
        Parameters(size_ratio=r)


@given(st.floats(min_value=1.0, max_value=50.0))
def test_size_ratio_at_least_one_accepted(r):
    assert Parameters(size_ratio=r).size_ratio == r


@given(
    st.sampled_from(["d_large", "rho_grain", "g", "p0", "u0", "A", "B", "shear_band_width", "C_s"]),
    st.floats(max_value=0.0),
)
def test_nonpositive_rejected(name, value):
    with pytest.raises(ParameterError, match=name):
        Parameters(**{name: value})


@given(
    st.sampled_from([n for n in Parameters.field_names() if n not in CHOICES]),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
def test_nonfinite_rejected(name, value):
    with pytest.raises(ParameterError, match=f"{name} must be finite"):
        Parameters(**{name: value})


@pytest.mark.parametrize("name", CHOICES)
@pytest.mark.parametrize("value", ["", "nope", 3, None])
def test_unknown_choice_rejected(name, value):
    with pytest.raises(ParameterError, match=f"{name}=.* is not known; choose one of"):
        Parameters(**{name: value})


def test_choices_from_strings():
    p = Parameters.from_mapping({"pressure": "lithostatic", "shear": " band ", "C_s": "0.3"})
    assert (p.pressure, p.shear, p.C_s) == ("lithostatic", "band", 0.3)


@given(st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0)))
def test_small_fraction_outside_unit_interval_rejected(k):
    with pytest.raises(ParameterError, match="small_fraction"):
        Parameters(small_fraction=k)


@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
@pytest.mark.parametrize("k", [0.5, 0.3])
def test_critical_size_ratio_gives_pe_c_for_every_closure(closure, k):
    p = Parameters(closure=closure, small_fraction=k)
    rc, _ = theory.critical_size_ratio(p)
    assert rc > 1.0
    assert make_closure(p.replace(size_ratio=rc)).Pe == pytest.approx(theory.PE_CRITICAL, rel=1e-9)


@pytest.mark.parametrize(
    "kwargs, what",
    [
        ({"g": 1e-320}, "layer height"),
        ({"phi_solid": 1e-300}, "layer height"),
        ({"mu_w": 1e300}, "layer height"),
        ({"u0": 1e-300}, "shear rate"),
        ({"size_ratio": 1e300}, "small-grain diameter"),
    ],
)
def test_derived_scales_out_of_reach_rejected_at_construction(kwargs, what):
    # each input is in range, but h, gdot or d_s over- or underflows: refused here, not later
    with pytest.raises(ParameterError, match=what):
        Parameters(**kwargs)


@given(
    st.sampled_from(["g", "p0", "u0", "rho_grain", "d_large", "phi_solid", "mu_w"]),
    st.floats(min_value=-300, max_value=300),
)
def test_any_decade_gives_finite_derived_scales_or_a_parameter_error(name, exponent):
    value = 10.0**exponent
    if name == "phi_solid":
        value = min(value, 1.0)
    if name == "mu_w":
        value = 0.342 + value
    try:
        p = Parameters(**{name: value})
    except ParameterError:
        return
    for derived in (p.layer_height, p.shear_rate, p.d_small):
        assert math.isfinite(derived) and derived > 0


@pytest.mark.parametrize("values", [3, "size_ratio=2", [("size_ratio", 2)], None])
def test_from_mapping_refuses_a_non_mapping(values):
    with pytest.raises(ParameterError, match="mapping"):
        Parameters.from_mapping(values)
