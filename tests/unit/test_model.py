"""The finite-volume model: Jacobian, conservation, cell-Peclet guard, symmetry."""

import numpy as np
import pytest

from granmix import Grid, ParameterError, Parameters, SegregationModel
from granmix.closures import CLOSURE_REGISTRY
from granmix.model import required_nz
from granmix.params import PRESSURES

CASES = [(r, k, c) for r in (1.0, 1.3, 2.0, 5.0) for k in (0.5, 0.3) for c in CLOSURE_REGISTRY]
PROFILES = [
    (pr, sh)
    for pr in PRESSURES
    for sh in ("uniform", "band", "mu_i")
    if (pr, sh) != ("lithostatic", "mu_i")
]


def fd_bands(model, phi, eps=1e-7):
    """Tridiagonal Jacobian by central differences, three coloured perturbations at a time."""
    n = phi.size
    lower, main, upper = np.zeros(n - 1), np.zeros(n), np.zeros(n - 1)
    for c in range(3):
        e = np.zeros(n)
        e[c::3] = eps
        col = (model.rhs(phi + e) - model.rhs(phi - e)) / (2 * eps)
        for j in range(c, n, 3):
            main[j] = col[j]
            if j > 0:
                upper[j - 1] = col[j - 1]
            if j < n - 1:
                lower[j] = col[j + 1]
    return lower, main, upper


def check_jacobian(model, rng):
    phi = rng.uniform(0.05, 0.95, model.grid.nz)
    got = model.jacobian_bands(phi)
    scale = max(np.abs(b).max() for b in got)
    for g, want in zip(got, fd_bands(model, phi), strict=True):
        assert np.abs(g - want).max() <= 1e-6 * scale


@pytest.mark.parametrize("size_ratio, k, closure", CASES)
def test_jacobian_matches_finite_differences(size_ratio, k, closure, rng):
    p = Parameters(size_ratio=size_ratio, small_fraction=k, closure=closure)
    check_jacobian(SegregationModel(p, Grid(required_nz(p, 160))), rng)


def test_dense_and_banded_jacobian_agree(rng):
    model = SegregationModel(Parameters(size_ratio=2.0), Grid(40))
    phi = rng.uniform(0, 1, 40)
    lower, main, upper = model.jacobian_bands(phi)
    dense = np.diag(main) + np.diag(upper, 1) + np.diag(lower, -1)
    np.testing.assert_array_equal(model.jacobian(phi).toarray(), dense)


@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
@pytest.mark.parametrize("pressure, shear", PROFILES)
def test_jacobian_with_profiles(pressure, shear, closure, rng):
    p = Parameters(size_ratio=3.0, closure=closure, pressure=pressure, shear=shear)
    model = SegregationModel(p, Grid(required_nz(p, 100)))
    if pressure == "lithostatic" and closure != "schlick2015":
        assert model.upwind_faces > 0  # the blended faces near the p = 0 top are exercised
    check_jacobian(model, rng)


@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
@pytest.mark.parametrize("pressure, shear", PROFILES)
def test_rhs_conserves_mass_to_roundoff(closure, pressure, shear, rng):
    p = Parameters(size_ratio=3.0, closure=closure, pressure=pressure, shear=shear)
    model = SegregationModel(p, Grid(required_nz(p)))
    for _ in range(5):
        phi = rng.uniform(0, 1, model.grid.nz)
        rate = model.rhs(phi)
        assert abs(np.mean(rate)) <= 1e-12 * np.abs(rate).max()


def test_wall_fluxes_are_zero(rng):
    model = SegregationModel(Parameters(), Grid(64))
    q = model.flux(rng.uniform(0, 1, 64))
    assert q[0] == 0.0 and q[-1] == 0.0


def test_mixed_monodisperse_is_steady():
    model = SegregationModel(Parameters(size_ratio=1.0), Grid(50))
    assert np.abs(model.rhs(np.full(50, 0.5))).max() == 0.0


def test_cell_peclet_guard():
    # R_d = 5: Pe_max = Pe(phi = 0) = 290.6, so nz must exceed 145
    with pytest.raises(ParameterError, match=r"use nz >= 146"):
        SegregationModel(Parameters(size_ratio=5.0), Grid(145))
    m = SegregationModel(Parameters(size_ratio=5.0), Grid(146))
    assert m.cell_peclet <= 2.0


def test_constant_closure_mirror_symmetry(rng):
    # with constant coefficients, phi -> 1 - phi together with z -> 1 - z maps solutions to
    # solutions (swap the species and turn the layer upside down)
    model = SegregationModel(Parameters(size_ratio=2.0, closure="constant"), Grid(60))
    phi = rng.uniform(0, 1, 60)
    mirrored = 1.0 - phi[::-1]
    np.testing.assert_allclose(model.rhs(mirrored), -model.rhs(phi)[::-1], atol=1e-10)


def test_time_scales():
    p = Parameters()
    model = SegregationModel(p)
    assert model.t_hat_per_t_diff == pytest.approx(model.closure.Pe, rel=1e-12)
    assert model.seconds_per_t_diff == pytest.approx(p.layer_height**2 / model.D_ref)
