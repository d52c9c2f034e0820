"""Integrators: conservation, bounds, independence of the start, RK45 vs BDF, honest failures."""

import numpy as np
import pytest

from granmix import (
    METHODS,
    Grid,
    ParameterError,
    Parameters,
    SegregationModel,
    Solver,
    SolverError,
    initial_profile,
    integrate,
    simulate,
)

MATRIX = [(r, ic) for r in (1.0, 1.1, 2.0, 3.2, 5.0) for ic in ("stable", "unstable", "mixed")]


@pytest.mark.parametrize("method", ["EXTRAP", "BDF"])
@pytest.mark.parametrize("size_ratio, ic", MATRIX)
def test_mass_and_bounds_on_every_step(size_ratio, ic, method):
    model = SegregationModel(Parameters(size_ratio=size_ratio), Grid(250))
    phi0 = initial_profile(ic, model.grid, 0.5)
    tr = integrate(
        model,
        phi0,
        Solver(method=method),
        None,
        lambda t, y, d: (y.min(), y.max(), np.mean(y) - 0.5),
    )
    assert tr.status == "steady", tr.message
    lo, hi, drift = tr.observed.T
    assert lo.min() >= -1e-10 and hi.max() <= 1 + 1e-10
    assert np.abs(drift).max() <= 1e-12


@pytest.mark.parametrize("size_ratio", [1.1, 2.0, 3.2])
@pytest.mark.parametrize("k", [0.5, 0.3])
def test_final_state_does_not_depend_on_the_start(size_ratio, k):
    p = Parameters(size_ratio=size_ratio, small_fraction=k)
    finals = [simulate(p, ic=ic).phi_final for ic in ("stable", "unstable", "mixed")]
    for other in finals[1:]:
        assert np.abs(other - finals[0]).max() < 1e-6


def test_rk45_and_bdf_agree_to_their_tolerance():
    p = Parameters(size_ratio=2.0)
    t_end = 1.5 * simulate(p, ic="unstable", nz=100).model.seconds_per_t_diff / 15.83  # t_hat ~ 1.5
    runs = {
        m: simulate(
            p, ic="unstable", nz=100, t_end=t_end, solver=Solver(method=m, rtol=1e-7, atol=1e-10)
        )
        for m in ("BDF", "RK45", "Radau")
    }
    ref = runs["BDF"].phi
    for m in ("RK45", "Radau"):
        np.testing.assert_allclose(runs[m].t, runs["BDF"].t, rtol=1e-12)
        assert np.abs(runs[m].phi - ref).max() < 2e-5, m
        assert np.abs(runs[m].S - runs["BDF"].S).max() < 1e-5, m


def test_samples_hold_a_uniform_grid_and_the_transient():
    # to steady state: t = 0, the end, a uniform grid k dt over the whole run (between n_out/2
    # and n_out points) and, where they are finer, progress points in the early transient
    r = simulate(Parameters(size_ratio=2.0), ic="unstable")
    t = r.trajectory.t
    assert t[0] == 0.0 and t[-1] == r.trajectory.t_steps[-1]
    assert np.all(np.diff(t) > 0)
    dt = t[-2] - t[-3]  # the late samples are the uniform grid's
    grid = np.arange(0, int(t[-1] / dt * (1 + 1e-12)) + 1) * dt
    assert 201 // 2 <= grid.size <= 201 + 1
    k = np.searchsorted(t, grid * (1 - 1e-12))
    np.testing.assert_allclose(t[k], grid, rtol=1e-9, atol=0)  # every grid point is a sample
    assert 201 // 2 <= r.t.size <= 2 * 201 + 2
    assert r.t_hat[1] < 1e-3 and np.count_nonzero(r.t_hat < 1.0) >= 60


@pytest.mark.parametrize("method", ["EXTRAP", "BDF", "Radau", "CVODE"])
@pytest.mark.parametrize("ic", ["unstable", "stable"])
def test_sampled_S_resolves_the_early_transient(method, ic):
    # Pe = 10 (constant closure): the file's S, interpolated linearly at t_hat = 0.05, against
    # the dense output of S (Hermite on S, dS/dt at the steps, right to ~1e-5 here). With 201
    # samples uniform in t_hat over the whole run (dt_hat ~ 0.05) this erred by 2e-3 to 1e-2.
    from granmix.diagnostics import hermite_eval
    from granmix.theory import peclet_prefactor

    base = Parameters(E=0.0, closure="constant")
    p = base.replace(size_ratio=1.0 + 10.0 / peclet_prefactor(base))
    r = simulate(p, ic=ic, method=method)
    tr, k = r.trajectory, r.model.t_hat_per_t_diff
    dd = None if tr.d2S_steps is None else tr.d2S_steps / k**2
    t_hat = np.array([0.01, 0.05, 0.2])
    dense = hermite_eval(tr.t_steps * k, tr.S_steps, tr.dS_steps / k, t_hat, dd)
    err = np.abs(np.interp(t_hat, r.t_hat, r.S) - dense)
    assert err[1] < 2e-4, err
    assert err.max() < 5e-4, err


