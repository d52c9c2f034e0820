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


# ---------------------------------------------------------------------- Pe -> 0
def _small_pe_series(closure):
    r"""S_inf of a uniform-pressure steady state to O(Pe^4), from the zero-flux profile.

    At steady state eq. (phi_s_ndl) has zero flux, phi' = -g(phi) with g = kappa(phi) phi (1 - phi)
    (eq. (dphidz_mix) for constant Pe). Write g = lam g_hat, phi = K + lam psi1 + lam^2 psi2 +
    lam^3 psi3 + ..., zeta = z - 1/2, and fix each order's constant by int psi_n = 0 (the mean
    is K): psi1 = -g0 zeta, psi2 = (g0 g1/2)(zeta^2 - 1/12), psi3 = -(g0 g1^2/2)(zeta^3/3 -
    zeta/12) - g0^2 g2 zeta^3/6 (g_n = d^n g/d phi^n at K). psi_n has the parity of n, so the
    odd orders of Var = int (phi - K)^2 vanish and

        Var = g0^2/12 + (g0^3 g2/240 - g0^2 g1^2/720) + O(g^6).

    For the logistic of eq. (phisan) at K = 1/2 (g = Pe phi (1 - phi): g0 = Pe/4, g1 = 0,
    g2 = -2 Pe) this is S_inf = 4 Var = Pe^2/48 - Pe^4/1920, the expansion of eq. (SPe),
    1 - (4/Pe) tanh(Pe/4) = x^2/3 - 2 x^4/15 + ..., x = Pe/4. The remainder is O(Pe^4) relative.
    """
    k = closure.params.small_fraction
    form = closure.peclet_form()  # g and its derivatives by hand (differences would cost digits)
    if hasattr(form, "a"):  # kappa = a + b (1 - phi): g = c phi - (c + b) phi^2 + b phi^3
        a, b = float(form.a), float(form.b)
        c = a + b
        g = np.array(
            [
                c * k - (c + b) * k**2 + b * k**3,
                c - 2 * (c + b) * k + 3 * b * k**2,
                -2 * (c + b) + 6 * b * k,
            ]
        )
    else:  # schlick2015: kappa = P w, w = (1 - chi phi)^-2, g = P w q with q = phi (1 - phi)
        big, chi = float(form.P), float(form.chi)
        w = np.array([1.0, 2 * chi, 6 * chi**2]) / (1 - chi * k) ** np.array([2.0, 3.0, 4.0])
        q = np.array([k * (1 - k), 1 - 2 * k, -2.0])
        g = big * np.array(
            [q[0] * w[0], q[1] * w[0] + q[0] * w[1], q[2] * w[0] + 2 * q[1] * w[1] + q[0] * w[2]]
        )
    g0, g1, g2 = g
    var = g0**2 / 12 + (g0**3 * g2 / 240 - g0**2 * g1**2 / 720)
    return var / (k * (1 - k))


def _at_pe(base, pe):
    """``base`` with its Pe(K) scaled to ``pe`` (Pe is proportional to B, or to C_s)."""
    pe0 = make_closure(base).Pe
    if base.closure == "schlick2015":
        return base.replace(C_s=base.C_s * pe / pe0)
    return base.replace(B=base.B * pe / pe0)


SMALL_PE_CASES = [
    Parameters(),  # the paper's closure, K = 1/2
    Parameters(small_fraction=0.2),
    Parameters(closure="constant", small_fraction=0.7),  # the logistic, eq. (phisan)
    Parameters(size_ratio=4.0, small_fraction=1e-6),
    Parameters(closure="schlick2015", small_fraction=0.35),  # separable, about phi = K
]


