"""Exact Cole-Hopf solution of the constant-coefficient segregation-diffusion equation.

On ``z in [0, 1]`` the concentration ``phi(z, t)`` solves

    phi_t = d/dz [ phi (1 - phi) + Pe^{-1} phi_z ],   F = phi (1 - phi) + Pe^{-1} phi_z = 0

at ``z = 0`` and ``z = 1``, with depth mean ``K = 1/2``.  With ``eps = 1/Pe`` and
``phi = 1/2 - eps (ln psi)_z`` one finds ``F = 1/4 - eps^2 psi_zz / psi`` identically, and the
PDE is satisfied by ``psi_t = eps psi_zz - (Pe/4) psi``.  Then ``psi_t = -Pe psi F``, so the
zero-flux condition at a wall is exactly ``psi_t = 0`` there: ``psi`` keeps its initial wall
values.  With ``psi0(z) = exp(Pe int_0^z (1/2 - phi0) ds)`` we have ``psi0(0) = 1`` and
``psi0(1) = exp(Pe (1/2 - K)) = 1``, so ``psi = 1`` at both walls (Dirichlet).  Hence

    psi = psi_s(z) + sum_n b_n exp(-lambda_n t) sin(n pi z),
    psi_s = cosh(Pe (z - 1/2) / 2) / cosh(Pe / 4),   lambda_n = n^2 pi^2 / Pe + Pe / 4,
    b_n = 2 int_0^1 (psi0 - psi_s) sin(n pi z) dz,

and ``phi_s = 1 / (1 + exp(-Pe (1/2 - z)))``.  For piecewise-constant ``phi0``, ``psi0 - psi_s``
is a sum of exponentials on each piece, so ``b_n`` is evaluated in closed form.  Terms are kept
as sign * exp(log-magnitude); ``psi0`` and ``psi_s`` terms with equal exponents are merged
(with ``expm1``) before integrating, which removes the O(1) cancellation that would otherwise
swamp ``b_n ~ exp(-Pe/4)`` for the stable start; ``psi`` is divided by a constant, which
cancels in ``(ln psi)_z``.  Nothing overflows for ``Pe <= 1400``, the accepted range (``psi``
spans a factor ``exp(Pe/2)``, which must fit in a double).

Conditioning: the series' round-off is ``~1e-16 max|b_n| exp(-Pe t/4)`` while ``psi`` at the
walls is up to ``exp(-Pe/4)`` times smaller: for the unstable start it loses about
``Pe (1 - t) / 9`` digits near the walls (useless for Pe = 200, t < 0.5).  Whenever the
estimated error in ``phi`` exceeds 1e-12, or the series would need more than 1000 modes (small
``t``), the same solution is evaluated by the method of images (``psi - psi_s`` continued
oddly and 2-periodically; each exponential piece convolved with the Gaussian in closed form via
``log_ndtr``), which is well conditioned and cheap there; the two agree to ~1e-14 where both
are accurate.
"""

from __future__ import annotations

import warnings
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import log_ndtr

#: a start of the Cole-Hopf solution: ``"stable"``, ``"unstable"``, or (interior breakpoints,
#: the constant values between them)
ColeHopfIC = str | tuple[ArrayLike, ArrayLike]

_NAMED = {"stable": ([0.5], [1.0, 0.0]), "unstable": ([0.5], [0.0, 1.0])}
_SERIES_MAX = 1000  # automatic mode counts above this: use the images (cheaper)
_GL_NODES = 16
_PE_MAX = 1400.0  # psi spans exp(Pe/2); beyond this it leaves the double range


def _check_pe(Pe: float) -> float:
    try:
        ok = 0 < float(Pe) <= _PE_MAX
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(
            f"Pe must be finite and > 0 (accepted range 0 < Pe <= {_PE_MAX:g}), got {Pe!r}"
        )
    return float(Pe)


def _check_t(t: ArrayLike) -> np.ndarray:
    ta = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(ta) & (ta >= 0)):
        raise ValueError(f"t must be finite and >= 0 (accepted range 0 <= t < inf), got {t!r}")
    return ta


