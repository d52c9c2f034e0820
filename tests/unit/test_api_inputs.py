"""Bad and extreme input at the Python API: a ParameterError naming the argument, or a result."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granmix.solvers.compiled as compiled
from granmix import (
    Grid,
    ParameterError,
    Parameters,
    Solver,
    SolverError,
    exact_steady_state,
    make_closure,
    required_nz,
    simulate,
    theory,
)
from granmix.grid import NZ_MAX


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"t_end": "abc"}, "t_end"),
        ({"t_end": "100"}, "t_end"),
        ({"t_end": [1, 2]}, "t_end"),
        ({"t_end": -1.0}, "t_end"),
        ({"nz": 250.7}, "nz"),
        ({"nz": "250"}, "nz"),
        ({"params": "x"}, "params"),
        ({"params": {"size_ratio": 2}}, "params"),
        ({"solver": "EXTRAP"}, "solver"),
    ],
)
def test_simulate_refuses_bad_arguments_by_name(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        simulate(**kwargs)


@pytest.mark.parametrize("kwargs", [{"max_steps": "x"}, {"n_out": 3.5}, {"rtol": "1e-6"}])
def test_solver_refuses_non_numbers(kwargs):
    with pytest.raises(ParameterError, match=next(iter(kwargs))):
        Solver(**kwargs)


def test_solver_accepts_numpy_scalars():
    s = Solver(rtol=np.float32(1e-6), atol=np.float64(1e-9), max_steps=np.int64(1000))
    assert isinstance(s.rtol, float) and isinstance(s.max_steps, int)
    assert s.rtol == pytest.approx(1e-6, rel=1e-6)


def test_grid_beyond_the_largest_is_refused():
    Grid(NZ_MAX)
    with pytest.raises(ParameterError, match=str(NZ_MAX)):
        Grid(NZ_MAX + 1)


@pytest.mark.parametrize("kwargs", [{"A": 1e-12}, {"E": 1e6}])
def test_segregation_beyond_any_grid_is_one_clear_error(kwargs):
    # these asked for nz ~ 1e12 and 4e6 cells and ran out of memory
    with pytest.raises(ParameterError, match="beyond the largest grid"):
        required_nz(Parameters(**kwargs))


def test_full_step_records_end_the_run_with_a_plain_message(monkeypatch):
    # room for 40 step records at nz = 250: the run stops there and says why
    monkeypatch.setattr(compiled, "RECORD_BYTES", 16 * 250 * 42)
    with pytest.raises(SolverError, match="step records are full"):
        simulate(Parameters(), ic="unstable")


@settings(max_examples=60, deadline=None)
@given(
    st.floats(min_value=0.0, max_value=2.0),  # log10 size_ratio
    st.floats(min_value=-6.0, max_value=3.0),  # log10 A
    st.floats(min_value=-6.0, max_value=3.0),  # log10 B
    st.floats(min_value=-3.0, max_value=4.0),  # log10 E
    st.floats(min_value=-2.0, max_value=6.0),  # log10 p0
    st.floats(min_value=1e-6, max_value=1 - 1e-6),  # K
)
def test_any_decades_give_results_in_range_or_a_granmix_error(lr, la, lb, le, lp, k):
    try:
        p = Parameters(size_ratio=10**lr, A=10**la, B=10**lb, E=10**le, p0=10**lp, small_fraction=k)
        closure = make_closure(p)
        pe = closure.Pe
        assert math.isfinite(pe) and pe >= 0
        assert 0.0 <= theory.segregation_steady_logistic(pe, k) <= 1.0
        exact = exact_steady_state(closure)
        if exact is not None:
            z1, z2, delta = exact.mixing_layer()
            assert 0.0 <= z1 <= z2 <= 1.0 and 0.0 <= delta <= 1.0
            assert 0.0 <= exact.S_inf <= 1.0
        if required_nz(p) > 1500:
            return  # valid, but too fine a grid for a unit test; checked above without one
        run = simulate(p, throw=False)
    except (ParameterError, SolverError):
        return
    if run.success:
        assert 0.0 <= run.S_inf <= 1.0 + 1e-12
        # bounds up to the integrator's own local error (atol = 1e-9): a state may overshoot by
        # about atol, never by more than ten times it
        slack = 10 * run.solver.atol
        assert np.all((run.phi >= -slack) & (run.phi <= 1 + slack))
    else:
        assert run.trajectory.message


# ------------------------------------------------------------------ a hostile-input pass
def _bad_calls():
    import granmix as gm
    from granmix.inference.synthetic import synthetic_data
    from granmix.initial import initial_profile
    from granmix.size_distribution import lognormal_bins

    P = Parameters()
    M = gm.Mixture([1e-4, 2e-4], [0.5, 0.5])
    data = synthetic_data(P, [np.inf], np.linspace(0.02, 0.98, 12) * P.layer_height, 0.02, 1)
    # (call, what the one-line message must say); each was a raw TypeError, ValueError,
    # OverflowError, ZeroDivisionError or AttributeError, or a silent wrong acceptance
    return [
        (lambda: Parameters(p0=10**400), "p0 must be finite, got an integer of 401 digits"),
        (lambda: Parameters(g=1e308), "the layer height h = 0 is outside"),
        (lambda: Parameters(size_ratio=np.complex128(2 + 1j)), "size_ratio must be a real"),
        (lambda: simulate(P, ic=[0.5] * 59 + [[0.5]]), "initial profile must be"),
        (lambda: simulate(P, ic=None), "ic must be one of stable, unstable, mixed"),
        (lambda: simulate(P, nz=50, throw="no"), "throw must be True or False"),
        (lambda: simulate(P.replace(A=1e308), nz=50, t_end=100.0), "the diffusion rate A u0/h"),
        (lambda: gm.simulate_batch(P), "params must be a sequence of granmix.Parameters"),
        (lambda: gm.simulate_batch([{"size_ratio": 2}]), "case 0 is a dict"),
        (lambda: gm.simulate_batch([P], solver="EXTRAP"), "solver must be a granmix.Solver"),
        (lambda: gm.simulate_batch([P], nz=60, t_end=[10.0]), "t_end must be a real number"),
        (lambda: gm.simulate_batch([P], nz=60, t_end=True), "t_end must be a real number"),
        (lambda: gm.simulate_batch([P], nz=60, t_hat=[[0, 1], [2, 3]]), "t_hat must be a non"),
        (lambda: gm.simulate_batch([P], nz=60, t_hat=[-5, 0, 1]), "t_hat must be finite"),
        (lambda: gm.simulate_batch([P, P], ic=[np.full(60, 0.5)] * 2, nz=60), "ic[0]='ndarray'"),
        (lambda: gm.simulate_batch([P, P], ic=["stable"], nz=60), "ic: expected one value or 2"),
        (lambda: Solver(method=["BDF"]), "method=['BDF'] is not known"),
        (lambda: gm.simulate_mixture(P, M, solver="BDF"), "solver must be a granmix.Solver"),
        (lambda: gm.simulate_mixture(P, M, nz=50, throw="no"), "throw must be True or False"),
        (lambda: gm.simulate_mixture_batch(mixtures="abc", nz=50), "mixtures must be one granm"),
        (lambda: gm.simulate_mixture_batch(params=(p for p in [P, P]), mixtures=M), "generator"),
        (lambda: gm.Mixture(np.array([[1e-4, 2e-4], [3e-4, 4e-4]]), [0.25] * 4), "shape (2, 2)"),
        (lambda: gm.Mixture.from_mapping([1, 2]), "got a list"),
        (lambda: lognormal_bins(1e-4, 1e300, 5), "beyond what can be computed"),
        (lambda: initial_profile("stable", Grid(50), 1.5), "small_fraction=1.5 is outside"),
        (lambda: Parameters.from_mapping({1: 2}), "parameter names must be text, got 1"),
        (lambda: Parameters.from_mapping({"A": 1}, base={"A": 1}), "base must be a granmix"),
        (lambda: P.replace(foo=1), "unknown parameter 'foo'; accepted names: size_ratio"),
        (lambda: Parameters.from_mapping({"closure": None}), "closure must be a name"),
        (lambda: make_closure("trewhela2021"), "make_closure takes a granmix.Parameters"),
        (lambda: required_nz({}), "params must be a granmix.Parameters"),
        (lambda: gm.run_to_dataset(gm.simulate_mixture(P, M, nz=50)), "got a MixtureRun"),
        (lambda: gm.fit([1, 2, 3], "B"), "data must be a CSV file's path or a FitData"),
        (lambda: gm.fit(data, "B", nz="50"), "nz must be an integer"),
        (lambda: gm.fit(data, "B", ic=np.full(50, 0.5)), "ic=a ndarray is not known"),
        (lambda: gm.fit(data, "B", solver="BDF"), "solver must be a granmix.Solver"),
    ]


@pytest.mark.parametrize("k", range(36))
def test_hostile_calls_are_one_parameter_error(k):
    call, expect = _bad_calls()[k]
    with pytest.raises(ParameterError) as info:
        call()
    assert expect in str(info.value) and "\n" not in str(info.value), str(info.value)


def test_the_hostile_call_list_is_covered_whole():
    assert len(_bad_calls()) == 36


def test_a_profile_that_is_not_finite_has_no_mixing_layer():
    from granmix import mixing_layer

    assert all(math.isnan(v) for v in mixing_layer(np.full(50, np.nan)))
