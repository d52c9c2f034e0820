"""Pressure and shear-rate profiles: their defining properties, the runs they drive, the physics
facts they imply (gdot cancels from Pe, p does not) and how bad input is rejected."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from granmix import Parameters, simulate
from granmix.cli import main
from granmix.closures import CLOSURE_REGISTRY, make_closure
from granmix.exact.steady import SeparableSteadyState
from granmix.model import required_nz
from granmix.params import ParameterError
from granmix.profiles import make_pressure, make_shear
from granmix.solvers import Solver

BASE = Parameters()
H = BASE.layer_height
#: schlick2015 with Pe ~ 40 (the paper's R_d = 2 gives Pe ~ 945, nz >= 1062)
SCHLICK = dict(size_ratio=1.2, d_large=1e-3)


def closure_params(closure, **kw):
    extra = SCHLICK if closure == "schlick2015" else {}
    return Parameters(closure=closure, **extra, **kw)


def layer_integral(gdot, h, points=None):
    """int_0^h gdot dz by adaptive quadrature over z [m] (gdot takes z_hat)."""
    val, err = quad(
        lambda z: float(gdot(np.array([z / h]))[0]),
        0.0,
        h,
        points=points,
        limit=400,
        epsabs=0.0,
        epsrel=1e-13,
    )
    return val


# ------------------------------------------------------------------ 1. profile definitions
@pytest.mark.parametrize("lam", [1e-3, 0.01, 0.05, 1.0, 1e3])
@pytest.mark.parametrize("u0", [0.3, 1.0, 4.0])
def test_band_integrates_to_u0(lam, u0):
    p = BASE.replace(shear="band", shear_band_width=lam, u0=u0)
    s = make_shear(p)
    assert layer_integral(s, H) == pytest.approx(u0, rel=1e-10)
    # the shape: exponential in (h - z) with e-folding width lambda
    z = np.linspace(0, 1, 11)
    g = s(z)
    np.testing.assert_allclose(np.log(g[1:] / g[:-1]), H / lam / 10, rtol=1e-9)
    # lambda >> h tends to uniform shear: |gdot h/u0 - 1| <= h/lambda
    assert np.max(np.abs(g * H / u0 - 1.0)) <= H / lam


def test_user_array_integrates_to_u0(rng):
    data = rng.uniform(0.2, 3.0, 17)
    p = BASE.replace(shear="profile", u0=2.5)
    s = make_closure(p, data).shear_profile
    nodes = np.linspace(0, H, data.size)
    assert layer_integral(s, H, points=nodes[1:-1]) == pytest.approx(2.5, rel=1e-10)
    g = s(nodes / H)
    np.testing.assert_allclose(g / g[0], data / data[0], rtol=1e-12)  # only the shape is kept


@pytest.mark.parametrize("span", [(0.0, 1.0), (-0.1, 1.1), (4e-4, 1 - 4e-4)])
def test_user_pairs_integrate_to_u0(span, rng):
    z = np.sort(rng.uniform(span[0], span[1], 12) * H)
    z[0], z[-1] = span[0] * H, span[1] * H
    data = np.column_stack([z, rng.uniform(0.5, 2.0, z.size)])
    s = make_shear(BASE.replace(shear="profile", u0=0.7), data=data)
    inner = z[(z > 0) & (z < H)]
    assert layer_integral(s, H, points=inner) == pytest.approx(0.7, rel=1e-10)
    np.testing.assert_allclose(
        s(inner / H), s.scale * np.interp(inner, data[:, 0], data[:, 1]), rtol=1e-13
    )


def test_user_callable_integrates_to_u0():
    s = make_shear(BASE.replace(shear="profile", u0=1.5), data=lambda z: 1.0 + 5.0 * (z / H) ** 2)
    assert layer_integral(s, H) == pytest.approx(1.5, rel=1e-10)
    # independent: int_0^h (1 + 5 z^2/h^2) dz = 8 h/3
    assert s.scale == pytest.approx(1.5 / (8.0 * H / 3.0), rel=1e-12)
    const = make_shear(BASE.replace(shear="profile"), data=lambda z: 3.0)  # scalar: broadcast
    np.testing.assert_allclose(const(np.linspace(0, 1, 5)), BASE.shear_rate, rtol=1e-12)


def mu_i_reference(p):
    """tau, z_yield and gdot(z_hat) of mu(I) plane shear under overburden, solved here."""
    beta = p.mu_w / p.mu1 - 1.0  # rho Phi g h / p0 with h of Section 2
    dbar = (1.0 - p.chi_d * p.small_fraction) * p.d_large

    def pres(z):
        return p.p0 * (1.0 + beta * (1.0 - z))

    def rate(tau, z):
        mu = tau / pres(z)
        inertial = np.where(mu > p.mu1, p.I0 * (mu - p.mu1) / (p.mu2 - mu), 0.0)
        return inertial * np.sqrt(pres(z) / p.rho_grain) / dbar

    def z_yield(tau):
        return float(np.clip(1.0 - (tau / (p.mu1 * p.p0) - 1.0) / beta, 0.0, 1.0))

    def speed(tau):
        zy = z_yield(tau)
        f = lambda z: float(rate(tau, z))  # noqa: E731
        return p.layer_height * quad(f, zy, 1.0, epsabs=0.0, epsrel=1e-11, limit=200)[0]

    tau = brentq(
        lambda t: speed(t) - p.u0,
        p.mu1 * p.p0 * (1 + 1e-3),
        p.mu2 * p.p0 * (1 - 1e-4),
        xtol=1e-13,
        rtol=1e-14,
    )
    return tau, z_yield(tau), lambda z: rate(tau, z)


@pytest.mark.parametrize("u0", [0.3, 1.0, 3.0, 10.0])
def test_mu_i_overburden(u0):
    p = BASE.replace(shear="mu_i", pressure="overburden", u0=u0)
    s = make_shear(p)
    tau, zy, rate = mu_i_reference(p)
    assert s.tau == pytest.approx(tau, rel=1e-10)
    assert s.z_yield == pytest.approx(zy, abs=1e-10)
    assert 0.0 < s.z_yield < 1.0
    assert layer_integral(s, H, points=[s.z_yield * H]) == pytest.approx(u0, rel=1e-10)
    z = np.linspace(0, 1, 401)
    g = s(z)
    np.testing.assert_allclose(g, rate(z), rtol=1e-8, atol=1e-12 * g.max())
    assert np.all(g[z < s.z_yield] == 0.0) and np.all(g[z > s.z_yield] > 0)
    # mu(I) = tau / p in the flowing zone, with I from the code's shear rate
    fl = z > s.z_yield + 1e-6
    pres = make_pressure(p)(z[fl])
    inertial = g[fl] * (1.0 - p.chi_d * p.small_fraction) * p.d_large / np.sqrt(pres / p.rho_grain)
    mu = p.mu1 + (p.mu2 - p.mu1) / (1.0 + p.I0 / inertial)
    np.testing.assert_allclose(mu, s.tau / pres, rtol=1e-11)


@pytest.mark.parametrize("u0", [0.3, 1.0, 10.0])
def test_mu_i_uniform_pressure_is_uniform_shear(u0):
    p = BASE.replace(shear="mu_i", u0=u0)
    s = make_shear(p)
    z = np.linspace(0, 1, 51)
    np.testing.assert_allclose(s(z), u0 / H, rtol=1e-12)
    assert s.z_yield == 0.0
    assert layer_integral(s, H) == pytest.approx(u0, rel=1e-10)


def test_pressure_profiles():
    beta = BASE.mu_w / BASE.mu1 - 1.0  # rho Phi g h / p0 = mu_w/mu1 - 1 (Section 2)
    z = np.linspace(0, 1, 21)
    expect = {
        "uniform": (BASE.p0, BASE.p0),
        "overburden": (BASE.p0 * (1 + beta), BASE.p0),
        "lithostatic": (beta * BASE.p0, 0.0),
    }
    for name, (bottom, top) in expect.items():
        pr = make_pressure(BASE.replace(pressure=name))
        assert pr.beta == pytest.approx(beta, rel=1e-13)
        assert float(pr(0.0)) == pytest.approx(bottom, rel=1e-13)
        assert float(pr(1.0)) == pytest.approx(top, abs=1e-10)
        np.testing.assert_allclose(np.diff(pr(z), 2), 0.0, atol=1e-10 * BASE.p0)  # linear
        assert pr.singular_top == (name == "lithostatic")
    lith = make_pressure(BASE.replace(pressure="lithostatic"))
    assert float(lith(0.0)) == pytest.approx(
        BASE.rho_grain * BASE.phi_solid * BASE.g * H, rel=1e-13
    )
    assert float(lith(1.0)) == 0.0
    assert float(lith.pi(1.0)) == math.inf and float(lith.Pi(1.0)) == math.inf


@pytest.mark.parametrize("name", ["uniform", "overburden", "lithostatic"])
def test_pi_and_its_integral(name):
    pr = make_pressure(BASE.replace(pressure=name))
    z = np.linspace(0.01, 0.99, 50)
    np.testing.assert_allclose(pr.pi(z), BASE.p0 / pr(z), rtol=1e-13)
    e = 1e-6
    np.testing.assert_allclose((pr.Pi(z + e) - pr.Pi(z - e)) / (2 * e), pr.pi(z), rtol=1e-7)
    assert float(pr.Pi(0.0)) == 0.0
    for zz in (0.3, 0.9):
        assert float(pr.Pi(zz)) == pytest.approx(quad(lambda x: float(pr.pi(x)), 0, zz)[0])
    p1, d1, d2 = pr.pi_derivatives(z)
    np.testing.assert_allclose(d1, (pr.pi(z + e) - pr.pi(z - e)) / (2 * e), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(
        d2, (pr.pi(z + 1e-4) - 2 * p1 + pr.pi(z - 1e-4)) / 1e-8, rtol=1e-4, atol=1e-6
    )


# ------------------------------------------------------------------ 2. runs: mass, bounds, order
def run_case(closure, pressure, shear, ic):
    # schlick2015 + band + unstable is where the cubic dense output overshot phi = 1 (by 1e-6 at
    # nz = 128) before solve.hermite_states fell back to linear interpolation for such samples
    return pytest.param(closure, pressure, shear, ic)


RUN_CASES = [
    run_case(c, pr, sh, ic)
    for c in CLOSURE_REGISTRY
    for pr in ("uniform", "overburden", "lithostatic")
    for sh in ("uniform", "band")
    for ic in ("stable", "unstable")
]


@pytest.mark.parametrize("closure, pressure, shear, ic", RUN_CASES)
def test_mass_and_bounds(closure, pressure, shear, ic):
    p = closure_params(closure, pressure=pressure, shear=shear, small_fraction=0.4)
    run = simulate(p, ic=ic, nz=64)
    assert run.steady
    assert run.mass_drift <= 1e-12
    assert np.max(np.abs(run.phi.mean(axis=1) - 0.4)) <= 1e-12
    assert np.all(np.isfinite(run.phi))
    assert run.phi.min() >= -1e-10 and run.phi.max() <= 1 + 1e-10


def test_mass_conserved_where_samples_overshoot():
    # the case whose cubic dense output overshot: mass, steady, final state within bounds
    p = closure_params("schlick2015", shear="band", small_fraction=0.4)
    run = simulate(p, ic="unstable", nz=64)
    assert run.steady and run.mass_drift <= 1e-12
    assert run.phi_final.min() >= 0.0 and run.phi_final.max() <= 1 + 1e-13
    assert run.phi.max() <= 1 + 1e-6


def steady_errors(p, nzs, ic="stable"):
    errs = []
    for nz in nzs:
        run = simulate(p, ic=ic, nz=nz)
        errs.append(np.abs(run.phi_final - run.exact.cell_averages(nz)).max())
    errs = np.array(errs)
    return errs, np.log2(errs[:-1] / errs[1:])


# measured orders (max norm, nz = 40/80/160): 1.94-2.01 for every closure and pressure
@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
@pytest.mark.parametrize("pressure", ["uniform", "overburden", "lithostatic"])
def test_steady_state_converges_at_second_order(closure, pressure):
    p = closure_params(closure, pressure=pressure)
    errs, orders = steady_errors(p, [40, 80, 160])
    assert np.all(orders >= 1.85), (errs, orders)
    assert errs[-1] < 2e-3


def test_schlick_default_needs_fine_grid():
    p = Parameters(closure="schlick2015")
    # independently: kappa is largest at phi = 1 (dbar = d_s): h C_s d_s ln R_d / (A d_s^2)
    pe_max = p.layer_height * p.C_s * np.log(p.size_ratio) / (p.A * p.d_small)
    assert required_nz(p) == math.floor(pe_max / 2) + 1
    assert make_closure(p).Pe == pytest.approx(945, rel=2e-3)
    with pytest.raises(ParameterError, match=f"use nz >= {math.floor(pe_max / 2) + 1}"):
        simulate(p, nz=500)


def test_lithostatic_high_pe_converges_at_first_order_at_least():
    # R_d = 5: ~100 upwind-blended faces near the top; measured orders on 64/128/256:
    # 1.31, 0.95 (blending is first order and covers a fixed number of faces, i.e. a
    # fraction ~ 100/nz of the layer); R_d = 3 (29 blended faces) still gives 1.95, 1.98
    errs, orders = steady_errors(Parameters(pressure="lithostatic", size_ratio=5.0), [64, 128, 256])
    assert np.all(orders >= 0.85), (errs, orders)
    errs, orders = steady_errors(Parameters(pressure="lithostatic", size_ratio=3.0), [64, 128, 256])
    assert np.all(orders >= 1.85), (errs, orders)


# ------------------------------------------------------------------ 3. physics facts
TIGHT = Solver(steady_tol=1e-11)
PROFILE = dict(shear_profile=lambda z: 1.0 + 50.0 * z)  # a linear ramp, z in metres


def run_with(pressure, shear, ic="stable", nz=100):
    kw = PROFILE if shear == "profile" else {}
    return simulate(BASE.replace(pressure=pressure, shear=shear), ic=ic, nz=nz, solver=TIGHT, **kw)


@pytest.mark.parametrize("ic", ["stable", "unstable"])
def test_shear_profile_changes_time_not_steady_state(ic):
    runs = {sh: run_with("uniform", sh, ic) for sh in ("uniform", "band", "mu_i", "profile")}
    ref = runs["uniform"]
    for sh, run in runs.items():
        assert run.steady
        assert run.S_inf == pytest.approx(ref.S_inf, abs=1e-8), sh
        np.testing.assert_allclose(run.phi_final, ref.phi_final, atol=1e-7)
    # mu_i at uniform pressure is uniform shear: the same run
    assert runs["mu_i"].tau_m_hat == pytest.approx(ref.tau_m_hat, rel=1e-9)
    # the band shears the base ~exp(-h/lambda) ~ 1e-4 as fast: mixing takes far longer
    assert runs["band"].tau_m_hat > 10 * ref.tau_m_hat
    if ic == "stable":  # measured: +39 % (stable), -4 % (unstable) for the ramp 1 + 50 z
        assert abs(runs["profile"].tau_m_hat / ref.tau_m_hat - 1) > 0.2


def test_depth_dependent_pressure_changes_steady_state_and_time():
    uni = run_with("uniform", "uniform", "unstable")
    for pr in ("overburden", "lithostatic"):
        run = run_with(pr, "uniform", "unstable")
        assert abs(run.S_inf - uni.S_inf) > 0.05, pr
        assert abs(run.S_inf_exact - uni.S_inf_exact) > 0.05, pr
        assert abs(run.tau_m_hat / uni.tau_m_hat - 1) > 0.2, pr
    # overburden lowers Pe everywhere (p >= p0): less segregated and slower, from both starts
    over = run_with("overburden", "uniform", "stable")
    assert over.S_inf < uni.S_inf
    assert over.tau_m_hat > 1.2 * run_with("uniform", "uniform", "stable").tau_m_hat


@pytest.mark.parametrize("pressure", ["overburden", "lithostatic"])
def test_band_does_not_change_steady_state_with_pressure_profile(pressure):
    uni, band = run_with(pressure, "uniform"), run_with(pressure, "band")
    assert band.S_inf == pytest.approx(uni.S_inf, abs=1e-8)
    np.testing.assert_allclose(band.phi_final, uni.phi_final, atol=1e-7)
    assert band.S_inf_exact == pytest.approx(uni.S_inf_exact, abs=1e-13)
    assert band.tau_m_hat > 10 * uni.tau_m_hat


MU_I = BASE.replace(pressure="overburden", shear="mu_i", u0=10.0)


def test_mu_i_static_base_keeps_initial_values(rng):
    nz = 60
    phi0 = rng.uniform(0.05, 0.95, nz)
    run = simulate(MU_I, ic=phi0)
    n0 = run.static_cells
    z_y = run.model.closure.shear_profile.z_yield
    # the first interior face above z_y (face j at (j+1)/nz) is the first that moves
    assert n0 == math.floor(z_y * nz) and 0 < n0 < nz
    np.testing.assert_allclose(
        run.phi[:, :n0], np.broadcast_to(phi0[:n0], (run.phi.shape[0], n0)), rtol=0, atol=4e-16
    )
    np.testing.assert_array_equal(run.phi_final[:n0], phi0[:n0])
    assert np.max(np.abs(run.phi[-1, n0:] - phi0[n0:])) > 0.1  # the rest did move
    ds = run.to_dataset()
    assert ds.attrs["static_cells"] == n0
    assert ds.attrs["mu_i_z_yield"] == pytest.approx(z_y)
    np.testing.assert_array_equal(ds["shear_rate"].values[: n0 - 1], 0.0)


def test_mu_i_static_base_is_bit_for_bit_at_every_sample():
    run = simulate(MU_I, ic="mixed", nz=50)
    n0 = run.static_cells
    assert n0 > 0
    np.testing.assert_array_equal(run.phi[:, :n0], np.full((run.phi.shape[0], n0), 0.5))


def test_mu_i_flowing_part_converges_to_exact():
    # The discrete flowing region starts at the bottom face of the cell holding z_y, the exact one
    # at z_y: the flowing part holds O(dz) extra mass, so the error is O(dz) but not monotone in
    # nz (it follows frac(z_y nz)). Measured for u0 = 10 (z_y = 0.643), max over cells above the
    # yield cell, in units of K dz/(1 - z_y): 0.18, 0.64, 0.35, 0.20, 0.70 for nz = 50, 60, 100,
    # 120, 200 (so nz = 50/100/200 gives "orders" 0.04, 0.00).
    z_y = make_shear(MU_I).z_yield
    for nz in (50, 60, 100, 120, 200):
        run = simulate(MU_I, ic="mixed", nz=nz)
        n0 = run.static_cells
        ex = run.exact.cell_averages(nz)
        # the exact base is the initial state (to round-off of the partial-cell arithmetic)
        np.testing.assert_allclose(ex[: n0 - 1], 0.5, rtol=0, atol=1e-13)
        err = np.abs(run.phi_final - ex)[n0 + 1 :].max()
        assert err <= 1.0 * 0.5 / nz / (1 - z_y), (nz, err)


def test_mu_i_yield_on_a_face_converges_at_second_order():
    # choose u0 so that z_y sits (1e-7 above) a face of every grid: then the discrete and exact
    # flowing regions coincide; measured orders 2.00, 2.00 (nz = 50/100/200)
    base = BASE.replace(pressure="overburden", shear="mu_i")
    u0 = brentq(lambda u: make_shear(base.replace(u0=u)).z_yield - (0.64 + 1e-7), 3, 30, xtol=1e-14)
    p = base.replace(u0=u0)
    errs = []
    for nz in (50, 100, 200):
        run = simulate(p, ic="mixed", nz=nz)
        assert run.static_cells == round(0.64 * nz)
        errs.append(np.abs(run.phi_final - run.exact.cell_averages(nz)).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders >= 1.9), (errs, orders)


# ------------------------------------------------------------------ where the grains never move
@pytest.mark.parametrize(
    "data, z_static, flows",
    [
        ([1.0, 2.0, 3.0], 0.0, True),  # moves everywhere
        ([0.0, 1.0, 2.0], 0.0, True),  # zero only at the wall z = 0: nothing is static
        ([0.0, 0.0, 0.0, 1.0, 2.0], 0.5, True),  # a static base below h/2
        ([[0.0, 0.0], [0.3 * H, 0.0], [0.31 * H, 1.0], [H, 2.0]], 0.3, True),
        ([[0.0, 1.0], [0.4 * H, 1.0], [0.45 * H, 0.0], [0.6 * H, 1.0], [H, 1.0]], 0.0, False),
        ([2.0, 1.0, 0.0], 0.0, True),  # zero only at the top wall
        ([1.0, 0.0, 1.0, 1.0], 0.0, False),  # a still height inside the layer
        (lambda z: np.maximum(z - 0.25 * H, 0.0), 0.25, True),  # found by bisection
        (lambda z: np.where(np.abs(z - 0.5 * H) < 0.05 * H, 0.0, 1.0), 0.0, False),  # a band
    ],
)
def test_user_profile_says_where_it_is_static(data, z_static, flows):
    s = make_shear(BASE.replace(shear="profile"), data=data)
    assert s.z_static == pytest.approx(z_static, abs=1e-12)
    assert s.has_static_base == (z_static > 0) and s.flows_above_base == flows
    z = np.linspace(0.0, 1.0, 2001)
    g = s(z)
    assert np.all(g[z < s.z_static] == 0.0)
    if flows:
        assert np.all(g[(z > s.z_static + 1e-9) & (z < 1.0)] > 0.0)


def test_static_base_is_one_definition_for_every_profile():
    # the model's static cells are the cells under the profile's z_static, whatever the profile
    # (mu_i below its yield surface, or user data that vanish below a height)
    nz = 50
    mu = simulate(MU_I, ic="mixed", nz=nz)
    assert mu.static_cells == math.floor(mu.model.closure.shear_profile.z_static * nz) > 0
    data = [[0.0, 0.0], [0.3 * H, 0.0], [0.31 * H, 1.0], [H, 2.0]]
    user = simulate(BASE.replace(shear="profile"), ic="mixed", nz=nz, shear_profile=data)
    assert user.static_cells == 15  # the face at z_hat = 0.3 is still: gdot(0.3 h) = 0
    gdot = user.model.closure.shear_rate(user.grid.interior_faces)
    assert np.all(gdot[: user.static_cells] == 0.0) and np.all(gdot[user.static_cells :] > 0.0)


def test_user_static_base_has_the_exact_state_of_a_static_base():
    # user data that vanish below z_s = 0.3 leave a static base, as mu_i does: the exact steady
    # state holds the initial mass above it (before, no exact state was given); z_s sits on a
    # face of every grid here, so the flowing parts coincide and the order is 2 (measured 2.00)
    data = [[0.0, 0.0], [0.3 * H, 0.0], [0.31 * H, 1.0], [H, 2.0]]
    errs = []
    for nz in (50, 100, 200):
        run = simulate(BASE.replace(shear="profile"), ic="mixed", nz=nz, shear_profile=data)
        assert run.steady and run.static_cells == round(0.3 * nz)
        assert isinstance(run.exact, SeparableSteadyState) and run.exact.z_lo == 0.3
        assert run.exact_reason.startswith("separable") and "above z_hat = 0.3" in run.exact_reason
        base = run.exact.cell_averages(nz)[: run.static_cells]
        np.testing.assert_allclose(base, 0.5, rtol=0, atol=1e-15)  # the base keeps its start
        errs.append(np.abs(run.phi_final - run.exact.cell_averages(nz)).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders >= 1.9), (errs, orders)
    assert abs(run.S_inf - run.S_inf_exact) < 1e-4


# ------------------------------------------------------------------ 4. lithostatic top
@pytest.mark.parametrize("closure", ["trewhela2021", "constant"])
def test_lithostatic_top(closure):
    p = Parameters(pressure="lithostatic", closure=closure)
    run = simulate(p, ic="unstable", nz=100)
    assert run.model.upwind_faces > 0
    assert np.all(np.isfinite(run.phi)) and np.all(np.isfinite(run.S))
    ds = run.to_dataset()
    for name, var in ds.variables.items():
        if var.dtype.kind == "f":
            assert np.all(np.isfinite(var.values)), name
    for name, val in ds.attrs.items():
        if isinstance(val, float):
            assert math.isfinite(val), name
    top = run.phi_final[-5:]
    # the exact state decays as (1 - z)^(kappa/beta) ~ (1 - z)^12; the integrator's atol is
    # 1e-9, so round-off-sized negatives (measured down to -2e-28) are tolerated
    assert np.all(top < 1e-10) and run.phi[:, -5:].min() >= -1e-20
    ex = run.exact
    assert float(ex.profile(np.array([1.0]))[0]) == 0.0
    near = ex.profile(1.0 - np.logspace(-1, -8, 8))
    assert np.all(np.diff(near) < 0) and near[-1] < 1e-50 and np.all(near >= 0)


@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
def test_lithostatic_semidiscrete_scheme_is_positive(closure, rng):
    # with phi_i = 0 (or 1) and any neighbours, d phi_i/dt >= 0 (<= 0): the upwind weights
    # keep the scheme monotone where the cell Peclet number exceeds 2
    from granmix import Grid, SegregationModel

    p = closure_params(closure, pressure="lithostatic")
    p = p if closure == "schlick2015" else p.replace(size_ratio=3.0)
    model = SegregationModel(p, Grid(80))
    assert model.upwind_faces > 0 or closure == "schlick2015"  # schlick: Pe bounded, central
    for _ in range(20):
        phi = rng.uniform(0, 1, 80)
        zeros = rng.choice(80, 20, replace=False)
        ones = np.setdiff1d(rng.choice(80, 20, replace=False), zeros)
        phi[zeros], phi[ones] = 0.0, 1.0
        r = model.rhs(phi)
        scale = 1e-11 * np.abs(r).max()
        assert r[zeros].min() >= -scale and r[ones].max() <= scale


# ------------------------------------------------------------------ 5. bad input
BAD = [
    (dict(shear="band", shear_band_width=0.0), None, "shear_band_width=0 is outside"),
    (dict(shear="band", shear_band_width=-0.01), None, "shear_band_width=-0.01 is outside"),
    (dict(shear="band", shear_band_width=float("nan")), None, "shear_band_width must be finite"),
    (dict(shear="profile"), [1.0, np.nan, 2.0], "shear_profile contains NaN"),
    (dict(shear="profile"), [1.0, -0.5, 2.0], "shear_profile has negative shear rates"),
    (dict(shear="profile"), [0.0, 0.0, 0.0], "shear_profile integrates to zero"),
    (dict(shear="profile"), np.ones((3, 3)), "shear_profile has shape (3, 3)"),
    (dict(shear="profile"), [1.0], "shear_profile has 1 value(s)"),
    (dict(shear="profile"), [[0.0, 1.0], [0.5 * H, 2.0]], "must cover the layer"),
    (dict(shear="profile"), [[0.1 * H, 1.0], [H, 2.0]], "must cover the layer"),
    (dict(shear="profile"), [[0.0, 1.0], [0.0, 2.0], [H, 1.0]], "finite and increasing"),
    (dict(shear="profile"), lambda z: 1.0 / 0.0, "shear_profile function failed"),
    (dict(shear="profile"), lambda z: -np.ones_like(z), "negative shear rates"),
    (dict(shear="profile"), lambda z: np.ones(3), "shear_profile function returned shape"),
    (dict(shear="profile"), None, "shear=profile needs a shear_profile"),
    (dict(shear="band"), [1.0, 2.0], "set shear=profile to use it"),
    (dict(shear="mu_i", pressure="lithostatic"), None, "shear=mu_i has no solution"),
    (dict(pressure="hydrostatic"), None, "pressure='hydrostatic' is not known"),
    (dict(shear="couette"), None, "shear='couette' is not known"),
]


@pytest.mark.parametrize("kwargs, data, message", BAD)
def test_bad_profile_input(kwargs, data, message):
    with pytest.raises(ParameterError) as exc:
        simulate(BASE.replace(**kwargs), shear_profile=data, nz=40)
    assert message in str(exc.value)


BAD_CLI = [
    (["--param", "shear=band", "--param", "shear_band_width=0"], None, "shear_band_width=0 is"),
    (["--param", "shear_band_width=nan"], None, "shear_band_width must be finite"),
    (["--param", "pressure=hydrostatic"], None, "pressure='hydrostatic' is not known"),
    (["--param", "shear=couette"], None, "shear='couette' is not known"),
    (["--param", "shear=mu_i", "--param", "pressure=lithostatic"], None, "no solution"),
    (["--param", "shear=profile"], None, "shear=profile needs a shear_profile"),
    (["--param", "shear=band"], "1\n2\n3\n", "set shear=profile to use it"),
    (["--param", "shear=profile"], "1\nnan\n3\n", "shear_profile contains NaN"),
    (["--param", "shear=profile"], "1\n-2\n3\n", "negative shear rates"),
    (["--param", "shear=profile"], "0\n0\n0\n", "integrates to zero"),
    (["--param", "shear=profile"], "0 1\n0.01 2\n", "must cover the layer"),
    (["--param", "shear=profile"], "1 2 3\n4 5 6\n", "1 or 2"),
    (["--param", "shear=profile"], "1\nabc\n", "line 2: not a number"),
]


@pytest.mark.parametrize("args, text, message", BAD_CLI)
def test_bad_profile_cli(args, text, message, tmp_path, capsys):
    out = tmp_path / "never.nc"
    argv = ["run", *args, "--nz", "40", "--out", str(out)]
    if text is not None:
        f = tmp_path / "gdot.txt"
        f.write_text(text)
        argv += ["--shear-profile", str(f)]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("granmix: error: ") and message in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out.exists()


def test_cli_profiles_run(tmp_path, capsys):
    from granmix import open_dataset

    f = tmp_path / "gdot.csv"
    z = np.linspace(0, H, 9)
    f.write_text("".join(f"{a:.10g}, {1 + 20 * a:.10g}\n" for a in z))
    out = tmp_path / "r.nc"
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "run",
                "--param",
                "shear=profile",
                "--param",
                "pressure=overburden",
                "--shear-profile",
                str(f),
                "--nz",
                "60",
                "--out",
                str(out),
            ]
        )
    assert exc.value.code == 0, capsys.readouterr().err
    ds = open_dataset(out)
    assert ds.attrs["shear"] == "profile" and ds.attrs["pressure"] == "overburden"
    gd = ds["shear_rate"].values
    # linear profile 1 + 20 z rescaled to int = u0: gdot(z) = u0 (1 + 20 z)/(h + 10 h^2)
    zc = ds["z"].values
    np.testing.assert_allclose(gd, BASE.u0 * (1 + 20 * zc) / (H + 10 * H**2), rtol=1e-8)
    np.testing.assert_allclose(
        ds["pressure"].values,
        make_pressure(BASE.replace(pressure="overburden"))(zc / H),
        rtol=1e-12,
    )


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"shear_band_width": 1e-4}, "narrower than the largest grain"),
        ({"shear_band_width": 1.25e-4, "d_large": 1e-4}, "underflow"),
    ],
)
def test_band_narrower_than_the_continuum_is_rejected(changes, match):
    with pytest.raises(ParameterError, match=match):
        simulate(Parameters(shear="band", **changes))


@pytest.mark.parametrize("shear", ["band", "profile", "mu_i"])
def test_steady_state_with_shear_profiles_converges_at_second_order(shear):
    # uniform pressure (mu_i has no static base there): the shear profile sets the local
    # diffusivity and velocity but cancels from Pe, so the exact steady state is the same
    kw = {"shear_profile": lambda z: 1.0 + 50.0 * z} if shear == "profile" else {}
    errs = []
    for nz in (40, 80, 160):
        run = simulate(Parameters(shear=shear), ic="unstable", nz=nz, **kw)
        assert run.steady and run.static_cells == 0
        errs.append(np.abs(run.phi_final - run.exact.cell_averages(nz)).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders >= 1.85), (errs, orders)


@pytest.mark.parametrize(
    "data",
    [np.ones(10) * (1 + 1j), lambda z: z * (1 + 1j)],
    ids=["array", "function"],
)
def test_complex_shear_profile_refused(data):
    with pytest.raises(ParameterError, match="complex"):
        make_shear(Parameters(shear="profile"), make_pressure(Parameters()), data)


@pytest.mark.parametrize(
    "data",
    [np.full(10, 1e308), np.full(10, 1e-320), lambda z: np.full_like(z, 1e-320)],
    ids=["near-overflow", "subnormal", "subnormal-function"],
)
def test_extreme_but_valid_shear_data_give_the_uniform_result(data):
    # only the shape matters: a constant near 1e308 or 1e-320 is uniform shear ("integrates to
    # zero" and a step-size underflow before the data were divided by their peak)
    uniform = simulate(Parameters())
    run = simulate(Parameters(shear="profile"), shear_profile=data)
    assert run.S_inf == pytest.approx(uniform.S_inf, abs=1e-12)
    assert np.allclose(
        run.model.closure.shear_profile(np.linspace(0, 1, 5)), Parameters().shear_rate
    )
