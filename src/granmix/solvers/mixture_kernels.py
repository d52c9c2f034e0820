r"""Compiled pieces of the N-species engine (:mod:`.mixture_compiled`, :mod:`.mixture_bdf`): the
face kernel (rhs and analytic block-tridiagonal Jacobian of the reduced state, the fast form of
:class:`~granmix.mixture_closures.FastMixture`), the rhs alone with the faces innermost
(vectorised), block Thomas keeping the inverse of each pivot block (an LU with partial pivoting;
Cramer's rule for 2 x 2 blocks), S with dS/dt_D of a state (the
:mod:`granmix.mixture_diagnostics` formulas) and the loops' step record and saved-state buffer.
numba, with ``cache=True``; each writes into arrays it is given, so the time loops allocate
nothing.
"""

import platform

import numba as nb
import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba import types
from numba.extending import intrinsic

__all__: list[str] = []

#: the MXCSR bit flush-to-zero (0x8000), x86-64 only. Denormals-are-zero (0x0040) as well was
#: measured slower (the ternary study 1.80-1.84 s against 1.36-1.39 s with either bit alone, on
#: one thread; not understood), and it is not needed: inside the loop every value is a result
_FTZ = 0x8000 if platform.machine().lower() in ("x86_64", "amd64") else 0


def _mxcsr_call(builder: ir.IRBuilder, name: str, slot: ir.Value) -> None:
    fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()])
    fn = builder.module.globals.get(name) or ir.Function(builder.module, fnty, name)
    builder.call(fn, [builder.bitcast(slot, ir.IntType(8).as_pointer())])


@intrinsic
def _mxcsr(typingctx, bits):
    """Set the x86 MXCSR to ``bits`` (from a previous call) or, with ``bits`` < 0, OR the
    flush-to-zero bit into it; returns the previous MXCSR. A no-op returning 0 off x86-64."""

    def codegen(context, builder, signature, args):
        i32 = ir.IntType(32)
        if not _FTZ:
            return ir.Constant(ir.IntType(64), 0)
        slot = builder.alloca(i32)
        _mxcsr_call(builder, "llvm.x86.sse.stmxcsr", slot)
        old = builder.load(slot)
        arg = builder.trunc(args[0], i32)
        new = builder.select(
            builder.icmp_signed("<", args[0], ir.Constant(ir.IntType(64), 0)),
            builder.or_(old, ir.Constant(i32, _FTZ)),
            arg,
        )
        builder.store(new, slot)
        _mxcsr_call(builder, "llvm.x86.sse.ldmxcsr", slot)
        return builder.zext(old, ir.IntType(64))

    return types.int64(types.int64), codegen


@nb.njit(cache=True, nogil=True, inline="always")
def _fp_mode(bits):
    """:func:`_mxcsr` (set the x86 FP mode; ``bits`` < 0: flush denormal results to zero), for
    the time loops: denormal operands cost ~100 cycles each on x86, and the exponential tails of
    a segregated start fill whole regions of phi with them (measured: a ternary run at
    nz = 20000 is about 3x faster with them flushed, with the same steps and phi to 3e-15)."""
    return _mxcsr(bits)  # type: ignore[call-arg]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _pow(x, a):
    """x**a with the closures' exponents 0, 1, 2 as products (pow is the kernel's dearest
    operation otherwise)."""
    if a == 2.0:
        return x * x
    if a == 0.0:
        return 1.0
    if a == 1.0:
        return x
    return x**a


def _work(m, n, nz):
    """The work arrays of :func:`_eval` (the first eight) and :func:`_rhs_faces` (the rest) for
    N = n species (m = n - 1 evolved) on nz cells."""
    nf = max(nz - 1, 1)
    return (np.empty(n), np.empty(m), np.empty((m, n)), np.empty(m), np.empty((m, n)),
            np.empty(n + 1), np.empty(n + 1), np.empty((m, n)),
            np.empty((n, nf)), np.empty((m, nf)), np.empty((4, nf)), np.empty((n + 1, nf)),
            np.empty((n + 1, nf)), np.empty((m, nf)))  # fmt: skip


