"""Diagnostics: pure functions of a profile or of a run's S(t) record.

Degree of segregation and mixing (Section 3), the variance budget of eq. (evolution-eq-seg-2),
the mixing-layer thickness by the curvature method (Section 4), the time to maximum mixing and the
segregation time (Section 5). None of them integrates anything; they work equally on a live run
and on a saved dataset.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq, minimize_scalar

from .model import SegregationModel
from .params import ParameterError

__all__ = [
    "degree_of_segregation",
    "degree_of_mixing",
    "variance_budget",
    "mixing_layer",
    "edge_or_wall",
    "tau_max_mixing",
    "tau_segregation",
    "power_law_fit",
    "hermite",
    "hermite_eval",
]

Array = NDArray[np.float64]


def degree_of_segregation(phi: ArrayLike, small_fraction: float | None = None) -> Array:
    """S = Var(phi_s) / sigma_sg^2, sigma_sg^2 = K (1 - K) (Section 3; 1/4 for K = 1/2).

    The variance is the depth average over the last axis. ``small_fraction`` (K) defaults to the
    profile's own mean, which equals K to round-off for a conservative run.

    Parameters
    ----------
    phi : array_like
        Cell averages of phi_s on a uniform grid, z on the last axis (any leading axes).
    small_fraction : float, optional
        K; default: the mean of each profile.

    Returns
    -------
    numpy.ndarray
        S, with the leading axes of ``phi``.
    """
    phi = np.asarray(phi, dtype=float)
    mean = np.mean(phi, axis=-1)
    var = np.mean((phi - mean[..., None]) ** 2, axis=-1)
    k = mean if small_fraction is None else small_fraction
    return var / (k * (1.0 - k))


def degree_of_mixing(phi: ArrayLike, small_fraction: float | None = None) -> Array:
    """M = 1 - S (Section 5).

    Parameters
    ----------
    phi, small_fraction
        As for :func:`degree_of_segregation`.

    Returns
    -------
    numpy.ndarray
        M, with the leading axes of ``phi``.
    """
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

    Parameters
    ----------
    model : SegregationModel
        The model whose face coefficients s_f, d_f are used.
    phi : array_like
        Cell averages, z on the last axis.
    small_fraction : float, optional
        K; default: the mean of each profile.

    Returns
    -------
    production, dissipation : numpy.ndarray
        The two terms, in units of dS/dt_D.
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


def edge_or_wall(
    z_edge: ArrayLike, curv_edge: ArrayLike, z_wall: ArrayLike, curv_wall: ArrayLike
) -> Array:
    r"""The wall rule of the curvature method: a mixing-layer edge, or the wall.

    Section 4 puts the edges of the mixing layer at the extrema of d2 phi/dz2 either side of the
    steepest point (eq. (z1z2_mix)), so that delta_m = z2 - z1 (eq. (delta_m)). Where the
    strongest extremum on a side is no stronger than the curvature at the wall, ``|phi''|`` grows
    all the way to the wall: the layer reaches it, and the edge sits on the wall (so a layer that
    spans the domain has delta_m = 1, eq. (delta_m) capped at Pe < Pe_c). The edge is kept only
    where its ``|phi''|`` exceeds the wall's strictly; a side without an extremum (``curv_edge`` NaN
    or -inf) gives the wall. Vectorised: any broadcastable shapes.

    Parameters
    ----------
    z_edge, curv_edge
        Height of the strongest extremum of phi'' on the side, and its ``|phi''|``.
    z_wall, curv_wall
        Height of the wall (0 or 1, or the top of a static base) and ``|phi''|`` there (at the
        sample next to the wall on a grid).
    """
    keep = np.asarray(curv_edge, dtype=float) > np.asarray(curv_wall, dtype=float)
    return np.where(keep, z_edge, z_wall)


def mixing_layer(phi: ArrayLike, flat_tol: float = 1e-8) -> tuple[float, float, float]:
    """Mixing-layer edges and thickness by the curvature method of Section 4, eq. (delta_m).

    On cell averages on a uniform grid over z_hat in [0, 1]: the centre is the steepest point
    (largest ``|d phi/dz|`` on the faces); on each side the edge is the extremum of d2 phi/dz2 of
    largest magnitude, both refined to sub-cell accuracy with a parabola through three samples.
    An edge no stronger than the curvature on the cell next to the wall is placed on that wall
    (:func:`edge_or_wall`), so a layer spanning the domain has delta_m = 1; so is a profile
    whose steepest face is next to a wall (a wall boundary layer rather than an interior
    interface). A flat profile (max ``|grad|`` < ``flat_tol``) is fully mixed: (0, 1, 1); one
    with a NaN or inf gives (NaN, NaN, NaN).

    Returns
    -------
    (z1, z2, delta_m)
        Lower edge, upper edge and delta_m = z2 - z1, in units of h.
    """
    phi = np.asarray(phi, dtype=float)
    if phi.ndim != 1:
        raise ParameterError(f"mixing_layer takes a 1-D profile, got shape {phi.shape}")
    if not np.all(np.isfinite(phi)):
        return math.nan, math.nan, math.nan  # no layer in a profile that is not finite
    n = phi.size
    dz = 1.0 / n
    grad = np.abs(np.diff(phi)) / dz  # at faces z = (j + 1) dz
    if n < 5 or grad.max() < flat_tol:
        return 0.0, 1.0, 1.0
    j = int(np.argmax(grad))
    if j in (0, grad.size - 1):
        # steepest on the face next to a wall: a wall boundary layer (e.g. phi ~ (1 - z)^q with
        # q < 1 under lithostatic pressure), not an interior interface; the layer spans
        return 0.0, 1.0, 1.0
    off = _vertex(grad[j - 1], grad[j], grad[j + 1]) if 0 < j < grad.size - 1 else 0.0
    z_c = (j + 1 + off) * dz
    curv = (phi[:-2] - 2.0 * phi[1:-1] + phi[2:]) / dz**2  # at centres i = 1..n-2
    zc_cells = (np.arange(1, n - 1) + 0.5) * dz
    edges = []
    for side, wall in ((zc_cells < z_c, 0.0), (zc_cells > z_c, 1.0)):
        idx = np.flatnonzero(side)
        if idx.size < 2:  # no sample between the centre and the one next to the wall
            edges.append(wall)
            continue
        wall_most, inner = (idx[0], idx[1:]) if wall == 0.0 else (idx[-1], idx[:-1])
        m = inner[int(np.argmax(np.abs(curv[inner])))]
        if 0 < m < curv.size - 1:
            a = np.abs(curv[m - 1 : m + 2])
            off = _vertex(-a[0], -a[1], -a[2])
        else:
            off = 0.0
        edge = float(np.clip(zc_cells[m] + off * dz, 0.0, 1.0))
        edges.append(float(edge_or_wall(edge, abs(curv[m]), wall, abs(curv[wall_most]))))
    z1, z2 = edges
    return z1, z2, z2 - z1


def mixing_layer_above(phi: ArrayLike, n_static: int) -> tuple[float, float, float]:
    """:func:`mixing_layer` of the cells above a static base of ``n_static`` cells.

    The base (``shear=mu_i`` below its yield surface) keeps its initial state, and the jump at the
    yield surface is not a mixing layer: the curvature method is applied to the flowing cells,
    with the yield face as their bottom wall; edges are returned in z_hat of the whole layer.
    NaN if fewer than 5 cells flow.
    """
    phi = np.asarray(phi, dtype=float)
    if n_static == 0:
        return mixing_layer(phi)
    n = phi.size
    if n - n_static < 5:
        return (float("nan"),) * 3
    z1, z2, _ = mixing_layer(phi[n_static:])
    base, span = n_static / n, 1.0 - n_static / n
    z1, z2 = base + span * z1, base + span * z2
    return z1, z2, z2 - z1


def hermite(
    t0: float,
    t1: float,
    y0: float,
    y1: float,
    d0: float,
    d1: float,
    dd0: float | None = None,
    dd1: float | None = None,
) -> Callable[[ArrayLike], Array]:
    """Hermite interpolant on [t0, t1] (cubic, or quintic with second derivatives)."""
    dd = None if dd0 is None else np.array([dd0, dd1], dtype=float)
    return lambda t: hermite_eval([t0, t1], [y0, y1], [d0, d1], t, dd)


def hermite_eval(
    t_nodes: ArrayLike, y: ArrayLike, dy: ArrayLike, t: ArrayLike, ddy: ArrayLike | None = None
) -> Array:
    """Piecewise Hermite interpolant through (t_nodes, y, dy[, ddy]), evaluated at ``t``.

    Cubic from values and first derivatives; quintic (6th-order accurate) when the second
    derivatives ``ddy`` are given too. Beyond the last node the value is held at the last y
    (used for records that end at steady state); before the first node, the first y.
    """
    tn, y, dy = (np.asarray(a, dtype=float) for a in (t_nodes, y, dy))
    t = np.asarray(t, dtype=float)
    k = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, tn.size - 2)
    h = tn[k + 1] - tn[k]
    s = np.clip((t - tn[k]) / h, 0.0, 1.0)
    if ddy is None:
        h00 = (1 + 2 * s) * (1 - s) ** 2
        h10 = s * (1 - s) ** 2
        h01 = s**2 * (3 - 2 * s)
        h11 = s**2 * (s - 1)
        out = h00 * y[k] + h10 * h * dy[k] + h01 * y[k + 1] + h11 * h * dy[k + 1]
    else:
        dd = np.asarray(ddy, dtype=float)
        s2, s3 = s * s, s * s * s
        s4, s5 = s3 * s, s3 * s * s
        out = (
            (1 - 10 * s3 + 15 * s4 - 6 * s5) * y[k]
            + (s - 6 * s3 + 8 * s4 - 3 * s5) * h * dy[k]
            + 0.5 * (s2 - 3 * s3 + 3 * s4 - s5) * h * h * dd[k]
            + (10 * s3 - 15 * s4 + 6 * s5) * y[k + 1]
            + (-4 * s3 + 7 * s4 - 3 * s5) * h * dy[k + 1]
            + 0.5 * (s3 - 2 * s4 + s5) * h * h * dd[k + 1]
        )
    out = np.where(t >= tn[-1], y[-1], out)
    return np.where(t <= tn[0], y[0], out)


def _interval_min(f, t0: float, t1: float) -> tuple[float, float]:
    """(t, value) of the minimum of the smooth interpolant f on [t0, t1]."""
    res = minimize_scalar(
        lambda x: float(f(x)),
        bounds=(t0, t1),
        method="bounded",
        options={"xatol": 1e-14 * max(abs(t1), 1e-300) + 1e-300},
    )
    cands = [(t0, float(f(t0))), (t1, float(f(t1))), (float(res.x), float(res.fun))]
    return min(cands, key=lambda c: c[1])


class _DenseS:
    """The Hermite dense output of S from its record at step ends (cubic from S and dS/dt,
    quintic with d2S/dt2 too): exact rates from the variance budget, not differences."""

    def __init__(
        self, t: ArrayLike, S: ArrayLike, dS_dt: ArrayLike, d2S_dt2: ArrayLike | None = None
    ) -> None:
        self.t, self.S, self.dS = (np.asarray(x, dtype=float) for x in (t, S, dS_dt))
        self.dd = None if d2S_dt2 is None else np.asarray(d2S_dt2, dtype=float)

    def piece(self, lo: int) -> Callable[[ArrayLike], Array]:
        """The interpolant on [t[lo], t[lo + 1]]."""
        t, S, dS, dd = self.t, self.S, self.dS, self.dd
        if dd is None:
            return hermite(t[lo], t[lo + 1], S[lo], S[lo + 1], dS[lo], dS[lo + 1])
        return hermite(t[lo], t[lo + 1], S[lo], S[lo + 1], dS[lo], dS[lo + 1], dd[lo], dd[lo + 1])

    def minimum(self) -> tuple[float, float] | None:
        """(t, S) of the minimum of S if it is a transient one (not at either end), else None."""
        t, S = self.t, self.S
        k = int(np.argmin(S))
        if k == S.size - 1 or k == 0:  # no transient minimum (k = 0: S never fell, nothing moved)
            return None
        best = (float(t[k]), float(S[k]))
        for lo in (k - 1, k):
            if 0 <= lo and lo + 1 < S.size:
                cand = _interval_min(self.piece(lo), t[lo], t[lo + 1])
                if cand[1] < best[1]:
                    best = cand
        return best

    def first_crossing(self, level: float, rising: bool, t_from: float) -> float:
        """First time >= ``t_from`` at which S reaches ``level`` (from below if ``rising``).

        The first step end at or beyond the level is found and the crossing refined in the
        interval before it (from ``t_from`` if that falls inside it). NaN if never reached.
        """
        t = self.t
        sign = 1.0 if rising else -1.0
        lo = int(np.clip(np.searchsorted(t, t_from, side="right") - 1, 0, t.size - 1))
        f0 = self.piece(lo) if lo + 1 < t.size else (lambda x: self.S[-1])
        if sign * (float(f0(t_from)) - level) >= 0.0:
            return float(t_from)
        hit = np.flatnonzero(sign * (self.S[lo + 1 :] - level) >= 0.0)
        if hit.size == 0:
            return float("nan")
        k = lo + 1 + int(hit[0])
        a = t_from if k == lo + 1 else t[k - 1]
        f = self.piece(k - 1)
        return float(brentq(lambda x: float(f(x)) - level, a, t[k], xtol=1e-14))


def tau_max_mixing(
    t: ArrayLike,
    S: ArrayLike,
    dS_dt: ArrayLike,
    ic: str,
    S_inf: float | None = None,
    fraction: float = 0.99,
    d2S_dt2: ArrayLike | None = None,
) -> float:
    """Time to maximum mixing tau_m (Section 5), on the record of S and dS/dt at step ends.

    Between records S is the Hermite interpolant of (S, dS/dt) — cubic, or quintic when the
    second derivative ``d2S_dt2`` is recorded too (the compiled engine records it) — a dense
    output built from exact rates (the variance budget), not from differencing.

    - ``ic="unstable"``: the time of the minimum of S (maximum of M). NaN if the minimum is not
      a transient one (it lies at the end of the record: S decreases all the way to steady state;
      or at the start: S never decreases, e.g. a static layer).
    - ``ic="stable"``: the first time M >= ``fraction`` * M_inf, with M_inf = 1 - ``S_inf`` (the
      paper's 99 % criterion). NaN if not reached, if S_inf is not known, or if M_inf = 0.
    - ``ic="user"`` (a user-supplied start): as ``unstable``, the time of a transient minimum
      of S; NaN if S has none.
    - ``ic="mixed"``: NaN (a mixed start is most mixed at t = 0).

    Parameters
    ----------
    t, S, dS_dt : array_like
        Step ends and S, dS/dt there (any time unit; the result is in the same).
    ic : str
        The start: ``"stable"``, ``"unstable"``, ``"mixed"`` or ``"user"``.
    S_inf : float, optional
        Steady S (needed for the stable start).
    fraction : float
        Of M_inf, for the stable start (0.99).
    d2S_dt2 : array_like, optional
        d2S/dt2 at the step ends (quintic dense output).

    Returns
    -------
    float
        tau_m, or NaN where it is not defined.
    """
    dense = _DenseS(t, S, dS_dt, d2S_dt2)
    if ic in ("unstable", "user"):
        best = dense.minimum()
        return float("nan") if best is None else best[0]
    if ic == "stable":
        if S_inf is None or not np.isfinite(S_inf) or S_inf >= 1.0:
            return float("nan")  # unknown, or nothing mixes (M_inf = 0)
        target = 1.0 - fraction * (1.0 - S_inf)  # M >= f M_inf  <=>  S <= target
        return dense.first_crossing(target, rising=False, t_from=float(dense.t[0]))
    return float("nan")


def tau_segregation(
    t: ArrayLike,
    S: ArrayLike,
    dS_dt: ArrayLike,
    ic: str,
    S_inf: float | None,
    fraction: float = 0.99,
    d2S_dt2: ArrayLike | None = None,
) -> float:
    """Segregation time tau_seg: how long S takes to settle on S_inf (Sections 1 and 5).

    The paper's second timescale, of restratification toward the stable state; Section 5 argues
    tau_seg ~ Pe^-1 (in h^2/D units) over a unit height, from eq. (nl_phi_nu-2). Definition
    (on the same Hermite dense output of S as :func:`tau_max_mixing`): the approach starts at
    t0 with S0 = S(t0), and

        tau_seg = t99 - t0,  t99 = first t >= t0 with S(t) - S0 >= ``fraction`` (S_inf - S0)

    (the inequality taken in the direction from S0 to S_inf), with ``fraction`` = 0.99:

    - ``ic="unstable"`` (and ``"user"``): t0 = tau_m, the time of the transient minimum of S
      (maximum mixing), S0 = S_min: the time from maximum mixing until S has recovered 99 % of
      S_inf - S_min. NaN if S has no transient minimum.
    - ``ic="stable"`` and ``"mixed"``: t0 = 0, S0 = S(0): the time for S to complete 99 % of its
      approach to S_inf (falling from 1 for the stable start, rising from 0 for the mixed one).
      For the stable start (S0 = 1) this is the paper's own rule for the stable start's tau_m
      (M >= 0.99 M_inf), so tau_seg = tau_m there.

    NaN where it is not defined: S_inf unknown or not finite (the run is not steady),
    S_inf = S0 (nothing to approach), or the level never reached.

    Parameters
    ----------
    t, S, dS_dt, ic, d2S_dt2
        As for :func:`tau_max_mixing`.
    S_inf : float or None
        Steady S of the run (NaN or None: the result is NaN).
    fraction : float
        Of the way from S0 to S_inf (0.99).

    Returns
    -------
    float
        tau_seg in the unit of ``t``, or NaN where it is not defined.
    """
    if S_inf is None or not np.isfinite(S_inf):
        return float("nan")
    dense = _DenseS(t, S, dS_dt, d2S_dt2)
    if ic in ("unstable", "user"):
        best = dense.minimum()
        if best is None:
            return float("nan")
        t0, s0 = best
    elif ic in ("stable", "mixed"):
        t0, s0 = float(dense.t[0]), float(dense.S[0])
    else:
        return float("nan")
    if S_inf == s0:
        return float("nan")
    level = s0 + fraction * (S_inf - s0)
    return dense.first_crossing(level, rising=S_inf > s0, t_from=t0) - t0


def power_law_fit(
    x: ArrayLike,
    y: ArrayLike,
    x_min: float = 0.0,
    x_max: float = np.inf,
    min_points: int = 3,
) -> tuple[float, float, int] | None:
    """Least-squares fit of log y = a log x + b over the finite y > 0 with x_min < x < x_max.

    Used for the effective exponents of tau_m(Pe) and tau_seg(Pe) across a study (Section 5,
    eq. tau_m_scaling). Returns ``(a, b, n)`` (n points used), or None with fewer than
    ``min_points``.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(x) & np.isfinite(y) & (x > x_min) & (x < x_max) & (y > 0)
    n = int(ok.sum())
    if n < max(min_points, 2):
        return None
    a, b = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return float(a), float(b), n


#: A run that stops as steady with S this far from the exact steady S_inf, having covered less
#: than half the way to it from S(0), has not reached it (:func:`stalled`).
STEADY_S_TOL = 1e-2


def stalled(s_start: ArrayLike, s_end: ArrayLike, s_exact: ArrayLike) -> NDArray[np.bool_]:
    """Whether a run that passed the steady-state rate test has in fact not moved.

    The rate test compares the largest rate with the reference transport time; where the shear
    nearly vanishes (a narrow band under the top wall: e^-45 of its mean at mid-layer for a band
    of h/90) the interface evolves far more slowly, and after one step nothing seems to move. A
    stop is stalled when S is more than ``STEADY_S_TOL`` from the exact steady S_inf and has
    covered less than half the way to it from S(0): a grid too coarse for the layer leaves S off
    by its discretisation error (1e-2 under a lithostatic top at high Pe) but has covered the way.
    False where there is no exact steady state (NaN).
    """
    s0, s1, ex = (np.asarray(x, dtype=float) for x in (s_start, s_end, s_exact))
    with np.errstate(invalid="ignore", divide="ignore"):
        covered = np.abs(s0 - s1) / np.maximum(np.abs(s0 - ex), 1e-300)
        return np.isfinite(ex) & (np.abs(s1 - ex) > STEADY_S_TOL) & (covered < 0.5)
