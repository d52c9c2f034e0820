"""The solver against the exact Cole–Hopf transient of the constant-coefficient closure."""

import numpy as np
import pytest

from granmix import (
    Parameters,
    SegregationModel,
    Solver,
    cole_hopf_profile,
    cole_hopf_segregation,
    make_closure,
    simulate,
)
from granmix.closures import peclet_prefactor

T_HAT = np.array([0.05, 0.25, 1.0, 3.0])


def burgers_params(pe: float) -> Parameters:
    # constant closure with E = 0: Pe = P0 (R_d - 1) exactly
    base = Parameters(E=0.0, closure="constant")
    return base.replace(size_ratio=1.0 + pe / peclet_prefactor(base))


def run_on_grid(pe, ic, nz):
    p = burgers_params(pe)
    model = SegregationModel(p)
    seconds_per_t_hat = model.seconds_per_t_diff / model.t_hat_per_t_diff
    run = simulate(
        p,
        ic=ic,
        nz=nz,
        t_end=3.0 * seconds_per_t_hat,
        solver=Solver(rtol=1e-10, atol=1e-13, n_out=61),
    )
    idx = np.searchsorted(run.t_hat, T_HAT - 1e-9)
    assert np.allclose(run.t_hat[idx], T_HAT, rtol=1e-9)
    return run, idx


def test_constant_closure_has_the_requested_peclet():
    assert make_closure(burgers_params(10.0)).Pe == pytest.approx(10.0, rel=1e-13)


def test_orientation_values():
    # Pe = 10, unstable start: S = 0.7286, 0.2689, 0.2224, 0.6047 at t_hat = 0.05, 0.25, 1, 3
    s = cole_hopf_segregation(T_HAT, 10.0, "unstable")
    np.testing.assert_allclose(s, [0.7286, 0.2689, 0.2224, 0.6047], atol=5e-5)


@pytest.mark.parametrize("ic", ["unstable", "stable"])
def test_segregation_converges_to_cole_hopf_at_second_order(ic):
    exact = cole_hopf_segregation(T_HAT, 10.0, ic)
    nzs = [100, 200, 400, 800]
    errors = []
    for nz in nzs:
        run, idx = run_on_grid(10.0, ic, nz)
        errors.append(np.abs(run.S[idx] - exact).max())
    order = np.polyfit(np.log(nzs), -np.log(errors), 1)[0]
    assert order >= 1.9, errors
    assert errors[-1] < 2e-5


def test_profile_matches_cole_hopf():
    run, idx = run_on_grid(10.0, "unstable", 400)
    for k, t in zip(idx, T_HAT, strict=True):
        exact = cole_hopf_profile(run.z_hat, t, 10.0, "unstable")
        assert np.abs(run.phi[k] - exact).max() < 2e-4, t


def test_unstable_start_passes_through_a_transient_minimum():
    run, _ = run_on_grid(10.0, "unstable", 200)
    tau = run.tau_m_hat
    t = np.linspace(0.2, 2.0, 2001)
    s = cole_hopf_segregation(t, 10.0, "unstable")
    assert tau == pytest.approx(t[np.argmin(s)], abs=2e-3)
