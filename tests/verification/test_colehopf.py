"""Self-checks of granmix.exact.colehopf (exact Cole-Hopf solution) against independent
references."""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.integrate import quad, solve_ivp

try:
    from granmix.exact import colehopf as ch
except ImportError:  # package not installed: use the source tree
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
    from granmix.exact import colehopf as ch

GENERAL = ([0.2, 0.5, 0.7], [0.25, 1.0, 0.0, 0.5])  # mean 0.05 + 0.3 + 0 + 0.15 = 1/2
ICS = ["stable", "unstable", GENERAL]
GL_X, GL_W = np.polynomial.legendre.leggauss(20)


def _gl(m):
    """Composite Gauss-Legendre rule on [0, 1] with m panels (independent of the module)."""
    left = np.arange(m)[:, None] / m
    return (left + 0.5 * (GL_X + 1) / m).ravel(), np.tile(GL_W / (2 * m), m)


def _phi0(z, ic):
    breaks, values = ch._NAMED[ic] if isinstance(ic, str) else ic
    return np.asarray(values)[np.searchsorted(breaks, z, side="right")]


def _fv_segregation(pe, n_cells, times, ic="unstable"):
    """Finite-volume method of lines: central face values, BDF, exact tridiagonal jacobian."""
    h, e = 1.0 / n_cells, 1.0 / pe
    zc = (np.arange(n_cells) + 0.5) * h

    def rhs(_t, phi):
        pf = 0.5 * (phi[1:] + phi[:-1])
        flux = np.concatenate([[0.0], pf * (1 - pf) + e * np.diff(phi) / h, [0.0]])
        return np.diff(flux) / h

    def jac(_t, phi):
        a = 0.5 - 0.5 * (phi[1:] + phi[:-1])  # d(pf (1 - pf)) / d(phi_i) = (1 - 2 pf) / 2
        dl, du = a - e / h, a + e / h  # dF_{i+1/2} / d phi_i, d phi_{i+1}
        diag = np.zeros(n_cells)
        diag[:-1] += dl
        diag[1:] -= du
        return sp.diags([diag / h, du / h, -dl / h], [0, 1, -1], format="csc")

    sol = solve_ivp(
        rhs,
        (0.0, times[-1]),
        _phi0(zc, ic),
        method="BDF",
        t_eval=times,
        jac=jac,
        rtol=1e-10,
        atol=1e-12,
    )
    assert sol.success
    return 4.0 * h * np.sum((sol.y - 0.5) ** 2, axis=0), sol.y, zc


def test_orientation_values_pe10_unstable():
    s = ch.cole_hopf_segregation([0.05, 0.25, 1.0, 3.0], 10.0, "unstable")
    np.testing.assert_allclose(s, [0.7286, 0.2689, 0.2224, 0.6047], atol=5e-5)
    # full-precision values of this implementation (confirmed by the FV test below)
    np.testing.assert_allclose(
        s, [0.7285982675, 0.2689104921, 0.2223631596, 0.6046508674], atol=2e-10
    )


def test_finite_volume_pe10_unstable():
    times = np.linspace(0.05, 1.0, 20)
    exact = ch.cole_hopf_segregation(times, 10.0, "unstable")
    s1000, _, _ = _fv_segregation(10.0, 1000, times)
    s2000, y, zc = _fv_segregation(10.0, 2000, times)
    assert np.max(np.abs(s2000 - exact)) < 1e-6  # measured 1.9e-7, O(h^2)
    assert np.max(np.abs((4 * s2000 - s1000) / 3 - exact)) < 1e-9  # Richardson: 6e-11
    prof = ch.cole_hopf_profile(zc, 1.0, 10.0, "unstable")
    assert np.max(np.abs(y[:, -1] - prof)) < 1e-5