_work_nb = nb.njit(cache=True, nogil=True)(_work)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _chi_sorted(phi, order, dsh, c0, c1):
    """Prefix sums over the species in diameter order: c0[p] = sum_{q<p} phi_(q) and
    c1[p] = sum_{q<p} phi_(q) (d_(q) - d_(0)), (q) the q-th smallest (``dsh``: the sorted
    diameters less the smallest)."""
    n = phi.size
    c0[0] = 0.0
    c1[0] = 0.0
    for p in range(n):
        v = phi[order[p]]
        c0[p + 1] = c0[p] + v
        c1[p + 1] = c1[p] + v * dsh[p]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _chi_pair(i, j, pairs, span_inv, dlo, c0, c1):
    """chi_ij = sum_k clip((d_k - d_lo)/(d_hi - d_lo), 0, 1) phi_k from the sums of
    :func:`_chi_sorted`: the species at sorted positions lo..hi (ties included) by the linear
    weight, those above by 1 (``pairs[i, j]`` = (lo, hi + 1), ``span_inv`` = 1/(d_hi - d_lo),
    0 where d_i = d_j, ``dlo`` = d_lo - d_(0))."""
    lo, h1 = pairs[i, j, 0], pairs[i, j, 1]
    mid = (c1[h1] - c1[lo]) - dlo[i, j] * (c0[h1] - c0[lo])
    return mid * span_inv[i, j] + (c0[c0.size - 1] - c0[h1])


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _hw_sorted(i, H, phi, order, pairs, span_inv, dlo, dsh, da, db, hw):
    """hw[i, k] = sum_j H_ij W_ijk phi_j for the interpolation weights, every k at once: each j
    adds a piecewise-linear function of d_k (0 up to the pair's smaller diameter, linear between
    the two, 1 above), kept as difference arrays of its intercept ``da`` and slope ``db`` over
    the sorted positions and summed in one pass (O(N) for one i instead of O(N^2))."""
    n = phi.size
    for p in range(n + 1):
        da[p] = 0.0
        db[p] = 0.0
    for j in range(n):
        sl = H[i, j] * phi[j] * span_inv[i, j]
        lo, h1 = pairs[i, j, 0], pairs[i, j, 1]
        db[lo] += sl
        db[h1] -= sl
        da[lo] -= sl * dlo[i, j]
        da[h1] += sl * dlo[i, j] + (H[i, j] * phi[j] if span_inv[i, j] != 0.0 else 0.0)
    acc_a = 0.0
    acc_b = 0.0
    for p in range(n):
        acc_a += da[p]
        acc_b += db[p]
        hw[i, order[p]] = acc_a + acc_b * dsh[p]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _eval(
    y,
    d,
    F,
    alpha,
    G,
    H,
    HW,
    W,
    has_h,
    interp,
    order,
    pairs,
    span_inv,
    dlo,
    dsh,
    Dz,
    beta,
    s_scale,
    d_ref,
    dz,
    want_jac,  # noqa: PLR0913
    rhs,
    lower,
    diag,
    upper,
    work,
):
    """rhs (N-1, nz) and, with ``want_jac``, the Jacobian blocks (nz, N-1, N-1) of the reduced
    state, written into the given arrays (``work``: :func:`_work`). ``HW[i, k, j]`` is
    ``H[i, j] W[i, j, k]``, laid out so that the inner sum over j runs contiguously. With
    ``interp`` (:attr:`~granmix.mixture_closures.FastMixture.interpolated`) W is the linear
    interpolation in diameter (:func:`~granmix.mixture_closures.large_weights`), and chi_ij and
    sum_j H_ij W_ijk phi_j come from sums over the species in diameter order (``order``: the
    species by increasing diameter, ``dsh`` the sorted diameters less the smallest; ``pairs``,
    ``span_inv``, ``dlo``: each pair's sorted positions, 1/(d_hi - d_lo) and d_lo - d_(0)):
    O(N^2) a face instead of O(N^3).
    """
    phi, grad, base, bsum, dq, c0, c1, hw = work[:8]
    m, nz = y.shape
    n = m + 1
    inv = 1.0 / dz
    for i in range(m):  # each face writes its cells in order: only the wall cell starts at 0
        rhs[i, 0] = 0.0
    if want_jac:  # each face writes its blocks in order: only the wall blocks start at 0
        lower[0] = 0.0
        diag[0] = 0.0
        upper[nz - 1] = 0.0
    for f in range(nz - 1):
        a, b = f, f + 1
        last = 1.0
        dbar = 0.0
        for k in range(m):
            phi[k] = 0.5 * (y[k, a] + y[k, b])
            grad[k] = (y[k, b] - y[k, a]) * inv
            last -= phi[k]
            dbar += d[k] * phi[k]
        phi[m] = last
        dbar += d[m] * last
        # base_ij = G_ij + H_ij chi_ij, bsum_i = sum_j base_ij phi_j (only the evolved species'
        # fluxes are needed); the three cases in separate loops, the branches outside them
        if has_h and interp:
            _chi_sorted(phi, order, dsh, c0, c1)
            for i in range(m):
                acc = 0.0
                for j in range(n):
                    v = G[i, j] + H[i, j] * _chi_pair(i, j, pairs, span_inv, dlo, c0, c1)
                    base[i, j] = v
                    acc += v * phi[j]
                bsum[i] = acc
        elif has_h:
            for i in range(m):
                acc = 0.0
                for j in range(n):
                    chi = 0.0
                    for k in range(n):
                        chi += W[i, j, k] * phi[k]
                    v = G[i, j] + H[i, j] * chi
                    base[i, j] = v
                    acc += v * phi[j]
                bsum[i] = acc
        else:
            for i in range(m):
                acc = 0.0
                for j in range(n):
                    v = G[i, j]
                    base[i, j] = v
                    acc += v * phi[j]
                bsum[i] = acc
        da = _pow(dbar, alpha)
        fa = F[f] * da
        db = _pow(dbar, beta)
        dcoef = Dz[f] * db / d_ref
        for i in range(m):
            q = (s_scale * fa * bsum[i] * phi[i] + dcoef * grad[i]) * inv
            rhs[i, a] += q
            rhs[i, b] = -q
        if not want_jac:
            continue
        dfa = F[f] * alpha * da / dbar if alpha != 0.0 else 0.0  # alpha dbar^(alpha - 1)
        ddc = Dz[f] * beta * db / dbar / d_ref if beta != 0.0 else 0.0
        for i in range(m):  # hw[i, k] = sum_j H_ij W_ijk phi_j
            if not has_h:
                for k in range(n):
                    hw[i, k] = 0.0
            elif interp:
                _hw_sorted(i, H, phi, order, pairs, span_inv, dlo, dsh, c0, c1, hw)
            else:
                for k in range(n):
                    acc = 0.0
                    for j in range(n):
                        acc += HW[i, k, j] * phi[j]
                    hw[i, k] = acc
        for i in range(m):
            for k in range(n):
                v = s_scale * phi[i] * (dfa * d[k] * bsum[i] + fa * hw[i, k])
                v += s_scale * fa * base[i, k] * phi[i]
                if k == i:
                    v += s_scale * fa * bsum[i]
                v += ddc * d[k] * grad[i]
                dq[i, k] = v
        for i in range(m):
            for k in range(m):
                amk = 0.5 * (dq[i, k] - dq[i, m])
                ga = amk - (dcoef * inv if i == k else 0.0)  # dQ_i / dy_a,k
                gb = amk + (dcoef * inv if i == k else 0.0)  # dQ_i / dy_b,k
                diag[a, i, k] += ga * inv  # set by the face below (or zero at the wall)
                upper[a, i, k] = gb * inv
                diag[b, i, k] = -gb * inv
                lower[b, i, k] = -ga * inv


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _pair_sums(G, H, pairs, span_inv, dlo, fphi, c0, c1, bs):
    """bs[i, f] = sum_j (G_ij + H_ij chi_ij) phi_j at every face for the interpolated weights
    (the prefix sums c0, c1 of :func:`_rhs_faces`), over the pairs i < j: chi_ij = chi_ji (the
    pair's sorted positions, 1/(d_hi - d_lo) and d_lo are symmetric), so each is computed once
    for both rows, and each row still adds its terms in the order j = 0 .. N-1, the same sums
    as one row at a time. A pair (i, j) whose G_ij and H_ij are zero adds nothing to row i."""
    m, nf = bs.shape
    n = m + 1
    for i in range(m):
        for f in range(nf):
            bs[i, f] = 0.0
    for i in range(m):
        # terms j < i were added by the earlier rows' pairs; j = i, then j > i here
        for j in range(i, n):
            g, hh = G[i, j], H[i, j]
            gt, ht = (G[j, i], H[j, i]) if i < j < m else (0.0, 0.0)
            own = g != 0.0 or hh != 0.0
            other = gt != 0.0 or ht != 0.0
            if not (own or other):
                continue
            # g + hh chi is g exactly where hh = 0 (chi is finite), so one loop serves both
            lo, h1 = pairs[i, j, 0], pairs[i, j, 1]
            dl, si = dlo[i, j], span_inv[i, j]
            if own and other:
                for f in range(nf):
                    mid = (c1[h1, f] - c1[lo, f]) - dl * (c0[h1, f] - c0[lo, f])
                    chi = mid * si + (c0[n, f] - c0[h1, f])
                    bs[i, f] += (g + hh * chi) * fphi[j, f]
                    bs[j, f] += (gt + ht * chi) * fphi[i, f]
            elif own:
                for f in range(nf):
                    mid = (c1[h1, f] - c1[lo, f]) - dl * (c0[h1, f] - c0[lo, f])
                    chi = mid * si + (c0[n, f] - c0[h1, f])
                    bs[i, f] += (g + hh * chi) * fphi[j, f]
            else:
                for f in range(nf):
                    mid = (c1[h1, f] - c1[lo, f]) - dl * (c0[h1, f] - c0[lo, f])
                    chi = mid * si + (c0[n, f] - c0[h1, f])
                    bs[j, f] += (gt + ht * chi) * fphi[i, f]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _rhs_faces(y, d, F, alpha, G, H, W, has_h, interp, order, pairs, span_inv, dlo, dsh, Dz,  # noqa: PLR0913
               beta, s_scale, d_ref, dz, rhs, work):  # fmt: skip
    """The rhs of :func:`_eval` (the same fluxes, without the Jacobian) with the faces as the
    innermost loop: every sum over species runs over whole rows of faces, which the compiler
    vectorises (measured at nz = 250: ten species 71 -> 28 us, three 5.5 -> 2.6 us)."""
    fphi, fgrad, aux, c0, c1, bs = work[8:]
    m, nz = y.shape
    n = m + 1
    nf = nz - 1
    inv = 1.0 / dz
    dbar, bsum, fa, dcoef = aux[0], aux[1], aux[2], aux[3]
    for f in range(nf):
        fphi[m, f] = 1.0
        dbar[f] = 0.0
    for k in range(m):
        dk = d[k]
        for f in range(nf):
            v = 0.5 * (y[k, f] + y[k, f + 1])
            fphi[k, f] = v
            fgrad[k, f] = (y[k, f + 1] - y[k, f]) * inv
            fphi[m, f] -= v
            dbar[f] += dk * v
    for f in range(nf):
        db = dbar[f] + d[m] * fphi[m, f]
        dbar[f] = db
        fa[f] = s_scale * F[f] * _pow(db, alpha)
        dcoef[f] = Dz[f] * _pow(db, beta) / d_ref
    if has_h and interp:
        for f in range(nf):
            c0[0, f] = 0.0
            c1[0, f] = 0.0
        for p in range(n):
            k = order[p]
            sh = dsh[p]
            for f in range(nf):
                v = fphi[k, f]
                c0[p + 1, f] = c0[p, f] + v
                c1[p + 1, f] = c1[p, f] + v * sh
    if has_h and interp:
        _pair_sums(G, H, pairs, span_inv, dlo, fphi, c0, c1, bs)
    for i in range(m):
        if has_h and interp:
            bsum = bs[i]
        else:
            bsum = aux[1]
            for f in range(nf):
                bsum[f] = 0.0
            for j in range(n):
                g = G[i, j]
                hh = H[i, j] if has_h else 0.0
                if g == 0.0 and hh == 0.0:
                    continue
                if hh == 0.0:
                    for f in range(nf):
                        bsum[f] += g * fphi[j, f]
                else:
                    for f in range(nf):
                        chi = 0.0
                        for k in range(n):
                            chi += W[i, j, k] * fphi[k, f]
                        bsum[f] += (g + hh * chi) * fphi[j, f]
        prev = 0.0
        for f in range(nf):
            q = (fa[f] * bsum[f] * fphi[i, f] + dcoef[f] * fgrad[i, f]) * inv
            rhs[i, f] = q - prev
            prev = q
        rhs[i, nz - 1] = -prev


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _kernel(y, mod, want_jac):
    """(rhs, lower, diag, upper) of :func:`_eval` in new arrays (for tests)."""
    m, nz = y.shape
    rhs = np.zeros((m, nz))
    lower = np.zeros((nz, m, m))
    diag = np.zeros((nz, m, m))
    upper = np.zeros((nz, m, m))
    _ev(y, mod, want_jac, rhs, lower, diag, upper, _work_nb(m, m + 1, nz))
    return rhs, lower, diag, upper


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _factor_n(lower, diag, upper, gh, inv, piv, x, pl):
    """Block Thomas for M = I - gh J, in place, in the explicit-inverse form: with the pivots
    M'_c = I - gh D_c + gh L_c X_{c-1} (-gh L_c the sub-diagonal block of M), ``inv[c]`` =
    M'_c^-1 (from an LU with partial pivoting, ``piv`` its row swaps), ``pl[c]`` = gh L_c and
    ``x[c]`` = X_c = M'_c^-1 (-gh U_c). :func:`_solve_n` is then two matrix-vector products a
    cell on the way down and one on the way up, with no divisions or triangular recurrences
    (explicit loops: BLAS calls on blocks this small cost more than the arithmetic). False if
    a pivot block is singular or not finite."""
    nz, m, _ = diag.shape
    for c in range(nz):
        w = x[c]  # the pivot block's LU, in X_c's slot until X_c is formed
        for i in range(m):
            for k in range(m):
                v = -gh * diag[c, i, k]
                if i == k:
                    v += 1.0
                w[i, k] = v
        if c > 0:  # - L_c X_{c-1}, with L_c = -gh lower_c (two j a pass, the same sums)
            xp = x[c - 1]
            for i in range(m):
                j = 0
                while j + 2 <= m:
                    l0 = gh * lower[c, i, j]
                    l1 = gh * lower[c, i, j + 1]
                    for k in range(m):
                        w[i, k] = (w[i, k] + l0 * xp[j, k]) + l1 * xp[j + 1, k]
                    j += 2
                if j < m:
                    l0 = gh * lower[c, i, j]
                    for k in range(m):
                        w[i, k] += l0 * xp[j, k]
        for col in range(m):  # LU with partial pivoting
            p = col
            big = abs(w[col, col])
            for r in range(col + 1, m):
                if abs(w[r, col]) > big:
                    big, p = abs(w[r, col]), r
            piv[c, col] = p
            if not (big > 0.0) or not np.isfinite(big):
                return False
            if p != col:
                for k in range(m):
                    w[col, k], w[p, k] = w[p, k], w[col, k]
            dinv = 1.0 / w[col, col]
            for r in range(col + 1, m):
                fac = w[r, col] * dinv
                w[r, col] = fac
                for k in range(col + 1, m):
                    w[r, k] -= fac * w[col, k]
        e = inv[c]  # M'_c^-1 = U^-1 L^-1 P, all columns at once (rows contiguous)
        for i in range(m):
            for k in range(m):
                e[i, k] = 1.0 if i == k else 0.0
        for col in range(m):
            p = piv[c, col]
            if p != col:
                for k in range(m):
                    e[col, k], e[p, k] = e[p, k], e[col, k]
        for i in range(1, m):
            for j in range(i):
                lij = w[i, j]
                for k in range(m):
                    e[i, k] -= lij * e[j, k]
        for i in range(m - 1, -1, -1):
            for j in range(i + 1, m):
                uij = w[i, j]
                for k in range(m):
                    e[i, k] -= uij * e[j, k]
            dinv = 1.0 / w[i, i]
            for k in range(m):
                e[i, k] *= dinv
        q = pl[c]
        for i in range(m):
            for k in range(m):
                q[i, k] = gh * lower[c, i, k] if c > 0 else 0.0
        xc = x[c]
        if c < nz - 1:
            for i in range(m):
                for k in range(m):
                    xc[i, k] = 0.0
                uc = upper[c]
                j = 0
                while j + 2 <= m:  # two j a pass, the same sums
                    e0 = -gh * e[i, j]
                    e1 = -gh * e[i, j + 1]
                    for k in range(m):
                        xc[i, k] = (xc[i, k] + e0 * uc[j, k]) + e1 * uc[j + 1, k]
                    j += 2
                if j < m:
                    e0 = -gh * e[i, j]
                    for k in range(m):
                        xc[i, k] += e0 * uc[j, k]
        else:  # no block above the last cell (its slot held the pivot's LU)
            for i in range(m):
                for k in range(m):
                    xc[i, k] = 0.0
    return True


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _matvec(a, v, init, sign, out):
    """out[i] = init[i] + sum_j a[i, j] (sign v[j]), the sum over j in order, four rows at a
    time (each v[j] loaded once for four rows: the solves are bound by loads). ``out`` may be
    ``init``: a row is read before it is written."""
    m = a.shape[0]
    i = 0
    while i + 4 <= m:
        a0, a1, a2, a3 = init[i], init[i + 1], init[i + 2], init[i + 3]
        for j in range(m):
            vj = sign * v[j]
            a0 += a[i, j] * vj
            a1 += a[i + 1, j] * vj
            a2 += a[i + 2, j] * vj
            a3 += a[i + 3, j] * vj
        out[i], out[i + 1], out[i + 2], out[i + 3] = a0, a1, a2, a3
        i += 4
    while i < m:
        acc = init[i]
        for j in range(m):
            acc += a[i, j] * (sign * v[j])
        out[i] = acc
        i += 1


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _solve_n(inv, pl, x, r, out, zc):
    """out (N-1, nz) = M^-1 r with the factors of :func:`_factor_n` (``zc`` (nz, N-1): work):
    z_c = inv_c (r_c + pl_c z_{c-1}) down, out_c = z_c - X_c out_{c+1} up (:func:`_matvec`;
    sign -1 is exact, so each value is the same sum, in the same order, as a plain loop's)."""
    m, nz = r.shape
    t, rc, zero, ob = np.empty(m), np.empty(m), np.zeros(m), np.empty(m)
    for c in range(nz):
        for i in range(m):
            rc[i] = r[i, c]
        if c > 0:
            _matvec(pl[c], zc[c - 1], rc, 1.0, t)
        else:
            t[:] = rc
        _matvec(inv[c], t, zero, 1.0, zc[c])
    for i in range(m):
        out[i, nz - 1] = zc[nz - 1, i]
    for c in range(nz - 2, -1, -1):
        for i in range(m):
            ob[i] = out[i, c + 1]
        z = zc[c]
        _matvec(x[c], ob, z, -1.0, z)
        for i in range(m):
            out[i, c] = z[i]


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _factor2(lower, diag, upper, gh, inv, pl, x):
    """Block Thomas for 2 x 2 blocks (three species), unrolled, in the explicit-inverse form:
    the pivot M'_c = I - gh D_c + gh L_c X_{c-1} is inverted by Cramer's rule (forward stable
    for 2 x 2 systems: Higham 2002, *Accuracy and Stability of Numerical Algorithms*,
    Sect. 1.10.1), ``inv[c]`` = M'_c^-1, ``pl[c]`` = M'_c^-1 gh L_c and ``x[c]`` =
    M'_c^-1 (-gh U_c). The forward sweep of :func:`_solve2` is then z_c = inv_c r_c +
    pl_c z_{c-1}: two multiply-adds on the cell-to-cell chain instead of a pivoted LU solve
    with two divisions (the solve is latency-bound at this block size). False if a pivot block
    is singular or not finite."""
    nz = diag.shape[0]
    x00 = x01 = x10 = x11 = 0.0
    for c in range(nz):
        w00 = 1.0 - gh * diag[c, 0, 0]
        w01 = -gh * diag[c, 0, 1]
        w10 = -gh * diag[c, 1, 0]
        w11 = 1.0 - gh * diag[c, 1, 1]
        l00 = l01 = l10 = l11 = 0.0
        if c > 0:
            l00, l01 = gh * lower[c, 0, 0], gh * lower[c, 0, 1]
            l10, l11 = gh * lower[c, 1, 0], gh * lower[c, 1, 1]
            w00 += l00 * x00 + l01 * x10
            w01 += l00 * x01 + l01 * x11
            w10 += l10 * x00 + l11 * x10
            w11 += l10 * x01 + l11 * x11
        det = w00 * w11 - w01 * w10
        if not (det != 0.0) or not np.isfinite(det):
            return False
        rd = 1.0 / det
        i00, i01, i10, i11 = w11 * rd, -w01 * rd, -w10 * rd, w00 * rd
        inv[c, 0, 0], inv[c, 0, 1], inv[c, 1, 0], inv[c, 1, 1] = i00, i01, i10, i11
        pl[c, 0, 0] = i00 * l00 + i01 * l10
        pl[c, 0, 1] = i00 * l01 + i01 * l11
        pl[c, 1, 0] = i10 * l00 + i11 * l10
        pl[c, 1, 1] = i10 * l01 + i11 * l11
        if c < nz - 1:
            u00, u01 = -gh * upper[c, 0, 0], -gh * upper[c, 0, 1]
            u10, u11 = -gh * upper[c, 1, 0], -gh * upper[c, 1, 1]
            x00 = i00 * u00 + i01 * u10
            x01 = i00 * u01 + i01 * u11
            x10 = i10 * u00 + i11 * u10
            x11 = i10 * u01 + i11 * u11
            x[c, 0, 0], x[c, 0, 1], x[c, 1, 0], x[c, 1, 1] = x00, x01, x10, x11
    return True


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _solve2(inv, pl, x, r, out, zc):
    """out (2, nz) = M^-1 r with the factors of :func:`_factor2` (``zc`` (nz, 2): work)."""
    nz = r.shape[1]
    z0 = z1 = 0.0
    for c in range(nz):
        r0, r1 = r[0, c], r[1, c]
        v0 = inv[c, 0, 0] * r0 + inv[c, 0, 1] * r1
        v1 = inv[c, 1, 0] * r0 + inv[c, 1, 1] * r1
        v0 += pl[c, 0, 0] * z0 + pl[c, 0, 1] * z1
        v1 += pl[c, 1, 0] * z0 + pl[c, 1, 1] * z1
        z0, z1 = v0, v1
        zc[c, 0], zc[c, 1] = v0, v1
    out[0, nz - 1], out[1, nz - 1] = z0, z1
    for c in range(nz - 2, -1, -1):
        o0 = zc[c, 0] - (x[c, 0, 0] * z0 + x[c, 0, 1] * z1)
        o1 = zc[c, 1] - (x[c, 1, 0] * z0 + x[c, 1, 1] * z1)
        out[0, c], out[1, c] = o0, o1
        z0, z1 = o0, o1


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _factor(lower, diag, upper, gh, lu, piv, x, pl):
    """Block Thomas for M = I - gh J in the explicit-inverse form (M'_c^-1 in ``lu``,
    M'_c^-1 gh L_c in ``pl``, X_c in ``x``; ``piv``: work): :func:`_factor_n`, or
    :func:`_factor2` for three species."""
    if diag.shape[1] == 2:
        return _factor2(lower, diag, upper, gh, lu, pl, x)
    return _factor_n(lower, diag, upper, gh, lu, piv, x, pl)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _solve(lu, pl, x, r, out, zc):
    """out = M^-1 r with the factors of :func:`_factor` (:func:`_solve_n`; :func:`_solve2`
    for three species)."""
    if r.shape[0] == 2:
        _solve2(lu, pl, x, r, out, zc)
    else:
        _solve_n(lu, pl, x, r, out, zc)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"}, inline="always")
