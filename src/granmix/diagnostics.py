"""Diagnostics: pure functions of a profile or of a run's S(t) record.

Degree of segregation and mixing (Section 3), the variance budget of eq. (evolution-eq-seg-2),
the mixing-layer thickness by the curvature method (Section 4), the time to maximum mixing
(Section 5) and mass. None of them integrates anything; they work equally on a live run and on a
saved dataset.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from .model import SegregationModel

__all__ = [
    "degree_of_segregation",
    "degree_of_mixing",
    "variance_budget",
    "mixing_layer",
    "tau_max_mixing",
    "hermite",
    "hermite_eval",
]

Array = NDArray[np.float64]


def degree_of_segregation(phi: ArrayLike, small_fraction: float | None = None) -> Array:
    """S = Var(phi_s) / sigma_sg^2, sigma_sg^2 = K (1 - K) (Section 3; 1/4 for K = 1/2).

    The variance is the depth average over the last axis. ``small_fraction`` (K) defaults to the
    profile's own mean, which equals K to round-off for a conservative run.
    """
    phi = np.asarray(phi, dtype=float)
    mean = np.mean(phi, axis=-1)
    var = np.mean((phi - mean[..., None]) ** 2, axis=-1)
    k = mean if small_fraction is None else small_fraction
    return var / (k * (1.0 - k))


def degree_of_mixing(phi: ArrayLike, small_fraction: float | None = None) -> Array:
    """M = 1 - S (Section 5)."""
    return 1.0 - degree_of_segregation(phi, small_fraction)


def variance_budget(
    model: SegregationModel, phi: ArrayLike, small_fraction: float | None = None
) -> tuple[Array, Array]:
    """Production and dissipation of S, eq. (evolution-eq-seg-2), in units of d S / d t_D.

    For the finite-volume scheme the discrete counterparts are, with Q_f = s_f phi_f (1 - phi_f)
    + d_f (grad phi)_f on the interior faces,

    ``production = -(2/sigma^2) sum_f s_f phi_f (1-phi_f) (grad phi)_f dz``  (segregation) and
    ``dissipation = -(2/sigma^2) sum_f d_f (grad phi)_f^2 dz``  (diffusive remixing, <= 0),

    and their sum equals dS/dt_D of the semi-discrete system exactly (summation by parts with
    zero wall flux), not just to discretisation error. Divide by h^2/D_ref for s-1.
    """
    phi = np.asarray(phi, dtype=float)
    k = np.mean(phi, axis=-1) if small_fraction is None else small_fraction
    sigma2 = k * (1.0 - k)
    seg, d, grad = model.face_terms(phi)
    dz = model.grid.dz
    production = -2.0 * np.sum(seg * grad, axis=-1) * dz / sigma2
    dissipation = -2.0 * np.sum(d * grad**2, axis=-1) * dz / sigma2
    return production, dissipation


def _vertex(y_m: float, y_0: float, y_p: float) -> float:
    """Offset in (-1/2, 1/2) cells of the extremum of the parabola through three samples."""
    den = y_m - 2.0 * y_0 + y_p
    if den == 0.0:
        return 0.0
    return float(np.clip(0.5 * (y_m - y_p) / den, -0.5, 0.5))


def mixing_layer(phi: ArrayLike, flat_tol: float = 1e-8) -> tuple[float, float, float]:
    """Mixing-layer edges and thickness by the curvature method of Section 4, eq. (delta_m).

    On cell averages on a uniform grid over z_hat in [0, 1]: the centre is the steepest point
    (largest |d phi/dz| on the faces); on each side the edge is the extremum of d2 phi/dz2 of
    largest magnitude, both refined to sub-cell accuracy with a parabola through three samples.
    An edge whose extremum is not interior (it sits on the cell next to the wall) is placed on
    that wall, so a layer spanning the domain has delta_m = 1. A flat profile (max |grad| <
    ``flat_tol``) is fully mixed: (0, 1, 1).

    Returns
    -------
    (z1, z2, delta_m)
        Lower edge, upper edge and delta_m = z2 - z1, in units of h.
    """
    phi = np.asarray(phi, dtype=float)
    n = phi.size
    dz = 1.0 / n
    grad = np.abs(np.diff(phi)) / dz  # at faces z = (j + 1) dz
    if n < 5 or grad.max() < flat_tol:
        return 0.0, 1.0, 1.0
    j = int(np.argmax(grad))
    off = _vertex(grad[j - 1], grad[j], grad[j + 1]) if 0 < j < grad.size - 1 else 0.0
    z_c = (j + 1 + off) * dz
    curv = (phi[:-2] - 2.0 * phi[1:-1] + phi[2:]) / dz**2  # at centres i = 1..n-2
    zc_cells = (np.arange(1, n - 1) + 0.5) * dz
    edges = []
    for side, wall in ((zc_cells < z_c, 0.0), (zc_cells > z_c, 1.0)):
        idx = np.flatnonzero(side)
        if idx.size == 0:
            edges.append(wall)
            continue
        m = idx[int(np.argmax(np.abs(curv[idx])))]
        wall_most = idx[0] if wall == 0.0 else idx[-1]
        if m == wall_most:
            edges.append(wall)
            continue
        if 0 < m < curv.size - 1:
            a = np.abs(curv[m - 1 : m + 2])
            off = _vertex(-a[0], -a[1], -a[2])
        else:
            off = 0.0
        edges.append(float(np.clip(zc_cells[m] + off * dz, 0.0, 1.0)))
    z1, z2 = edges
    return z1, z2, z2 - z1


def hermite(t0: float, t1: float, y0: float, y1: float, d0: float, d1: float):
    """Cubic Hermite interpolant on [t0, t1] from values and slopes; returns a callable."""
    return lambda t: hermite_eval([t0, t1], [y0, y1], [d0, d1], t)


def hermite_eval(t_nodes: ArrayLike, y: ArrayLike, dy: ArrayLike, t: ArrayLike) -> Array:
    """Piecewise cubic Hermite interpolant through (t_nodes, y, dy), evaluated at ``t``.

    Beyond the last node the value is held at the last y (used for records that end at steady
    state); before the first node, the first y.
    """
    tn, y, dy = (np.asarray(a, dtype=float) for a in (t_nodes, y, dy))
    t = np.asarray(t, dtype=float)
    k = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, tn.size - 2)
    h = tn[k + 1] - tn[k]
    s = np.clip((t - tn[k]) / h, 0.0, 1.0)
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s**2 * (3 - 2 * s)
    h11 = s**2 * (s - 1)
    out = h00 * y[k] + h10 * h * dy[k] + h01 * y[k + 1] + h11 * h * dy[k + 1]
    out = np.where(t >= tn[-1], y[-1], out)
    return np.where(t <= tn[0], y[0], out)


def _cubic_min(t0: float, t1: float, y0: float, y1: float, d0: float, d1: float):
    """(t, value) of the minimum of the Hermite cubic on [t0, t1]."""
    f = hermite(t0, t1, y0, y1, d0, d1)
    h = t1 - t0
    # derivative of the cubic in s is a quadratic: a s^2 + b s + c
    a = 6 * y0 + 3 * h * d0 - 6 * y1 + 3 * h * d1
    b = -6 * y0 - 4 * h * d0 + 6 * y1 - 2 * h * d1
    c = h * d0
    cands = [0.0, 1.0]
    if abs(a) > 1e-300:
        disc = b * b - 4 * a * c
        if disc >= 0:
            r = np.sqrt(disc)
            cands += [(-b + r) / (2 * a), (-b - r) / (2 * a)]
    elif abs(b) > 1e-300:
        cands.append(-c / b)
    ts = [t0 + s * h for s in cands if 0.0 <= s <= 1.0]
    vals = [float(f(t)) for t in ts]
    k = int(np.argmin(vals))
    return ts[k], vals[k]


def tau_max_mixing(
    t: ArrayLike,
    S: ArrayLike,
    dS_dt: ArrayLike,
    ic: str,
    S_inf: float | None = None,
    fraction: float = 0.99,
) -> float:
    """Time to maximum mixing tau_m (Section 5), on the record of S and dS/dt at step ends.

    Between records S is the cubic Hermite interpolant of (S, dS/dt), a 4th-order dense output
    (dS/dt comes from the exact variance budget, not from differencing).

    - ``ic="unstable"``: the time of the minimum of S (maximum of M). NaN if the minimum is not
      a transient one (it lies at the end of the record: S decreases all the way to steady state).
    - ``ic="stable"``: the first time M >= ``fraction`` * M_inf, with M_inf = 1 - ``S_inf`` (the
      paper's 99 % criterion). NaN if not reached or if S_inf is not known.
    - ``ic="mixed"``: NaN (a mixed start is most mixed at t = 0).
    """
    t, S, dS = (np.asarray(x, dtype=float) for x in (t, S, dS_dt))
    if ic == "unstable":
        k = int(np.argmin(S))
        if k == S.size - 1:
            return float("nan")
        best = (t[k], S[k])
        for lo in (k - 1, k):
            if 0 <= lo and lo + 1 < S.size:
                cand = _cubic_min(t[lo], t[lo + 1], S[lo], S[lo + 1], dS[lo], dS[lo + 1])
                if cand[1] < best[1]:
                    best = cand
        return float(best[0])
    if ic == "stable":
        if S_inf is None or not np.isfinite(S_inf):
            return float("nan")
        target = 1.0 - fraction * (1.0 - S_inf)  # M >= f M_inf  <=>  S <= target
        hit = np.flatnonzero(S <= target)
        if hit.size == 0:
            return float("nan")
        k = int(hit[0])
        if k == 0:
            return float(t[0])
        f = hermite(t[k - 1], t[k], S[k - 1], S[k], dS[k - 1], dS[k])
        return float(brentq(lambda x: float(f(x)) - target, t[k - 1], t[k], xtol=1e-14))
    return float("nan")
