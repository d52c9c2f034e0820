"""Exact steady states of the phi-dependent closure, checked without and with time stepping."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp
from scipy.special import expit

from granmix import Parameters, exact_steady_state, make_closure, simulate, theory
from granmix.diagnostics import mixing_layer


def cell_averages(exact, grid):
    return -np.diff(exact._H(exact.logit(grid.faces))) / grid.dz


@pytest.mark.parametrize("size_ratio", [1.1, 2.0, 3.2, 5.0])
@pytest.mark.parametrize("k", [0.5, 0.25])
def test_exact_state_solves_the_ode_and_conserves_mass(size_ratio, k):
    p = Parameters(size_ratio=size_ratio, small_fraction=k)
    closure = make_closure(p)
    ex = exact_steady_state(closure)
    # the profile solves d phi/dz = -Pe(phi) phi (1 - phi), i.e. du/dz = -Pe(phi) for the logit
    # u = ln(phi/(1-phi)) (precise where phi is within 1e-30 of 1): integrate it independently
    sol = solve_ivp(
        lambda z, u: -closure.peclet(expit(u), z),
        (0, 1),
        [float(ex.logit(0.0))],
        rtol=1e-12,
        atol=1e-12,
        dense_output=True,
    )
    z = np.linspace(0, 1, 41)
    np.testing.assert_allclose(ex.logit(z), sol.sol(z)[0], rtol=1e-9, atol=1e-9)
    mass, _ = quad(lambda x: float(ex.profile(x)), 0, 1, epsabs=1e-13, limit=200)
    assert mass == pytest.approx(k, abs=1e-11)
    var, _ = quad(lambda x: float(ex.profile(x)) ** 2, 0, 1, epsabs=1e-13, limit=200)
    assert ex.S_inf == pytest.approx((var - k**2) / (k * (1 - k)), abs=1e-10)


def test_no_feedback_gives_the_logistic():
    p = Parameters(size_ratio=2.0, E=0.0)
    ex = exact_steady_state(make_closure(p))
    pe = make_closure(p).Pe
    z = np.linspace(0, 1, 11)
    np.testing.assert_allclose(ex.profile(z), theory.logistic_profile(z, pe), atol=1e-13)
    assert ex.S_inf == pytest.approx(float(theory.segregation_steady(pe)), abs=1e-13)
    z1, z2, d = ex.mixing_layer()
    assert d == pytest.approx(theory.PE_CRITICAL / pe, rel=1e-10)
    assert (z1 + z2) / 2 == pytest.approx(0.5, abs=1e-12)


def test_exact_mixing_layer_against_curvature_of_fine_sample():
    ex = exact_steady_state(make_closure(Parameters(size_ratio=2.0)))
    z1, z2, d = ex.mixing_layer()
    n = 20000
    zc = (np.arange(n) + 0.5) / n
    assert mixing_layer(ex.profile(zc)) == pytest.approx((z1, z2, d), abs=2e-6)


def test_wide_layer_spans_the_domain_below_rc():
    rc, _ = theory.critical_size_ratio(Parameters())
    ex = exact_steady_state(make_closure(Parameters(size_ratio=1.1)))
    assert ex.mixing_layer() == (0.0, 1.0, 1.0)
    ex = exact_steady_state(make_closure(Parameters(size_ratio=rc + 0.2)))
    assert ex.mixing_layer()[2] < 1.0


def test_extreme_peclet_is_finite():
    # Pe(phi = 0) ~ 1600: phi at the walls is within 1e-300 of 0 and 1
    ex = exact_steady_state(make_closure(Parameters(size_ratio=10.0)))
    z = np.linspace(0, 1, 101)
    phi = ex.profile(z)
    assert np.all(np.isfinite(phi)) and np.all(np.diff(phi) <= 0)
    assert 0.99 < ex.S_inf < 1.0


@pytest.mark.parametrize("ic", ["stable", "unstable"])
def test_time_stepped_steady_state_matches_exact_at_nz250(ic):
    r = simulate(Parameters(size_ratio=2.0), ic=ic, nz=250)
    exact = cell_averages(r.exact, r.grid)
    err = np.abs(r.phi_final - exact).max()
    # central scheme: error ~ C dz^2 with C ~ 4 here (measured 6.7e-5 at nz = 250)
    assert err < 1e-4
    assert abs(r.S_inf - r.S_inf_exact) < 1e-4
    assert abs(r.delta_m - r.delta_m_exact) < 5e-4


@pytest.mark.parametrize("size_ratio", [2.0, 3.2])
def test_spatial_order_of_steady_state(size_ratio):
    errors, s_err = [], []
    nzs = [125, 250, 500, 1000, 2000]
    for nz in nzs:
        r = simulate(Parameters(size_ratio=size_ratio), ic="stable", nz=nz)
        errors.append(np.abs(r.phi_final - cell_averages(r.exact, r.grid)).max())
        s_err.append(abs(r.S_inf - r.S_inf_exact))
    order = np.polyfit(np.log(nzs), -np.log(errors), 1)[0]
    order_s = np.polyfit(np.log(nzs), -np.log(s_err), 1)[0]
    assert order >= 1.9, errors
    assert order_s >= 1.9, s_err


# ---------------------------------------------------------------------- one solver, many cases
MIXED_CASES = [
    Parameters(size_ratio=2.0),
    Parameters(size_ratio=1.0, small_fraction=0.4),  # nothing segregates
    Parameters(size_ratio=3.2, small_fraction=0.3, E=0.0),
    Parameters(size_ratio=2.0, closure="constant"),
    Parameters(size_ratio=2.0, pressure="overburden"),
    Parameters(size_ratio=1.5, pressure="lithostatic", small_fraction=0.6),
    Parameters(size_ratio=1.2, d_large=1e-3, closure="schlick2015"),
    Parameters(size_ratio=1.2, d_large=1e-3, closure="schlick2015", pressure="overburden"),
]


def test_steady_states_of_many_cases_are_the_single_case_states():
    # the vectorised solver (first axis = cases, closed-form and separable cases together) and
    # its views of one case (exact_steady_state: a batch of one) give the same states
    from granmix.exact.steady import SteadyStates

    states = SteadyStates([make_closure(p) for p in MIXED_CASES])
    kinds = [r.split(":")[0] for r in states.reason]
    assert kinds == ["closed form", "uniform", "closed form", "closed form"] + ["separable"] * 4
    z = np.linspace(0, 1, 37)
    z1, z2, dm = states.mixing_layer()
    profiles, cells = states.profile(z), states.cell_averages(40)
    for i, p in enumerate(MIXED_CASES):
        one = exact_steady_state(make_closure(p))
        if p.size_ratio == 1.0:
            assert one is None and states[i].S_inf == 0.0
            assert (states.S_inf[i], z1[i], z2[i], dm[i]) == (0.0, 0.0, 1.0, 1.0)
            np.testing.assert_array_equal(profiles[i], p.small_fraction)
            continue
        assert type(one) is type(states[i])
        assert states.S_inf[i] == pytest.approx(one.S_inf, abs=1e-13)
        assert (z1[i], z2[i], dm[i]) == pytest.approx(one.mixing_layer(), abs=1e-12)
        np.testing.assert_allclose(profiles[i], one.profile(z), rtol=0, atol=1e-13)
        np.testing.assert_allclose(cells[i], one.cell_averages(40), rtol=0, atol=1e-13)
        np.testing.assert_allclose(cells[i], states[i].cell_averages(40), rtol=0, atol=1e-13)


def test_separable_edges_agree_with_the_closed_form():
    # the two edge finders (quadrature path: zeros of phi''' on a grid, refined; closed form:
    # roots of the quartic (g^2)'' = 0) agree where both apply: uniform pressure
    from granmix.exact.steady import SeparableSteadyState

    for r, k in ((1.5, 0.5), (2.0, 0.35), (3.2, 0.5)):
        c = make_closure(Parameters(size_ratio=r, small_fraction=k))
        closed, sep = exact_steady_state(c), SeparableSteadyState(c, k)
        assert sep.mixing_layer() == pytest.approx(closed.mixing_layer(), abs=1e-13)
        assert sep.S_inf == pytest.approx(closed.S_inf, abs=1e-14)


def test_capabilities_not_names():
    # a renamed copy of a registry closure has the same closed form; a closure that gives only
    # kappa and steady_G (no stackable form) is solved by the damped quadrature path
    from granmix.closures import ClosurePeclet, Trewhela2021
    from granmix.exact.steady import ExactSteadyState, SeparableSteadyState

    class Renamed(Trewhela2021):
        name = "renamed"

    class OwnG(Trewhela2021):
        name = "own_g"

        def _peclet_form(self):
            return ClosurePeclet(self)

        def kappa(self, phi):
            a, b = self.peclet_coefficients()
            return a + b * (1.0 - np.asarray(phi, dtype=float))

        def steady_G(self, u):
            a, b = self.peclet_coefficients()
            c = a + b
            return (
                np.log(expit(u)) / c
                - np.log(expit(-u)) / a
                + b / (a * c) * np.log(c - b * expit(u))
            )

    p = Parameters(size_ratio=2.0, small_fraction=0.4)
    ref = exact_steady_state(make_closure(p))
    renamed = exact_steady_state(Renamed(p))
    assert isinstance(renamed, ExactSteadyState) and renamed == ref
    own = OwnG(p)
    assert not own.has_closed_form_steady_state and not own.peclet_form().monotone
    sep = exact_steady_state(own)
    assert isinstance(sep, SeparableSteadyState)
    z = np.linspace(0, 1, 51)
    np.testing.assert_allclose(sep.profile(z), ref.profile(z), rtol=0, atol=1e-11)
    assert sep.S_inf == pytest.approx(ref.S_inf, abs=1e-11)
    assert sep.mixing_layer() == pytest.approx(ref.mixing_layer(), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(min_value=1e-9, max_value=1 - 1e-9),
    st.floats(min_value=1.0, max_value=30.0),
    st.sampled_from(["trewhela2021", "constant"]),
)
def test_exact_outputs_lie_in_their_ranges_for_any_composition(k, rd, closure):
    # K near 0 or 1 puts the logistic's steepest point beyond a wall: the closed-form edges must
    # not be reported there (they gave delta_m_exact = -0.375 at K = 1e-6)
    ex = exact_steady_state(
        make_closure(Parameters(size_ratio=rd, small_fraction=k, closure=closure))
    )
    if ex is None:
        return
    z1, z2, delta = ex.mixing_layer()
    assert 0.0 <= z1 <= z2 <= 1.0 and 0.0 <= delta <= 1.0
    assert 0.0 <= ex.S_inf <= 1.0


@pytest.mark.parametrize("k", [1e-6, 0.01, 0.05, 0.95, 0.999999])
def test_exact_mixing_layer_matches_the_curvature_method_near_pure_compositions(k):
    p = Parameters(small_fraction=k)
    ex = exact_steady_state(make_closure(p))
    run = simulate(p, nz=2000)
    assert np.allclose(ex.mixing_layer(), run.mixing_layer, atol=2e-3)
