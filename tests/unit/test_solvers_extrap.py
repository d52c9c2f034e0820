"""The compiled engine (EXTRAP) and the batch API against the reference model and solvers."""

import numpy as np
import pytest

from granmix import (
    Grid,
    ParameterError,
    Parameters,
    SegregationModel,
    Solver,
    exact_steady_state,
    make_closure,
    simulate,
)
from granmix.closures import CLOSURE_REGISTRY
from granmix.model import required_nz
from granmix.runs.batch import simulate_batch, steady_batch
from granmix.solvers.extrap import integrate_batch, jacobian_compiled, rhs_compiled
from granmix.theory import PE_CRITICAL

SPREAD = [
    (ic, r, k)
    for ic in ("stable", "unstable")
    for r, k in ((1.0, 0.5), (1.5, 0.3), (3.2, 0.5), (5.0, 0.5), (2.0, 0.7))
]


@pytest.mark.parametrize("closure", list(CLOSURE_REGISTRY))
@pytest.mark.parametrize(
    "r, k, pressure, shear",
    [
        (1.0, 0.5, "uniform", "uniform"),
        (2.0, 0.3, "uniform", "uniform"),
        (5.0, 0.5, "uniform", "uniform"),
        (2.0, 0.5, "overburden", "mu_i"),
        (3.0, 0.4, "lithostatic", "band"),
    ],
)
def test_same_discretisation_as_the_model(closure, r, k, pressure, shear, rng):
    p = Parameters(size_ratio=r, small_fraction=k, closure=closure, pressure=pressure, shear=shear)
    model = SegregationModel(p, Grid(required_nz(p)))
    form = model.fast_form()
    for _ in range(3):
        phi = rng.uniform(0, 1, model.grid.nz)
        ref = model.rhs(phi)
        assert np.abs(rhs_compiled(phi, form) - ref).max() <= 1e-13 * max(np.abs(ref).max(), 1)
        for got, want in zip(jacobian_compiled(phi, form), model.jacobian_bands(phi), strict=True):
            assert np.abs(got - want).max() <= 1e-12 * max(np.abs(want).max(), 1)


@pytest.mark.parametrize("ic, r, k", SPREAD)
def test_extrap_agrees_with_tight_bdf(ic, r, k):
    p = Parameters(size_ratio=r, small_fraction=k)
    ref = simulate(p, ic=ic, solver=Solver(method="BDF", rtol=1e-10, atol=1e-13, steady_tol=1e-10))
    run = simulate(p, ic=ic)  # EXTRAP, default tolerances
    assert run.solver.method == "EXTRAP"
    assert np.abs(run.phi_final - ref.phi_final).max() < 1e-7
    assert abs(run.S_inf - ref.S_inf) < 1e-8
    if np.isfinite(ref.tau_m):
        assert run.tau_m == pytest.approx(ref.tau_m, rel=1e-4)
    assert run.mass_drift <= 1e-12


def test_extrap_error_follows_the_tolerance():
    p = Parameters(size_ratio=2.0)
    t_end = 0.2 * SegregationModel(p).seconds_per_t_diff
    ref = simulate(
        p, ic="unstable", t_end=t_end, solver=Solver(method="Radau", rtol=1e-12, atol=1e-14)
    )
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        run = simulate(p, ic="unstable", t_end=t_end, solver=Solver(rtol=rtol, atol=rtol * 1e-3))
        errors.append(np.abs(run.phi_final - ref.phi_final).max())
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors


def test_batch_agrees_with_single_runs():
    params = [Parameters(size_ratio=r, small_fraction=k) for _, r, k in SPREAD]
    ics = [ic for ic, _, _ in SPREAD]
    ds = simulate_batch(params, ics)
    assert list(ds["status"].values) == ["steady"] * len(SPREAD)
    for i, (p, ic) in enumerate(zip(params, ics, strict=True)):
        run = simulate(p, ic=ic)
        assert float(ds["S_inf"][i]) == pytest.approx(run.S_inf, abs=1e-13)
        assert float(ds["delta_m"][i]) == pytest.approx(run.delta_m, abs=1e-13)
        assert float(ds["tau_m_hat"][i]) == pytest.approx(run.tau_m_hat, rel=1e-9, nan_ok=True)
        np.testing.assert_allclose(ds["phi_s_final"][i], run.phi_final, atol=1e-14)
        # S on the batch's t_hat grid against a separate run stopped at that time
        k = np.searchsorted(ds["t_hat"].values, 0.5)
        th = float(ds["t_hat"][k])
        if run.model.t_hat_per_t_diff > 0:
            stop = th / run.model.t_hat_per_t_diff * run.model.seconds_per_t_diff
            short = simulate(p, ic=ic, t_end=stop)
            assert float(ds["S"][i, k]) == pytest.approx(short.S[-1], abs=1e-6)


def test_a_failing_case_does_not_spoil_the_batch():
    grid = Grid(250)
    params = [Parameters(size_ratio=r) for r in (1.5, 2.0, 3.0)]
    models = [SegregationModel(p, grid) for p in params]
    forms = [m.fast_form() for m in models]
    stack = [np.array([f[j] for f in forms]) for j in range(7)]
    phi0 = np.array([np.where(grid.centres < 0.5, 1.0, 0.0)] * 3)
    rate = np.array([min(1.0, 1.0 / m.t_hat_per_t_diff) for m in models])
    args = (np.full(3, 0.5), np.zeros(3), 1e3, 1e-6, 1e-9, 1e-8, rate, 20000)
    good = integrate_batch(phi0, stack, *args)
    bad = phi0.copy()
    bad[1, 10] = np.nan
    mixed = integrate_batch(bad, stack, *args)
    assert good["status"] == ["steady"] * 3
    assert mixed["status"][0] == mixed["status"][2] == "steady"
    assert mixed["status"][1] != "steady"
    for i in (0, 2):
        np.testing.assert_array_equal(mixed["y"][i], good["y"][i])


