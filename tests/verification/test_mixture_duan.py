"""The closure of Duan et al. (2021) through the N-species model: the published neutral state is
reached by the model, the direction of segregation follows the paper's equilibrium concentration,
the engine converges at second order to the tight two-species reference, and a ternary conserves
mass, agrees with the shooting reference and is flagged as ill-posed where its rates make it so.
"""

import numpy as np
import pytest

from granmix.duan_closure import equilibrium_fraction
from granmix.exact.mixture_steady import reference_steady_state
from granmix.grid import Grid
from granmix.mixture import Mixture
from granmix.mixture_closures import make_mixture_closure
from granmix.mixture_model import MixtureModel
from granmix.params import Parameters
from granmix.runs.mixture import simulate_mixture

P = Parameters()
R_D, R_RHO = 2.0, 3.0  # steel and glass in the paper's 20:80 example: c_l,eq = 0.264
C_EQ = float(equilibrium_fraction(R_D, R_RHO))


def _pair(large_fraction):
    return Mixture([1e-3, 1e-3 * R_D], [1 - large_fraction, large_fraction], [2500.0, 2500 * R_RHO])


def _height(run, species):
    phi = run.phi_final[species]
    z = run.grid.centres
    return float(np.sum(z * phi) / np.sum(phi))


@pytest.mark.parametrize("ic", ["stable", "unstable", "mixed"])
def test_a_mixture_at_the_equilibrium_concentration_mixes_completely(ic):
    # at c_l = c_l,eq the flux of eq. (3.1) vanishes at every height of a uniform bed, and the
    # uniform bed is the only zero-flux state with that mean: from either layered start the model
    # must end there (S -> 0), not merely near it
    run = simulate_mixture(P, _pair(C_EQ), ic=ic, closure="duan2021")
    assert run.status == "steady"
    assert run.S_inf < 1e-12
    assert abs(_height(run, 1) - 0.5) < 1e-9
    assert run.S_inf_exact < 1e-12
    # the pair's rate vanishes at phi = K, but the two species do segregate elsewhere: a
    # mixing layer is measured (the whole layer), not NaN as for identical species
    assert bool(run.model.pair_segregates.all())
    assert run.mixing_layers[0, 2] == pytest.approx(1.0)


@pytest.mark.parametrize(("large", "rises"), [(C_EQ + 0.2, True), (C_EQ - 0.15, False)])
def test_large_heavy_grains_rise_above_and_sink_below_the_equilibrium_concentration(large, rises):
    run = simulate_mixture(P, _pair(large), ic="mixed", closure="duan2021")
    assert run.status == "steady"
    assert (_height(run, 1) > 0.5) is rises
    assert run.S_inf > 0.1  # far from mixed
    assert run.S_inf == pytest.approx(run.S_inf_exact, rel=2e-3)


def test_second_order_convergence_to_the_two_species_reference():
    # the reference is solved about phi = K (the level height): shooting from a wall cannot
    # resolve a profile that leaves it exponentially close to c_l,eq
    errs = []
    for nz in (250, 500, 1000):
        law = make_mixture_closure("duan2021", P, _pair(0.6).K)
        model = MixtureModel(P, _pair(0.6), law, Grid(nz))
        ref = reference_steady_state(model)
        assert ref.method == "levels"
        run = simulate_mixture(P, _pair(0.6), ic="mixed", nz=nz, closure="duan2021")
        errs.append(float(np.max(np.abs(run.phi_final - ref.phi_cells))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.8), (errs, orders)


@pytest.mark.parametrize("r_d", [1.5, 2.0])
@pytest.mark.parametrize("r_rho", [2.5, 3.0, 3.5])
def test_the_reference_at_the_equilibrium_concentration_is_uniform(r_d, r_rho):
    # phi = K is then a fixed point of the level-height ODE, unstable one way: round-off in
    # phi(u_k) grows along it (at R_d = 2, R_rho = 3 from a level height at the bottom the top
    # reached phi_0 = 1 - 4e-14), so the level height is taken at the wall where it does not
    c_eq = float(equilibrium_fraction(r_d, r_rho))
    mix = Mixture([1e-3, 1e-3 * r_d], [1 - c_eq, c_eq], [2500.0, 2500 * r_rho])
    model = MixtureModel(P, mix, make_mixture_closure("duan2021", P, mix.K), Grid(250))
    ref = reference_steady_state(model)
    assert ref.method == "levels"
    assert ref.S_inf < 1e-12
    assert np.max(np.abs(ref.phi_cells - mix.K[:, None])) < 1e-10  # cell means of the quadrature


def test_a_density_contrasted_ternary_conserves_mass_and_is_flagged_ill_posed():
    mix = Mixture([1e-3, 1.4e-3, 2e-3], [0.3, 0.3, 0.4], [2500.0, 4000.0, 7000.0])
    runs = []
    for ic in ("stable", "mixed"):
        with pytest.warns(UserWarning, match="not hyperbolic"):
            runs.append(simulate_mixture(P, mix, ic=ic, closure="duan2021"))
    ds = runs[0].to_dataset()
    phi = ds.phi.values
    assert np.max(np.abs(phi.mean(axis=-1) - phi[0].mean(axis=-1))) < 1e-12
    assert np.max(np.abs(phi.sum(axis=1) - 1.0)) < 1e-12
    assert runs[0].S_inf == pytest.approx(runs[1].S_inf, rel=1e-7)
    # the shooting reference (N = 3) within discretisation error at nz = 250
    assert runs[0].S_inf == pytest.approx(float(ds.S_inf_exact), rel=1e-3)
