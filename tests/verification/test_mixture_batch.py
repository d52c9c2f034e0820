"""The batched N-species engine (:func:`granmix.simulate_mixture_batch`): each case equals its
single run, conserves every species and the sum, and N = 2 is the bidisperse run."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import Mixture, Parameters, Solver, simulate, simulate_mixture, simulate_mixture_batch
from granmix.params import ParameterError

TERNARY = Mixture([50e-6, 80e-6, 143e-6], [0.3, 0.3, 0.4])


def _cases():
    ps = [Parameters(size_ratio=r) for r in (1.5, 2.5)]
    mixes = [Mixture([p.d_large / p.size_ratio, p.d_large / np.sqrt(p.size_ratio), p.d_large],
                     [0.25, 0.25, 0.5]) for p in ps]  # fmt: skip
    return ps + [Parameters()], mixes + [TERNARY], ["stable", "unstable", "mixed"]


def test_batch_equals_single_runs_to_round_off():
    ps, mixes, ics = _cases()
    runs = simulate_mixture_batch(ps, mixes, ic=ics, nz=120)
    assert [r.ic for r in runs] == ics
    for p, mix, ic, run in zip(ps, mixes, ics, runs, strict=True):
        one = simulate_mixture(p, mix, ic=ic, nz=120)
        assert run.trajectory.engine == one.trajectory.engine == "compiled"
        assert run.status == one.status == "steady"
        # the same compiled loop on the same data: the same floating-point operations
        assert run.trajectory.n_steps == one.trajectory.n_steps
        np.testing.assert_allclose(run.trajectory.t_steps, one.trajectory.t_steps, rtol=1e-14)
        assert np.max(np.abs(run.phi - one.phi)) <= 1e-14
        assert run.S_inf == pytest.approx(one.S_inf, abs=1e-14)


def test_batch_runs_conserve_each_species_and_the_sum():
    ps, mixes, ics = _cases()
    for run in simulate_mixture_batch(ps, mixes, ic=ics, nz=120):
        k = run.mixture.K
        assert np.max(np.abs(run.mass - k[None, :])) < 1e-12
        assert np.max(np.abs(run.phi.sum(axis=1) - 1.0)) < 1e-12
        assert run.t[0] == 0.0 and run.trajectory.t[-1] == run.trajectory.t_steps[-1]


def test_n2_batch_is_the_bidisperse_run():
    ps = [Parameters(size_ratio=r) for r in (1.5, 2.0, 3.0)]
    runs = simulate_mixture_batch(ps, None, ic="unstable", nz=100)
    for p, run in zip(ps, runs, strict=True):
        ref = simulate(p, ic="unstable", nz=100)
        # same equations and grid; ROS2 against order-5 extrapolation: solver tolerance
        assert run.S_inf == pytest.approx(ref.S_inf, abs=1e-7)
        assert np.max(np.abs(run.phi_final[0] - ref.phi_final)) < 1e-7


def test_saved_states_are_bounded_and_on_step_ends():
    solver = Solver(n_out=9)
    (run,) = simulate_mixture_batch(Parameters(), TERNARY, ic="unstable", nz=80, solver=solver)
    tr = run.trajectory
    assert 2 <= tr.t.size <= 9 and tr.phi.shape == (tr.t.size, 3, 80)
    assert np.all(np.isin(tr.t, tr.t_steps)) and tr.t[-1] == tr.t_steps[-1]
    assert tr.S_steps.size == tr.n_steps + 1
    # S recorded inside the compiled loop is mixture_segregation of the saved states
    at = np.searchsorted(tr.t_steps, tr.t)
    np.testing.assert_allclose(tr.S_steps[at], run.S, rtol=1e-12, atol=1e-14)


def test_failure_is_a_status_and_t_end_stops():
    solver = Solver(max_steps=5)
    (bad,) = simulate_mixture_batch(Parameters(), TERNARY, nz=80, solver=solver)
    assert bad.status == "failed" and "maximum number of steps (5)" in bad.trajectory.message
    runs = simulate_mixture_batch(Parameters(), [TERNARY, TERNARY], nz=80, t_end=2.0)
    one = simulate_mixture(Parameters(), TERNARY, nz=80, t_end=2.0)
    for run in runs:
        assert run.status == "t_end" and run.t[-1] == pytest.approx(2.0, rel=1e-12)
        assert np.max(np.abs(run.phi_final - one.phi_final)) <= 1e-14


def test_case_counts_must_agree():
    with pytest.raises(ParameterError, match="numbers of cases"):
        simulate_mixture_batch([Parameters()] * 2, [TERNARY] * 3)


@pytest.mark.parametrize(("order4", "order"), [(False, 2.0), (True, 4.0)])
def test_temporal_order_of_the_compiled_schemes(order4, order):
    """Fixed steps on a smooth ternary start (nz = 40, to t_D = 0.02): the error against a
    2560-step reference halves by 2^order per halving of h (ROS2: 2, RODAS4: 4)."""
    from granmix.runs.mixture import _prepare
    from granmix.solvers.mixture_compiled import fixed_step_solution

    z = (np.arange(40) + 0.5) / 40
    c = np.cos(np.pi * z)
    ic = np.array([0.3 + 0.1 * c, 0.3 - 0.05 * c, 0.4 - 0.05 * c])
    case = _prepare(Parameters(), TERNARY, ic, 40, "EXTRAP", None, None, None, None)
    t = 0.02
    ref = fixed_step_solution(case.model, case.phi0, t / 2560, 2560, order4)
    errs = [
        np.max(np.abs(fixed_step_solution(case.model, case.phi0, t / n, n, order4) - ref))
        for n in (20, 40, 80)
    ]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - order) < 0.3), rates


def test_chunked_batch_is_the_same(monkeypatch):
    import granmix.solvers.mixture_compiled as mc

    ps, mixes, ics = _cases()
    whole = simulate_mixture_batch(ps, mixes, ic=ics, nz=60)
    monkeypatch.setattr(mc, "_CHUNK_BYTES", 1)  # one case per compiled call
    for a, b in zip(whole, simulate_mixture_batch(ps, mixes, ic=ics, nz=60), strict=True):
        assert a.trajectory.n_steps == b.trajectory.n_steps
        assert np.max(np.abs(a.phi - b.phi)) <= 1e-14


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_temporal_order_of_the_ndf(order):
    """Fixed steps of the NDF of each order (:mod:`granmix.solvers.mixture_bdf`) on the
    ternary case of the test above, from t_D = 0.02 (past the start's initial layer, where
    fixed steps are preasymptotic) over 0.05 t_D, the first ``order`` states from fine RODAS4
    steps: the error against a 5120-step RODAS4 reference falls by 2^order per halving of h
    (the slope of log error over n = 20, 40, 80 steps)."""
    from granmix.runs.mixture import _prepare
    from granmix.solvers.mixture_compiled import fixed_order_ndf, fixed_step_solution

    z = (np.arange(40) + 0.5) / 40
    c = np.cos(np.pi * z)
    ic = np.array([0.3 + 0.1 * c, 0.3 - 0.05 * c, 0.4 - 0.05 * c])
    case = _prepare(Parameters(), TERNARY, ic, 40, "EXTRAP", None, None, None, None)
    start = fixed_step_solution(case.model, case.phi0, 0.02 / 2560, 2560)
    t = 0.05
    ref = fixed_step_solution(case.model, start, t / 5120, 5120)
    errs = []
    for n in (20, 40, 80):
        h = t / n
        hist = [start] + [fixed_step_solution(case.model, start, h / 16, 16 * q)
                          for q in range(1, order + 1)]  # fmt: skip
        got = fixed_order_ndf(case.model, np.array(hist), h, n - order)
        errs.append(np.max(np.abs(got - ref)))
    slope = np.log2(errs[0] / errs[-1]) / 2
    assert abs(slope - order) < 0.3, (slope, errs)


def _with_scheme(monkeypatch, code):
    import granmix.solvers.mixture_compiled as mc

    monkeypatch.setattr(mc, "DEFAULT_SCHEME", code)


def test_ndf_runs_conserve_and_agree_with_rodas4(monkeypatch):
    """The NDF on the batch cases: each species' mass and the sum to round-off, and S_inf and
    tau_m those of RODAS4 to the tolerance's accuracy (rtol 1e-6)."""
    import granmix.solvers.mixture_compiled as mc

    ps, mixes, ics = _cases()
    _with_scheme(monkeypatch, mc.RODAS4)
    ref = simulate_mixture_batch(ps, mixes, ic=ics, nz=120)
    _with_scheme(monkeypatch, mc.NDF)
    runs = simulate_mixture_batch(ps, mixes, ic=ics, nz=120)
    for run, r4 in zip(runs, ref, strict=True):
        assert run.status == "steady"
        assert np.max(np.abs(run.mass - run.mixture.K[None, :])) < 1e-12
        assert np.max(np.abs(run.phi.sum(axis=1) - 1.0)) < 1e-12
        assert run.S_inf == pytest.approx(r4.S_inf, abs=1e-7)
        assert run.tau_m == pytest.approx(r4.tau_m, rel=1e-4, nan_ok=True)
        assert np.isnan(run.tau_m) == np.isnan(r4.tau_m)
        # the NDF keeps its Jacobian over many steps
        assert run.trajectory.n_jac < run.trajectory.n_steps / 5


