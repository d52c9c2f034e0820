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
