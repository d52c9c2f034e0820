r"""The compiled N-species engine: linearly implicit Rosenbrock methods and a variable-order
BDF with the analytic block-tridiagonal Jacobian, the face kernels, the block solve and the
whole time loop in numba.

Three schemes (:data:`ROS2`, :data:`RODAS4` and the default :data:`NDF`,
:data:`DEFAULT_SCHEME`):

- RODAS4 (Hairer & Wanner 1996, *Solving ODEs II*, Sect. IV.7, their published
  coefficients): six stages, order 4 with an embedded order-3 solution, stiffly accurate and
  L-stable; M k_i = gamma h f(y + sum_j a_ij k_j) + gamma sum_j c_ij k_j, y_new = y + sum_j m_j
  k_j, the last stage k_6 the error estimate; one Jacobian and one block factorisation of
  M = I - gamma h J a step.
- ROS2: the Rosenbrock 2(3) pair of Shampine & Reichelt (1997, SIAM J. Sci.
  Comput. 18, 1; MATLAB's ode23s), gamma = 1/(2 + sqrt(2)): M k_1 = f(y),
  k_2 = M^-1 (f(y + h k_1/2) - k_1) + k_1, y_new = y + h k_2, second order, with a third stage
  at y_new for the error estimate (the engine before RODAS4; about 3x its steps).
- NDF: the numerical differentiation formulas of orders 1 to 5 with modified Newton, the
  Jacobian and factorisation kept over many steps (:mod:`.mixture_bdf`): about two rhs calls
  and two block solves a step; ~1.5x RODAS4's steps, but far cheaper ones for many species.

The measured orders (fixed steps on a smooth start) are 4 and 2, and 1 to 5 for the NDF
(``tests/verification/test_mixture_batch.py``). Every rhs is a difference of face fluxes that
vanish on the walls, so every column sum of J over cells vanishes and each k conserves each
species' mass: the update keeps the masses to round-off. M is block tridiagonal with
(N - 1) x (N - 1) blocks, factorised by block Thomas with the inverse of each pivot block (from
an LU with partial pivoting; by Cramer's rule for 2 x 2 blocks), so that a solve is matrix-vector
products only. The step loop, the S record and the saved states are all inside one compiled call per
run (:func:`integrate_mixture_compiled`) or per batch of runs (:func:`integrate_mixture_batch`);
the states are kept on a bounded buffer (about 2 ``n_out`` rows, thinned to ``n_out``).

The engine takes closures with a :meth:`~granmix.mixture_closures.MixtureClosure.fast_form` and
grids without upwind-blended faces; :func:`granmix.simulate_mixture` falls back to scipy's BDF
otherwise. Stopping, the S record and failures as in :mod:`.mixture`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, Future, ThreadPoolExecutor, wait
from functools import partial
from typing import TypeVar

import numba as nb
import numpy as np
from numba.typed import List
from numpy.typing import NDArray

from ..mixture_closures import FastMixture, large_weights
from ..mixture_model import MixtureModel
from .base import Array, Solver
from .mixture import MixtureTrajectory, Observe, _thin
from .mixture_bdf import _fixed_ndf, _integrate_bdf
from .mixture_kernels import (
    _begin,
    _compact,
    _end,
    _ev,
    _factor,
    _fp_mode,
    _keep,
    _kernel,
    _observe,
    _record,
    _solve,
    _stop,
)
from .mixture_kernels import _work_nb as _work

__all__ = [
    "can_compile",
    "integrate_mixture_compiled",
    "integrate_mixture_batch",
    "rhs_and_jacobian",
    "fixed_step_solution",
    "fixed_order_ndf",
]

_D = 1.0 / (2.0 + math.sqrt(2.0))
_E32 = 6.0 + math.sqrt(2.0)

#: the largest phi a single run keeps as a view of the loop's state buffer [bytes]
_VIEW_BYTES = 64 * 2**20

#: bound on the raw state buffers of one batch chunk, all threads together [bytes]
_CHUNK_BYTES = 64 * 2**20

#: the control slots of a compiled loop (a float array of 3 a worker thread shares with the
#: caller): set _CANCEL nonzero to stop before the next step attempt; _T is the t_D of the last
#: accepted step and _DONE the cases of a batch call finished (progress, for a reader)
_CANCEL, _T, _DONE = 0, 1, 2

#: how long the waiting main thread sleeps between looks at the worker [s]
_POLL = 0.05

#: the fewest species for which the O(N^2) path of interpolated weights is taken: below, the
#: O(N^3) sums are as fast (measured: N = 3 about 20 % faster direct, N = 10 about 20 % slower)
_INTERP_MIN = 6

#: the schemes (codes of the compiled loops): ROS2, RODAS4 and the variable-order NDF
#: (:mod:`.mixture_bdf`)
ROS2, RODAS4, NDF = 0, 1, 2

#: the scheme when none is named (measured at nz = 250, ``benchmarks/bench_mixtures.py``: the
#: NDF takes ~1.5x RODAS4's steps but cheaper ones, the ternary study ~1.6x and the ten-bin run
#: ~2.2x faster than with RODAS4, whose (N-1)^3 Jacobian and factorisation every step dominate
#: for many species)
DEFAULT_SCHEME = NDF

#: RODAS4 (Hairer & Wanner 1996, Sect. IV.7, their published coefficients) in the form
#: M k_i = gamma h f(y + sum a_ij k_j) + gamma sum c_ij k_j, y_new = y + sum m_j k_j
_RODAS_GAMMA = 0.25
_RODAS_A = np.zeros((6, 6))
_RODAS_C = np.zeros((6, 6))
_a = (1.544, 0.9466785280815826, 0.2557011698983284, 3.314825187068521, 2.896124015972201,
      0.9986419139977817, 1.221224509226641, 6.019134481288629, 12.53708332932087,
      -0.687886036105895)  # fmt: skip
_c = (-5.6688, -2.430093356833875, -0.2063599157091915, -0.1073529058151375,
      -9.594562251023355, -20.47028614809616, 7.496443313967647, -10.24680431464352,
      -33.99990352819905, 11.7089089320616, 8.083246795921522, -7.981132988064893,
      -31.52159432874371, 16.31930543123136, -6.058818238834054)  # fmt: skip
_q = 0
for _i in range(1, 6):
    for _j in range(_i):
        _RODAS_A[_i, _j] = _a[_q] if _q < 10 else (_a[6:] + (1.0,))[_q - 10]
        _RODAS_C[_i, _j] = _c[_q]
        _q += 1
_RODAS_M = np.array([*_a[6:], 1.0, 1.0])


@nb.njit(cache=True, nogil=True)
def _states(n_keep, m, nz):
    """The saved-state buffer of a time loop for m = N - 1 evolved species: 2 ``n_keep`` rows
    and the final state, each with room for all N species (the loop writes the first m;
    :func:`~.mixture_kernels._compact` adds the last in place)."""
    return np.empty((2 * max(n_keep, 2) + 1, m + 1, nz))


@nb.njit(cache=True, nogil=True)
def _factors(m, nz):
    """The block factorisation's arrays (lu, piv, x, pl, zc) of :func:`_factor` and
    :func:`_solve`."""
    return (np.empty((nz, m, m)), np.empty((nz, m), dtype=np.int64), np.empty((nz, m, m)),
            np.empty((nz, m, m)), np.empty((nz, m)))  # fmt: skip


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _ros2(h, y, f0, mod, lo, di, up, fac, work, ks, ym, fs, y_new, f_new, jac_new):
    """One ROS2 step (module docstring): y_new, f_new = f(y_new) and the Jacobian at y_new;
    returns (ok, the error estimate's stage combination in ``ks[2]``, rhs calls)."""
    m, nz = y.shape
    gh = _D * h
    lu, piv, x, pl, zc = fac
    if not _factor(lo, di, up, gh, lu, piv, x, pl):
        return False, 0
    k1, k2, k3 = ks[0], ks[1], ks[2]
    f1, r = fs[0], fs[1]
    _solve(lu, pl, x, f0, k1, zc)
    for i in range(m):
        for c in range(nz):
            ym[i, c] = y[i, c] + 0.5 * h * k1[i, c]
    _ev(ym, mod, False, f1, jac_new[0], jac_new[1], jac_new[2], work)
    for i in range(m):
        for c in range(nz):
            r[i, c] = f1[i, c] - k1[i, c]
    _solve(lu, pl, x, r, k2, zc)
    for i in range(m):
        for c in range(nz):
            k2[i, c] += k1[i, c]
            y_new[i, c] = y[i, c] + h * k2[i, c]
    _ev(y_new, mod, True, f_new, jac_new[0], jac_new[1], jac_new[2], work)
    for i in range(m):
        for c in range(nz):
            r[i, c] = f_new[i, c] - _E32 * (k2[i, c] - f1[i, c]) - 2.0 * (k1[i, c] - f0[i, c])
    _solve(lu, pl, x, r, k3, zc)
    for i in range(m):
        for c in range(nz):
            k3[i, c] = (h / 6.0) * (k1[i, c] - 2.0 * k2[i, c] + k3[i, c])
    return True, 2


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _rodas4(h, y, f0, mod, lo, di, up, fac, work, ks, ym, fs, y_new, f_new, jac_new):
    """One RODAS4 step (Hairer & Wanner 1996, Sect. IV.7; six stages, order 4, embedded
    order 3, stiffly accurate): with M = I - gamma h J,
    M k_i = gamma h f(y + sum_j a_ij k_j) + gamma sum_j c_ij k_j, y_new = y + sum_j m_j k_j,
    error estimate k_6. Same outputs as :func:`_ros2` (the error in ``ks[5]``). The stage sums
    run one earlier stage at a time over whole contiguous rows (vectorised)."""
    m, nz = y.shape
    gh = _RODAS_GAMMA * h
    lu, piv, x, pl, zc = fac
    if not _factor(lo, di, up, gh, lu, piv, x, pl):
        return False, 0
    r = fs[0]
    for s in range(6):
        if s == 0:
            fst = f0
        else:
            for i in range(m):
                for c in range(nz):
                    ym[i, c] = y[i, c]
            for j in range(s):
                a = _RODAS_A[s, j]
                if a != 0.0:
                    for i in range(m):
                        for c in range(nz):
                            ym[i, c] += a * ks[j, i, c]
            fst = fs[1]
            _ev(ym, mod, False, fst, jac_new[0], jac_new[1], jac_new[2], work)
        for i in range(m):
            for c in range(nz):
                r[i, c] = gh * fst[i, c]
        for j in range(s):
            g = _RODAS_GAMMA * _RODAS_C[s, j]
            for i in range(m):
                for c in range(nz):
                    r[i, c] += g * ks[j, i, c]
        _solve(lu, pl, x, r, ks[s], zc)
    for i in range(m):
        for c in range(nz):
            y_new[i, c] = y[i, c]
    for j in range(6):
        a = _RODAS_M[j]
        for i in range(m):
            for c in range(nz):
                y_new[i, c] += a * ks[j, i, c]
    _ev(y_new, mod, True, f_new, jac_new[0], jac_new[1], jac_new[2], work)
    return True, 5


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _integrate(y0, mod, K, fast, t_bound, to_steady, rtol, atol, steady_tol, max_steps, n_keep,
               order4, ctl, states):  # fmt: skip
    """The whole time loop of one case, ROS2 or (``order4``) RODAS4, with preallocated work
    arrays and one Jacobian and block factorisation per step. ``ctl`` (float, 3): the control
    slots (:data:`_CANCEL` read before every step attempt, :data:`_T` written after every
    accepted one). ``states``: the saved-state buffer (:func:`_states`), given by the caller
    (allocated in the caller's thread, whose freed memory is reused from run to run: a buffer
    allocated in a fresh worker thread cost ~5 ms of page faults a ten-species run at nz =
    250).

    Returns (status code, n_steps, n_rhs, n_jac, t, steps (n_steps + 1, 3): t, S, dS/dt_D;
    states (count, N-1, nz) at the step indices ``idx``). States are kept on every ``stride``-th
    step in a buffer of 2 ``n_keep`` rows, the stride doubling (every other row dropped) when
    it fills, and the final state is always kept. Codes: 0 steady, 1 t_end, 2 max_steps,
    3 step-size underflow, 4 non-finite, 5 no steady state by t_bound, 6 cancelled.
    """
    fp_saved = _fp_mode(-1)
    m, nz = y0.shape
    n = m + 1
    sigma = 0.0
    for i in range(n):
        sigma += K[i] * (1.0 - K[i])
    work = _work(m, n, nz)
    y = y0.copy()
    y_new, ym = np.empty((m, nz)), np.empty((m, nz))
    f0, f_new = np.empty((m, nz)), np.empty((m, nz))
    ks = np.empty((6, m, nz))
    fs = np.empty((2, m, nz))
    jac = np.empty((3, nz, m, m))
    jac_new = np.empty((3, nz, m, m))
    fac = _factors(m, nz)
    expo = -1.0 / 4.0 if order4 else -1.0 / 3.0
    e_row = 5 if order4 else 2
    _ev(y, mod, True, f0, jac[0], jac[1], jac[2], work)
    steps, cap, nbuf, idx = _begin(y, f0, K, sigma, states, n_keep)
    count, stride = 1, 1
    t, h = 0.0, 1e-7 / fast
    n_steps, n_rhs, n_jac = 0, 1, 1
    while True:
        code = _stop(ctl, n_steps, max_steps)
        if code >= 0:
            break
        h = min(h, t_bound - t)
        if order4:
            ok, calls = _rodas4(h, y, f0, mod, jac[0], jac[1], jac[2], fac, work, ks,
                                ym, fs, y_new, f_new, jac_new)  # fmt: skip
        else:
            ok, calls = _ros2(h, y, f0, mod, jac[0], jac[1], jac[2], fac, work, ks,
                              ym, fs, y_new, f_new, jac_new)  # fmt: skip
        err = np.inf
        if ok:
            n_rhs += calls
            n_jac += 1
            acc = 0.0
            for i in range(m):
                for c in range(nz):
                    sc = atol + rtol * max(abs(y[i, c]), abs(y_new[i, c]))
                    acc += (ks[e_row, i, c] / sc) ** 2
            err = np.sqrt(acc / (m * nz))
        if not np.isfinite(err):
            h *= 0.25
            if h < 1e-300:
                code = 4
                break
            continue
        if err > 1.0:
            h *= max(0.2, 0.8 * err**expo)
            if h < 1e-14 * max(t, 1e-300):
                code = 3
                break
            continue
        secant = 0.0
        for i in range(m):
            for c in range(nz):
                secant = max(secant, abs(y_new[i, c] - y[i, c]))
        secant = secant / h * fast
        t += h
        n_steps += 1
        ctl[1] = t
        y, y_new = y_new, y
        f0, f_new = f_new, f0
        jac, jac_new = jac_new, jac
        s, ds = _observe(y, f0, K, sigma)
        steps, cap = _record(steps, cap, n_steps, t, s, ds)
        count, stride = _keep(states, idx, count, stride, nbuf, n_steps, y)
        if to_steady and secant < steady_tol:
            code = 0
            break
        if t >= t_bound * (1 - 1e-14):
            code = 5 if to_steady else 1
            break
        h *= min(5.0, 0.8 * max(err, 1e-12) ** expo)
    out_steps, out_states, out_idx = _end(states, idx, count, steps, n_steps, y)
    _fp_mode(fp_saved)
    return code, n_steps, n_rhs, n_jac, t, out_steps, out_states, out_idx


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _fixed(y0, mod, h, n_steps, order4):
    """``n_steps`` steps of size h without step control (for the order test)."""
    m, nz = y0.shape
    n = m + 1
    work = _work(m, n, nz)
    y, y_new, ym = y0.copy(), np.empty((m, nz)), np.empty((m, nz))
    f0, f_new = np.empty((m, nz)), np.empty((m, nz))
    ks, fs = np.empty((6, m, nz)), np.empty((2, m, nz))
    jac, jac_new = np.empty((3, nz, m, m)), np.empty((3, nz, m, m))
    fac = _factors(m, nz)
    _ev(y, mod, True, f0, jac[0], jac[1], jac[2], work)
    for _ in range(n_steps):
        if order4:
            _rodas4(h, y, f0, mod, jac[0], jac[1], jac[2], fac, work, ks, ym, fs,
                    y_new, f_new, jac_new)  # fmt: skip
        else:
            _ros2(h, y, f0, mod, jac[0], jac[1], jac[2], fac, work, ks, ym, fs,
                  y_new, f_new, jac_new)  # fmt: skip
        y, y_new = y_new, y
        f0, f_new = f_new, f0
        jac, jac_new = jac_new, jac
    return y


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _integrate_many(y0, d, F, alpha, G, H, HW, W, has_h, interp, order, pairs, span_inv, dlo,  # noqa: PLR0913
                    dsh, Dz, beta, s_scale, d_ref, dz,
                    K, fast, t_bound, to_steady, rtol, atol, steady_tol, max_steps, n_keep,
                    scheme, ctl):  # fmt: skip
    """:func:`_integrate` (``scheme`` :data:`ROS2` or :data:`RODAS4`) or
    :func:`~.mixture_bdf._integrate_bdf` (:data:`NDF`) for every case of a batch (leading axis
    of the per-case arrays), one after another in one compiled call; cancelled (``ctl``), it
    returns the cases it finished and the one it stopped in (:data:`_DONE` counts the finished
    ones)."""
    out = List()
    for b in range(y0.shape[0]):
        if ctl[0] != 0.0:
            break
        mod = (d[b], F[b], alpha[b], G[b], H[b], HW[b], W[b], has_h[b], interp[b], order[b],
               pairs[b], span_inv[b], dlo[b], dsh[b], Dz[b], beta[b], s_scale[b], d_ref[b],
               dz)  # fmt: skip
        states = _states(n_keep, y0.shape[1], y0.shape[2])
        if scheme == 2:
            res = _integrate_bdf(y0[b], mod, K[b], fast[b], t_bound[b], to_steady, rtol, atol,
                                 steady_tol, max_steps, n_keep, ctl, states)  # fmt: skip
        else:
            res = _integrate(y0[b], mod, K[b], fast[b], t_bound[b], to_steady, rtol, atol,
                             steady_tol, max_steps, n_keep, scheme == 1, ctl, states)  # fmt: skip
        out.append(res)
        if res[0] != 6:
            ctl[2] += 1.0
    return out


_R = TypeVar("_R")


def _scheme(scheme: int | None) -> int:
    """The scheme code: ``scheme``, or :data:`DEFAULT_SCHEME` when None."""
    code = DEFAULT_SCHEME if scheme is None else scheme
    if code not in (ROS2, RODAS4, NDF):
        raise ValueError(f"scheme must be ROS2 (0), RODAS4 (1) or NDF (2), got {scheme!r}")
    return code


def _control() -> Array:
    """Fresh control slots (:data:`_CANCEL`, :data:`_T`, :data:`_DONE`), all zero."""
    return np.zeros(3)


def _cancellable(
    tasks: Sequence[Callable[[], _R]],
    ctls: Sequence[Array],
    meanwhile: Callable[[], object] | None = None,
    tick: Callable[[], object] | None = None,
) -> list[_R]:
    """Run each task in a worker thread (the compiled loops release the GIL) while the main
    thread waits in short slices, so that its signal handlers run (SIGTERM raises
    :class:`~granmix._signals.Terminated`, Ctrl-C KeyboardInterrupt). ``meanwhile`` (Python
    work of the caller's) runs in the main thread once the workers are started: started
    before them in a thread of its own, it held the GIL while they started (up to the 5 ms
    switch interval each). On any exception there, or in a task, every control's
    :data:`_CANCEL` is set, the workers (which stop within a step) are joined, and the
    exception is re-raised. ``tick`` is called after each slice of the wait (every
    :data:`_POLL` s: a progress display reads the controls' :data:`_T`). Outside the main
    thread (no signal can reach it) a single task runs in the caller's thread, after
    ``meanwhile``, without ticks."""
    if len(tasks) == 1 and threading.current_thread() is not threading.main_thread():
        if meanwhile is not None:
            meanwhile()
        return [tasks[0]()]
    pool = ThreadPoolExecutor(len(tasks), thread_name_prefix="granmix-mixture")
    futs: list[Future[_R]] = []
    try:
        futs = [pool.submit(task) for task in tasks]
        if meanwhile is not None:
            meanwhile()
        pending = set(futs)
        while pending:
            done, pending = wait(pending, timeout=_POLL, return_when=FIRST_EXCEPTION)
            for fut in done:
                fut.result()  # a task's exception: raise it here (and cancel the others)
            if tick is not None and pending:
                tick()
        return [fut.result() for fut in futs]
    except BaseException:
        for ctl in ctls:
            ctl[_CANCEL] = 1.0
        raise
    finally:
        wait(futs)  # the workers see _CANCEL within a step
        pool.shutdown(wait=True)


_FIELDS = ("d", "F", "alpha", "G", "H", "HW", "W", "has_h", "interp", "order", "pairs", "span_inv",
           "dlo", "dsh", "Dz", "beta", "s_scale", "d_ref")  # fmt: skip


def _pair_tables(d: Array, order: NDArray[np.intp], m: int) -> dict[str, Array]:
    """For the interpolated weights: each pair's (lo, hi + 1) sorted positions (m, N, 2),
    1/(d_hi - d_lo) (0 where d_i = d_j) and d_lo - d_(0) (m, N), and the sorted diameters less
    the smallest, d_(q) - d_(0) (N,)."""
    pos = np.argsort(order)
    dsh = d[order] - d[order[0]]
    lo = np.minimum(pos[:m, None], pos[None, :])
    hi = np.maximum(pos[:m, None], pos[None, :])
    span = dsh[hi] - dsh[lo]
    return {
        "pairs": np.ascontiguousarray(np.stack([lo, hi + 1], axis=-1).astype(np.int64)),
        "span_inv": np.where(span > 0.0, 1.0 / np.where(span > 0.0, span, 1.0), 0.0),
        "dlo": np.ascontiguousarray(dsh[lo]),
        "dsh": np.ascontiguousarray(dsh),
    }


class _Compiled:
    """The model's fast form bound to its grid: rhs and Jacobian blocks of the reduced state."""

    def __init__(self, model: MixtureModel, form: FastMixture) -> None:
        self.model = model
        h_mat = np.ascontiguousarray(form.H, dtype=float)
        w = np.ascontiguousarray(form.W, dtype=float)
        m = model.n - 1
        d = np.ascontiguousarray(model.d, dtype=float)
        order = np.argsort(d, kind="stable")
        if form.interpolated and not np.array_equal(w, large_weights(d)):
            raise ValueError("a fast form with interpolated weights needs W = large_weights(d)")
        self.fields: dict[str, object] = {
            "d": d,
            "F": np.ascontiguousarray(form.F, dtype=float),
            "alpha": float(form.alpha),
            "G": np.ascontiguousarray(form.G, dtype=float),
            "H": h_mat,
            # HW[i, k, j] = H_ij W_ijk, for the Jacobian's contiguous sum over j
            "HW": np.ascontiguousarray(np.einsum("ij,ijk->ikj", h_mat, w)[:m]),
            "W": w,
            "has_h": bool(np.any(h_mat != 0.0)),
            # W by interpolation in diameter: chi from sums over the species in diameter order
            "interp": bool(form.interpolated) and model.n >= _INTERP_MIN,
            "order": order.astype(np.int64),
            **_pair_tables(d, order, m),
            "Dz": np.ascontiguousarray(form.Dz, dtype=float),
            "beta": float(form.beta),
            "s_scale": float(model.h / model.D_ref),
            "d_ref": float(model.D_ref),
        }
        self.args = tuple(self.fields[k] for k in _FIELDS) + (float(model.grid.dz),)

    def __call__(self, y: Array, jac: bool) -> tuple[Array, Array, Array, Array]:
        return _kernel(np.ascontiguousarray(y), self.args, jac)


def rhs_and_jacobian(model: MixtureModel, y: Array) -> tuple[Array, Array, Array, Array]:
    """(rhs (N-1, nz), lower, diag, upper (nz, N-1, N-1)) of the compiled kernel, for tests;
    raises if the closure has no fast form."""
    form = _fast_form(model)
    if form is None:
        raise ValueError(f"closure {model.closure.name!r} has no compiled form")
    return _Compiled(model, form)(np.asarray(y, dtype=float).reshape(model.n - 1, -1), True)


def _fast_form(model: MixtureModel) -> FastMixture | None:
    return model.closure.fast_form(model.d, model.rho, model._gdot_f, model._p_f, model.g)


def _owner(cls: type, name: str) -> type:
    return next(c for c in cls.__mro__ if name in c.__dict__)


def can_compile(model: MixtureModel) -> bool:
    """True when the compiled engine takes this model: a fast form defined with (or below) the
    class's ``pair_rates`` (a subclass that changes the rates but inherits its parent's fast form
    is not compiled), and no upwind faces."""
    cls = type(model.closure)
    own = issubclass(_owner(cls, "fast_form"), _owner(cls, "pair_rates"))
    return own and model.upwind_faces == 0 and _fast_form(model) is not None


def _bound(model: MixtureModel, phi0: Array) -> _Compiled:
    """The compiled form of ``model``, checked against its Python rhs at ``phi0``."""
    form = _fast_form(model)
    if form is None or model.upwind_faces:
        raise ValueError("the compiled N-species engine needs a fast form and no upwind faces")
    kern = _Compiled(model, form)
    y = np.ascontiguousarray(phi0[:-1], dtype=float)
    f0 = kern(y, False)[0]
    ref = model.rhs(0.0, y.ravel()).reshape(y.shape)
    # a bound on one face's segregation term, (cell Peclet number) / dz^2 in t_D units: at an
    # equilibrium start (a uniform mixture at a closure's neutral composition) the rhs itself
    # is round-off
    terms = model.cell_peclet / model.grid.dz**2 if math.isfinite(model.cell_peclet) else 0.0
    if np.max(np.abs(f0 - ref)) > 1e-10 * max(float(np.max(np.abs(ref))), terms, 1e-300):
        raise RuntimeError(
            f"closure {model.closure.name!r}: its fast_form disagrees with its pair_rates"
        )
    return kern


def _message(code: int, t: float, solver: Solver) -> tuple[str, str]:
    if code == 0:
        return "steady", f"steady state (max rate < {solver.steady_tol:g})"
    if code == 1:
        return "t_end", "reached t_end"
    if code == 2:
        return "failed", f"maximum number of steps ({solver.max_steps}) reached; increase max_steps"
    if code == 3:
        return "failed", f"step size underflow at t_D={t:.6g}"
    if code == 4:
        return "failed", f"non-finite phi at t_D={t:.6g}"
    return "failed", f"no steady state by t_D={t:.6g}; raise t_max_diff"


def _trajectory(
    model: MixtureModel, out: tuple, solver: Solver, wall: float, copy: bool = True
) -> MixtureTrajectory:
    """The trajectory of a compiled loop's output: the kept states thinned to ``n_out`` and
    completed with the last species in place in the loop's buffer (one pass, no temporaries);
    ``copy=False``: phi is a view of that buffer (no new array: a fresh one cost ~3 ms of page
    faults a ten-species run at nz = 250; the buffer is at most about twice phi), unless phi
    exceeds :data:`_VIEW_BYTES`: a large run's phi is copied, so that it does not hold twice
    its memory for as long as it is kept."""
    code, n_steps, n_rhs, n_jac, t, steps, states, idx = out
    status, message = _message(int(code), float(t), solver)
    keep = _thin(len(idx), solver.n_out)
    _compact(states, keep)
    phi = states[: keep.size]
    if copy or phi.nbytes > _VIEW_BYTES:
        phi = phi.copy()
    return MixtureTrajectory(
        t=steps[idx[keep], 0],
        phi=phi,
        t_steps=steps[:, 0].copy(),
        S_steps=steps[:, 1].copy(),
        dS_steps=steps[:, 2].copy(),
        status=status,
        message=message,
        n_steps=int(n_steps),
        n_rhs=int(n_rhs),
        n_jac=int(n_jac),
        wall_time=wall,
        engine="compiled",
    )


def integrate_mixture_batch(
    models: Sequence[MixtureModel],
    phi0s: Sequence[Array],
    solver: Solver,
    t_end: Sequence[float] | None = None,
    scheme: int | None = None,
) -> list[MixtureTrajectory]:
    """Integrate each ``models[b]`` from ``phi0s[b]`` (N, nz) to ``t_end[b]`` (t_D) or
    to steady state with ``scheme`` (:data:`ROS2`, :data:`RODAS4` or :data:`NDF`; None:
    :data:`DEFAULT_SCHEME`), the cases in one
    compiled call per worker thread (one after another). Every model must have the same
    number of species and cells. The wall time of each trajectory is the batch's, shared out
    in proportion to its steps."""
    if not models:
        return []
    start = time.perf_counter()
    kerns = [_bound(mod, p0) for mod, p0 in zip(models, phi0s, strict=True)]
    shapes = {(mod.n, mod.grid.nz) for mod in models}
    if len(shapes) != 1:
        raise ValueError(f"a batch needs one (species, cells) shape, got {sorted(shapes)}")
    stack = {k: np.array([kern.fields[k] for kern in kerns]) for k in _FIELDS}
    y0 = np.ascontiguousarray(np.array([p0[:-1] for p0 in phi0s], dtype=float))
    fast = np.array([max(1.0, mod.t_hat_per_t_diff) for mod in models])
    t_bound = (
        np.full(len(models), solver.t_max_diff)
        if t_end is None
        else np.array([float(t) for t in t_end], dtype=float)
    )
    k = np.ascontiguousarray(np.array([mod.mixture.K for mod in models], dtype=float))
    per_case: list[Array] = [y0, *(stack[f] for f in _FIELDS)]
    dz = float(models[0].grid.dz)
    opts = (t_end is None, solver.rtol, solver.atol, solver.steady_tol, solver.max_steps)
    code = _scheme(scheme)
    # the kernels release the GIL: the cases, dealt out in turn, run on numba's thread count,
    # each thread in chunks whose raw state buffers stay within _CHUNK_BYTES together
    threads = max(1, min(nb.get_num_threads(), len(models)))
    m, nz = y0.shape[1:]
    per_case_bytes = 8 * (2 * max(solver.n_out, 2) + 1) * m * nz
    chunk = max(1, _CHUNK_BYTES // (threads * per_case_bytes))

    ctls = [_control() for _ in range(threads)]

    def part(g: int) -> list[MixtureTrajectory]:
        mine = np.arange(g, len(models), threads)
        got: list[MixtureTrajectory] = []
        for lo in range(0, mine.size, chunk):
            if ctls[g][_CANCEL]:
                break
            sel = mine[lo : lo + chunk]
            sub = [np.ascontiguousarray(a[sel]) for a in per_case]
            rest = [np.ascontiguousarray(a[sel]) for a in (k, fast, t_bound)]
            call = (*sub, dz, *rest, *opts, solver.n_out, code, ctls[g])
            got.extend(_trajectory(models[b], out, solver, 0.0)
                       # cancelled, the call returns fewer cases (and the caller re-raises)
                       for b, out in zip(sel, _integrate_many(*call), strict=False))  # fmt: skip
        return got

    # a Ctrl-C or SIGTERM while the workers run stops them all within a step (_cancellable)
    parts = _cancellable([partial(part, g) for g in range(threads)], ctls)
    trajs: list[MixtureTrajectory] = [None] * len(models)  # type: ignore[list-item]
    for g, got in enumerate(parts):
        trajs[g::threads] = got
    wall = time.perf_counter() - start
    total = max(sum(tr.n_steps + 1 for tr in trajs), 1)
    for tr in trajs:
        tr.wall_time = wall * (tr.n_steps + 1) / total
    return trajs


def integrate_mixture_compiled(  # noqa: PLR0913
    model: MixtureModel,
    phi0: Array,
    solver: Solver,
    observe: Observe | None = None,
    t_end: float | None = None,
    scheme: int | None = None,
    meanwhile: Callable[[], object] | None = None,
    progress: Callable[[float], object] | None = None,
) -> MixtureTrajectory:
    """Integrate from ``phi0`` (N, nz) to ``t_end`` (t_D) or to steady state with ``scheme``
    (as :func:`integrate_mixture_batch`), the whole loop in one compiled call (in a worker
    thread: a Ctrl-C or SIGTERM stops it within a step). S and dS/dt_D are the
    :mod:`granmix.mixture_diagnostics` formulas, computed in the loop (``observe`` is accepted
    for the scipy loop's signature and not called). ``meanwhile`` is called in this thread
    while the loop runs (:func:`_cancellable`), and ``progress`` with the loop's time t_D
    about every :data:`_POLL` s after that."""
    start = time.perf_counter()
    kern = _bound(model, phi0)
    args = (
        np.ascontiguousarray(phi0[:-1], dtype=float),
        kern.args,
        np.ascontiguousarray(model.mixture.K, dtype=float),
        max(1.0, model.t_hat_per_t_diff),
        solver.t_max_diff if t_end is None else float(t_end),
    )
    opts = (t_end is None, solver.rtol, solver.atol, solver.steady_tol, solver.max_steps)
    ctl = _control()
    code = _scheme(scheme)
    states = _states(solver.n_out, *args[0].shape)  # in this thread: see _integrate
    if code == NDF:
        task = partial(_integrate_bdf, *args, *opts, solver.n_out, ctl, states)
    else:
        task = partial(_integrate, *args, *opts, solver.n_out, code == RODAS4, ctl, states)
    tick = None if progress is None else (lambda: progress(float(ctl[_T])))
    (out,) = _cancellable([task], [ctl], meanwhile, tick)
    return _trajectory(model, out, solver, time.perf_counter() - start, copy=False)


def fixed_step_solution(
    model: MixtureModel, phi0: Array, h: float, n_steps: int, order4: bool = True
) -> Array:
    """The state (N, nz) after ``n_steps`` steps of size ``h`` (t_D) from ``phi0`` with RODAS4
    (or, ``order4=False``, ROS2) and no step control: for measuring the temporal order."""
    kern = _bound(model, phi0)
    y0 = np.ascontiguousarray(phi0[:-1], dtype=float)
    return model.full(_fixed(y0, kern.args, float(h), int(n_steps), bool(order4)))


def fixed_order_ndf(model: MixtureModel, history: Array, h: float, n_steps: int) -> Array:
    """The state (N, nz) after ``n_steps`` NDF steps of size ``h`` (t_D) and order
    k = len(history) - 1, from the states ``history`` (k + 1, N, nz) at t = 0, h, ..., k h,
    without step or order control (:func:`~.mixture_bdf._fixed_ndf`): for measuring the
    temporal order."""
    hist = np.ascontiguousarray(np.asarray(history, dtype=float)[:, :-1])
    kern = _bound(model, np.asarray(history[0], dtype=float))
    order = hist.shape[0] - 1
    if not 1 <= order <= 5:
        raise ValueError(f"history must hold 2 to 6 states (orders 1 to 5), got {hist.shape[0]}")
    return model.full(_fixed_ndf(hist, kern.args, float(h), int(n_steps), order))
