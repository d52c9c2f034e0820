r"""The N-species engine's variable-order BDF scheme: the numerical differentiation formulas
(NDF) of orders 1 to 5 with a quasi-constant step and a modified Newton iteration that keeps
its Jacobian and block factorisation over many steps, in numba.

The method is scipy's ``BDF`` (:class:`scipy.integrate.BDF`: Shampine & Reichelt 1997, SIAM
J. Sci. Comput. 18, 1, the NDF of their Sect. 2.3 with the kappa of their Table 1; the
backward-difference array D and its rescaling on a step change of their Sect. 2.1) on the
engine's block-tridiagonal Jacobian: order k, step h, predictor y_p = sum_{j<=k} D_j,
psi = sum_{j=1}^k gamma_j D_j / alpha_k and the corrector c f(y) - psi - (y - y_p) = 0,
c = h / alpha_k, solved by Newton with M = I - c J factorised by :func:`._factor`. J is
evaluated again only when the iteration fails to converge (at most 4 iterations, with CVODE's
convergence test: :func:`_newton`); M is factorised again when c has moved by more than
:data:`_DGMAX` from the c of its factorisation (CVODE's rule; scipy factorises on every change
of h or k) or after a failed iteration, and when a growing step is what moved c, M is
factorised at c :data:`_C_AHEAD` (ahead of the step's growth). The local error is
error_const_k ``|y - y_p|``; the next step and order from the errors of orders k - 1, k, k + 1
(Shampine & Reichelt's Sect. 2.3).

Per step this costs one or two rhs calls and block solves, against RODAS4's five rhs, one
Jacobian, one factorisation and six solves (:mod:`.mixture_compiled`): a large-N gain where the
Jacobian and its blocks dominate. Every update is a combination of rhs values passed through
M^-1 and of differences of states, so each species' mass is kept to round-off as with RODAS4.
Loop bookkeeping (the S record, the saved states, the control slots) as in
:func:`.mixture_compiled._integrate`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .mixture_kernels import (
    _begin,
    _end,
    _ev,
    _factor,
    _fp_mode,
    _keep,
    _observe,
    _record,
    _solve,
    _stop,
    _total,
)
from .mixture_kernels import _work_nb as _work

__all__: list[str] = []

#: the highest order; Newton iterations per attempt
_MAX_ORDER, _NEWTON_MAXITER = 5, 4
#: CVODE's Newton convergence test (Hindmarsh et al. 2005, ACM TOMS 31, 363, Sect. 2.1; the
#: code's cvNlsConvTest): converged when error_const_k min(1, R) ``|dy|`` <= this, R the
#: convergence rate (kept from step to step, 1 after a new factorisation), i.e. when the
#: iteration's remaining error is this fraction of the local error allowed. CVODE's 0.1 let
#: unconverged corrections into the error estimate (ten species, nz = 250: 35 % more steps and
#: 40 rejected from the stable start); 0.01 took 7 % more steps and 8 % fewer rhs calls than
#: scipy's test (the correction's extrapolated remainder under min(0.03, rtol^0.5) = 1e-3 of the
#: tolerance, which needs two iterations on every step), with S(t) as close to a tight reference
#: (rtol 1e-10) as before
_NEWTON_COEF = 0.01
#: CVODE's ratio of successive corrections taken as divergence, and its bound on how fast the
#: rate estimate may fall from one iteration to the next
_RDIV, _CRDOWN = 2.0, 0.3
#: a run to steady state is near it once the last step's secant (max |dy| / h, t_hat units) is
#: under this many steady_tol: Newton's remaining error must then stay under half of
#: steady_tol h / fast in every value (or :data:`_ABS_FLOOR`, within round-off's reach).
#: Without it, runs with R_d = 30 (nz = 6925, Pe ~ 7000) had their secant held above
#: steady_tol by the unconverged corrections (about 1e-8 a step, against the 7e-10 the test
#: needs at h = 500) and ended at t_bound, unsteady; with the bound from 100 steady_tol on, a
#: two-species one still did (its secant stayed above 1e-6 until the last step)
_NEAR_STEADY, _ABS_FLOOR = 1e4, 1e-13
#: bounds of one step-size change
_MIN_FACTOR, _MAX_FACTOR = 0.2, 10.0
#: the factorisation of M = I - c J is kept while ``|c / c_lu - 1|`` <= this (c_lu its c):
#: CVODE's dgmax (Hindmarsh et al. 2005, ACM TOMS 31, 363, Sect. 2.1). Measured (ten species,
#: nz = 250, one machine): 0 (scipy's rule, a new factorisation on every change of h) 66 and
#: 91 ms from the stable and unstable starts, 0.3 55 and 71 ms with the same steps; 0.5 was no
#: faster and moved a ternary steady state by 2e-9
_DGMAX = 0.3
#: when a growing step moves c past :data:`_DGMAX`, M is factorised at c times this: the steps
#: grow, so the factorisation is then good for c up to 1.5 times the c where it was needed
#: instead of 1.3 (ten species, nz = 250, stable start: 38 factorisations instead of 42)
_C_AHEAD = 1.0 + 0.5 * _DGMAX
#: Shampine & Reichelt's (1997) Table 1 kappa of the NDF, orders 0 to 5
_KAPPA = np.array([0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0])
_GAMMA = np.concatenate(([0.0], np.cumsum(1.0 / np.arange(1, _MAX_ORDER + 1))))
_ALPHA = (1.0 - _KAPPA) * _GAMMA
_ERROR_CONST = _KAPPA * _GAMMA + 1.0 / np.arange(1, _MAX_ORDER + 2)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _r_matrix(mat, order, factor):
    """Shampine & Reichelt's (1997, Sect. 2.1) R of a step change by ``factor``, (order + 1)^2:
    R_0j = 1, R_ij = prod_{l<=i} (l - 1 - factor j) / l (R_i0 = 0 for i > 0)."""
    for j in range(order + 1):
        mat[0, j] = 1.0
    for i in range(1, order + 1):
        mat[i, 0] = 0.0
        for j in range(1, order + 1):
            mat[i, j] = mat[i - 1, j] * (i - 1 - factor * j) / i


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _change_d(D, order, factor, ru, rm, um, new):
    """Rescale the differences D[1..order] for a step h -> factor h (Shampine & Reichelt
    1997, Sect. 2.1: D <- (R U)^T D, U the R of factor 1). D[0] (the state) is left as it is:
    (R U)[:, 0] is e_0 and the rows j >= 1 of (R U)^T weigh D[0] by alternating binomial sums,
    zero in exact arithmetic, so it is left out exactly and the differences keep zero mass.
    ``new``: work (order + 1, N-1, nz)."""
    _r_matrix(rm, order, factor)
    _r_matrix(um, order, 1.0)
    for i in range(order + 1):
        for j in range(order + 1):
            acc = 0.0
            for q in range(order + 1):
                acc += rm[i, q] * um[q, j]
            ru[i, j] = acc
    m, nz = D.shape[1], D.shape[2]
    for i in range(m):  # one species row at a time: its differences stay in the L1 cache
        for k in range(1, order + 1):
            for c in range(nz):
                new[k, i, c] = 0.0
            for j in range(1, order + 1):
                w = ru[j, k]
                for c in range(nz):
                    new[k, i, c] += w * D[j, i, c]
        for k in range(1, order + 1):
            for c in range(nz):
                D[k, i, c] = new[k, i, c]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _scaled_norm(x, s, wt):
    """The RMS norm of s x wt over every value of x (N-1, nz) (``wt`` = 1 / (atol + rtol
    ``|y|``), the reciprocal error scale, set once a step: each norm is then multiplications,
    with no division). Each cell's squares are summed over the species in a row of nz (a
    vectorised pass: the lanes are cells, so each cell's sum runs in program order), then the
    cells in :func:`_total`: a fixed order whatever the compiler vectorises, so a case gives
    the same steps in a batch as alone."""
    m, nz = x.shape
    acc = np.zeros(nz)
    for i in range(m):
        for c in range(nz):
            e = (s * x[i, c]) * wt[i, c]
            acc[c] += e * e
    return np.sqrt(_total(acc) / (m * nz))


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _norm(x, wt):
    """:func:`_scaled_norm` (x, 1, wt)."""
    return _scaled_norm(x, 1.0, wt)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _update(y, d, dy):
    """y += dy and d += dy."""
    yv, dv, v = y.reshape(-1), d.reshape(-1), dy.reshape(-1)
    for k in range(v.size):
        yv[k] += v[k]
        dv[k] += v[k]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _error(y, d, ec, rtol, atol, wt):
    """The local error estimate :func:`_scaled_norm` (d, ``ec``, wt) with the error scale wt =
    1 / (atol + rtol ``|y|``) set first."""
    yv, w = y.reshape(-1), wt.reshape(-1)
    for k in range(w.size):
        w[k] = 1.0 / (atol + rtol * abs(yv[k]))
    return _scaled_norm(d, ec, wt)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _max_abs(x):
    """max ``|x|`` over every value, NaN if any is NaN: the largest of the values' bit patterns
    with the sign cleared (for doubles without sign these order as the values do, with every
    NaN above infinity), an integer maximum that the compiler vectorises (a floating maximum
    with NaN kept does not vectorise)."""
    bits = x.reshape(-1).view(np.int64)
    top = 0
    for k in range(bits.size):
        top = max(top, bits[k] & 0x7FFFFFFFFFFFFFFF)
    return np.array([top]).view(np.float64)[0]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _derivative(psi, d, ic, y_new, y, f, diff):
    """f = (psi + d) ``ic`` (the corrector's derivative, ``ic`` = 1/c) and max ``|y_new - y|``
    (:func:`_max_abs`; ``diff``: work)."""
    pv, dv, fv = psi.reshape(-1), d.reshape(-1), f.reshape(-1)
    a, b, w = y_new.reshape(-1), y.reshape(-1), diff.reshape(-1)
    for k in range(fv.size):
        fv[k] = (pv[k] + dv[k]) * ic
        w[k] = a[k] - b[k]
    return _max_abs(diff)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _predict(D, order, a_k, rtol, atol, y_pred, psi, wt):
    """The predictor y_p = sum_{j<=k} D_j, psi = sum_{j=1}^k gamma_j D_j / alpha_k and the
    reciprocal error scale wt = 1 / (atol + rtol ``|y_p|``)."""
    m, nz = y_pred.shape
    for i in range(m):  # one species row at a time, one difference at a time (vectorised)
        for c in range(nz):
            y_pred[i, c] = D[0, i, c]
            psi[i, c] = 0.0
        for j in range(1, order + 1):
            g = _GAMMA[j] / a_k
            for c in range(nz):
                v = D[j, i, c]
                y_pred[i, c] += v
                psi[i, c] += g * v
        for c in range(nz):
            wt[i, c] = 1.0 / (atol + rtol * abs(y_pred[i, c]))


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _newton(mod, y_pred, psi, cc, wt, coef, ec, rate, maxiter, fac, jac, work, y, d, f, r, dy,  # noqa: PLR0913
            abs_tol):  # fmt: skip
    """Modified Newton on c f(y) - psi - d = 0, d = y - y_p, from y = y_p with the factors
    ``fac`` of M, with CVODE's convergence test (:data:`_NEWTON_COEF`): converged when
    ``ec`` min(1, R) ``|dy|`` <= ``coef`` (``ec`` the order's error constant), the rate R =
    max(:data:`_CRDOWN` R, ``|dy| / |dy_prev|``) updated from the second iteration on and
    ``rate`` on the first (the rate of the last iteration before, 1 after a new factorisation),
    and min(1, R) max ``|dy|`` <= ``abs_tol`` (the iteration's remaining error in every value:
    near steady state, small beside what the steady test measures; inf elsewhere). Gives up
    after ``maxiter`` iterations, on a correction :data:`_RDIV` times the one before, or on a
    non-finite residual. Returns (converged, iterations, rate); y and d hold the iterate."""
    lu, piv, x, pl, zc = fac
    m, nz = y.shape
    for i in range(m):
        for c in range(nz):
            y[i, c] = y_pred[i, c]
            d[i, c] = 0.0
    dy_old = -1.0
    for k in range(maxiter):
        _ev(y, mod, False, f, jac[0], jac[1], jac[2], work)
        for i in range(m):
            for c in range(nz):
                r[i, c] = cc * f[i, c] - psi[i, c] - d[i, c]
        _solve(lu, pl, x, r, dy, zc)
        _update(y, d, dy)  # a failed iteration's y and d are not used
        dy_norm = _norm(dy, wt)
        # a residual that is not finite makes the correction, and so its norm, not finite (a
        # NaN or an infinity passes through M^-1's products to every later cell, and a finite
        # residual whose correction overflows fails the same way): tested once, on the norm,
        # instead of with a sum over the residual (a chain of N nz dependent additions)
        if not np.isfinite(dy_norm):
            return False, k + 1, rate
        if k > 0:
            if dy_norm > _RDIV * dy_old:
                return False, k + 1, rate
            rate = max(_CRDOWN * rate, dy_norm / dy_old)
        if ec * min(1.0, rate) * dy_norm <= coef and (
            abs_tol == np.inf or min(1.0, rate) * _max_abs(dy) <= abs_tol
        ):
            return True, k + 1, rate
        dy_old = dy_norm
    return False, maxiter, rate


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _advance(D, order, d):
    """The differences of the accepted step: D^{j+1} y_n = D^j y_n - D^j y_{n-1}, with
    d = D^{k+1} y_n (the corrector's y_n - y_p); D[0] becomes y_n."""
    m, nz = d.shape
    for i in range(m):  # one species row at a time
        for c in range(nz):
            D[order + 2, i, c] = d[i, c] - D[order + 1, i, c]
            D[order + 1, i, c] = d[i, c]
        for j in range(order, -1, -1):
            for c in range(nz):
                D[j, i, c] += D[j + 1, i, c]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _integrate_bdf(y0, mod, K, fast, t_bound, to_steady, rtol, atol, steady_tol, max_steps,  # noqa: PLR0912, PLR0915
                   n_keep, ctl, states):  # fmt: skip
    """The whole NDF time loop of one case (module docstring). Arguments, control slots and
    returns as :func:`.mixture_compiled._integrate`; n_jac counts Jacobian evaluations and
    the factorisations are not returned."""
    fp_saved = _fp_mode(-1)
    m, nz = y0.shape
    n = m + 1
    sigma = 0.0
    for i in range(n):
        sigma += K[i] * (1.0 - K[i])
    work = _work(m, n, nz)
    fac = (np.empty((nz, m, m)), np.empty((nz, m), dtype=np.int64), np.empty((nz, m, m)),
           np.empty((nz, m, m)), np.empty((nz, m)))  # fmt: skip
    lu, piv, x, pl = fac[:4]
    jac = np.empty((3, nz, m, m))
    D = np.zeros((_MAX_ORDER + 3, m, nz))
    ru, rm, um = np.empty((3, _MAX_ORDER + 1, _MAX_ORDER + 1))
    dnew = np.empty((_MAX_ORDER + 1, m, nz))
    y = y0.copy()
    y_pred, y_new = np.empty((m, nz)), np.empty((m, nz))
    wt, psi, d = np.empty((m, nz)), np.empty((m, nz)), np.empty((m, nz))
    f, r, dy = np.empty((m, nz)), np.empty((m, nz)), np.empty((m, nz))
    _ev(y, mod, True, f, jac[0], jac[1], jac[2], work)
    steps, cap, nbuf, idx = _begin(y, f, K, sigma, states, n_keep)
    count, stride = 1, 1
    t, h = 0.0, 1e-7 / fast
    D[0] = y
    for i in range(m):
        for c in range(nz):
            D[1, i, c] = h * f[i, c]
    order, n_equal = 1, 0
    have_lu = False
    c_lu = rate = 1.0
    secant = np.inf  # the last accepted step's max |dy| / h (in t_hat units)
    n_steps, n_rhs, n_jac = 0, 1, 1
    while True:
        code = _stop(ctl, n_steps, max_steps)
        if code >= 0:
            break
        min_step = 10.0 * (np.nextafter(t, np.inf) - t)
        if h < min_step:
            _change_d(D, order, min_step / h, ru, rm, um, dnew)
            h = min_step
            n_equal = 0
        current_jac = False
        accepted = False
        n_iter = 0
        err = 0.0
        t_new = t
        while not accepted:
            if ctl[0] != 0.0 or h < min_step:
                break
            t_new = t + h
            if t_new > t_bound:
                t_new = t_bound
                _change_d(D, order, (t_new - t) / h, ru, rm, um, dnew)
                n_equal = 0
                have_lu = False
            h = t_new - t
            a_k = _ALPHA[order]
            cc = h / a_k
            # near steady state, the iteration's remaining error must stay small beside the
            # change the steady test looks for (max |dy| over a step below steady_tol h/fast):
            # the test's floor would otherwise be Newton's, and a run could end at t_bound
            abs_tol = np.inf
            if to_steady and secant < _NEAR_STEADY * steady_tol:
                abs_tol = max(0.5 * steady_tol * h / fast, _ABS_FLOOR)
            _predict(D, order, a_k, rtol, atol, y_pred, psi, wt)
            ahead = False  # a growing step moved c: factorise ahead of it
            if have_lu and abs(cc / c_lu - 1.0) > _DGMAX:
                ahead = cc > c_lu
                have_lu = False
            converged = False
            while not converged:
                if not have_lu:
                    c_lu = cc * _C_AHEAD if ahead else cc
                    ahead = False
                    if not _factor(jac[0], jac[1], jac[2], c_lu, lu, piv, x, pl):
                        break
                    have_lu = True
                    rate = 1.0
                converged, n_iter, rate = _newton(mod, y_pred, psi, cc, wt, _NEWTON_COEF,
                                                  _ERROR_CONST[order], rate, _NEWTON_MAXITER,
                                                  fac, jac, work, y_new, d, f, r, dy,
                                                  abs_tol)  # fmt: skip
                n_rhs += n_iter
                if converged or current_jac:
                    break
                _ev(y_pred, mod, True, f, jac[0], jac[1], jac[2], work)
                n_rhs += 1
                n_jac += 1
                have_lu = False
                current_jac = True
            if not converged:
                h *= 0.5
                _change_d(D, order, 0.5, ru, rm, um, dnew)
                n_equal = 0
                have_lu = False
                continue
            err = _error(y_new, d, _ERROR_CONST[order], rtol, atol, wt)
            if err > 1.0:
                safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
                factor = max(_MIN_FACTOR, safety * err ** (-1.0 / (order + 1)))
                h *= factor
                _change_d(D, order, factor, ru, rm, um, dnew)
                n_equal = 0
                continue  # the factorisation is kept (a stale M still converges)
            accepted = True
        if not accepted:
            code = 6 if ctl[0] != 0.0 else 3
            break
        # the corrector's own derivative, f(y_new) to the Newton tolerance, and max |y_new - y|
        big = _derivative(psi, d, 1.0 / cc, y_new, y, f, dy)
        secant = big / h * fast
        n_equal += 1
        t = t_new
        n_steps += 1
        ctl[1] = t
        y, y_new = y_new, y
        _advance(D, order, d)
        s, ds = _observe(y, f, K, sigma)
        steps, cap = _record(steps, cap, n_steps, t, s, ds)
        count, stride = _keep(states, idx, count, stride, nbuf, n_steps, y)
        if np.isnan(secant):
            code = 4
            break
        if to_steady and secant < steady_tol:
            code = 0
            break
        if t >= t_bound * (1 - 1e-14):
            code = 5 if to_steady else 1
            break
        if n_equal < order + 1:
            continue
        safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
        e_m = np.inf
        if order > 1:
            e_m = _scaled_norm(D[order], _ERROR_CONST[order - 1], wt)
        e_p = np.inf
        if order < _MAX_ORDER:
            e_p = _scaled_norm(D[order + 2], _ERROR_CONST[order + 1], wt)
        best, delta = 0.0, 0
        for q in range(3):
            e = e_m if q == 0 else (err if q == 1 else e_p)
            fq = e ** (-1.0 / (order + q)) if e > 0.0 else np.inf
            if q == 0 or fq > best:
                best, delta = fq, q - 1
        order += delta
        factor = min(_MAX_FACTOR, safety * best)
        h *= factor
        _change_d(D, order, factor, ru, rm, um, dnew)
        n_equal = 0
    out_steps, out_states, out_idx = _end(states, idx, count, steps, n_steps, y)
    _fp_mode(fp_saved)
    return code, n_steps, n_rhs, n_jac, t, out_steps, out_states, out_idx


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _fixed_ndf(history, mod, h, n_steps, order):
    """``n_steps`` NDF steps of order ``order`` and size h from the states ``history``
    (order + 1, N-1, nz) at t = 0, h, ..., order h, without step or order control and with
    Newton iterated to round-off on the Jacobian of each step's predictor (for the order test).
    Returns the last state."""
    k, m, nz = history.shape
    work = _work(m, m + 1, nz)
    fac = (np.empty((nz, m, m)), np.empty((nz, m), dtype=np.int64), np.empty((nz, m, m)),
           np.empty((nz, m, m)), np.empty((nz, m)))  # fmt: skip
    lu, piv, x, pl = fac[:4]
    jac = np.empty((3, nz, m, m))
    D = np.zeros((_MAX_ORDER + 3, m, nz))
    tmp = history.copy()
    D[0] = tmp[k - 1]
    for j in range(1, k):  # after pass j, tmp[q] = nabla^j y_q (q >= j): D_j = nabla^j y_last
        for q in range(k - 1, j - 1, -1):
            tmp[q] = tmp[q] - tmp[q - 1]
        D[j] = tmp[k - 1]
    y_pred, y, d = np.empty((m, nz)), np.empty((m, nz)), np.empty((m, nz))
    psi, wt = np.empty((m, nz)), np.ones((m, nz))
    f, r, dy = np.empty((m, nz)), np.empty((m, nz)), np.empty((m, nz))
    cc = h / _ALPHA[order]
    for _ in range(n_steps):
        _predict(D, order, _ALPHA[order], 0.0, 1.0, y_pred, psi, wt)
        _ev(y_pred, mod, True, f, jac[0], jac[1], jac[2], work)
        _factor(jac[0], jac[1], jac[2], cc, lu, piv, x, pl)
        _newton(
            mod, y_pred, psi, cc, wt, 1e-15, 1.0, 1.0, 50, fac, jac, work, y, d, f, r, dy, np.inf
        )
        _advance(D, order, d)
    return D[0].copy()