def test_finite_volume_pe200_unstable_uses_images():
    times = np.array([0.02, 0.05, 0.25, 0.5, 1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        exact = ch.cole_hopf_segregation(times, 200.0, "unstable")
    s2000, _, _ = _fv_segregation(200.0, 2000, times)
    s4000, _, _ = _fv_segregation(200.0, 4000, times)
    assert np.max(np.abs((4 * s4000 - s2000) / 3 - exact)) < 2e-9  # measured 2.6e-10


def test_exp_sin_integral_matches_quadrature():
    k = np.pi * np.arange(1, 8)
    for logc, sign, alpha, p, q in [
        (0.0, 1.0, 5.0, 0.0, 0.5),
        (-3.0, -1.0, -40.0, 0.2, 0.9),
        (1.0, 1.0, 0.0, 0.3, 0.35),
    ]:
        got = ch.exp_sin_integral(logc, sign, alpha, p, q, k)

        def f(z, kk, c=logc, sg=sign, a=alpha, p=p):
            return sg * np.exp(c + a * (z - p)) * np.sin(kk * z)

        ref = [quad(f, p, q, args=(kk,), epsabs=1e-14, epsrel=1e-12, limit=200)[0] for kk in k]
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("ic", ICS)
def test_bn_closed_form_against_quadrature(ic):
    pe, n = 10.0, np.arange(1, 6)
    edges, values = ch._parse_ic(ic)
    terms, big = ch._terms(pe, edges, values)
    b = np.exp(big) * sum(2 * ch.exp_sin_integral(*tm, n * np.pi) for tm in terms)
    z, w = _gl(400)
    cum = np.concatenate([[0.0], np.cumsum((0.5 - values) * np.diff(edges))])
    psi0 = np.exp(pe * np.interp(z, edges, cum))  # int_0^z (1/2 - phi0) is piecewise linear
    psi_s = np.cosh(pe * (z - 0.5) / 2) / np.cosh(pe / 4)
    ref = [2 * np.sum(w * (psi0 - psi_s) * np.sin(nn * np.pi * z)) for nn in n]
    np.testing.assert_allclose(b, ref, atol=1e-9)


@pytest.mark.parametrize("pe", [10.0, 40.0, 200.0])
@pytest.mark.parametrize("ic", ICS)
def test_profile_mean_and_bounds(ic, pe):
    z, w = _gl(400)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for t in [1e-3, 0.05, 0.3, 1.0, 4.0]:
            phi = ch.cole_hopf_profile(z, t, pe, ic)
            assert abs(np.sum(w * phi) - 0.5) < 1e-10
            assert phi.min() > -1e-12 and phi.max() < 1 + 1e-12


@pytest.mark.parametrize("ic", ICS)
def test_steady_logistic_limit(ic):
    z = np.linspace(0, 1, 501)
    for pe, t in [(10.0, 20.0), (200.0, 10.0)]:
        phi_s = 1.0 / (1.0 + np.exp(-pe * (0.5 - z)))
        assert np.max(np.abs(ch.cole_hopf_profile(z, t, pe, ic) - phi_s)) < 1e-10
    assert (
        np.max(
            np.abs(ch.cole_hopf_profile(z, 1.0, 10.0, ic) - 0.5 + 0.5 * np.tanh(5.0 * (z - 0.5)))
        )
        > 1e-4
    )  # not yet steady at t = 1


@pytest.mark.parametrize("pe", [10.0, 40.0, 100.0])
@pytest.mark.parametrize("ic", ICS)
def test_series_and_images_agree(ic, pe):
    z = np.linspace(0, 1, 801)
    edges, values = ch._parse_ic(ic)
    terms, big = ch._terms(pe, edges, values)
    for t in [0.01, 0.2, 1.0]:
        ps, dps, err = ch._series(z, t, pe, terms, big, 2 * ch._auto_modes(t, pe))
        pi, dpi = ch._images(z, t, pe, terms, big)
        if err < 1e-12:
            assert np.max(np.abs(dps / ps - dpi / pi)) / pe < 1e-12


@pytest.mark.parametrize("ic", ICS)
def test_truncation_and_quadrature_converged(ic):
    z = np.linspace(0, 1, 301)
    for t in [0.002, 0.05, 1.0]:
        n = ch._auto_modes(t, 10.0)
        a = ch.cole_hopf_profile(z, t, 10.0, ic, n_modes=n)
        b = ch.cole_hopf_profile(z, t, 10.0, ic, n_modes=3 * n)
        assert np.max(np.abs(a - b)) < 1e-12
        assert np.max(np.abs(ch.cole_hopf_profile(z, t, 10.0, ic, n_modes=n // 4) - b)) > 1e-12
    for pe, t in [(10.0, 1e-6), (10.0, 0.05), (200.0, 1e-4), (200.0, 0.5)]:
        s = ch.cole_hopf_segregation(t, pe, ic)
        assert abs(s - ch.cole_hopf_segregation(t, pe, ic, n_quad=6000)) < 1e-11
        if t < 1e-3:  # and the comparison is sensitive: too few panels are visibly wrong
            assert abs(s - ch.cole_hopf_segregation(t, pe, ic, n_quad=4)) > 1e-9
    # t = 1e-8, Pe = 200: layers ~7e-6 wide, need the refinement towards the breakpoints
    edges, _ = ch._parse_ic(ic)
    offs = np.r_[-1, 1][:, None] * np.geomspace(1e-9, 0.1, 30)
    cuts = np.r_[np.linspace(0, 1, 2001), np.add.outer(edges, offs).ravel()]
    cuts = np.unique(np.clip(cuts, 0, 1))
    h = np.diff(cuts)[:, None]
    zq, wq = (cuts[:-1, None] + 0.5 * h * (GL_X + 1)).ravel(), (0.5 * h * GL_W).ravel()
    ref = 4 * np.sum(wq * (ch.cole_hopf_profile(zq, 1e-8, 200.0, ic) - 0.5) ** 2)
    assert abs(ch.cole_hopf_segregation(1e-8, 200.0, ic) - ref) < 1e-11


def test_initial_state():
    for ic in ["stable", "unstable"]:
        assert ch.cole_hopf_segregation(0.0, 10.0, ic) == 1.0
        assert abs(ch.cole_hopf_segregation(1e-9, 10.0, ic) - 1.0) < 1e-3
    z = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(ch.cole_hopf_profile(z, 0.0, 10.0, "unstable"), z >= 0.5)
    assert ch.cole_hopf_segregation(0.0, 10.0, GENERAL) == pytest.approx(0.55)


def test_stable_monotone_unstable_interior_minimum():
    t = np.linspace(0.0, 4.0, 161)
    s_st = ch.cole_hopf_segregation(t, 10.0, "stable")
    assert np.all(np.diff(s_st) < 0)
    s_un = ch.cole_hopf_segregation(t, 10.0, "unstable")
    i = int(np.argmin(s_un))
    assert 0 < i < t.size - 1 and s_un[i] < 0.05 and s_un[-1] > s_un[i] + 0.5
    assert np.all(np.diff(s_un[: i + 1]) < 0) and np.all(np.diff(s_un[i:]) > 0)
    assert abs(s_un[-1] - s_st[-1]) < 1e-3  # same steady state, 1 - (4/Pe) tanh(Pe/4)
    assert abs(ch.cole_hopf_segregation(40.0, 10.0, "stable") - (1 - 0.4 * np.tanh(2.5))) < 1e-12


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"Pe": 0.0}, r"Pe .*0 < Pe.*0\.0"),
        ({"Pe": -1.0}, r"Pe .*-1\.0"),
        ({"Pe": np.nan}, r"Pe .*nan"),
        ({"Pe": np.inf}, r"Pe .*inf"),
        ({"Pe": 2000.0}, r"Pe .*Pe <= 1400.*2000"),
        ({"Pe": "ten"}, r"Pe .*ten"),
        ({"t": -0.1}, r"t .*0 <= t.*-0\.1"),
        ({"t": np.nan}, r"t .*nan"),
        ({"t": [0.1, np.inf]}, r"t .*inf"),
        ({"ic": "sideways"}, r"ic .*sideways"),
        ({"ic": ([0.5], [1.0, 1.0])}, r"ic: depth mean .*1/2.*1\.0"),
        ({"ic": ([0.5], [1.5, -0.5])}, r"ic: .*\[0, 1\]"),
        ({"ic": ([0.6, 0.4], [0.5, 0.5, 0.5])}, r"ic: breaks"),
        ({"ic": ([0.5], [0.5])}, r"ic: need len"),
        ({"ic": 3}, r"ic must"),
        ({"n_quad": 0}, r"n_quad .*0"),
        ({"n_quad": 2.5}, r"n_quad .*2\.5"),
    ],
)
def test_segregation_bad_inputs(kwargs, match):
    args = {"t": 0.1, "Pe": 10.0, "ic": "unstable"} | kwargs
    with pytest.raises(ValueError, match=match):
        ch.cole_hopf_segregation(**args)


def test_profile_bad_inputs():
    with pytest.raises(ValueError, match=r"z must lie in \[0, 1\]"):
        ch.cole_hopf_profile([0.5, 1.2], 0.1, 10.0)
    with pytest.raises(ValueError, match=r"t must be a scalar"):
        ch.cole_hopf_profile(0.5, [0.1, 0.2], 10.0)
    with pytest.raises(ValueError, match=r"t must be finite .*-1"):
        ch.cole_hopf_profile(0.5, -1.0, 10.0)
    with pytest.raises(ValueError, match=r"Pe must be finite .*-3"):
        ch.cole_hopf_profile(0.5, 0.1, -3.0)
    with pytest.raises(ValueError, match=r"n_modes .*0"):
        ch.cole_hopf_profile(0.5, 0.1, 10.0, n_modes=0)
    with pytest.raises(ValueError, match=r"ic must be one of"):
        ch.cole_hopf_profile(0.5, 0.1, 10.0, ic="Unstable")