def test_steady_batch_matches_exact_steady_state(rng):
    params = [Parameters(size_ratio=1.0)] + [
        Parameters(size_ratio=float(r), small_fraction=float(k), E=float(e))
        for r, k, e in zip(
            rng.uniform(1.01, 6, 40),
            rng.uniform(0.15, 0.85, 40),
            rng.choice([0.0, 1.0, 2.096], 40),
            strict=True,
        )
    ]
    ds = steady_batch(params)
    assert float(ds["S_inf"][0]) == 0.0 and float(ds["delta_m"][0]) == 1.0
    for i, p in enumerate(params[1:], start=1):
        ex = exact_steady_state(make_closure(p))
        assert float(ds["S_inf"][i]) == pytest.approx(ex.S_inf, abs=1e-12)
        assert float(ds["delta_m"][i]) == pytest.approx(ex.mixing_layer()[2], abs=1e-12)
        np.testing.assert_allclose(ds["phi_s"][i], ex.profile(ds["z_hat"].values), atol=1e-12)


def test_steady_batch_covers_every_pressure_and_closure():
    from granmix.model import required_nz

    ps = [
        Parameters(size_ratio=r, pressure=pr, closure=c)
        for r, c in ((2.0, "trewhela2021"), (2.0, "constant"), (1.3, "schlick2015"))
        for pr in ("uniform", "overburden", "lithostatic")
    ]
    ds = steady_batch(ps, nz=300)
    for i, p in enumerate(ps):
        run = simulate(p, ic="stable", nz=required_nz(p, 300))
        assert float(ds["S_inf"][i]) == pytest.approx(run.S_inf_exact, rel=1e-10)
        assert float(ds["delta_m"][i]) == pytest.approx(run.delta_m_exact, rel=1e-10)
        assert float(ds["S_inf"][i]) == pytest.approx(run.S_inf, abs=2e-3)  # and the run agrees


def test_steady_batch_refuses_a_static_base():
    with pytest.raises(ParameterError, match="static base"):
        steady_batch([Parameters(pressure="overburden", shear="mu_i")])


@pytest.mark.parametrize(
    "params",
    [Parameters(), {"size_ratio": 2}, [{"size_ratio": 2}], [Parameters(), "x"], 3.0, None],
    ids=["one-Parameters", "dict", "list-of-dicts", "list-with-str", "float", "None"],
)
def test_steady_batch_wants_a_sequence_of_parameters(params):
    with pytest.raises(ParameterError, match="sequence of granmix.Parameters"):
        steady_batch(params)


UNCOMPUTABLE = [
    Parameters(E=1e308),  # b = inf: Pe(1) = a + inf * 0
    Parameters(B=1e308),
    Parameters(A=1e-308),
    Parameters(B=1e300),  # finite, beyond 1e150
    Parameters(E=1e10),  # Pe(0)/Pe(1) = 1 + E (R_d - 1) beyond 1e6
    Parameters(closure="schlick2015", C_s=1e308),  # was > 100 s at full CPU
    Parameters(closure="schlick2015", C_s=1e10),  # was 13 s, S_inf = 1
    Parameters(closure="schlick2015", C_s=1e3),  # Pe 8e6: beyond the quadrature (1e5)
]


@pytest.mark.parametrize("bad", UNCOMPUTABLE)
def test_steady_batch_refuses_a_steady_state_it_cannot_compute(bad):
    import warnings

    from granmix.exact.steady import SteadyStates

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning flood on the way (it was 20000)
        with pytest.raises(ParameterError, match=r"case 1: no exact steady state: .*size_ratio="):
            steady_batch([Parameters(), bad], nz=50)
        states = SteadyStates([make_closure(bad), make_closure(Parameters())])
    assert states.reason[0].startswith("none: Pe(phi_s)") and states[0] is None
    assert np.isnan(states.S_inf[0]) and np.isnan(states.mixing_layer()[2][0])
    assert states.S_inf[1] == exact_steady_state(make_closure(Parameters())).S_inf


def test_steady_batch_gives_a_huge_but_finite_peclet_number_in_closed_form():
    # Pe = 4e11 is far beyond any grid (simulate refuses it) but its steady state is the step
    # of eq. (phisan) to within 1e-11: eq. (SPe) is 1 - 4/Pe there
    base = Parameters(closure="constant")
    pe0 = make_closure(base).Pe
    ds = steady_batch([base.replace(B=base.B * 1e10 / pe0 * 40)], nz=50)
    pe = float(ds["Pe"][0])
    assert float(ds["S_inf"][0]) == pytest.approx(1 - 4 / pe, rel=1e-15, abs=0)
    # the edges are heights near 1/2, exact to round-off: delta_m to about 1e-16 absolute
    assert float(ds["delta_m"][0]) == pytest.approx(PE_CRITICAL / pe, rel=0, abs=1e-15)
    np.testing.assert_array_equal(ds["phi_s"].values[0][:24], 1.0)
    np.testing.assert_array_equal(ds["phi_s"].values[0][26:], 0.0)


def test_batch_with_profiles_matches_single_runs():
    ps = [
        Parameters(pressure="overburden", shear="mu_i"),
        Parameters(pressure="lithostatic", shear="band"),
    ]
    ds = simulate_batch(ps, ic="mixed")
    for i, p in enumerate(ps):
        run = simulate(p, ic="mixed")
        assert float(ds["delta_m"][i]) == pytest.approx(run.delta_m, rel=1e-6)
        assert float(ds["S_inf"][i]) == pytest.approx(run.S_inf, rel=1e-6)
