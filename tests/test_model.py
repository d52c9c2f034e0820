"""The finite-volume model: Jacobian, conservation, cell-Peclet guard, symmetry."""

import numpy as np
import pytest

from granmix import Grid, ParameterError, Parameters, SegregationModel
from granmix.closures import CLOSURE_REGISTRY

CASES = [(r, k, c) for r in (1.0, 1.3, 2.0, 5.0) for k in (0.5, 0.3) for c in CLOSURE_REGISTRY]


@pytest.mark.parametrize("size_ratio, k, closure", CASES)
def test_jacobian_matches_finite_differences(size_ratio, k, closure, rng):
    p = Parameters(size_ratio=size_ratio, small_fraction=k, closure=closure)
    n = 160
    model = SegregationModel(p, Grid(n))
    phi = rng.uniform(0.05, 0.95, n)
    jac = model.jacobian(phi).toarray()
    eps = 1e-7
    fd = np.empty_like(jac)
    for j in range(n):
        e = np.zeros(n)
        e[j] = eps
        fd[:, j] = (model.rhs(phi + e) - model.rhs(phi - e)) / (2 * eps)
    scale = np.abs(jac).max()
    assert np.abs(jac - fd).max() <= 1e-6 * scale


@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
def test_rhs_conserves_mass_to_roundoff(closure, rng):
    model = SegregationModel(Parameters(size_ratio=3.0, closure=closure), Grid(250))
    for _ in range(5):
        phi = rng.uniform(0, 1, 250)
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
