"""N-species parameters, closures and model: validation, the N = 2 reduction, splitting a species,
listing order, the initial layers, and the Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import Parameters
from granmix.closures import make_closure
from granmix.duan_closure import Duan2021
from granmix.grid import Grid
from granmix.initial import initial_profile, mixture_initial_profile
from granmix.mixture import Mixture, split_mixture_mapping
from granmix.mixture_closures import (
    MIXTURE_CLOSURE_REGISTRY,
    Duan2021Mixture,
    adapt_closure,
    ill_posed_fraction,
    make_mixture_closure,
)
from granmix.mixture_model import MixtureModel
from granmix.model import SegregationModel
from granmix.params import ParameterError
from granmix.runs.mixture import mixture_parameters, simulate_mixture
from granmix.solvers.mixture_compiled import rhs_and_jacobian

RNG = np.random.default_rng(12)


def _model(params, mix, closure=None, nz=120):
    law = make_mixture_closure(closure or params.closure, params, mix.K)
    if isinstance(law, Duan2021Mixture):
        # R_d up to 2.86 here, beyond its fits; its rates have no coefficient to weaken (as C_s
        # does for the others), so D is made stronger instead to keep the grid fine enough
        law = Duan2021Mixture(A=60.0, law=Duan2021(extrapolate=True))
    return MixtureModel(params, mix, law, Grid(nz))


def _random_state(n, nz):
    x = RNG.dirichlet(np.ones(n), nz).T
    return x


# ---------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"diameters": [1e-4, 2e-4], "fractions": [0.2, 0.3, 0.5]}, "same length"),
        ({"diameters": [1e-4, 2e-4], "fractions": [0.5, 0.6]}, "fractions sum to"),
        ({"diameters": [1e-4, -2e-4], "fractions": [0.5, 0.5]}, r"diameters\[1\]"),
        ({"diameters": [1e-4, 0.0], "fractions": [0.5, 0.5]}, r"diameters\[1\]"),
        ({"diameters": [1e-4, 2e-4], "fractions": [1.0, 0.0]}, r"fractions\[0\]"),
        (
            {"diameters": [1e-4, 2e-4], "fractions": [0.5, 0.5], "densities": [2500, 0]},
            r"densities\[1\]",
        ),
        ({"diameters": [1e-4, 2e-4], "fractions": [0.5, 0.5], "densities": [1]}, "same length"),
        ({"diameters": [1e-4] * 51, "fractions": [1 / 51] * 51}, "N in"),
        ({"diameters": [1e-4], "fractions": [1.0]}, "N in"),
        ({"diameters": [1e-4, "x"], "fractions": [0.5, 0.5]}, "real number"),
        ({"diameters": [1e-4, float("nan")], "fractions": [0.5, 0.5]}, "finite"),
        ({"diameters": 1e-4, "fractions": [0.5, 0.5]}, "list"),
    ],
)
def test_bad_mixture_gets_one_error_naming_the_parameter(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Mixture(**kwargs)


def test_mixture_accepts_comma_separated_strings_and_rescales_fractions():
    mix = Mixture("71.5e-6, 100e-6,143e-6", "0.2,0.3,0.5")
    assert mix.diameters == (71.5e-6, 100e-6, 143e-6)
    assert sum(mix.fractions) == pytest.approx(1.0, abs=1e-15)
    near = Mixture([1e-4, 2e-4], [0.5, 0.5 + 5e-7])  # within the tolerance: rescaled
    assert abs(sum(near.fractions) - 1.0) < 1e-15


def test_bidisperse_and_n_species_names_at_once_name_both():
    values = {"size_ratio": 2.0, "diameters": "1e-4,2e-4", "fractions": "0.5,0.5"}
    with pytest.raises(ParameterError, match="size_ratio.*diameters"):
        split_mixture_mapping(values)
    with pytest.raises(ParameterError, match="fractions is missing"):
        split_mixture_mapping({"diameters": "1e-4,2e-4"})
    with pytest.raises(ParameterError, match="N-species closure"):
        mixture_parameters({"closure": "schlick2016"})
    p, mix, closure = mixture_parameters(
        {"diameters": "1e-4,2e-4", "fractions": "0.4,0.6", "closure": "schlick2016", "p0": "500"}
    )
    assert p.p0 == 500.0 and mix is not None and mix.n == 2 and closure == "schlick2016"
    rest, none = split_mixture_mapping({"size_ratio": 3.0})
    assert none is None and rest == {"size_ratio": 3.0}


def test_unequal_densities_need_a_density_closure():
    mix = Mixture([1e-4, 2e-4], [0.5, 0.5], [2500.0, 4000.0])
    with pytest.raises(ParameterError, match="densities"):
        _model(Parameters(), mix)


# ---------------------------------------------------------------------- closures
@pytest.mark.parametrize("name", list(MIXTURE_CLOSURE_REGISTRY))
def test_pair_rates_are_antisymmetric_and_fluxes_sum_to_zero(name):
    p = Parameters()
    mix = Mixture([50e-6, 80e-6, 100e-6, 143e-6], [0.1, 0.2, 0.3, 0.4])
    law = make_mixture_closure(name, p, mix.K)
    phi = _random_state(4, 30)
    f = law.pair_rates(phi, mix.d, mix.rho(2500.0), np.full(30, 10.0), np.full(30, 1e3), 9.81)
    assert f.shape == (4, 4, 30)
    np.testing.assert_allclose(f, -np.swapaxes(f, 0, 1), rtol=0, atol=0)
    assert np.all(np.diagonal(f, axis1=0, axis2=1) == 0)
    assert np.all(f[0, 1:] > 0)  # the smallest sinks relative to every other species
    flux = np.sum(f * phi[:, None] * phi[None, :], axis=1)
    assert np.max(np.abs(flux.sum(axis=0))) < 1e-14 * np.max(np.abs(f))


def test_constant_closure_with_E_zero_is_the_pairwise_bidisperse_rate():
    p = Parameters(E=0.0)
    mix = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    law = make_mixture_closure("constant", p, mix.K)
    f = law.pair_rates(_random_state(3, 5), mix.d, mix.rho(2500), 7.0, 800.0, 9.81)
    dbar_k = float(mix.K @ mix.d)
    pref = p.B * p.rho_grain * 9.81 * 7.0 * dbar_k**2 / 800.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        np.testing.assert_allclose(f[i, j], pref * (mix.d[j] / mix.d[i] - 1), rtol=1e-14)


def test_log_closure_is_additive():
    p = Parameters()
    mix = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    law = make_mixture_closure("schlick2016", p, mix.K)
    phi = _random_state(3, 7)
    f = law.pair_rates(phi, mix.d, mix.rho(2500), 3.0, 1e3, 9.81)
    c, u = law.additive_form(phi, mix.d, mix.rho(2500.0), 3.0)
    np.testing.assert_allclose(f, c * (u[:, None, None] - u[None, :, None]), rtol=1e-14)
    np.testing.assert_allclose(f[0, 1], p.C_s * 3.0 * (mix.d @ phi) * np.log(80 / 50), rtol=1e-14)


def test_the_registry_closures_are_hyperbolic_and_a_non_monotone_one_is_flagged():
    p = Parameters()
    mix = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    for name in MIXTURE_CLOSURE_REGISTRY:
        law = make_mixture_closure(name, p, mix.K)
        if name == "duan2021":  # its fits hold for R_d <= 2 only (test_duan_closure.py)
            with pytest.raises(ParameterError, match="R_d=2.86"):
                law.check_species(mix.d, mix.rho(2500))
            continue
        assert ill_posed_fraction(law, mix.d, mix.rho(2500), 10.0, 1e3, 9.81) == 0.0, name

    class Rotating(type(make_mixture_closure("constant", p, mix.K))):  # type: ignore[misc]
        def pair_rates(self, phi, d, rho, gdot, p, g):
            # a cyclic order (0 sinks past 1, 1 past 2, 2 past 0): not a monotone ordering
            x = np.asarray(phi)
            f = np.zeros((3, 3) + x.shape[1:])
            f[0, 1], f[1, 2], f[2, 0] = 1.0, 1.0, 1.0
            return f - np.swapaxes(f, 0, 1)

    bad = Rotating.from_parameters(p, mix.K)
    assert ill_posed_fraction(bad, mix.d, mix.rho(2500), 10.0, 1e3, 9.81) > 0.5
    with pytest.warns(UserWarning, match="not hyperbolic"):
        run = simulate_mixture(p, mix, ic="mixed", nz=40, closure=bad, t_end=1e-3)
    # it inherits the constant closure's fast form but not its rates: not compiled
    assert run.trajectory.engine == "scipy"


def test_the_ill_posedness_warning_fires_on_the_compiled_path_too(monkeypatch):
    # the compiled path runs the check beside the loop, in a second thread: its answer must
    # still reach the caller as the warning, pointing at the caller's line
    import granmix.runs.mixture as rm

    monkeypatch.setattr(rm, "_ill_posed", lambda model: 0.25)
    mix = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    with pytest.warns(UserWarning, match="not hyperbolic at 25% of sampled") as got:
        run = simulate_mixture(Parameters(), mix, ic="mixed", nz=40, t_end=1e-3)
    assert run.trajectory.engine == "compiled"
    assert got[0].filename == __file__
    with pytest.warns(UserWarning, match="not hyperbolic at 25% of sampled") as got:
        rm.simulate_mixture_batch(Parameters(), [mix, mix], ic="mixed", nz=40, t_end=1e-3)
    assert len(got) == 2 and got[0].filename == __file__


def test_the_ill_posedness_check_is_kept_for_equal_inputs_only(monkeypatch):
    # the check (seeded, so a function of its inputs) is computed once for equal closure,
    # species, shear rate and pressure; a closure that is not a value is checked every time
    import dataclasses

    import granmix.runs.mixture as rm

    calls: list[tuple] = []

    def counted(*args):
        calls.append(args)
        return ill_posed_fraction(*args)

    monkeypatch.setattr(rm, "ill_posed_fraction", counted)
    monkeypatch.setattr(rm, "_ILL_POSED", type(rm._ILL_POSED)())
    p = Parameters()
    mix = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    run = lambda **kw: simulate_mixture(kw.pop("params", p), mix, ic="mixed", nz=40,  # noqa: E731
                                        t_end=1e-3, **kw)  # fmt: skip
    run()
    run(closure=make_mixture_closure("trewhela2021", p, mix.K))  # an equal closure
    assert len(calls) == 1
    run(params=dataclasses.replace(p, u0=2 * p.u0))  # twice the shear rate u0/h
    run(closure=make_mixture_closure("trewhela2021", dataclasses.replace(p, B=0.9 * p.B), mix.K))
    assert len(calls) == 3

    class Scaled(type(make_mixture_closure("trewhela2021", p, mix.K))):  # type: ignore[misc]
        scale = 1.0  # state outside the dataclass fields: its answers are not kept

    law = Scaled.from_parameters(p, mix.K)
    assert rm._value_key(law) is None and rm._value_key(np.ones(2)) is None
    run(closure=law)
    run(closure=law)
    assert len(calls) == 5
    monkeypatch.setattr(rm, "_ILL_POSED_KEEP", 2)
    for k in range(4):
        rm._ill_posed(rm._prepare(dataclasses.replace(p, p0=(k + 1) * p.p0), mix, "mixed", 40,
                                  "EXTRAP", None, None, None, None, False).model)  # fmt: skip
    assert len(rm._ILL_POSED) == 2


# ---------------------------------------------------------------------- the model
@pytest.mark.parametrize("closure", ["trewhela2021", "constant"])
@pytest.mark.parametrize(
    ("pressure", "shear"),
    [
        (pressure, shear)
        for pressure in ("uniform", "overburden", "lithostatic")
        for shear in ("uniform", "band", "mu_i")
        if not (pressure == "lithostatic" and shear == "mu_i")  # no mu(I) flow with p = 0 top
    ],
)
def test_n2_rhs_is_the_bidisperse_rhs_to_round_off(closure, pressure, shear):
    p = Parameters(closure=closure, pressure=pressure, shear=shear, small_fraction=0.3)
    nz = 300
    model = _model(p, Mixture.from_parameters(p), nz=nz)
    ref = SegregationModel(p, Grid(nz))
    phi = RNG.uniform(0, 1, nz)
    got = model.rhs_full(model.full(phi[None]))[0]
    scale = np.max(np.abs(ref.rhs(phi)))
    assert np.max(np.abs(got - ref.rhs(phi))) < 1e-13 * scale
    assert model.upwind_faces == ref.upwind_faces
    assert model.D_ref == pytest.approx(ref.D_ref, rel=1e-15)
    assert model.t_hat_per_t_diff == pytest.approx(ref.t_hat_per_t_diff, rel=1e-14)


@pytest.mark.parametrize("name", list(MIXTURE_CLOSURE_REGISTRY))
def test_splitting_a_species_into_identical_halves_changes_nothing(name):
    p = Parameters(C_s=0.01)
    whole = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    split = Mixture([50e-6, 80e-6, 143e-6, 80e-6], [0.2, 0.18, 0.5, 0.12])
    a, b = _model(p, whole, name), _model(p, split, name)
    phi = _random_state(3, a.grid.nz)
    share = RNG.uniform(0.2, 0.8, a.grid.nz)
    phi4 = np.vstack([phi[0], share * phi[1], phi[2], (1 - share) * phi[1]])
    ra, rb = a.rhs_full(phi), b.rhs_full(phi4)
    scale = np.max(np.abs(ra))
    for i, j in ((0, 0), (2, 2)):
        assert np.max(np.abs(rb[j] - ra[i])) < 1e-13 * scale
    assert np.max(np.abs(rb[1] + rb[3] - ra[1])) < 1e-13 * scale


@pytest.mark.parametrize("name", list(MIXTURE_CLOSURE_REGISTRY))
def test_listing_order_does_not_matter(name):
    p = Parameters(C_s=0.01)
    mix = Mixture([50e-6, 80e-6, 143e-6, 100e-6], [0.2, 0.3, 0.4, 0.1])
    perm = np.array([2, 0, 3, 1])
    other = Mixture(mix.d[perm], mix.K[perm])
    a, b = _model(p, mix, name), _model(p, other, name)
    phi = _random_state(4, a.grid.nz)
    ra, rb = a.rhs_full(phi), b.rhs_full(phi[perm])
    assert np.max(np.abs(rb - ra[perm])) < 1e-13 * np.max(np.abs(ra))
    np.testing.assert_array_equal(perm[b.order], a.order)


def test_jacobian_is_the_derivative_of_the_rhs():
    p = Parameters()
    mix = Mixture([50e-6, 80e-6, 143e-6], [0.2, 0.3, 0.5])
    model = _model(p, mix, nz=40)
    y = _random_state(3, 40)[:-1].ravel()
    jac = model.jacobian(0.0, y).toarray()
    assert np.all(jac[model.sparsity().toarray() == 0] == 0)
    v = RNG.normal(size=y.size)
    h = 1e-6
    fd = (model.rhs(0, y + h * v) - model.rhs(0, y - h * v)) / (2 * h)
    assert np.max(np.abs(jac @ v - fd)) < 1e-5 * np.max(np.abs(fd))


def test_initial_layers_hold_their_fractions_and_reduce_to_the_bidisperse_starts():
    grid = Grid(97)
    k = np.array([0.2, 0.3, 0.5])
    for ic in ("stable", "unstable", "mixed"):
        phi = mixture_initial_profile(ic, grid, k, [0, 1, 2])
        np.testing.assert_allclose(phi.mean(axis=1), k, rtol=0, atol=1e-15)
        np.testing.assert_allclose(phi.sum(axis=0), 1.0, rtol=0, atol=1e-15)
    stable = mixture_initial_profile("stable", grid, k, [0, 1, 2])
    assert stable[0, 0] == 1 and stable[2, -1] == 1 and stable[1, 30] == 1
    unstable = mixture_initial_profile("unstable", grid, k, [0, 1, 2])
    assert unstable[2, 0] == 1 and unstable[0, -1] == 1
    for ic in ("stable", "unstable", "mixed"):
        two = mixture_initial_profile(ic, grid, [0.3, 0.7], [0, 1])
        np.testing.assert_array_equal(two[0], initial_profile(ic, grid, 0.3))


def test_closure_for_n2_peclet_matches_the_bidisperse_closure():
    p = Parameters(small_fraction=0.4)
    model = _model(p, Mixture.from_parameters(p))
    assert model.t_hat_per_t_diff == pytest.approx(make_closure(p).Pe, rel=1e-14)


@pytest.mark.parametrize("name", list(MIXTURE_CLOSURE_REGISTRY))
def test_compiled_kernel_is_the_model_and_its_jacobian_the_derivative(name):
    p = Parameters(C_s=0.01, pressure="overburden", shear="band")
    mix = Mixture([50e-6, 80e-6, 100e-6, 143e-6], [0.1, 0.2, 0.3, 0.4])
    model = _model(p, mix, name, nz=100)
    y = _random_state(4, 100)[:-1]
    rhs, lower, diag, upper = rhs_and_jacobian(model, y)
    ref = model.rhs(0.0, y.ravel()).reshape(y.shape)
    assert np.max(np.abs(rhs - ref)) < 1e-13 * np.max(np.abs(ref))
    v = RNG.normal(size=y.shape)
    jv = np.einsum("cik,kc->ic", diag, v)
    jv[:, 1:] += np.einsum("cik,kc->ic", lower[1:], v[:, :-1])
    jv[:, :-1] += np.einsum("cik,kc->ic", upper[:-1], v[:, 1:])
    h = 1e-6
    fd = (model.rhs(0, (y + h * v).ravel()) - model.rhs(0, (y - h * v).ravel())) / (2 * h)
    assert np.max(np.abs(jv.ravel() - fd)) < 1e-6 * np.max(np.abs(fd))


def test_a_closure_written_elsewhere_plugs_in_through_the_shared_interface():
    # a toy size-and-density law with only ``pair_rates``: larger grains rise, heavier ones sink
    class Toy:
        def pair_rates(self, phi, d, rho, gdot, p, g):
            x = np.asarray(phi)
            w = np.log(np.asarray(d)) - 0.5 * np.log(np.asarray(rho) / 2500.0)
            scale = 0.01 * np.asarray(gdot) * np.tensordot(d, x, axes=(0, 0))
            return scale * (w[None, :] - w[:, None])[:, :, None] * np.ones(x.shape[1:])

    law = adapt_closure(Toy(), A=0.108, name="toy")
    mix = Mixture([80e-6, 80e-6, 143e-6], [0.3, 0.3, 0.4], [2500.0, 5000.0, 2500.0])
    run = simulate_mixture(Parameters(), mix, ic="mixed", nz=100, closure=law)
    assert run.steady and run.trajectory.engine == "scipy"
    assert run.to_dataset().attrs["closure"] == "toy"
    # the shooting reference, started from ln phi extrapolated to the wall (the large species'
    # wall fraction there underflows in the discrete solution), agrees to discretisation error
    assert abs(run.S_inf - run.S_inf_exact) < 5e-3
    assert np.max(np.abs(run.mass - mix.K)) < 1e-12
    # the heavy species of equal size ends lower than its light twin
    z = run.grid.centres
    heavy, light = (np.sum(z * run.phi_final[i]) / np.sum(run.phi_final[i]) for i in (1, 0))
    assert heavy < light


def test_a_large_single_run_copies_its_phi_out_of_the_loop_buffer(monkeypatch):
    """Below _VIEW_BYTES phi is a view of the compiled loop's state buffer (no new array); above,
    a copy (the buffer is up to twice phi); the values are the same."""
    import granmix.solvers.mixture_compiled as mc
    from granmix import Mixture, simulate_mixture

    mix = Mixture([80e-6, 100e-6, 140e-6], [0.3, 0.3, 0.4])
    view = simulate_mixture(mixture=mix, nz=40).phi
    monkeypatch.setattr(mc, "_VIEW_BYTES", 0)
    copied = simulate_mixture(mixture=mix, nz=40).phi
    assert view.base is not None and copied.base is None
    np.testing.assert_array_equal(view, copied)


def test_cached_pair_tables_are_those_of_the_diameters_and_read_only():
    from granmix.mixture_closures import _pair_tables, _ratio_and_sign, large_weights

    for d in ([70e-6, 100e-6, 140e-6], [140e-6, 70e-6, 100e-6], [50e-6, 60e-6, 90e-6, 200e-6]):
        dd = np.array(d)
        r, sign, w = _pair_tables(dd.tobytes())
        r0, s0 = _ratio_and_sign(dd)
        assert np.array_equal(r, r0) and np.array_equal(sign, s0)
        assert np.array_equal(w, large_weights(dd).reshape(dd.size**2, dd.size))
        with pytest.raises(ValueError, match="read-only"):
            w[0, 0] = 1.0


def test_pair_rates_of_a_list_and_a_permuted_array_agree():
    law = make_mixture_closure("trewhela2021", Parameters(), [0.2, 0.3, 0.5])
    d = [70e-6, 100e-6, 140e-6]
    phi = np.array([[0.2, 0.5], [0.3, 0.1], [0.5, 0.4]])
    f = law.pair_rates(phi, d, [2500.0] * 3, 10.0, 1000.0, 9.81)
    perm = [2, 0, 1]
    fp = law.pair_rates(phi[perm], np.array(d)[perm], [2500.0] * 3, 10.0, 1000.0, 9.81)
    assert np.allclose(fp, f[np.ix_(perm, perm)], rtol=1e-14, atol=0.0)


def test_variances_of_a_large_profile_are_taken_in_blocks_with_the_same_values(monkeypatch):
    import granmix.mixture_diagnostics as md

    phi = RNG_BLOCKS.uniform(0.0, 1.0, (7, 3, 50))
    k = phi.mean(axis=(0, 2))
    whole = md._variance(phi, k)
    monkeypatch.setattr(md, "_CHUNK", 2 * 3 * 50)  # two saved states a block, the last one alone
    np.testing.assert_array_equal(md._variance(phi, k), whole)
    np.testing.assert_array_equal(md._variance(phi[None], k), whole[None])
    np.testing.assert_allclose(whole, np.var(phi, axis=-1) + (phi.mean(-1) - k) ** 2, rtol=1e-12)


RNG_BLOCKS = np.random.default_rng(77)