@pytest.mark.parametrize("size_ratio", [1.3, 3.0])
def test_sampled_S_resolves_the_whole_run(size_ratio):
    # unstable start: the sharp minimum of S (tau_m) and the late transient too. Uniform
    # samples erred by 1e-2 at the minimum, samples uniform in log t or in the change of S by
    # 8e-3 (S' = 0 there); measured now 2.1e-4 (R_d = 1.3) and 2.7e-4 (R_d = 3)
    from granmix.diagnostics import hermite_eval

    r = simulate(Parameters(size_ratio=size_ratio), ic="unstable")
    tr, k = r.trajectory, r.model.t_hat_per_t_diff
    t_hat = np.geomspace(1e-4, r.t_hat[-1], 4000)
    dense = hermite_eval(tr.t_steps * k, tr.S_steps, tr.dS_steps / k, t_hat, tr.d2S_steps / k**2)
    assert np.abs(np.interp(t_hat, r.t_hat, r.S) - dense).max() < 5e-4
    assert r.t.size <= 1.6 * 201


def test_t_end_gives_exact_output_grid():
    p = Parameters()
    r0 = simulate(p, ic="stable")
    t_end = r0.t[-1] / 10
    r = simulate(p, ic="stable", t_end=t_end)
    assert r.status == "t_end" and r.t.size == 201
    assert r.t[-1] == pytest.approx(t_end, rel=1e-12)
    assert np.isnan(r.S_inf) and np.isnan(r.delta_m)  # not steady: no steady-state values


def test_max_steps_is_a_failure_not_a_result():
    with pytest.raises(SolverError, match="maximum number of steps"):
        simulate(Parameters(), solver=Solver(max_steps=5))
    run = simulate(Parameters(), solver=Solver(max_steps=5), throw=False)
    assert run.status == "failed" and not run.success


def test_no_steady_state_by_t_max_is_a_failure():
    with pytest.raises(SolverError, match="no steady state by"):
        simulate(Parameters(), solver=Solver(t_max_diff=1e-3))


@pytest.mark.parametrize(
    "method",
    [
        "RK45",
        pytest.param(
            "CVODE",
            marks=pytest.mark.skipif(
                METHODS["CVODE"].missing() is not None, reason="scikit-sundae not installed"
            ),
        ),
    ],
)
def test_nonfinite_state_is_reported(method):
    class Broken(SegregationModel):
        def rhs(self, phi):
            out = super().rhs(phi)
            # breaks down once the bottom cell has lost 1e-3 of its small grains
            return out * np.nan if phi[0] < 1 - 1e-3 else out

    model = Broken(Parameters(), Grid(50))
    with np.errstate(all="ignore"):
        tr = integrate(model, initial_profile("stable", model.grid), Solver(method=method))
    assert tr.status == "failed"
    assert "non-finite" in tr.message or "failed" in tr.message


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "Euler"}, "method='Euler' is not known"),
        ({"rtol": 0}, "rtol=0 is outside"),
        ({"atol": -1}, "atol=-1 is outside"),
        ({"steady_tol": float("nan")}, "steady_tol=nan is outside"),
        ({"max_steps": 0}, "max_steps=0 is outside"),
        ({"n_out": 2}, "n_out=2 is outside"),
    ],
)
def test_bad_solver_settings(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        Solver(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"ic": "upside-down"}, "ic='upside-down' is not known"),
        ({"nz": 4}, r"nz=4 is outside the accepted range \[8, 1000000\]"),
        ({"nz": 100.5}, "nz must be an integer"),
        ({"t_end": -1.0}, r"t_end=-1.0 s is outside"),
        ({"t_end": float("nan")}, "t_end=nan s is outside"),
    ],
)
def test_bad_run_settings(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        simulate(Parameters(), **kwargs)


def test_dense_output_stays_in_bounds_and_keeps_still_cells():
    from granmix.solvers import hermite_states

    t_nodes = np.array([0.0, 1.0])
    # cell 0 rises to 1 with a steep start (the cubic would overshoot 1); cell 1 never moves
    y = np.array([[0.5, 0.3], [1.0, 0.3]])
    f = np.array([[3.0, 0.0], [0.0, 0.0]])
    t = np.linspace(0.0, 1.0, 11)
    out = hermite_states(t_nodes, y, f, t)
    assert out.max() <= 1.0 + 1e-12 and out.min() >= 0.0
    np.testing.assert_array_equal(out[:, 1], 0.3)  # bit for bit
    # where the cubic stays in bounds it is used (third-order accurate); where it would
    # overshoot, the sample is pulled onto the bound (the largest in-bounds blend with the chord)
    cubic = 0.5 + (3 * t**2 - 2 * t**3) * 0.5 + 3.0 * t * (1 - t) ** 2
    inside = cubic <= 1.0
    assert inside.any() and (~inside).any()
    np.testing.assert_allclose(out[inside, 0], cubic[inside], rtol=1e-14)
    np.testing.assert_allclose(out[~inside, 0], 1.0 + 1e-12, rtol=1e-14)