def _total(acc):
    """sum of ``acc`` in four interleaved partial sums, in a fixed order."""
    n = acc.size
    a0 = a1 = a2 = a3 = 0.0
    k = 0
    while k + 4 <= n:
        a0 += acc[k]
        a1 += acc[k + 1]
        a2 += acc[k + 2]
        a3 += acc[k + 3]
        k += 4
    while k < n:
        a0 += acc[k]
        k += 1
    return (a0 + a1) + (a2 + a3)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _observe(y, f, K, sigma):
    """(S, dS/dt_D) of the full state (the last species 1 - sum y, its rate - sum f): one
    species row at a time over the cells, each cell's sums built up in rows of nz (a vectorised
    pass whose lanes are cells, each summed in program order), then the cells in four
    interleaved partial sums (:func:`_total`): a fixed order, whatever the compiler
    vectorises."""
    m, nz = y.shape
    last = np.ones(nz)
    rate = np.zeros(nz)
    var = np.zeros(nz)
    ds = np.zeros(nz)
    for i in range(m):
        ki = K[i]
        for c in range(nz):
            v = y[i, c]
            g = f[i, c]
            dev = v - ki
            var[c] += dev * dev
            ds[c] += dev * g
            last[c] -= v
            rate[c] -= g
    km = K[m]
    for c in range(nz):
        dev = last[c] - km
        var[c] += dev * dev
        ds[c] += dev * rate[c]
    return _total(var) / nz / sigma, 2.0 * _total(ds) / nz / sigma


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def _ev(y, mod, want_jac, rhs, lower, diag, upper, work):
    """:func:`_eval` with the case's data as one tuple ``mod`` and the work arrays ``work``."""
    d, F, alpha, G, H, HW, W, has_h, interp, order, pairs, span_inv, dlo, dsh = mod[:14]
    Dz, beta, s_scale, d_ref, dz = mod[14:]
    if not want_jac and y.shape[1] > 1:
        _rhs_faces(y, d, F, alpha, G, H, W, has_h, interp, order, pairs, span_inv, dlo, dsh, Dz,
                   beta, s_scale, d_ref, dz, rhs, work)  # fmt: skip
        return
    _eval(y, d, F, alpha, G, H, HW, W, has_h, interp, order, pairs, span_inv, dlo, dsh, Dz, beta,
          s_scale, d_ref, dz, want_jac, rhs, lower, diag, upper, work)  # fmt: skip


