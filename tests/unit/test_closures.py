"""Every closure of the registry, under every pressure profile: the Peclet factorisation, the
analytic derivatives, the steady-state antiderivative G, the exact steady profile and the compiled
engine."""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import expit

from granmix import Grid, Parameters, SegregationModel
from granmix.closures import CLOSURE_REGISTRY, make_closure
from granmix.exact.steady import exact_steady_state
from granmix.model import required_nz
from granmix.solvers.extrap import rhs_compiled

CLOSURES = list(CLOSURE_REGISTRY)
PRESSURES = ["uniform", "overburden", "lithostatic"]
#: schlick2015 with a moderate Pe (~40); the paper's R_d = 2 gives ~945
SCHLICK = dict(size_ratio=1.2, d_large=1e-3)


def params(closure, **kw):
    base = dict(SCHLICK) if closure == "schlick2015" else {}
    base.update(kw)
    return Parameters(closure=closure, **base)


PHI = np.linspace(0.0, 1.0, 21)
Z = np.linspace(0.0, 0.98, 11)


@pytest.mark.parametrize("closure", CLOSURES)
@pytest.mark.parametrize("pressure", PRESSURES)
@pytest.mark.parametrize("shear", ["uniform", "band"])
def test_peclet_factorises(closure, pressure, shear):
    c = make_closure(params(closure, pressure=pressure, shear=shear, small_fraction=0.3))
    pp, zz = np.meshgrid(PHI, Z)
    f, _ = c.velocity(pp, zz)
    d, _ = c.diffusivity(pp, zz)
    ratio = c.params.layer_height * f / d
    np.testing.assert_allclose(c.kappa(pp) * c.depth_factor(zz), ratio, rtol=1e-12)
    np.testing.assert_allclose(c.peclet(pp, zz), ratio, rtol=1e-12)
    # the depth factor, independently: (p0/p)^m with m = 1 unless f_sl ignores pressure
    m = 0 if closure == "schlick2015" else 1
    np.testing.assert_allclose(c.depth_factor(Z), (c.params.p0 / c.pressure(Z)) ** m, rtol=1e-13)
    assert c.pressure_exponent == m


@pytest.mark.parametrize("closure", CLOSURES)
@pytest.mark.parametrize("pressure", PRESSURES)
def test_analytic_phi_derivatives(closure, pressure):
    c = make_closure(params(closure, pressure=pressure, shear="band"))
    phi = np.linspace(0.02, 0.98, 25)
    e = 1e-6
    for z in (0.0, 0.4, 0.95):
        for fun in (c.velocity, c.diffusivity):
            val, der = fun(phi, z)
            fd = (fun(phi + e, z)[0] - fun(phi - e, z)[0]) / (2 * e)
            np.testing.assert_allclose(der, fd, rtol=1e-6, atol=1e-9 * np.abs(val).max())
        f, df, d, dd = c.coefficients(phi, np.full_like(phi, z))
        np.testing.assert_allclose(f, c.velocity(phi, z)[0], rtol=1e-14)
        np.testing.assert_allclose(dd, c.diffusivity(phi, z)[1], rtol=1e-14)


@pytest.mark.parametrize(
    "closure, extra",
    [(c, {}) for c in CLOSURES]
    + [("trewhela2021", {"E": 0.0}), ("schlick2015", {"size_ratio": 3.0})],
)
def test_steady_G_is_the_antiderivative(closure, extra):
    c = make_closure(params(closure, **extra))
    u = np.linspace(-30, 30, 241)
    e = 1e-5
    dG = (c.steady_G(u + e) - c.steady_G(u - e)) / (2 * e)
    np.testing.assert_allclose(dG, 1.0 / c.kappa(expit(u)), rtol=1e-7)
    assert np.all(np.isfinite(c.steady_G(np.array([-700.0, 700.0]))))


@pytest.mark.parametrize("closure", CLOSURES)
@pytest.mark.parametrize("pressure", PRESSURES)
@pytest.mark.parametrize("k", [0.25, 0.6])
def test_exact_profile_solves_zero_flux(closure, pressure, k):
    c = make_closure(params(closure, pressure=pressure, small_fraction=k))
    ex = exact_steady_state(c)
    top = 0.999 if pressure == "lithostatic" else 1.0
    z = np.linspace(0.0, top, 20001)
    phi = ex.profile(z)
    dz = z[1] - z[0]
    fd = (phi[2:] - phi[:-2]) / (2 * dz)
    rhs = -c.peclet(phi[1:-1], z[1:-1]) * phi[1:-1] * (1 - phi[1:-1])
    np.testing.assert_allclose(fd, rhs, rtol=0, atol=2e-5 * np.abs(rhs).max())
    mass = quad(lambda x: float(ex.profile(np.array([x]))[0]), 0, 1, limit=400, epsabs=1e-13)[0]
    assert mass == pytest.approx(k, abs=1e-10)
    assert np.all(np.diff(phi) <= 0) and phi.min() >= 0 and phi.max() <= 1
    # cell averages of the exact profile average to K
    assert np.mean(ex.cell_averages(200)) == pytest.approx(k, abs=1e-12)