def _parse_ic(ic: ColeHopfIC) -> tuple[np.ndarray, np.ndarray]:
    """Return piece edges (including 0 and 1) and the constant value on each piece."""
    if isinstance(ic, str):
        if ic not in _NAMED:
            raise ValueError(f"ic must be one of {sorted(_NAMED)} or (breaks, values), got {ic!r}")
        ic = _NAMED[ic]
    try:
        breaks, values = (np.atleast_1d(np.asarray(a, dtype=float)) for a in ic)
    except (TypeError, ValueError):
        msg = f"ic must be a known name or a (breaks, values) pair, got {ic!r}"
        raise ValueError(msg) from None
    edges = np.concatenate([[0.0], breaks, [1.0]])
    if breaks.ndim != 1 or values.shape != (breaks.size + 1,):
        raise ValueError(f"ic: need len(values) == len(breaks) + 1, got {ic!r}")
    if not (np.all(np.diff(edges) > 0) and np.all((values >= 0) & (values <= 1))):
        raise ValueError(
            f"ic: breaks must increase strictly inside (0, 1) and values lie in [0, 1], got {ic!r}"
        )
    mean = float(np.sum(values * np.diff(edges)))
    if abs(mean - 0.5) > 1e-12:
        raise ValueError(f"ic: depth mean of phi0 must be 1/2 (K = 1/2), got {mean!r}")
    return edges, values


def exp_sin_integral(logc, sign, alpha, p, q, k) -> np.ndarray:
    """Closed form of ``int_p^q sign exp(logc + alpha (z - p)) sin(k z) dz``.

    Scalars ``logc, sign, alpha, p, q``; ``k`` is an array of wavenumbers (vectorised).
    The antiderivative is ``e^{alpha z} (alpha sin kz - k cos kz) / (alpha^2 + k^2)``; its end
    values are formed from the integrand's own (finite) end values, so nothing overflows.
    """
    k = np.asarray(k, dtype=float)
    ep, eq = np.exp(logc), np.exp(logc + alpha * (q - p))
    prim_q = eq * (alpha * np.sin(k * q) - k * np.cos(k * q))
    prim_p = ep * (alpha * np.sin(k * p) - k * np.cos(k * p))
    return sign * (prim_q - prim_p) / (alpha * alpha + k * k)


def _terms(Pe: float, edges: np.ndarray, values: np.ndarray):
    """Terms (logc at p, sign, alpha, p, q) of ``(psi0 - psi_s) e^{-big}``, and ``big``.

    ``big = log max psi0`` (at least 0), so the scaled terms are at most O(1).
    """
    a_s, lc = 0.5 * Pe, 0.25 * Pe + np.log1p(np.exp(-0.5 * Pe))  # lc = log(2 cosh(Pe/4))
    logI = Pe * np.concatenate([[0.0], np.cumsum((0.5 - values) * np.diff(edges))])
    shift = max(float(logI.max()), 0.0)
    out = []
    for j, (p, q) in enumerate(pairwise(edges)):
        a0 = Pe * (0.5 - values[j])
        ts = {a0: [logI[j] - shift, 1.0]}
        for a, lq in ((a_s, a_s * (p - 0.5) - lc), (-a_s, -a_s * (p - 0.5) - lc)):
            lq -= shift
            lp = ts.pop(a, [-np.inf])[0]  # merge e^lp - e^lq (if psi0 has this exponent)
            if lp != lq:
                hi, lo = max(lp, lq), min(lp, lq)
                ts[a] = [hi + np.log(-np.expm1(lo - hi)), 1.0 if lp > lq else -1.0]
        out += [(lg, s, a, p, q) for a, (lg, s) in ts.items()]
    return out, shift


def _psi_s(z: np.ndarray, Pe: float, shift: float) -> tuple[np.ndarray, np.ndarray]:
    """Scaled steady ``psi_s e^{-shift}`` and its derivative, in overflow-free form."""
    x = 0.5 * Pe * (z - 0.5)
    e = np.exp(-2.0 * np.abs(x))
    base = np.exp(np.abs(x) - 0.25 * Pe - shift) / (1.0 + np.exp(-0.5 * Pe))
    return base * (1.0 + e), 0.5 * Pe * np.sign(x) * base * (1.0 - e)


def _auto_modes(t: float, Pe: float) -> int:
    # tail factor exp(-n^2 pi^2 t / Pe) <= e^-41 times the dynamic range e^{Pe/2} of psi
    return int(np.ceil(np.sqrt((41.0 + 0.5 * Pe) * Pe / (np.pi**2 * t)) + 2.0))


