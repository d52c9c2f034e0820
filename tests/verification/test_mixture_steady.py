"""N-species runs and steady states against the bidisperse model, the additive-rate exact steady
state and the boundary-value reference."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import Parameters, simulate
from granmix.closures import make_closure
from granmix.exact.mixture_steady import (
    additive_steady_state,
    mixture_steady_state,
    reference_steady_state,
)
from granmix.exact.steady import exact_steady_state
from granmix.grid import Grid
from granmix.mixture import Mixture
from granmix.mixture_closures import make_mixture_closure
from granmix.mixture_model import MixtureModel
from granmix.runs.mixture import simulate_mixture

TERNARY = Mixture([50e-6, 80e-6, 143e-6], [0.3, 0.3, 0.4])
QUATERNARY = Mixture([50e-6, 80e-6, 100e-6, 143e-6], [0.2, 0.3, 0.1, 0.4])


def _model(params, mix, closure, nz):
    return MixtureModel(params, mix, make_mixture_closure(closure, params, mix.K), Grid(nz))


@pytest.mark.parametrize(("ic", "method"), [("stable", "EXTRAP"), ("unstable", "BDF")])
def test_n2_run_is_the_bidisperse_run(ic, method):
    p = Parameters(size_ratio=2.0)
    run = simulate_mixture(p, ic=ic, nz=100, method=method)
    ref = simulate(p, ic=ic, nz=100, method=method)
    # same equations and grid (rhs equal to round-off, test_mixture); the runs differ only by
    # their steps (for EXTRAP: granmix's order-5 extrapolation vs the N-species RODAS4 engine),
    # i.e. to the solver tolerances
    assert run.trajectory.engine == ("compiled" if method == "EXTRAP" else "scipy")
    assert run.S_inf == pytest.approx(ref.S_inf, abs=1e-7)
    assert run.S_inf_exact == pytest.approx(ref.S_inf_exact, rel=1e-11)
    assert run.tau_m == pytest.approx(ref.tau_m, rel=1e-3 if ic == "stable" else 1e-5)
    assert np.max(np.abs(run.phi_final[0] - ref.phi_final)) < 1e-7
    np.testing.assert_allclose(run.mixing_layers[0], ref.mixing_layer, atol=1e-7)


def test_compiled_and_scipy_engines_agree():
    p = Parameters()
    a = simulate_mixture(p, TERNARY, ic="unstable", nz=120)
    b = simulate_mixture(p, TERNARY, ic="unstable", nz=120, method="BDF")
    assert a.trajectory.engine == "compiled" and b.trajectory.engine == "scipy"
    assert a.S_inf == pytest.approx(b.S_inf, abs=1e-7)
    assert a.tau_m == pytest.approx(b.tau_m, rel=1e-4)
    assert np.max(np.abs(a.phi_final - b.phi_final)) < 1e-6


@pytest.mark.parametrize("method", ["EXTRAP", "BDF"])
def test_runs_conserve_every_species_and_keep_the_sum_and_the_bounds(method):
    p = Parameters()
    for ic in ("stable", "unstable", "mixed"):
        run = simulate_mixture(p, QUATERNARY, ic=ic, nz=120, method=method)
        assert run.steady
        assert np.max(np.abs(run.mass - QUATERNARY.K)) < 1e-12
        assert np.max(np.abs(run.phi.sum(axis=1) - 1.0)) < 1e-12
        assert run.phi.min() > -1e-12 and run.phi.max() < 1 + 1e-12
        if ic != "mixed":
            assert np.isfinite(run.tau_m)
    # the run's steady state is the grid's discrete steady state (found without time stepping)
    discrete = run.model.steady_state(run.phi_final)
    assert np.max(np.abs(run.phi_final - discrete)) < 1e-6


def test_listing_order_and_splitting_do_not_change_a_run():
    p = Parameters()
    base = simulate_mixture(p, TERNARY, ic="unstable")
    perm = [2, 0, 1]
    other = simulate_mixture(p, Mixture(TERNARY.d[perm], TERNARY.K[perm]), ic="unstable")
    assert other.S_inf == pytest.approx(base.S_inf, abs=1e-7)
    assert other.tau_m == pytest.approx(base.tau_m, rel=1e-4)
    assert np.max(np.abs(other.phi_final - base.phi_final[perm])) < 1e-6
    halves = Mixture([50e-6, 80e-6, 80e-6, 143e-6], [0.3, 0.15, 0.15, 0.4])
    split = simulate_mixture(p, halves, ic="unstable")
    merged = split.phi_final[[0, 3]]
    assert np.max(np.abs(merged - base.phi_final[[0, 2]])) < 1e-6
    assert np.max(np.abs(split.phi_final[1] + split.phi_final[2] - base.phi_final[1])) < 1e-6


def test_pair_layers_of_strongly_segregating_pairs_sit_on_their_own_interfaces():
    """Each adjacent pair's mixing layer contains its own interface of the segregated state (the
    cumulative depth mean of the species below it) and not the other's, and a 1 % change of
    the fractions moves it by little. (The weakly segregating pairs beside a strong one are
    ill-conditioned: the mixture_diagnostics module docstring's limit.)"""
    p = Parameters()
    d = [50e-6, 100e-6, 200e-6]
    runs = [simulate_mixture(p, Mixture(d, k), nz=150) for k in ([0.3, 0.3, 0.4],
                                                                   [0.3, 0.31, 0.39])]  # fmt: skip
    for run in runs:
        layers = run.mixing_layers
        interfaces = np.cumsum(run.mixture.K[run.model.order])[:-1]
        for m, z in enumerate(interfaces):
            z1, z2, delta = layers[m]
            assert z1 < z < z2 and delta == pytest.approx(z2 - z1) and delta < 0.2
        assert layers[0, 1] < interfaces[1] and layers[1, 0] > interfaces[0]
    assert np.max(np.abs(runs[0].mixing_layers - runs[1].mixing_layers)) < 0.02


def test_split_species_keep_the_other_layers_and_have_none_between_them():
    p = Parameters()
    two = simulate_mixture(p, Mixture([1e-4, 2e-4], [0.6, 0.4]), nz=100)
    three = simulate_mixture(p, Mixture([1e-4, 1e-4, 2e-4], [0.3, 0.3, 0.4]), nz=100)
    assert list(three.model.pair_segregates) == [False, True]
    assert np.all(np.isnan(three.mixing_layers[0]))  # identical halves: no interface
    np.testing.assert_allclose(three.mixing_layers[1], two.mixing_layers[0], atol=1e-9)
    assert three.S_inf_exact >= 0.0


@pytest.mark.parametrize("closure", ["trewhela2021", "constant"])
@pytest.mark.parametrize("pressure", ["uniform", "overburden"])
def test_n2_reference_steady_state_is_the_bidisperse_exact_one(closure, pressure):
    p = Parameters(closure=closure, pressure=pressure, small_fraction=0.3)
    model = _model(p, Mixture.from_parameters(p), closure, 250)
    ref = reference_steady_state(model)
    exact = exact_steady_state(make_closure(p))
    assert ref.S_inf == pytest.approx(exact.S_inf, abs=1e-11)
    assert np.max(np.abs(ref.phi_cells[0] - exact.cell_averages(250))) < 1e-9


def test_additive_closed_form_is_the_shooting_reference():
    p = Parameters(C_s=0.01)
    model = _model(p, TERNARY, "schlick2016", 200)
    closed = additive_steady_state(model)
    # started at the closed form's wall values: the shooting then meets its own equations (a
    # different formulation: ln phi_i in z, not the softmax in zeta) in a few iterations
    shot = reference_steady_state(model, guess=closed.phi_bottom * (1 + 1e-3))
    assert closed.S_inf == pytest.approx(shot.S_inf, abs=1e-11)
    assert np.max(np.abs(closed.phi_cells - shot.phi_cells)) < 1e-9
    assert mixture_steady_state(model).method == "additive"


def _order(closure, mix, exact_of, nzs=(100, 200, 400)):
    """Observed orders of the discrete steady state against an exact one, computed once on the
    finest grid (its face masses give every coarser grid's exact cell averages)."""
    p = Parameters(C_s=0.01)
    exact = exact_of(_model(p, mix, closure, nzs[-1]))
    errs = []
    for nz in nzs:
        model = _model(p, mix, closure, nz)
        cells = np.diff(exact.mass[:, :: nzs[-1] // nz], axis=1) * nz
        discrete = model.steady_state(cells)
        np.testing.assert_allclose(discrete.mean(axis=1), mix.K, atol=1e-14)
        errs.append(np.max(np.abs(discrete - cells)))
    return np.log2(np.array(errs[:-1]) / np.array(errs[1:]))


def test_spatial_order_two_against_the_additive_exact_steady_state():
    rates = _order("schlick2016", TERNARY, additive_steady_state)
    assert np.all(rates > 1.95), rates


@pytest.mark.parametrize(
    ("closure", "mix"),
    [("trewhela2021", TERNARY), ("constant", TERNARY), ("trewhela2021", QUATERNARY)],
)
def test_ternary_and_quaternary_converge_at_order_two_to_the_reference(closure, mix):
    rates = _order(closure, mix, reference_steady_state, nzs=(100, 200, 400))
    assert np.all(rates > 1.95), rates


def test_a_fine_grids_reference_starts_from_a_coarse_grid_and_is_the_same(monkeypatch):
    # the shooting's start comes from the discrete steady state on a coarse grid when the
    # model's is fine (its cost grows with nz); the reference is the shooting solution's either
    # way, to its tolerance
    import granmix.exact.mixture_steady as ms

    model = _model(Parameters(), QUATERNARY, "trewhela2021", 2000)
    grids: list[int] = []
    steady = MixtureModel.steady_state

    def seen(self, *args, **kwargs):
        grids.append(self.grid.nz)
        return steady(self, *args, **kwargs)

    monkeypatch.setattr(MixtureModel, "steady_state", seen)
    coarse = reference_steady_state(model)
    assert grids == [ms._START_NZ]
    monkeypatch.setattr(ms, "_START_NZ", 10**6)
    full = reference_steady_state(model)
    assert grids == [250, 2000]
    assert coarse.S_inf == pytest.approx(full.S_inf, rel=1e-12)
    np.testing.assert_allclose(coarse.phi_cells, full.phi_cells, rtol=1e-9, atol=1e-12)
    # the same model on the other grid
    other = model.on_grid(Grid(300))
    assert other.grid.nz == 300 and other.closure is model.closure
    assert other.params is model.params and other.mixture is model.mixture


def test_a_coarse_start_that_fails_falls_back_to_the_models_grid(monkeypatch):
    import granmix.exact.mixture_steady as ms

    model = _model(Parameters(), TERNARY, "trewhela2021", 1200)
    steady = MixtureModel.steady_state

    def fails_coarse(self, *args, **kwargs):
        if self.grid.nz != 1200:
            raise RuntimeError("Newton did not converge in 50 iterations")
        return steady(self, *args, **kwargs)

    monkeypatch.setattr(MixtureModel, "steady_state", fails_coarse)
    np.testing.assert_allclose(ms._discrete_start(model),
                               ms._log_wall_values(steady(model)), rtol=1e-14)  # fmt: skip