# the compiled engine: tests/test_fast.py covers (uniform, uniform), (overburden, mu_i) and
# (lithostatic, band); these are the remaining pressure x shear pairs, user profile included
FAST_CASES = [
    ("uniform", "band"),
    ("uniform", "profile"),
    ("overburden", "uniform"),
    ("overburden", "band"),
    ("overburden", "profile"),
    ("lithostatic", "uniform"),
    ("lithostatic", "profile"),
]


@pytest.mark.parametrize("closure", CLOSURES)
@pytest.mark.parametrize("pressure, shear", FAST_CASES)
def test_compiled_rhs_equals_model(closure, pressure, shear, rng):
    p = params(closure, pressure=pressure, shear=shear, small_fraction=0.45)
    data = rng.uniform(0.1, 2.0, 13) if shear == "profile" else None
    model = SegregationModel(p, Grid(required_nz(p, 120)), shear_profile=data)
    form = model.fast_form()
    assert form is not None
    for _ in range(3):
        phi = rng.uniform(0, 1, model.grid.nz)
        ref = model.rhs(phi)
        got = rhs_compiled(phi, form)
        assert np.abs(got - ref).max() <= 1e-13 * max(np.abs(ref).max(), 1.0)


@pytest.mark.parametrize("shear", ["uniform", "band"])
def test_schlick_formula(shear):
    # Schlick et al. (2015): f_sl = C_s d_s ln(R_d) gdot; D_sl = A gdot dbar^2
    p = Parameters(closure="schlick2015", size_ratio=2.5, C_s=0.3, shear=shear)
    c = make_closure(p)
    h, lam = p.layer_height, p.shear_band_width
    z = np.linspace(0, 1, 9)
    if shear == "uniform":
        gdot = np.full_like(z, p.u0 / h)
    else:
        gdot = p.u0 / (lam * (1 - np.exp(-h / lam))) * np.exp(-(1 - z) * h / lam)
    d_s = p.d_large / 2.5
    for phi in (0.0, 0.3, 1.0):
        f, df = c.velocity(np.full_like(z, phi), z)
        np.testing.assert_allclose(f, 0.3 * d_s * np.log(2.5) * gdot, rtol=1e-12)
        np.testing.assert_array_equal(df, 0.0)
        dbar = (1 - phi * 1.5 / 2.5) * p.d_large
        d, _ = c.diffusivity(np.full_like(z, phi), z)
        np.testing.assert_allclose(d, p.A * gdot * dbar**2, rtol=1e-12)
    # no pressure dependence: the same f_sl and Pe for every pressure profile
    pe = {pr: make_closure(p.replace(pressure=pr)).peclet(PHI[:, None], Z) for pr in PRESSURES}
    f = {pr: make_closure(p.replace(pressure=pr)).velocity(0.4, Z)[0] for pr in PRESSURES}
    for pr in PRESSURES[1:]:
        np.testing.assert_array_equal(pe[pr], pe["uniform"])
        np.testing.assert_array_equal(f[pr], f["uniform"])
    # Pe = h C_s d_s ln R_d / (A dbar^2) at phi = K
    dbar = (1 - 0.5 * 1.5 / 2.5) * p.d_large
    assert c.Pe == pytest.approx(h * 0.3 * d_s * np.log(2.5) / (p.A * dbar**2), rel=1e-12)


def test_schlick_steady_state_independent_of_pressure():
    states = [
        exact_steady_state(make_closure(params("schlick2015", pressure=pr))) for pr in PRESSURES
    ]
    z = np.linspace(0, 1, 101)
    for st in states[1:]:
        np.testing.assert_allclose(st.profile(z), states[0].profile(z), atol=1e-12)
        assert st.S_inf == pytest.approx(states[0].S_inf, abs=1e-12)


@pytest.mark.parametrize("closure", ["trewhela2021", "constant"])
def test_closed_form_matches_separable_at_uniform_pressure(closure):
    # the closed form (ExactSteadyState) and the quadrature path (SeparableSteadyState) agree
    from granmix.exact.steady import ExactSteadyState, SeparableSteadyState

    c = make_closure(params(closure, small_fraction=0.35))
    closed = exact_steady_state(c)
    assert isinstance(closed, ExactSteadyState)
    sep = SeparableSteadyState(c, 0.35)
    z = np.linspace(0, 1, 201)
    np.testing.assert_allclose(sep.profile(z), closed.profile(z), atol=1e-11)
    assert sep.S_inf == pytest.approx(closed.S_inf, abs=1e-11)
    np.testing.assert_allclose(sep.cell_averages(50), closed.cell_averages(50), atol=1e-11)
