"""The compiled N-species kernel's O(N^2) path for interpolated weights (``trewhela2021``) is the
general O(N^3) sum over W_ijk, and both are the model's rhs."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import Mixture, Parameters
from granmix.grid import Grid
from granmix.mixture_closures import large_weights, make_mixture_closure
from granmix.mixture_model import MixtureModel
from granmix.solvers import mixture_compiled as mc
from granmix.solvers.mixture_kernels import _kernel

RNG = np.random.default_rng(12)

#: unsorted diameters with a tie (a pair of equal diameters has chi = 0, W = 0)
_D = [143e-6, 50e-6, 80e-6, 80e-6, 200e-6, 61e-6, 100e-6]


def _case(d: list[float], nz: int = 100) -> tuple[MixtureModel, np.ndarray]:
    n = len(d)
    k = RNG.uniform(0.5, 1.5, n)
    mix = Mixture(d, k / k.sum())
    p = Parameters(pressure="overburden", shear="band")
    model = MixtureModel(p, mix, make_mixture_closure("trewhela2021", p, mix.K), Grid(nz), None)
    phi = RNG.uniform(0.05, 1.0, (n, nz))
    return model, phi / phi.sum(axis=0)


def _both(model: MixtureModel, y: np.ndarray) -> tuple[tuple, tuple]:
    form = mc._fast_form(model)
    assert form is not None and form.interpolated
    args = list(mc._Compiled(model, form).args)
    i = mc._FIELDS.index("interp")
    args[i] = True
    fast = _kernel(y, tuple(args), True)
    args[i] = False
    return fast, _kernel(y, tuple(args), True)


@pytest.mark.parametrize("d", [_D, _D[:3], sorted(_D)[::-1]])
def test_sorted_sums_are_the_general_weights_and_the_model(d):
    model, phi = _case(d)
    y = np.ascontiguousarray(phi[:-1])
    fast, general = _both(model, y)
    ref = model.rhs(0.0, y.ravel()).reshape(y.shape)
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(fast[0] - ref)) < 1e-13 * scale
    assert np.max(np.abs(fast[0] - general[0])) < 1e-13 * scale
    for a, b in zip(fast[1:], general[1:], strict=True):  # the Jacobian blocks
        assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b))


@pytest.mark.parametrize("interp", [True, False])
@pytest.mark.parametrize(
    ("closure", "d"),
    [("trewhela2021", _D), ("constant", _D), ("schlick2016", [97e-6, 100e-6, 103e-6, 99e-6])],
)
def test_face_major_rhs_is_the_jacobian_kernels_rhs(closure, d, interp):
    """The rhs-only path (:func:`~granmix.solvers.mixture_kernels._rhs_faces`, faces innermost)
    and the rhs the Jacobian kernel returns are the same fluxes: equal to round-off, for the
    interpolated weights, the general W sums and a closure without an E term."""
    n, nz = len(d), 100
    k = RNG.uniform(0.5, 1.5, n)
    mix = Mixture(d, k / k.sum())
    p = Parameters(pressure="overburden", shear="band")
    model = MixtureModel(p, mix, make_mixture_closure(closure, p, mix.K), Grid(nz), None)
    phi = RNG.uniform(0.05, 1.0, (n, nz))
    y = np.ascontiguousarray((phi / phi.sum(axis=0))[:-1])
    form = mc._fast_form(model)
    assert form is not None
    args = list(mc._Compiled(model, form).args)
    args[mc._FIELDS.index("interp")] = interp and form.interpolated
    kinds.add((bool(args[mc._FIELDS.index("has_h")]), bool(args[mc._FIELDS.index("interp")])))
    rhs_only = _kernel(y, tuple(args), False)[0]
    with_jac = _kernel(y, tuple(args), True)[0]
    ref = model.rhs(0.0, y.ravel()).reshape(y.shape)
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(rhs_only - with_jac)) < 1e-13 * scale
    assert np.max(np.abs(rhs_only - ref)) < 1e-13 * scale


#: the (has_h, interp) branches the test above went through
kinds: set[tuple[bool, bool]] = set()


def test_face_major_rhs_went_through_every_branch():
    assert kinds == {(True, True), (True, False), (False, False)}


def test_interpolated_form_with_other_weights_is_refused():
    model, _ = _case(_D[:4])
    form = mc._fast_form(model)
    assert form is not None
    w = large_weights(np.asarray(model.d))
    from dataclasses import replace

    bad = replace(form, W=0.5 * w)
    with pytest.raises(ValueError, match="large_weights"):
        mc._Compiled(model, bad)


def test_a_run_leaves_the_threads_floating_point_mode_as_it_was():
    # the time loop flushes denormals to zero while it runs (x86): the caller's thread must get
    # gradual underflow back. Outside the main thread the loop runs in the caller's thread.
    import threading

    from granmix import simulate_mixture

    got: list[float] = []

    def run() -> None:
        mix = Mixture([50e-6, 80e-6, 143e-6], [0.3, 0.3, 0.4])
        simulate_mixture(Parameters(), mix, nz=40, t_end=1.0)
        got.append(float(np.multiply(np.array([1e-300]), 1e-10)[0]))

    worker = threading.Thread(target=run)
    worker.start()
    worker.join()
    assert got == [pytest.approx(1e-310, rel=1e-6)]


def _blocks(nz, m, pivot):
    lower, diag, upper = (RNG.normal(size=(nz, m, m)) for _ in range(3))
    if pivot:  # large off-diagonal entries: the LU swaps its pivot rows
        diag[:, 1, 0] += 50.0
    lower[::7, 0, 1] = 0.0
    return lower, diag, upper


def _applied(lower, diag, upper, gh, out):
    """M out, M = I - gh J (J block tridiagonal)."""
    mv = out - gh * np.einsum("cik,kc->ic", diag, out)
    mv[:, 1:] -= gh * np.einsum("cik,kc->ic", lower[1:], out[:, :-1])
    mv[:, :-1] -= gh * np.einsum("cik,kc->ic", upper[:-1], out[:, 1:])
    return mv


@pytest.mark.parametrize("pivot", [False, True])
@pytest.mark.parametrize("m", [2, 3, 9])
def test_block_thomas_solves_and_the_two_by_two_path_is_the_general_one(pivot, m):
    from granmix.solvers.mixture_kernels import _factor, _factor_n, _solve, _solve_n

    nz, gh = 50, 0.3
    lower, diag, upper = _blocks(nz, m, pivot)
    r = RNG.normal(size=(m, nz))
    outs: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    for fac, sol in ((_factor, _solve), (_factor_n, _solve_n)):
        lu, x, pl = np.zeros((nz, m, m)), np.zeros((nz, m, m)), np.zeros((nz, m, m))
        piv = np.zeros((nz, m), dtype=np.int64)
        out = np.empty((m, nz))
        assert fac(lower, diag, upper, gh, lu, piv, x, pl)
        sol(lu, pl, x, r, out, np.empty((nz, m)))
        if pivot and fac is _factor_n:
            assert piv[:, 0].mean() > 0.5  # the row swaps are exercised
        # each solves M out = r
        np.testing.assert_allclose(_applied(lower, diag, upper, gh, out), r, atol=1e-10)
        outs.append(out)
        xs.append(x)
    # the dispatcher (the unrolled path for 2 x 2 blocks) and the general loops agree: the
    # same X_c = M'_c^-1 (-gh U_c) and solution to round-off
    np.testing.assert_allclose(xs[0], xs[1], rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(outs[0], outs[1], rtol=1e-11, atol=1e-13)


def test_a_singular_pivot_block_is_reported():
    from granmix.solvers.mixture_kernels import _factor

    for m in (2, 4):
        nz = 5
        lower, upper = np.zeros((nz, m, m)), np.zeros((nz, m, m))
        diag = np.zeros((nz, m, m))
        diag[2] = np.eye(m)  # M'_2 = I - I = 0
        args = (np.zeros((nz, m, m)), np.zeros((nz, m), dtype=np.int64), np.zeros((nz, m, m)))
        assert not _factor(lower, diag, upper, 1.0, args[0], args[1], args[2], np.zeros((nz, m, m)))