def test_ndf_single_run_is_the_batch_run_and_stops_on_t_end():
    """The NDF (the default scheme) on four species: one run equals its batch case to
    round-off, and it stops on t_end."""
    import granmix.solvers.mixture_compiled as mc

    mix = Mixture([50e-6, 70e-6, 100e-6, 143e-6], [0.2, 0.3, 0.3, 0.2])
    assert mc._scheme(None) == mc.DEFAULT_SCHEME == mc.NDF
    with pytest.raises(ValueError, match="scheme"):
        mc._scheme(7)
    one = simulate_mixture(Parameters(), mix, ic="unstable", nz=80)
    (run,) = simulate_mixture_batch(Parameters(), mix, ic="unstable", nz=80)
    assert one.status == run.status == "steady"
    assert run.trajectory.n_steps == one.trajectory.n_steps
    assert np.max(np.abs(run.phi - one.phi)) <= 1e-14
    assert np.max(np.abs(run.mass - mix.K[None, :])) < 1e-12
    end = simulate_mixture(Parameters(), mix, nz=80, t_end=2.0)
    assert end.status == "t_end" and end.t[-1] == pytest.approx(2.0, rel=1e-12)


@pytest.mark.parametrize("d", [[10e-6, 300e-6], [10e-6, 100e-6, 300e-6]])
def test_ndf_reaches_the_steady_test_at_high_peclet(d):
    # Pe ~ 7000 (R_d = 30 overall, nz = 6925): the steady test divides each step's change by h
    # and multiplies by Pe, so Newton's remaining error must shrink with it near steady state
    # (without that bound these runs reached t_bound unsteady)
    k = [0.5, 0.5] if len(d) == 2 else [0.2, 0.3, 0.5]
    run = simulate_mixture(Parameters(), Mixture(d, k), throw=False)
    assert run.status == "steady", run.trajectory.message
    assert np.max(np.abs(run.mass - run.mixture.K[None, :])) < 1e-12