@nb.njit(cache=True, nogil=True, inline="always")
def _stop(ctl, n_steps, max_steps):
    """A time loop's check before each step: 6 when the cancel slot ``ctl[0]`` is set, 2 when
    ``max_steps`` are done, else -1 (go on)."""
    if ctl[0] != 0.0:
        return 6
    if n_steps + 1 > max_steps:
        return 2
    return -1


@nb.njit(cache=True, nogil=True)
def _begin(y, f, K, sigma, states, n_keep):
    """The step record and the saved-state buffer of a time loop, holding the start y (with f =
    its rhs): returns (steps, cap, nbuf, idx), the record's row 0 and the buffer's row 0 set."""
    cap = 1024
    steps = np.empty((cap, 3))
    nbuf = 2 * max(n_keep, 2)
    idx = np.empty(nbuf + 1, dtype=np.int64)
    s, ds = _observe(y, f, K, sigma)
    steps[0, 0], steps[0, 1], steps[0, 2] = 0.0, s, ds
    states[0, : y.shape[0]] = y
    idx[0] = 0
    return steps, cap, nbuf, idx


@nb.njit(cache=True, nogil=True)
def _end(states, idx, count, steps, n_steps, y):
    """A time loop's outputs: the final state y kept (unless it already is), the step record
    cut to its rows; returns (steps, states, idx)."""
    if idx[count - 1] != n_steps:
        states[count, : y.shape[0]] = y
        idx[count] = n_steps
        count += 1
    return steps[: n_steps + 1].copy(), states[:count], idx[:count].copy()


