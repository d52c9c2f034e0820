"""Where the time of one EXTRAP step goes: the compiled kernels timed one by one.

Run by hand:  python benchmarks/profile_step.py

One step of order k (granmix.solvers.extrap._K) = 1 Jacobian (at the new state), the k tridiagonal
factorisations (h = H/1 ... H/k, computed together), k(k+1)/2 back-substitutions, k(k-1)/2
right-hand sides inside the substeps + 1 at the new state, the extrapolation table and the error
norm. The script times each kernel in a compiled loop, adds up the floor, and compares it with
the measured cost per step of a real run.
"""

from __future__ import annotations

import time

import numpy as np
from _common import header
from numba import njit

import granmix as gm
from granmix.solvers import extrap as fast


@njit(cache=False)
def _loop_rhs(phi, a_s, a_d, theta, chi_s, chi_d, w0, w1, dz, out, n):
    # each call depends on the previous one, so the compiler cannot hoist it out of the loop
    for _ in range(n):
        fast._rhs(phi, a_s, a_d, theta, chi_s, chi_d, w0, w1, dz, out)
        phi[0] += 1e-300 * out[0]


@njit(cache=False)
def _loop_jac(phi, a_s, a_d, theta, chi_s, chi_d, w0, w1, dz, lo, ma, up, n):
    for _ in range(n):
        fast._jacobian(phi, a_s, a_d, theta, chi_s, chi_d, w0, w1, dz, lo, ma, up)
        phi[0] += 1e-300 * ma[0]


@njit(cache=False)
def _loop_factor(h, lo, ma, up, cps, dinvs, n):
    for _ in range(n):
        fast._factor_all(h, lo, ma, up, cps, dinvs)
        ma[0] += 1e-300 * dinvs[0, -1]


@njit(cache=False)
def _loop_solve(h, lo, cp, dinv, rhs, x, n):
    for _ in range(n):
        fast._solve(h, lo, cp, dinv, rhs, x)
        rhs[0] += 1e-300 * x[-1]


def per_call(fn, *args, n=20000):
    fn(*args, 10)
    t0 = time.perf_counter()
    fn(*args, n)
    return (time.perf_counter() - t0) / n


def main() -> None:
    header("cost of one EXTRAP step, nz = 250")
    model = gm.SegregationModel(gm.Parameters(size_ratio=2.0))
    a_s, a_d, theta, chi_s, chi_d, w0, w1 = model.fast_form()
    n = model.grid.nz
    phi = gm.theory.logistic_profile(model.grid.centres, 15.0)
    out = np.empty(n)
    lo, ma, up, cp, dinv = (
        np.empty(n - 1),
        np.empty(n),
        np.empty(n - 1),
        np.empty(n - 1),
        np.empty(n),
    )
    dz = 1.0 / n
    t_rhs = per_call(_loop_rhs, phi, a_s, a_d, theta, chi_s, chi_d, w0, w1, dz, out)
    t_jac = per_call(_loop_jac, phi, a_s, a_d, theta, chi_s, chi_d, w0, w1, dz, lo, ma, up)
    k = fast._K
    cps, dinvs = np.empty((k, n - 1)), np.empty((k, n))
    t_fac = per_call(_loop_factor, 1e-3, lo, ma, up, cps, dinvs)
    cp[:], dinv[:] = cps[0], dinvs[0]  # a real factorisation (uninitialised memory can hold
    # denormals or NaNs, which slow the arithmetic down)
    t_sol = per_call(_loop_solve, 1e-3, lo, cp, dinv, out, np.empty(n))
    n_rhs, n_sol = k * (k - 1) // 2 + 1, k * (k + 1) // 2
    floor = n_rhs * t_rhs + t_jac + t_fac + n_sol * t_sol
    print(
        f"order k = {k}: rhs {1e6 * t_rhs:.2f} us, jacobian {1e6 * t_jac:.2f} us, "
        f"{k} factorisations together {1e6 * t_fac:.2f} us, solve {1e6 * t_sol:.2f} us"
    )
    print(
        f"floor per step ({n_rhs} rhs + 1 jac + factorisations + {n_sol} solves): "
        f"{1e6 * floor:.1f} us  [rhs {100 * n_rhs * t_rhs / floor:.0f} %, jac "
        f"{100 * t_jac / floor:.0f} %, factor {100 * t_fac / floor:.0f} %, solve "
        f"{100 * n_sol * t_sol / floor:.0f} %]"
    )
    phi0 = gm.initial_profile("stable", model.grid)
    form = model.fast_form()
    args = (phi0, form, 0.5, 0.0, 1e3, 1e-6, 1e-9, 1e-8, 1 / model.t_hat_per_t_diff, 100000)
    fast.integrate_one(*args)
    reps = 20
    t0 = time.perf_counter()
    for _ in range(reps):
        res = fast.integrate_one(*args)
    per_run = (time.perf_counter() - t0) / reps
    per_step = per_run / res["n_steps"]
    print(
        f"measured: {1e3 * per_run:.2f} ms per run, {res['n_steps']} steps, "
        f"{1e6 * per_step:.1f} us per step (incl. rejected steps, table, error norm, "
        f"storing states): {per_step / floor:.2f} x the floor"
    )


if __name__ == "__main__":
    main()