def _log_dndtr(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``log(Phi(hi) - Phi(lo))`` for ``hi > lo``, using the tail that avoids cancellation."""
    flip = lo > 0
    la, lb = log_ndtr(np.where(flip, -hi, lo)), log_ndtr(np.where(flip, -lo, hi))
    with np.errstate(divide="ignore"):
        return lb + np.log(-np.expm1(la - lb))


def _images(z: np.ndarray, t: float, Pe: float, terms, big: float):
    """Scaled ``psi, psi_z`` by the method of images (for small t, where the series is poor).

    ``psi - psi_s`` solves the heat equation (times ``e^{-Pe t/4}``) with the odd, 2-periodic
    extension of ``psi0 - psi_s`` as data; each exponential piece convolved with the Gaussian
    gives ``exp(...) (Phi(hi) - Phi(lo))``, formed in log space.  ``(psi0 - psi_s)`` is
    continuous, so ``psi_z`` is the same sum with each piece weighted by its exponent.
    """
    sig = np.sqrt(2.0 * t / Pe)
    n_img = int(np.ceil(5.0 * sig)) + 1
    log_list: list[np.ndarray] = []
    wts: list[tuple[float, float]] = []
    for lg, s, a, p, q in terms:
        for m in range(-n_img, n_img + 1):  # translate by 2m, and reflect about m
            for lg2, s2, a2, p2, q2 in (
                (lg, s, a, p + 2 * m, q + 2 * m),
                (lg + a * (q - p), -s, -a, 2 * m - q, 2 * m - p),
            ):
                mu = z + 2.0 * a2 * t / Pe
                lq = lg2 + a2 * (z - p2) + (a2 * a2 / Pe - 0.25 * Pe) * t
                log_list.append(lq + _log_dndtr((p2 - mu) / sig, (q2 - mu) / sig))
                wts.append((s2, a2))
    logs = np.array(log_list)
    top = max(float(logs.max()), -big)
    ps, dps = _psi_s(z, Pe, big + top)
    ex = np.exp(logs - top)
    sg, al = np.array(wts).T
    return ps + sg @ ex, dps + (sg * al) @ ex


def _series(z: np.ndarray, t: float, Pe: float, terms, big: float, n_modes: int):
    """Scaled ``psi, psi_z`` from the sine series, and an estimate of the round-off in phi."""
    shift = max(big - 0.25 * Pe * t, 0.0)  # psi / e^shift stays O(1) at time t
    k = np.arange(1, n_modes + 1) * np.pi
    b = np.zeros(k.size)
    for lg, s, a, p, q in terms:
        b += 2.0 * exp_sin_integral(lg, s, a, p, q, k)
    c = b * np.exp(-(k * k / Pe + 0.25 * Pe) * t + big - shift)
    psi, dpsi = _psi_s(z, Pe, shift)
    for i0 in range(0, z.size, 512):  # chunked to bound memory
        zz = z[i0 : i0 + 512, None] * k
        psi[i0 : i0 + 512] += np.sin(zz) @ c
        dpsi[i0 : i0 + 512] += np.cos(zz) @ (c * k)
    err = 2.2e-16 * np.sum(np.abs(c) * (1.0 + k / Pe)) * np.sqrt(k.size) / psi.min()
    return psi, dpsi, (err if psi.min() > 0 else np.inf)


def _profile(z: np.ndarray, t: float, Pe: float, edges, values, n_modes) -> np.ndarray:
    if t == 0:
        return values[np.clip(np.searchsorted(edges, z, side="right") - 1, 0, values.size - 1)]
    terms, big = _terms(Pe, edges, values)
    n = _auto_modes(t, Pe) if n_modes is None else int(n_modes)
    err = np.inf
    if n_modes is not None or n <= _SERIES_MAX:
        psi, dpsi, err = _series(z, t, Pe, terms, big, n)
    if not err < 1e-12:  # series too slow or too much round-off: images instead
        psi, dpsi = _images(z, t, Pe, terms, big)
    if not (np.all(np.isfinite(psi)) and psi.min() > 0):
        warnings.warn(
            f"Cole-Hopf evaluation failed at Pe={Pe}, t={t}", RuntimeWarning, stacklevel=3
        )
    return 0.5 - dpsi / (Pe * psi)


def cole_hopf_profile(
    z: ArrayLike, t: float, Pe: float, ic: ColeHopfIC = "unstable", n_modes: int | None = None
) -> np.ndarray:
    """Exact concentration profile ``phi(z, t)`` from the Cole-Hopf series.

    Parameters
    ----------
    z : array_like
        Heights in ``[0, 1]``.
    t : float
        Time, ``t >= 0``.  At ``t == 0`` the (right-continuous) initial profile is returned.
    Pe : float
        Peclet number, ``0 < Pe <= 1400``.
    ic : str or (breaks, values)
        ``"stable"`` (phi0 = 1 below z = 1/2), ``"unstable"`` (phi0 = 1 above z = 1/2), or a
        pair of strictly increasing interior breakpoints and the ``len(breaks) + 1`` constant
        values in ``[0, 1]``; the depth mean must be 1/2.
    n_modes : int, optional
        Number of sine modes.  Default: the smallest ``N`` with
        ``exp(-N^2 pi^2 t / Pe) <= exp(-41 - Pe/2)`` (truncation error far below 1e-12 even
        relative to the dynamic range ``exp(Pe/2)`` of ``psi``); if that exceeds 1000 modes
        the images are used instead (see module docstring).  An explicit ``n_modes`` forces
        the series unless its round-off estimate exceeds 1e-12.

    Returns
    -------
    numpy.ndarray
        ``phi`` at ``z`` (same shape as ``z``).
    """
    Pe = _check_pe(Pe)
    ta = _check_t(t)
    if ta.ndim != 0:
        raise ValueError(f"t must be a scalar for cole_hopf_profile, got shape {ta.shape}")
    za = np.asarray(z, dtype=float)
    if not np.all((za >= 0) & (za <= 1)):
        raise ValueError(f"z must lie in [0, 1] (accepted range 0 <= z <= 1), got {z!r}")
    edges, values = _parse_ic(ic)
    if n_modes is not None and not (isinstance(n_modes, int | np.integer) and n_modes >= 1):
        raise ValueError(f"n_modes must be a positive integer (1 <= n_modes), got {n_modes!r}")
    return _profile(za.ravel(), float(ta), Pe, edges, values, n_modes).reshape(za.shape)


def _quad_rule(t: float, Pe: float, edges: np.ndarray, n_quad: int | None):
    """Composite 16-point Gauss-Legendre nodes and weights on [0, 1] for ``S(t)``."""
    w = min(1.0 / Pe, np.sqrt(t / Pe))  # narrowest feature width
    m = n_quad or int(np.clip(np.ceil(6.0 / w), 32, 4000))
    cuts = [np.linspace(0.0, 1.0, m + 1)]
    if n_quad is None and 6.0 / w > m:  # tiny t: geometric refinement around all breakpoints
        d = w / 6.0 * 2.0 ** np.arange(np.ceil(np.log2(6.0 / (w * m))) + 1)
        cuts += [np.clip(b + sg * d, 0.0, 1.0) for b in edges for sg in (-1.0, 1.0)]
    c = np.unique(np.concatenate(cuts))
    x, wg = np.polynomial.legendre.leggauss(_GL_NODES)
    h = np.diff(c)[:, None]
    return (c[:-1, None] + 0.5 * h * (x + 1.0)).ravel(), (0.5 * h * wg).ravel()


def cole_hopf_segregation(
    t: ArrayLike, Pe: float, ic: ColeHopfIC = "unstable", n_quad: int | None = None
) -> float | np.ndarray:
    """Segregation index ``S(t) = 4 int_0^1 (phi - 1/2)^2 dz``.

    Parameters
    ----------
    t : float or array_like
        Times, ``t >= 0``.
    Pe : float
        Peclet number, ``0 < Pe <= 1400``.
    ic : str or (breaks, values)
        Initial condition, see :func:`cole_hopf_profile`.
    n_quad : int, optional
        Number of equal panels of 16-point Gauss-Legendre quadrature.  Default: panels of width
        at most ``w / 6``, ``w = min(1/Pe, sqrt(t/Pe))`` the narrowest feature width, at least
        32; beyond 4000 panels (tiny ``t``), 4000 plus panels refined geometrically from width
        ``w / 6`` towards every breakpoint (converged to ~1e-12, see the self-check tests).

    Returns
    -------
    float or numpy.ndarray
        ``S`` with the shape of ``t``.  At ``t = 0`` it is computed exactly from ``phi0``.
    """
    Pe = _check_pe(Pe)
    ta = _check_t(t)
    edges, values = _parse_ic(ic)
    if n_quad is not None and not (isinstance(n_quad, int | np.integer) and n_quad >= 1):
        raise ValueError(f"n_quad must be a positive integer (1 <= n_quad), got {n_quad!r}")
    out = np.empty(ta.size)
    for i, ti in enumerate(ta.ravel()):
        if ti == 0:
            out[i] = 4.0 * np.sum(np.diff(edges) * (values - 0.5) ** 2)
            continue
        zq, wq = _quad_rule(float(ti), Pe, edges, n_quad)
        out[i] = 4.0 * np.sum(wq * (_profile(zq, float(ti), Pe, edges, values, None) - 0.5) ** 2)
    return float(out[0]) if ta.ndim == 0 else out.reshape(ta.shape)