@pytest.mark.parametrize("base", SMALL_PE_CASES, ids=lambda p: f"{p.closure}-K{p.small_fraction}")
@pytest.mark.parametrize("pe", [1e-3, 1e-5, 1e-8, 1e-10, 1e-12])
def test_small_pe_segregation_matches_its_series(base, pe):
    # the offset form z_hat = z0 - G(u) lost every digit here (S_inf = 2.3e-5 for 3.7e-23 at
    # Pe = 4e-11), and mean (1 - mean) - int phi (1 - phi) cancels to 1e-16-sized noise
    closure = make_closure(_at_pe(base, pe))
    ex = exact_steady_state(closure)
    assert ex.S_inf == pytest.approx(_small_pe_series(closure), rel=1e-10, abs=0)


def test_zero_pe_is_the_uniform_state():
    from granmix.exact.steady import SteadyStates, UniformSteadyState

    for p in (Parameters(size_ratio=1.0), Parameters(size_ratio=1.0, small_fraction=0.3)):
        states = SteadyStates([make_closure(p)])
        assert isinstance(states[0], UniformSteadyState)
        assert states.S_inf[0] == 0.0 and states.mixing_layer() == (0.0, 1.0, 1.0)
        np.testing.assert_array_equal(states.cell_averages(50), p.small_fraction)


def _variance_of_pi(depth):
    """Var of Pi(z_hat) over the layer: by quadrature where Pi is bounded (overburden); for
    lithostatic pressure Pi = -ln(1 - z)/beta, an exponential variable over beta: 1/beta^2."""
    from scipy.integrate import quad

    if not depth.is_bounded:
        return 1.0 / float(depth.c1) ** 2
    mean = quad(lambda z: float(depth.Pi(z)), 0, 1, epsabs=0, epsrel=1e-13)[0]
    return quad(lambda z: (float(depth.Pi(z)) - mean) ** 2, 0, 1, epsabs=0, epsrel=1e-13)[0]


@pytest.mark.parametrize("pressure", ["overburden", "lithostatic"])
@pytest.mark.parametrize("pe", [1e-9, 1e-12])
def test_small_pe_with_depth_dependent_pressure(pressure, pe):
    # leading order with depth: phi' = -pi(z) g(phi) gives psi1 = -g0 (Pi(z) - mean of Pi), so
    # S_inf -> g0^2 Var(Pi)/(K (1 - K)); the next order is O(Pe) relative (no parity symmetry)
    k = 0.4
    closure = make_closure(_at_pe(Parameters(pressure=pressure, small_fraction=k), pe))
    g0 = float(closure.kappa(np.array([k]))[0]) * k * (1 - k)
    want = g0**2 * _variance_of_pi(closure.depth_form()) / (k * (1 - k))
    assert exact_steady_state(closure).S_inf == pytest.approx(want, rel=100 * pe, abs=0)


PE_GRID = np.geomspace(1e-15, 1e3, 61)


@pytest.mark.parametrize(
    "base",
    [
        Parameters(),
        Parameters(small_fraction=0.2),
        Parameters(closure="constant", small_fraction=0.9),
    ],
    ids=["paper", "K0.2", "constant-K0.9"],
)
def test_exact_state_is_monotone_in_pe_and_keeps_its_mass(base):
    from granmix.exact.steady import SteadyStates

    states = SteadyStates([make_closure(_at_pe(base, pe)) for pe in PE_GRID])
    s = states.S_inf
    assert np.all(np.diff(s) > 0) and s[0] > 0 and s[-1] < 1, s  # never full segregation
    k = base.small_fraction
    for nz in (50, 250):
        assert np.abs(states.cell_averages(nz).mean(axis=1) - k).max() <= 1e-14
    np.testing.assert_allclose(states.profile(np.linspace(0, 1, 5))[0], k, rtol=1e-15)