@nb.njit(cache=True, nogil=True)
def _record(steps, cap, n_steps, t, s, ds):
    """Write (t, S, dS/dt_D) as row ``n_steps`` of the step record, doubling it when full;
    returns (steps, cap)."""
    if n_steps >= cap:
        grown = np.empty((2 * cap, 3))
        grown[:cap] = steps
        steps = grown
        cap *= 2
    steps[n_steps, 0], steps[n_steps, 1], steps[n_steps, 2] = t, s, ds
    return steps, cap


@nb.njit(cache=True, nogil=True)
def _keep(states, idx, count, stride, nbuf, n_steps, y):
    """Keep y as a saved state on every ``stride``-th step, in a buffer of ``nbuf`` rows: when it
    fills, every other row is dropped (the kept steps are multiples of 2 stride) and the stride
    doubles. Returns (count, stride)."""
    if n_steps % stride == 0:
        if count == nbuf:
            for q in range(nbuf // 2):
                states[q] = states[2 * q]
                idx[q] = idx[2 * q]
            count = nbuf // 2
            stride *= 2
        if n_steps % stride == 0:
            states[count, : y.shape[0]] = y
            idx[count] = n_steps
            count += 1
    return count, stride


@nb.njit(cache=True, nogil=True)
def _compact(states, keep):
    """Move the saved states ``keep`` (increasing row indices) to the buffer's first rows, in
    place, and complete each with the last species, 1 - sum of the others (summed in species
    order, as numpy sums over that axis). ``states`` (rows, N, nz): the loops fill rows :N-1."""
    m = states.shape[1] - 1
    nz = states.shape[2]
    for q in range(keep.size):
        src = keep[q]  # >= q: a row is read before it is overwritten
        if src != q:
            for i in range(m):
                for c in range(nz):
                    states[q, i, c] = states[src, i, c]
        for c in range(nz):
            states[q, m, c] = 0.0
        for i in range(m):
            for c in range(nz):
                states[q, m, c] += states[q, i, c]
        for c in range(nz):
            states[q, m, c] = 1.0 - states[q, m, c]