@pytest.mark.parametrize(
    "base", [Parameters(closure="schlick2015"), Parameters(pressure="overburden")]
)
def test_separable_state_is_monotone_in_pe_and_keeps_its_mass(base):
    from granmix.exact.steady import SteadyStates

    states = SteadyStates([make_closure(_at_pe(base, pe)) for pe in PE_GRID[::2]])
    assert np.all(np.diff(states.S_inf) > 0) and states.S_inf[-1] < 1
    # nz >= Pe: the cells resolve the interface; the mass condition is held on the solver's
    # own quadrature (2 Pe_max panels), exact to 5e-14 at Pe = 1000
    assert np.abs(states.cell_averages(2000).mean(axis=1) - 0.5).max() <= 1e-13


def test_edges_of_the_nearly_uniform_closed_form():
    # Pe <= 4 is solved about phi = K: below Pe_c no extremum of phi'' lies in the layer, so
    # both edges sit on the walls; above it the edges are eq. (z1z2_mix), delta_m = eq. (delta_m)
    base = Parameters(closure="constant")
    for pe in (1e-14, 1e-6, 1.0, 2.6):
        ex = exact_steady_state(make_closure(_at_pe(base, pe)))
        phi0, phi1 = ex.wall_values()
        assert phi0 > 0.5 > phi1  # the profile is not flat, the edges are not there
        assert ex.mixing_layer() == (0.0, 1.0, 1.0)
    for pe in (2.7, 3.0, 4.0):
        z1, z2, d = exact_steady_state(make_closure(_at_pe(base, pe))).mixing_layer()
        assert d == pytest.approx(theory.PE_CRITICAL / pe, rel=1e-12, abs=0)
        assert z1 == pytest.approx(0.5 - theory.PE_CRITICAL / (2 * pe), abs=1e-12)


def test_reported_small_pe_cases():
    from granmix import steady_batch

    p = Parameters()
    for b in (1e-6, 1e-12, 1e-15, 1e-16, 1e-20):
        ds = steady_batch([p.replace(B=b)], nz=50)
        pe = float(ds["Pe"][0])
        s = float(ds["S_inf"][0])
        assert s == pytest.approx(_small_pe_series(make_closure(p.replace(B=b))), rel=1e-10, abs=0)
        assert s == pytest.approx(pe**2 / 48, rel=1e-8, abs=0)  # K = 1/2: eq. (SPe)'s limit
        phi = ds["phi_s"].values[0]  # at the cell centres: K -+ Pe/8 (it was 1.0 everywhere)
        assert np.abs(phi - 0.5).max() <= pe / 8 + 1e-16 and np.all(np.diff(phi) <= 0)
        cells = exact_steady_state(make_closure(p.replace(B=b))).cell_averages(50)
        assert abs(cells.mean() - 0.5) <= 1e-15
        assert float(ds["delta_m"][0]) == 1.0
    # Pe = 4e-307: S_inf ~ 4e-615 underflows to 0 (it was NaN), the profile is K
    ds = steady_batch([p.replace(B=1e-308)], nz=50)
    assert float(ds["S_inf"][0]) == 0.0 and float(ds["delta_m"][0]) == 1.0
    np.testing.assert_array_equal(ds["phi_s"].values[0], 0.5)
    # near R_d = 1 (the time-stepped run agrees; its own S_inf is round-off)
    exact = []
    for r in (1 + 3e-15, 1 + 1e-12, 1 + 1e-8):
        run = simulate(p.replace(size_ratio=r), nz=50)
        exact.append(run.S_inf_exact)
        assert run.S_inf_exact == pytest.approx(
            _small_pe_series(run.model.closure), rel=1e-10, abs=0
        )
        assert run.S_inf_exact == pytest.approx(run.Pe**2 / 48, rel=1e-8, abs=0)
        assert run.delta_m_exact == 1.0
    assert np.all(np.diff(exact) > 0)
    run = simulate(p.replace(B=1e-20), nz=50)
    assert run.S_inf_exact == pytest.approx(run.Pe**2 / 48, rel=1e-12, abs=0)
    assert run.delta_m_exact == 1.0
    assert theory.segregation_steady_logistic(1e-8) == pytest.approx(1e-16 / 48, rel=1e-14, abs=0)
