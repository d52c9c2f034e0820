r"""Exact steady states of every closure and pressure model, without time stepping, for one case or
many at once (first axis = cases).

Every closure has Pe(phi, z) = kappa(phi) pi(z)^m (see :mod:`granmix.closures`), so the zero-flux
condition gives d phi/dz = -pi^m kappa(phi) phi (1 - phi), which separates: with u = logit(phi),

.. math::  G(u) = z_0 - \Pi(\hat z), \qquad G = \int \frac{du}{\kappa(\phi(u))},
           \qquad \Pi(\hat z) = \int_0^{\hat z} \pi^m\, dz'.

G comes from the closure (:meth:`~granmix.closures.Closure.peclet_form`), Pi from the pressure
profile (:class:`~granmix.profiles.DepthFactor`). dG/du = 1/kappa is bounded away from 0 and
infinity, so Newton on u (:func:`invert_G`) inverts G from any start, with no loss of precision
where phi is within 1e-300 of 0 or 1; z0 is fixed by the mass condition int phi dz = K.

Closed form (:class:`ExactSteadyState`): for kappa = a + b (1 - phi) at uniform pressure
(eq. (Peclet): a = P0 (R_d - 1), b = P0 E (R_d - 1)^2) the mass condition is closed form, int phi
dz = H(phi_0) - H(phi_1) with H = (1/a) ln[(c - b phi)/(1 - phi)], c = a + b, and so is
int phi (1 - phi) dz, which gives S_inf; with b = 0 the profile is the logistic of eq. (phisan) and
S_inf is eq. (SPe). The curvature edges of Section 4 are where d^3 phi/dz^3 = -(g'^2 + g g'') g
vanishes (g = kappa phi (1 - phi)), i.e. the roots in phi of the quartic (g^2)'' = 0, mapped to
z_hat through G; with b = 0 they are eq. (z1z2_mix) and delta_m is eq. (delta_m).

Depth-dependent pressure and other closures (:class:`SeparableSteadyState`): the mass condition and
S_inf are integrals of the exact profile, done by Gauss-Legendre quadrature on panels finer than
the interface; the curvature edges are the zeros of the third derivative
phi_zzz = -pi'' g + 3 pi pi' g g' - pi^3 g (g'^2 + g g'') (pi = 1 for m = 0), found on a fine
grid and refined by bisection. Overburden: Pi = ln[(1 + beta)/(1 + beta (1 - z))]/beta;
lithostatic: Pi = -ln(1 - z)/beta, infinite at the top, where phi_s = 0 exactly.

Both edges follow the wall rule of :func:`granmix.diagnostics.edge_or_wall`, as the discrete
curvature method does.

Small Pe (nearly uniform states, Pe(phi) up to 4 across the layer): the offset form loses every
digit as Pe -> 0 (z0 ~ G(logit K) grows like ln(Pe)/Pe while z_hat is of order 1), and S_inf,
which tends to Pe^2/48 (eq. (SPe) expanded: 1 - (4/Pe) tanh(Pe/4) = Pe^2/48 - Pe^4/1920 + ...),
would be a difference of two terms of order 1. Such states are solved about phi = K instead:
for Delta = u - logit K, c [G(u) - G(logit K)] = c (z_k - z_hat) (z_k: where phi = K) is written
as logs of one sign (closed form) or integrated by Gauss-Legendre in the logit (other closures),
and the mass and variance come from the deviations phi - K themselves, so that every result is
exact to a few units of round-off relative however small Pe is, and Pe -> 0 tends to the uniform
state phi_s = K, S_inf = 0, delta_m = 1 (the edges of eq. (z1z2_mix) leave the layer below Pe_c).
The closed form's S_inf comes from its variance wherever S_inf < 1/2.

Some states cannot be computed, and say so (reason ``"none: ..."``, NaN results): Pe(phi) not a
finite positive number (inputs whose products over- or underflow), above 1e150, varying over phi
by more than a factor 1e6 (G loses its digits), or, by quadrature, above 1e5 (the panels would
be coarser than the interface).

The shear profile cancels from Pe, so it changes nothing here, except where it vanishes: below a
static base (:attr:`~granmix.profiles.ShearProfile.z_static`, e.g. ``shear=mu_i`` with
depth-increasing pressure) the grains do not move, so they keep their initial values and the
steady state above it holds the initial mass found there. Where the shear rate vanishes inside
the layer (a still band of a user profile) each flowing part keeps its own mass and there is no
single steady state: :class:`SteadyStates` reports NaN there and says why (:attr:`reason`).

:class:`SteadyStates` is the solver, vectorised over cases: the closed-form cases are solved
together; the others in groups of one closure form, on ragged quadrature and edge grids.
:class:`ExactSteadyState` and :class:`SeparableSteadyState` are views of one case (a batch of one).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from ..closures import Closure, LinearPeclet, PecletForm
from ..diagnostics import edge_or_wall
from ..profiles import DepthFactor

__all__ = [
    "ExactSteadyState",
    "SeparableSteadyState",
    "UniformSteadyState",
    "SteadyStates",
    "exact_steady_state",
    "invert_G",
    "steady_segregation",
]

Array = NDArray[np.float64]
#: integer positions of cases (rows of the stacked parameters)
Index = NDArray[np.intp]
#: more cases than this share the closed form's RK2 predictor along z (one Python step per
#: height, which pays only when it serves many cases)
_PREDICTOR_CASES = 32


# ---------------------------------------------------------------------- shared pieces
def invert_G(
    G_kappa: Callable[[Array], tuple[Array, Array]],
    w: ArrayLike,
    u: ArrayLike,
    tol: float = 1e-12,
    damped: bool = False,
    max_iter: int = 100,
) -> Array:
    r"""u = logit(phi) with G(u) = w: the steady profile G(u) = z0 - Pi(z) solved for phi.

    Newton's method, u <- u - (G(u) - w) kappa(phi(u)), since dG/du = 1/kappa. For the b = 0
    closure this inverts eq. (phisan), u = Pe (K - z). G is convex (or concave) in u when kappa
    is monotone in phi, and then plain Newton converges from any start; ``damped`` halves a
    step until |G - w| does not grow (for closures of unknown shape). Where w = -inf (p = 0 at
    the top, or a flowing part of large grains only) u = -inf, i.e. phi = 0 (+inf: phi = 1).

    Parameters
    ----------
    G_kappa
        u -> (G(u), kappa(phi(u))), vectorised (:meth:`~granmix.closures.PecletForm.G_kappa`).
    w
        The targets z0 - Pi(z), any shape (e.g. cases x heights).
    u
        The start (same shape as ``w``), e.g. :func:`_asymptote_start` or a warm start.
    tol
        Stop when every step is below ``tol`` (1 + |u|); Newton is quadratic, so the last
        iterate is then exact to round-off.
    """
    w = np.asarray(w, dtype=float)
    x: Array = np.asarray(u, dtype=float)  # the iterate u
    if x.shape != w.shape:
        x = np.broadcast_to(x, w.shape)
    fin = np.isfinite(w)
    whole = bool(np.all(fin))
    if not whole:
        target, w, x = w, np.where(fin, w, 0.0), np.where(fin & np.isfinite(x), x, 0.0)
    g, kap = G_kappa(x)
    res = g - w
    for _ in range(max_iter):
        step = res * kap
        if np.all(np.abs(step) <= tol * (1.0 + np.abs(x))):
            x = x - step
            break
        trial = x - step
        g, kap = G_kappa(trial)
        new = g - w
        if damped:
            worse = np.abs(new) > np.abs(res)
            for _ in range(40):
                if not np.any(worse):
                    break
                step = np.where(worse, 0.5 * step, step)
                trial = np.where(worse, x - step, trial)
                g2, k2 = G_kappa(trial)
                new, kap = np.where(worse, g2 - w, new), np.where(worse, k2, kap)
                worse = np.abs(new) > np.abs(res)
        x, res = trial, new
    return x if whole else np.where(fin, x, target)


def _asymptote_start(form: PecletForm, w: Array) -> Array:
    """A start for :func:`invert_G`: G ~ G(0) + u/kappa(1) (u -> inf), G(0) + u/kappa(0)."""
    g0 = form.G(np.zeros(np.shape(form.kappa(0.5))))
    return np.where(w > g0, form.kappa(1.0) * (w - g0), form.kappa(0.0) * (w - g0))


def steady_segregation(mean: ArrayLike, mixed: ArrayLike, small_fraction: ArrayLike) -> Array:
    r"""S_inf = Var(phi)/(K (1 - K)) of a steady profile (Section 3), from its mean and its
    int phi (1 - phi) dz (``mixed``): Var = mean (1 - mean) - mixed.

    For the logistic eq. (phisan) at K = 1/2, mixed = tanh(Pe/4)/Pe, and this is eq. (SPe).
    """
    mean, mixed, k = (np.asarray(x, dtype=float) for x in (mean, mixed, small_fraction))
    # a variance over its segregated maximum lies in [0, 1]; the difference of two nearly equal
    # terms can leave it a rounding error outside (-4e-8 at K = 1e-9), which is clipped
    return np.clip((mean * (1.0 - mean) - mixed) / (k * (1.0 - k)), 0.0, 1.0)


def _gauss_panels(lo: float, hi: float, n_panels: int, n_gauss: int = 8) -> tuple[Array, Array]:
    """Nodes and weights of composite Gauss-Legendre on [lo, hi]."""
    x, w = np.polynomial.legendre.leggauss(n_gauss)
    edges = np.linspace(lo, hi, n_panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * w).ravel()


def _length_below(nz: int, z_lo: float) -> Array:
    """Length of each of nz equal cells of [0, 1] that lies below z_lo."""
    lo = np.arange(nz) / nz
    return np.clip(np.minimum(lo + 1.0 / nz, z_lo) - lo, 0.0, None)


def _cell_nodes(nz: int, lo: ArrayLike, n_gauss: int) -> tuple[Array, Array, Array]:
    """Gauss-Legendre nodes in each of nz equal cells, clipped below at ``lo`` (one per case):
    (nodes (cases, nz * n_gauss), half widths (cases, nz), weights (n_gauss,))."""
    x, w = np.polynomial.legendre.leggauss(n_gauss)
    lo = np.asarray(lo, dtype=float)[:, None]
    a = np.maximum(np.arange(nz) / nz, lo)
    b = np.maximum((np.arange(nz) + 1) / nz, lo)
    nodes = 0.5 * (a + b)[..., None] + 0.5 * (b - a)[..., None] * x
    return nodes.reshape(lo.shape[0], -1), 0.5 * (b - a), w


# ---------------------------------------------------------------------- near phi = K
#: the largest Pe(phi) for which a steady state is solved about phi = K ("nearly uniform"): the
#: logit then moves by at most this much across the layer. Its offset form G(u) = z0 - z_hat
#: would lose every digit as Pe -> 0 (z0 ~ ln(Pe)/Pe while z_hat is O(1)), and S_inf ~ Pe^2/48
#: written as mean (1 - mean) - int phi (1 - phi) dz would be a difference of two O(1) terms.
_MILD_PE = 4.0
#: in the series of the log1p remainders below, |t| = |y/(2 + y)| up to which the series is
#: summed (_LOG1P_TERMS terms reach 1e-20); beyond it the direct form is well conditioned
_LOG1P_SERIES_T, _LOG1P_TERMS = 0.7, 64


def _deviation(delta: Array, k: Array) -> tuple[Array, Array, Array, Array, Array]:
    """phi = expit(logit K + delta) about K, without cancellation or overflow for any delta.

    Returns (phi - K, ln(phi/K), ln((1 - phi)/(1 - K)), phi, 1 - phi). With e = exp(-|delta|),
    delta >= 0 gives phi/K = 1/s, s = K + (1 - K) e, so phi - K = K (1 - K)(1 - e)/s; delta < 0
    is the same with the species swapped (K -> 1 - K, phi -> 1 - phi). Each log is a log1p of a
    small positive or negative argument, or the log of a ratio far from 1, never a difference of
    logs that nearly cancel; K and 1 - K are never recomputed from each other's complement.
    """
    delta, k = np.broadcast_arrays(np.asarray(delta, dtype=float), np.asarray(k, dtype=float))
    ad = np.abs(delta)
    pos = delta >= 0
    kp, kq = np.where(pos, k, 1.0 - k), np.where(pos, 1.0 - k, k)  # toward, away from
    e, em = np.exp(-ad), -np.expm1(-ad)
    s = kp + kq * e
    dev = kp * kq * em / s
    x = -kq * em  # ln(phi/K) = -log1p(x) (delta >= 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        near = np.where(x >= -0.5, -np.log1p(x), -np.log(s))
        far = np.where(ad < 700.0, -np.log1p(kp * np.expm1(np.minimum(ad, 700.0))), -ad - np.log(s))
    d = np.where(pos, dev, -dev)
    log_k, log_1 = np.where(pos, near, far), np.where(pos, far, near)
    return d, log_k, log_1, k * np.exp(log_k), (1.0 - k) * np.exp(log_1)


def _log1p_ratios(y: Array, log1p_y: Array) -> tuple[Array, Array]:
    r"""(N1, N2) = ((log1p y - y)/y^2, (log1p y - y + y^2/2)/y^3), accurate for every y > -1.

    With t = y/(2 + y), log1p(y) = 2 atanh(t) = 2 (t + t^3/3 + ...), so both remainders are
    sums of terms of one sign (N1 -> -1/2, N2 -> 1/3 as y -> 0), summed as a series in t^2 for
    |t| <= 0.7; beyond, the direct forms (``log1p_y`` given: a log of a ratio far from 1, exact
    even where the ratio's numerator underflowed) are well conditioned.
    """
    y = np.asarray(y, dtype=float)
    t = y / (2.0 + y)
    s = t * t
    total = np.zeros_like(s)  # sum_k s^k/(2k + 3)
    for j in range(_LOG1P_TERMS - 1, -1, -1):
        total = total * s + 1.0 / (2 * j + 3)
    q = 1.0 / (2.0 + y)
    n1_series = (-1.0 + 2.0 * y * total * q * q) * q
    n2_series = 0.5 * q + 2.0 * total * q**3
    direct = np.abs(t) > _LOG1P_SERIES_T
    with np.errstate(divide="ignore", invalid="ignore"):
        yd = np.where(direct, y, 1.0)
        n1_direct = (np.asarray(log1p_y, dtype=float) / yd - 1.0) / yd
        n2_direct = (n1_direct + 0.5) / yd
    return np.where(direct, n1_direct, n1_series), np.where(direct, n2_direct, n2_series)


# ---------------------------------------------------------------------- closed form (a + b(1-phi))
class _ClosedForm:
    r"""Steady states with kappa = a + b (1 - phi) at uniform pressure, many cases (first axis).

    Each case is fixed by ``z_k``, the height where phi = K (in (0, 1) for every Pe), solved from
    the mass condition, in one of two ways:

    * Pe(0) = c = a + b > ``_MILD_PE``: the offset form z_hat = o - G(u), o = z_k + G(logit K),
      with the closed-form mass H(u(0)) - H(u(1)) = K (:meth:`LinearPeclet.mass_antiderivative`);
    * c <= ``_MILD_PE`` (nearly uniform): about phi = K, with Delta = u - logit K,

      .. math::  \hat G(\Delta) = c\,[G(u) - G(\mathrm{logit}\,K)] = c\,(z_k - \hat z),
                 \qquad \hat G = \ln\frac{\phi}{K} + \ln\frac{c - bK}{c - b\phi}
                 + \frac{c}{a}\ln\frac{c + a e^{u}}{c + a e^{u_K}},

      three logs of one sign (that of Delta), each a log1p of a small argument, so that the
      profile's deviation from K is exact to round-off however small Pe is.

    The mass and variance integrals, int (phi - K) dz and int (phi - K)^2 dz, are closed forms
    in the wall deviations d = phi - K (:meth:`_moments`); S_inf comes from the variance where
    S_inf < 1/2 (mean (1 - mean) - int phi (1 - phi) dz would cancel there) and from
    :func:`steady_segregation` where it is larger.
    """

    def __init__(self, form: LinearPeclet, small_fraction: Array, z_k: Array | None = None) -> None:
        self.form = form
        self.k = np.asarray(small_fraction, dtype=float)
        self.n = self.k.size
        self.a = np.broadcast_to(np.asarray(form.a, dtype=float), self.k.shape)
        self.b = np.broadcast_to(np.asarray(form.b, dtype=float), self.k.shape)
        self.c = self.a + self.b
        self.u_k = np.log(self.k) - np.log1p(-self.k)
        self.mild = self.c <= _MILD_PE
        self._near, self._far = np.flatnonzero(self.mild), np.flatnonzero(~self.mild)
        self._walls: Array | None = None  # phi at z_hat = 0, 1 (cases, 2)
        self._wall_delta: Array | None = None  # u - logit K there
        self.z_k = self._solve_mass() if z_k is None else np.asarray(z_k, dtype=float)
        #: offsets of the offset-form cases, z_hat = o - G(u) (NaN for the nearly uniform ones)
        self._offset = np.full(self.n, np.nan)
        far = self._far
        if far.size:
            self._offset[far] = self.z_k[far] + self.form.take(far).G(self.u_k[far])

    # ------------------------------------------------------------------ the two forms
    def _G(self, u: Array, rows: Index) -> Array:
        """G(u) of the cases ``rows`` (u: (rows,) or (rows, m))."""
        return self.form.take(rows if u.ndim == 1 else rows[:, None]).G(u)

    def _far_logit(self, w: Array, rows: Index, guess: Array | None = None) -> Array:
        """u with G(u) = w (rows, m) for offset-form cases (:func:`invert_G`)."""
        form = self.form.take(rows[:, None])
        return invert_G(form.G_kappa, w, _asymptote_start(form, w) if guess is None else guess)

    def _centred_G(self, delta: Array, rows: Index) -> tuple[Array, Array]:
        """(G_hat(Delta), dG_hat/dDelta = c/kappa) of the nearly uniform cases ``rows``."""
        a, b, c, k = (x[rows][:, None] for x in (self.a, self.b, self.c, self.k))
        d, log_k, _, phi, one_minus = _deviation(delta, k)
        kap = a + b * one_minus
        with np.errstate(over="ignore", invalid="ignore"):
            # ln[(c - bK)/(c - b phi)] and ln[(c + a e^u)/(c + a e^uK)], each as a log1p of a
            # positive argument (so never of a ratio near 0, where a << b)
            log_b = np.where(d >= 0, np.log1p(b * d / kap), -np.log1p(-b * d / (a + b * (1 - k))))
            rho_k = a * k / (c * (1.0 - k) + a * k)
            rho_phi = a * phi / (c * one_minus + a * phi)
            up = np.log1p(rho_k * np.expm1(np.minimum(delta, 700.0)))
            down = -np.log1p(rho_phi * np.expm1(np.minimum(-delta, 700.0)))
        log_a = np.where(delta >= 0, up, down)
        return log_k + log_b + (c / a) * log_a, c / kap

    def _near_delta(self, target: Array, rows: Index, guess: Array) -> Array:
        """Delta with G_hat(Delta) = target (rows, m): Newton (G_hat is convex and increasing
        with G_hat' in [1, c/a], so it converges from any start), to a relative step of 2e-15
        (quadratic convergence: the step after it is at round-off)."""
        x = np.asarray(guess, dtype=float)
        for _ in range(60):
            g, slope = self._centred_G(x, rows)
            step = (g - target) / slope
            x = x - step
            if np.all(np.abs(step) <= 2e-15 * np.abs(x)):
                break
        return x

    def _near_start(self, z: Array, rows: Index, z_k: Array) -> tuple[Array, Array]:
        """(target c (z_k - z), its linear inverse kappa(K)(z_k - z)) at heights z (rows, m)."""
        w = z_k[:, None] - z
        kap_k = (self.a + self.b * (1.0 - self.k))[rows][:, None]
        return self.c[rows][:, None] * w, kap_k * w

    # ------------------------------------------------------------------ the mass condition
    def _solve_mass(self) -> Array:
        z_k = np.full(self.n, 0.5)
        self._wall_delta = np.zeros((self.n, 2))
        if self._far.size:
            z_k[self._far] = self._solve_offset(self._far)
        if self._near.size:
            z_k[self._near] = self._solve_centred(self._near)
        self._walls = self._phi(self._wall_delta)
        return z_k

    def _solve_offset(self, rows: Index) -> Array:
        r"""z_k of offset-form cases, by safeguarded Newton on the offset o = z_k + G(logit K) in
        (G(logit K), G(logit K) + 1), all at once (d mass/d o = phi(0) - phi(1)); each Newton in
        u warm-starts from the last o (G' >= 1/c, so u moves by at most c |do|).

        The mass condition is int phi dz = (1/a) [ln((c - b phi)/(1 - phi))]_{phi1}^{phi0} = K
        for K <= 1/2 and int (1 - phi) dz = (1/c) [ln(phi/(c - b phi))]_{phi1}^{phi0} = 1 - K
        above, each log a ratio of the two walls' values (:meth:`_wall_log_ratios`): both keep
        their relative precision for K or 1 - K down to 1e-300, where a difference of
        :meth:`~granmix.closures.LinearPeclet.mass_antiderivative` values of order 1 would not.
        """
        a, c, k = self.a[rows], self.c[rows], self.k[rows]
        g_k = self._G(self.u_k[rows], rows)
        lo, hi = g_k.copy(), g_k + 1.0
        o = g_k + 0.5
        walls = np.array([0.0, 1.0])
        low = k <= 0.5
        scale = np.minimum(k, 1.0 - k)
        best, stalled = np.full(rows.size, np.inf), np.zeros(rows.size, dtype=int)
        held = np.zeros(rows.size, dtype=bool)
        u = None
        for _ in range(200):
            u = self._far_logit(o[:, None] - walls, rows, u)
            log_phi, log_rest, log_b, gap = self._wall_log_ratios(u, rows)
            err = np.where(low, (log_b - log_rest) / a - k, (1.0 - k) - (log_phi - log_b) / c)
            # held: the mass to round-off relative to K (or 1 - K), or at the noise of its
            # evaluation (a few ulps, more where b >> a): three steps without halving |err|
            size = np.abs(err)
            stalled = np.where((size > 0.5 * best) & (size <= 1e-12 * scale), stalled + 1, 0)
            best = np.minimum(best, size)
            held |= (size <= 1e-15 * scale) | (stalled >= 3) | (size == 0)
            lo, hi = np.where(err < 0, o, lo), np.where(err > 0, o, hi)
            new = o - err / np.maximum(gap, 1e-300)
            new = np.where((new < lo) | (new > hi), 0.5 * (lo + hi), new)
            new = np.where(held, o, new)
            o = new
            if np.all(held):
                break
        z_k = o - g_k
        # the walls of the state held by z_k (its offset is recomputed from it)
        o = z_k + g_k
        assert self._wall_delta is not None
        u = self._far_logit(o[:, None] - walls, rows, u)
        self._wall_delta[rows] = u - self.u_k[rows][:, None]
        return z_k

    def _wall_log_ratios(self, u: Array, rows: Index) -> tuple[Array, Array, Array, Array]:
        """(ln(phi0/phi1), ln((1-phi0)/(1-phi1)), ln((c-b phi0)/(c-b phi1)), phi0 - phi1) from
        u at the walls (rows, 2) (:meth:`_log_ratios`)."""
        return self._log_ratios(u[:, 0], u[:, 1], self.a[rows], self.b[rows])

    @staticmethod
    def _log_ratios(u0: Array, u1: Array, a: Array, b: Array) -> tuple[Array, Array, Array, Array]:
        """(ln(phi0/phi1), ln((1-phi0)/(1-phi1)), ln((c-b phi0)/(c-b phi1)), phi0 - phi1) of
        the profile's values phi0 = expit(u0) > phi1 = expit(u1) at two heights: differences of
        ln phi = -log1p(e^-u) (exact to relative round-off for phi near 1 and near 0), the gap
        from whichever of phi and 1 - phi is the smaller."""
        log_phi0, log_phi1 = -np.logaddexp(0.0, -u0), -np.logaddexp(0.0, -u1)
        log_rest0, log_rest1 = -np.logaddexp(0.0, u0), -np.logaddexp(0.0, u1)
        phi0, phi1, rest0, rest1 = expit(u0), expit(u1), expit(-u0), expit(-u1)
        gap = np.where(phi1 >= 0.5, rest1 - rest0, phi0 - phi1)
        x = -b * gap / (a + b * rest1)  # (c - b phi0)/(c - b phi1) = 1 + x
        ratio = (a + b * rest0) / (a + b * rest1)
        with np.errstate(divide="ignore", invalid="ignore"):
            log_b = np.where(x >= -0.5, np.log1p(x), np.log(ratio))
        return log_phi0 - log_phi1, log_rest0 - log_rest1, log_b, gap

    def _solve_centred(self, rows: Index) -> Array:
        """z_k of nearly uniform cases: int (phi - K) dz = 0 (:meth:`_moments`, increasing in
        z_k, with slope phi(0) - phi(1)) by Newton safeguarded by bisection on (0, 1)."""
        k = self.k[rows][:, None]
        walls = np.array([0.0, 1.0])
        z = np.full(rows.size, 0.5)
        lo, hi = np.zeros(rows.size), np.ones(rows.size)
        delta = None
        at_walls = np.broadcast_to(walls, (rows.size, 2))
        for _ in range(100):
            target, start = self._near_start(at_walls, rows, z)
            delta = self._near_delta(target, rows, start if delta is None else delta)
            mass, _ = self._moments(delta, rows)
            d = _deviation(delta, k)[0]
            slope = d[:, 0] - d[:, 1]
            lo, hi = np.where(mass < 0, z, lo), np.where(mass > 0, z, hi)
            with np.errstate(divide="ignore", invalid="ignore"):
                new = np.where(slope > 0, z - mass / slope, z)  # slope 0: flat to round-off
            new = np.where((new < lo) | (new > hi), 0.5 * (lo + hi), new)
            new = np.where((mass == 0) | (slope == 0), z, new)
            done = np.all(np.abs(new - z) <= 1e-15 * z)
            z = new
            if done:
                break
        target, start = self._near_start(at_walls, rows, z)
        assert self._wall_delta is not None and delta is not None
        self._wall_delta[rows] = self._near_delta(target, rows, delta)
        return z

    def _moments(self, delta: Array, rows: Index) -> tuple[Array, Array]:
        r"""(int (phi - K) dz, int (phi - K)^2 dz/(K (1 - K))) of cases ``rows`` from Delta at
        the walls (rows, 2), in closed form.

        With dz = -d phi/g, g = kappa phi (1 - phi), and the partial fractions
        1/g = sum_p r_p/(phi - p) over the poles p = 0, 1, c/b (r = 1/c, -1/a, b/(ac)), each
        integral is sum_p r_p int_{d(1)}^{d(0)} s^n/(s + q_p) ds, q_p = K - p, and

        .. math::  \int_0^d \frac{s\,ds}{s + q} = -\frac{d^2}{q} N_1(d/q), \qquad
                   \int_0^d \frac{s^2\,ds}{s + q} = \frac{d^3}{q} N_2(d/q)

        (:func:`_log1p_ratios`): at small Pe every term is of the order of the result (the
        leading terms of the logs cancel analytically, not numerically). The poles 1 and c/b
        meet as a/b -> 0, and their terms then cancel to about b/a of their size. The second
        moment comes divided by K (1 - K) (it is S_inf where the mean is K), the factors
        ordered so that nothing underflows where S_inf is a normal number (K = 1e-300).
        """
        a, b, c, k = (x[rows][:, None] for x in (self.a, self.b, self.c, self.k))
        d, log_k, log_1, _, one_minus = _deviation(delta, k)
        kap_k = a + b * (1.0 - k)
        xb = b / kap_k
        log_b = np.where(d >= 0, -np.log1p(b * d / (a + b * one_minus)), np.log1p(-xb * d))
        dc = d / c
        spread = (d / k) * dc / (1.0 - k)
        mass, var = np.zeros(rows.size), np.zeros(rows.size)
        # (c r_p/q_p, d/q_p, ln(1 + d/q_p)) for p = 0, 1, c/b
        for weight, y, log1p_y in (
            (1.0 / k, d / k, log_k),
            (c / (a * (1.0 - k)), -d / (1.0 - k), log_1),
            (-(b / a) * xb, -xb * d, log_b),
        ):
            n1, n2 = _log1p_ratios(y, log1p_y)
            wd = weight * d
            m = wd * dc * n1
            v = wd * spread * n2
            mass += m[:, 1] - m[:, 0]
            var += v[:, 0] - v[:, 1]
        return mass, var

    # ------------------------------------------------------------------ the profile
    def _delta(self, z: ArrayLike) -> Array:
        """u(z) - logit K for every case (cases, m): the nearly uniform cases solved for it
        directly (never through u, whose rounding would swamp it as Pe -> 0); an increasing grid
        of heights common to many offset-form cases starts Newton from an RK2 march of
        du/dz = -kappa along it."""
        z = np.asarray(z, dtype=float)
        zz = np.broadcast_to(z, (self.n, z.shape[-1])) if z.ndim == 1 else z
        delta = np.empty(zz.shape)
        near, far = self._near, self._far
        if near.size:
            target, start = self._near_start(zz[near], near, self.z_k[near])
            delta[near] = self._near_delta(target, near, start)
        if far.size:
            delta[far] = self._far_profile_logit(z, far) - self.u_k[far][:, None]
        return delta

    def logit(self, z: ArrayLike) -> Array:
        """u(z) for every case (cases, m)."""
        return self.u_k[:, None] + self._delta(z)

    def _far_profile_logit(self, z: Array, rows: Index) -> Array:
        zz = z[rows] if z.ndim > 1 else z
        w = self._offset[rows][:, None] - (zz[None, :] if zz.ndim == 1 else zz)
        if zz.ndim != 1 or zz.size < 3 or rows.size < _PREDICTOR_CASES or np.any(np.diff(zz) <= 0):
            return self._far_logit(w, rows)
        a, b = self.a[rows], self.b[rows]
        c = a + b
        u = np.empty((rows.size, zz.size))
        u[:, 0] = self._far_logit(w[:, :1], rows)[:, 0]
        for i in range(1, zz.size):
            dz = zz[i] - zz[i - 1]
            k1 = -(c - b * expit(u[:, i - 1]))
            k2 = -(c - b * expit(u[:, i - 1] + dz * k1))
            u[:, i] = u[:, i - 1] + 0.5 * dz * (k1 + k2)
        return self._far_logit(w, rows, guess=u)

    def _phi(self, delta: Array) -> Array:
        """phi from u - logit K (cases, m): K + (phi - K) for the nearly uniform cases, so that
        Pe -> 0 gives phi_s = K exactly."""
        phi = np.empty(delta.shape)
        near, far = self._near, self._far
        if far.size:
            phi[far] = expit(self.u_k[far][:, None] + delta[far])
        if near.size:
            k = self.k[near][:, None]
            phi[near] = k + _deviation(delta[near], k)[0]
        return phi

    def profile(self, z: ArrayLike) -> Array:
        """phi_s(z) (cases, m)."""
        return self._phi(self._delta(z))

    def wall_values(self) -> tuple[Array, Array]:
        """(phi(0), phi(1)) of every case."""
        if self._walls is None:
            self._walls = self._phi(self._wall_deltas())
        return self._walls[:, 0], self._walls[:, 1]

    def _wall_deltas(self) -> Array:
        """u - logit K at the walls (cases, 2)."""
        if self._wall_delta is None:
            self._wall_delta = self._delta(np.array([0.0, 1.0]))
        return self._wall_delta

    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid (cases, nz): the offset-form cases in closed form,
        nz times int phi dz = (1/a) [ln((c - b phi)/(1 - phi))] between the cell's faces where
        phi <= 1/2 there, 1 - nz (1/c) [ln(phi/(c - b phi))] above (both from log ratios of
        the faces' values, so that a cell of any width and a profile of any steepness keep
        the mass to round-off); the nearly uniform ones (smooth) by ``n_gauss``-point
        Gauss-Legendre in each cell."""
        out = np.empty((self.n, nz))
        near, far = self._near, self._far
        if near.size:
            nodes, half, w = _cell_nodes(nz, np.zeros(near.size), n_gauss)
            delta = np.empty((self.n, nodes.shape[1]))
            target, start = self._near_start(
                np.broadcast_to(nodes[0], (near.size, nodes.shape[1])), near, self.z_k[near]
            )
            delta[near] = self._near_delta(target, near, start)
            prof = self._phi(delta)[near].reshape(near.size, nz, n_gauss)
            out[near] = half * (prof @ w) * nz
        if far.size:
            u = self._far_profile_logit(np.linspace(0.0, 1.0, nz + 1), far)
            a, b = self.a[far][:, None], self.b[far][:, None]
            log_phi, log_rest, log_b, _ = self._log_ratios(u[:, :-1], u[:, 1:], a, b)
            low = expit(u[:, :-1]) <= 0.5
            mass = (log_b - log_rest) / a
            rest = (log_phi - log_b) / (a + b)
            out[far] = np.where(low, nz * mass, 1.0 - nz * rest)
        return out

    @cached_property
    def S_inf(self) -> Array:
        phi0, phi1 = self.wall_values()
        direct = steady_segregation(self.k, self.form.mixed_integral(phi0, phi1), self.k)
        use = np.flatnonzero(self.mild | (direct < 0.5))
        if use.size == 0:
            return direct
        _, spread = self._moments(self._wall_deltas()[use], use)
        out = direct.copy()
        out[use] = np.clip(spread, 0.0, 1.0)
        return out

    @cached_property
    def edges(self) -> tuple[Array, Array, Array]:
        """(z1, z2, delta_m): the extrema of phi'' of largest |phi''| either side of the steepest
        point, the roots in phi of (g^2)'' = 0 (g = kappa phi (1 - phi); b = 0: eq. (z1z2_mix),
        delta_m = 2 ln(2 + sqrt 3)/Pe, eq. (delta_m)), with the wall rule."""
        # g/c = phi - (1 + beta) phi^2 + beta phi^3, beta = b/c in [0, 1): the same roots as g,
        # with coefficients of order 1 whatever the size of Pe
        beta = self.b / self.c
        n = self.n
        g = np.zeros((n, 4))  # increasing powers
        g[:, 1], g[:, 2], g[:, 3] = 1.0, -(1.0 + beta), beta
        g2 = np.zeros((n, 7))
        for i in range(4):
            for j in range(4):
                g2[:, i + j] += g[:, i] * g[:, j]
        quartic = np.stack([g2[:, m] * m * (m - 1) for m in range(2, 7)], axis=1)  # degree 4
        lead = quartic[:, 4]
        small = np.abs(lead) < 1e-300
        comp = np.zeros((n, 4, 4))
        comp[:, 1:, :3] = np.eye(3)
        comp[:, :, 3] = -quartic[:, :4] / np.where(small, 1.0, lead)[:, None]
        roots = np.linalg.eigvals(comp)
        real = np.where(np.abs(roots.imag) < 1e-9, roots.real, np.nan)
        real[small] = np.nan
        # b = 0 (logistic): (g^2)'' is quadratic, roots 1/2 -+ sqrt(3)/6
        logi = small & (np.abs(quartic[:, 2]) > 0)
        real[logi, 0], real[logi, 1] = 0.5 - np.sqrt(3) / 6, 0.5 + np.sqrt(3) / 6
        # steepest point: the root in (0, 1) of g'/c = 1 - 2 (1 + beta) phi + 3 beta phi^2, as
        # 1/(3 beta) over the other root (no cancellation, and 1/2 at beta = 0)
        phi_c = 2.0 / (2.0 * (1.0 + beta) + np.sqrt(4 * (1 + beta) ** 2 - 12 * beta))

        def curv(phi: Array) -> Array:  # |phi''|/c^2 = |g g'|/c^2
            gv = phi - (1 + beta)[:, None] * phi**2 + beta[:, None] * phi**3
            gp = 1.0 - 2 * (1 + beta)[:, None] * phi + 3 * beta[:, None] * phi**2
            return np.abs(gv * gp)

        cr = np.where(np.isfinite(real), curv(np.nan_to_num(real, nan=0.5)), -np.inf)
        phi0, phi1 = self.wall_values()
        rows = np.arange(n)
        edges = []
        # lower edge: phi between phi_c and phi0 (bottom wall); upper: between phi1 and phi_c
        for lo, hi, wall, z_wall in ((phi_c, phi0, phi0, 0.0), (phi1, phi_c, phi1, 1.0)):
            ok = np.isfinite(real) & (real > lo[:, None]) & (real < hi[:, None])
            score = np.where(ok, cr, -np.inf)
            best = np.argmax(score, axis=1)
            r = np.where(np.isfinite(score[rows, best]), real[rows, best], 0.5)
            edges.append(
                edge_or_wall(self._height(r), score[rows, best], z_wall, curv(wall[:, None])[:, 0])
            )
        # a steepest point beyond a wall (phi_c outside [phi1, phi0]: K near 0 or 1) leaves only a
        # wall boundary layer in the domain, and the layer spans it, as in the discrete rule
        # (diagnostics.mixing_layer) and the separable one; edges found beyond a wall (the
        # roots' z lie outside [0, 1]) never stand
        at_wall = (phi_c >= phi0) | (phi_c <= phi1)
        z1 = np.where(at_wall, 0.0, np.clip(edges[0], 0.0, 1.0))
        z2 = np.where(at_wall, 1.0, np.clip(edges[1], 0.0, 1.0))
        return z1, z2, z2 - z1

    def _height(self, phi: Array) -> Array:
        """The height z_hat where each case's profile takes the value phi (one per case)."""
        u = np.log(phi) - np.log1p(-phi)
        z = np.empty(self.n)
        near, far = self._near, self._far
        if far.size:
            z[far] = self._offset[far] - self._G(u[far], far)
        if near.size:
            g, _ = self._centred_G((u - self.u_k)[near][:, None], near)
            z[near] = self.z_k[near] - g[:, 0] / self.c[near]
        return z


# ---------------------------------------------------------------------- separable (quadrature)
#: under lithostatic pressure (Pi -> inf at the top) a quadrature in P = Pi(z) stops where the
#: weight dz/dP = q exp(-c1 (P - P_start)) has fallen by exp(-50)
_TOP_SPAN = 50.0


def _depth_quadrature(
    z_lo: float, n_panels: int, c0: float, c1: float, kappa_max: float
) -> tuple[Array, Array]:
    """Nodes P = Pi(z) and weights (in z) of composite Gauss-Legendre on [z_lo, 1] for
    pi = 1/q, q = c0 + c1 (1 - z): ``n_panels`` equal panels in z; under a p = 0 top (c0 = 0)
    the last of them is done in P instead, where dz = q dP with q = q(z_s) exp(-c1 (P - P_s))
    (the profile phi ~ (1 - z)^(kappa(0)/c1) is singular at the top in z, smooth in P), on
    panels of width <= min(5, 2 c1/kappa_max)/c1 up to P_s + _TOP_SPAN/c1."""
    q0 = c0 + c1
    if c0 > 0.0 or c1 == 0.0:
        z, w = _gauss_panels(z_lo, 1.0, n_panels)
        p = z if c1 == 0.0 else (math.log(q0) - np.log(c0 + c1 * (1.0 - z))) / c1
        return p, w
    top = 1.0 - (1.0 - z_lo) / n_panels
    z, w = _gauss_panels(z_lo, top, n_panels - 1) if n_panels > 1 else (np.empty(0),) * 2
    p_s = (math.log(q0) - math.log(c1 * (1.0 - top))) / c1
    n_top = int(min(max(10.0, math.ceil(_TOP_SPAN * max(1.0, kappa_max / c1) / 5.0)), 20_000))
    p_top, w_top = _gauss_panels(p_s, p_s + _TOP_SPAN / c1, n_top)
    w_top = w_top * c1 * (1.0 - top) * np.exp(-c1 * (p_top - p_s))
    p = (math.log(q0) - np.log(c1 * (1.0 - z))) / c1
    return np.concatenate([p, p_top]), np.concatenate([w, w_top])


class _Separable:
    """Exact steady states for Pe = kappa(phi) pi(z)^m on flowing intervals [z_lo, 1], many
    cases of one stackable closure form (first axis = cases), on ragged quadrature and edge
    grids (flat arrays with a case index per point)."""

    def _set_cases(
        self,
        form: PecletForm,
        depth: DepthFactor,
        small_fraction: Array,
        mass: Array,
        z_lo: Array,
        frozen: Sequence[Array | None],
        kappa_max: Array,
    ) -> None:
        """The cases' closure form, depth factor, K, masses, flowing bottoms and frozen
        coefficients (shared by :class:`_NearUniform`, which solves them differently)."""
        self.form, self.depth = form, depth
        self.k, self.mass, self.z_lo = small_fraction, mass, z_lo
        self.frozen = list(frozen)
        self.n = self.k.size
        self._kappa_max = kappa_max
        self._damped = not form.monotone

    def __init__(
        self,
        form: PecletForm,
        depth: DepthFactor,
        small_fraction: Array,
        mass: Array,
        z_lo: Array,
        frozen: Sequence[Array | None],
        kappa_max: Array,
    ) -> None:
        self._set_cases(form, depth, small_fraction, mass, z_lo, frozen, kappa_max)
        n_panels = np.minimum(np.maximum(400, 2.0 * kappa_max), 200_000).astype(int)
        nodes = [
            _depth_quadrature(float(z), int(p), float(c0), float(c1), float(k))
            for z, p, c0, c1, k in zip(
                z_lo,
                n_panels,
                np.broadcast_to(depth.c0, z_lo.shape),
                np.broadcast_to(depth.c1, z_lo.shape),
                kappa_max,
                strict=True,
            )
        ]
        self._pi_q = np.concatenate([q for q, _ in nodes])  # P = Pi(z) at the nodes
        self._wq = np.concatenate([w for _, w in nodes])  # their weights in z
        self._rq = np.repeat(np.arange(self.n), [q.size for q, _ in nodes])
        self._form_q = form.take(self._rq)
        self._u_q: Array | None = None
        self.z0 = self._solve_mass()
        self._phi_q = expit(self._invert(self._form_q, self.z0[self._rq] - self._pi_q, self._u_q))

    @classmethod
    def of(
        cls,
        closures: Sequence[Closure],
        mass: Sequence[float],
        z_lo: Sequence[float],
        frozen: Sequence[Array | None],
    ) -> _Separable:
        """The group of ``closures`` (all with one :attr:`~PecletForm.stack_key`)."""
        forms = [c.peclet_form() for c in closures]
        return cls(
            type(forms[0]).stack(forms),
            DepthFactor.stack([c.depth_form() for c in closures]),
            np.array([c.params.small_fraction for c in closures]),
            np.asarray(mass, dtype=float),
            np.asarray(z_lo, dtype=float),
            frozen,
            np.array([c.kappa_max() for c in closures]),
        )

    # ------------------------------------------------------------------ profile
    def _invert(self, form: PecletForm, w: Array, guess: Array | None = None) -> Array:
        start = _asymptote_start(form, w) if guess is None else guess
        return invert_G(form.G_kappa, w, start, tol=1e-14, damped=self._damped)

    def _u(self, z: Array, rows: Index, guess: Array | None = None) -> Array:
        """u at heights z of the cases ``rows`` (broadcast together)."""
        w = self.z0[rows] - self.depth.take(rows).Pi(z)
        return self._invert(self.form.take(rows), w, guess)

    def logit(self, z: ArrayLike, rows: Index) -> Array:
        """u (NaN below z_lo) at heights z (common (m,) or one row per case) of cases ``rows``."""
        z = np.asarray(z, dtype=float)
        r = rows[:, None]
        u = self._u(z if z.ndim > 1 else z[None, :], r)
        return np.where(z >= self.z_lo[r], u, np.nan)

    def _phi(self, z: Array, rows: Index) -> Array:
        """phi on the flowing part (NaN below z_lo)."""
        return expit(self.logit(z, rows))

    def profile(self, z: ArrayLike, rows: Index) -> Array:
        """phi_s (cases, m); below z_lo the frozen initial cell averages (if given)."""
        z = np.asarray(z, dtype=float)
        phi = self._phi(z, rows)
        zz = np.broadcast_to(z, phi.shape)
        for j, i in enumerate(rows):
            base = self.frozen[i]
            if base is not None and self.z_lo[i] > 0:
                idx = np.clip((zz[j] * base.size).astype(int), 0, base.size - 1)
                phi[j] = np.where(zz[j] < self.z_lo[i], base[idx], phi[j])
        return phi

    def _mass_and_slope(self, z0: Array) -> tuple[Array, Array]:
        """int phi dz over each flowing part, and its derivative in z0 (dphi/dw = phi(1-phi)
        kappa), at offsets z0; warm-starts Newton from the last call."""
        u = self._invert(self._form_q, z0[self._rq] - self._pi_q, self._u_q)
        self._u_q = np.where(np.isfinite(u), u, -745.0)
        phi = expit(u)
        dphi = phi * (1.0 - phi) * self._form_q.kappa(phi)
        # with weights, bincount sums floats (numpy's stubs type it as counts)
        mass = np.asarray(np.bincount(self._rq, self._wq * phi, self.n), dtype=np.float64)
        return mass, np.asarray(np.bincount(self._rq, self._wq * dphi, self.n), dtype=np.float64)

    def _solve_mass(self) -> Array:
        """z0 with int_{z_lo}^1 phi dz = mass, by bracketing and safeguarded Newton (every case
        at once); +-inf where the flowing part holds one species only (nothing moves there)."""
        length = 1.0 - self.z_lo
        tol = 1e-13 * length
        empty, full = self.mass <= tol, self.mass >= length - tol
        outside = (self.mass < -tol) | (self.mass > length + tol)
        if np.any(outside):
            i = int(np.flatnonzero(outside)[0])
            raise ValueError(f"flowing-region mass {self.mass[i]:g} outside [0, {length[i]:g}]")
        z0 = np.where(empty, -np.inf, np.where(full, np.inf, 0.5))
        active = ~(empty | full)
        if not np.any(active):
            return z0
        lo, hi = np.full(self.n, -1.0), np.full(self.n, 2.0)
        for end, factor, sign in ((lo, 2.0, 1.0), (hi, 2.0, -1.0)):
            while True:  # the mass increases with z0: widen until it brackets the target
                err = self._mass_and_slope(np.where(active, end, z0))[0] - self.mass
                widen = active & (sign * err > 0)
                if not np.any(widen):
                    break
                end[widen] *= factor
        z = np.where(active, 0.5 * (lo + hi), z0)
        for _ in range(200):
            mass, slope = self._mass_and_slope(z)
            err = mass - self.mass
            lo, hi = np.where(err < 0, z, lo), np.where(err > 0, z, hi)
            new = z - err / np.maximum(slope, 1e-300)
            new = np.where((new <= lo) | (new >= hi), 0.5 * (lo + hi), new)
            new = np.where(active, new, z0)
            done = ~active | (np.abs(new - z) <= 1e-15 * (1.0 + np.abs(z)))
            z = new
            if np.all(done):
                break
        self._mass_and_slope(z)  # leave the warm start at the solution
        return z

    # ------------------------------------------------------------------ diagnostics
    def _phi_p(self, p: Array, rows: Index) -> Array:
        """phi on the flowing part at P = Pi(z) values (rows, m)."""
        w = self.z0[rows][:, None] - p
        return expit(self._invert(self.form.take(rows[:, None]), w))

    def cell_averages(self, nz: int, rows: Index, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid (the finite-volume solution's unknowns):
        ``n_gauss``-point Gauss-Legendre in P = Pi(z) on each cell's flowing part, dz = q dP
        with q = q(z_i) exp(-c1 (P - P_i)) (z itself at uniform pressure), so that the top cell
        under a p = 0 top (where phi ~ (1 - z)^(kappa(0)/c1) is singular in z) is as exact
        as the others (it ends _TOP_SPAN/c1 above its bottom, where its weight is e^-50)."""
        x, w = np.polynomial.legendre.leggauss(n_gauss)
        c0 = np.broadcast_to(self.depth.c0, self.k.shape)[rows][:, None]
        c1 = np.broadcast_to(self.depth.c1, self.k.shape)[rows][:, None]
        faces = np.maximum(np.arange(nz + 1) / nz, self.z_lo[rows][:, None])
        q = c0 + c1 * (1.0 - faces)
        with np.errstate(divide="ignore", invalid="ignore"):
            p = np.where(c1 == 0.0, faces, (np.log(c0 + c1) - np.log(q)) / c1)
            lo = p[:, :-1]
            hi = np.where(np.isfinite(p[:, 1:]), p[:, 1:], lo + _TOP_SPAN / c1)
        half = 0.5 * (hi - lo)
        nodes = (lo + half)[..., None] + half[..., None] * x
        weight = (
            half[..., None] * w * q[:, :-1, None] * np.exp(-c1[..., None] * (nodes - lo[..., None]))
        )
        phi = self._phi_p(nodes.reshape(rows.size, -1), rows).reshape(nodes.shape)
        flowing = np.sum(weight * phi, axis=-1)
        for t in np.flatnonzero(c0[:, 0] == 0.0):  # the top cell under a p = 0 top: panels
            k1 = float(c1[t, 0])
            ratio = max(1.0, float(self._kappa_max[rows[t]]) / k1)
            n_top = int(min(max(10.0, math.ceil(25.0 * ratio)), 20_000))
            pt, wt = _gauss_panels(float(lo[t, -1]), float(hi[t, -1]), n_top, n_gauss)
            wt = wt * q[t, -2] * np.exp(-k1 * (pt - lo[t, -1]))
            flowing[t, -1] = float(np.sum(wt * self._phi_p(pt[None, :], rows[t : t + 1])[0]))
        for j, i in enumerate(rows):
            if self.z_lo[i] > 0:
                base = self.frozen[i] if self.frozen[i] is not None else np.full(nz, np.nan)
                if base.size != nz:
                    raise ValueError(f"the frozen base is on {base.size} cells, not {nz}")
                flowing[j] = flowing[j] + _length_below(nz, self.z_lo[i]) * base
        return flowing * nz

    @cached_property
    def S_inf(self) -> Array:
        """Var(phi)/(K(1-K)) over the whole layer (flowing part by quadrature, plus the base)."""
        phi = self._phi_q
        mean = np.bincount(self._rq, self._wq * phi, self.n)
        mixed = np.bincount(self._rq, self._wq * phi * (1.0 - phi), self.n)
        for i in np.flatnonzero(self.z_lo > 0):
            base = self.frozen[i]
            if base is not None:
                part = _length_below(base.size, self.z_lo[i])
                mean[i] += float(np.sum(part * base))
                mixed[i] += float(np.sum(part * base * (1.0 - base)))
        return steady_segregation(mean, mixed, self.k)

    def _derivatives(
        self, z: Array, rows: Index, guess: Array | None = None
    ) -> tuple[Array, Array, Array, Array]:
        """(phi', phi'', phi''') of the exact profile at flowing heights z of cases rows, and u."""
        u = self._u(z, rows, guess)
        phi = expit(u)
        # g = kappa phi (1 - phi) and its phi-derivatives
        k, kp, kpp = self.form.take(rows).kappa_derivatives(phi)
        q, qp = phi * (1 - phi), 1 - 2 * phi
        g, gp, gpp = k * q, kp * q + k * qp, kpp * q + 2 * kp * qp - 2.0 * k
        p, pp, ppp = self.depth.take(rows).pi_derivatives(z)
        d1 = -p * g
        d2 = -pp * g + p**2 * g * gp
        d3 = -ppp * g + 3 * p * pp * g * gp - p**3 * g * (gp**2 + g * gpp)
        return d1, d2, d3, u

    @cached_property
    def edges(self) -> tuple[Array, Array, Array]:
        """(z1, z2, delta_m) of every case: the extrema of phi'' of largest magnitude either side
        of the steepest point, with the wall rule of :func:`~granmix.diagnostics.edge_or_wall`
        (an edge no stronger than the wall's curvature sits on the wall)."""
        z1, z2 = self.z_lo.copy(), np.ones(self.n)
        z2[~np.isfinite(self.z0)] = self.z_lo[~np.isfinite(self.z0)]  # one species: a sharp step
        cases = np.flatnonzero(np.isfinite(self.z0))
        if cases.size == 0:
            return z1, z2, z2 - z1
        # a fine grid on each flowing part (up to just below a p = 0 top)
        top = np.where(self.depth.take(cases).c0 > 0, 1.0, 1.0 - 1e-9)
        npts = np.minimum(np.maximum(4000, 40.0 * self._kappa_max[cases]), 400_000).astype(int)
        z = np.concatenate(
            [np.linspace(self.z_lo[i], t, m) for i, t, m in zip(cases, top, npts, strict=True)]
        )
        seg = np.repeat(np.arange(cases.size), npts)
        start = np.concatenate([[0], np.cumsum(npts)[:-1]])
        end = start + npts - 1
        d1, d2, d3, _ = self._derivatives(z, cases[seg])
        # the steepest point of each case (first of equal maxima); at a wall it is a boundary
        # layer and the mixing layer spans the flowing part
        steep = np.abs(d1)
        top_of = np.maximum.reduceat(steep, start)
        hit = np.flatnonzero(steep == top_of[seg])
        j = hit[np.unique(seg[hit], return_index=True)[1]]
        at_wall = (j == start) | (j == end)
        z_c = z[j]
        # the extrema of phi'': sign changes of phi''' inside a case's grid, refined by bisection
        s = np.sign(d3)
        k = np.flatnonzero((s[:-1] * s[1:] < 0) & (seg[:-1] == seg[1:]))
        lo, hi, f_lo, rk = z[k], z[k + 1], d3[k], cases[seg[k]]
        u = None
        for _ in range(100):
            if np.all(hi - lo <= 1e-14):
                break
            mid = 0.5 * (lo + hi)
            _, _, f_mid, u = self._derivatives(mid, rk, u)
            zero = f_mid == 0.0
            right = (np.sign(f_mid) == np.sign(f_lo)) & ~zero  # the root lies in (mid, hi)
            lo, hi = np.where(right | zero, mid, lo), np.where(right & ~zero, hi, mid)
            f_lo = np.where(right, f_mid, f_lo)
        root = 0.5 * (lo + hi)
        curv = np.abs(self._derivatives(root, rk, u)[1])
        for side, wall_at, z_wall, out in ((-1, start, None, z1), (1, end, 1.0, z2)):
            on_side = np.sign(root - z_c[seg[k]]) == side
            best = np.full(cases.size, -np.inf)
            np.maximum.at(best, seg[k][on_side], curv[on_side])
            pick = on_side & (curv == best[seg[k]])
            z_edge = np.full(cases.size, np.nan)
            z_edge[seg[k][pick]] = root[pick]
            wall = self.z_lo[cases] if z_wall is None else z_wall
            edge = edge_or_wall(z_edge, best, wall, np.abs(d2[wall_at]))
            out[cases] = np.where(at_wall, wall, edge)
        return z1, z2, z2 - z1


# ---------------------------------------------------------------------- separable, nearly uniform
def _depth_span(depth: DepthFactor, z_lo: Array) -> tuple[Array, Array]:
    """(P_lo, P_hi): the range of P = Pi(z) that the nearly uniform quadrature covers on the
    flowing part [z_lo, 1] (to Pi(1), or a span _TOP_SPAN/c1 under a p = 0 top)."""
    p_lo = np.asarray(depth.Pi(z_lo), dtype=float)
    bounded = depth.c0 > 0.0
    with np.errstate(divide="ignore"):
        top = np.where(bounded, depth.Pi(np.ones_like(p_lo)), p_lo + _TOP_SPAN / depth.c1)
    return p_lo, np.asarray(top, dtype=float)


def _near_uniform(closure: Closure, mass: float, z_lo: float) -> bool:
    """True when a separable steady state on [z_lo, 1] is solved about its mean
    (:class:`_NearUniform`): the logit moves by at most ``_MILD_PE`` across the flowing part,
    which holds both species."""
    length = 1.0 - z_lo
    if not 1e-13 * length < mass < length * (1.0 - 1e-13):
        return False
    p_lo, p_hi = _depth_span(closure.depth_form(), np.array(z_lo))
    return bool(closure.kappa_max() * float(p_hi - p_lo) <= _MILD_PE)


class _NearUniform(_Separable):
    r"""Nearly uniform separable steady states (the logit moves by at most ``_MILD_PE`` across
    the flowing part), of any stackable closure form, solved about the flowing part's mean K_f.

    With Delta = u - logit K_f, P = Pi(z) and the scale s = kappa(K_f), the profile is

    .. math::  \hat G(\Delta) = s \int_0^\Delta \frac{dt}{\kappa(\phi(\mathrm{logit}\,K_f + t))}
               = s\,(\theta - P),

    with hat G by Gauss-Legendre in t (exact to round-off: the integrand is analytic within
    Im t < pi of the real axis and |Delta| <= _MILD_PE), so that phi - K_f is exact however
    small Pe is; theta (P where phi = K_f) is fixed by int (phi - K_f) dz = 0. Both moments are
    Gauss-Legendre sums in P, where dz = q dP with q = q(z_lo) exp(-c1 (P - P_lo)) smooth (the
    pressure's q = p/p0 vanishing at a lithostatic top only makes the weight decay).
    """

    _N_T = 24  # Gauss nodes in t
    _PANELS, _N_P = 10, 16  # Gauss panels and nodes in P

    def __init__(
        self,
        form: PecletForm,
        depth: DepthFactor,
        small_fraction: Array,
        mass: Array,
        z_lo: Array,
        frozen: Sequence[Array | None],
        kappa_max: Array,
    ) -> None:
        self._set_cases(form, depth, small_fraction, mass, z_lo, frozen, kappa_max)
        self.k_f = mass / (1.0 - z_lo)
        self.u_f = np.log(self.k_f) - np.log1p(-self.k_f)
        self._scale = np.broadcast_to(np.asarray(form.kappa(self.k_f), dtype=float), (self.n,))
        self._t, self._wt = np.polynomial.legendre.leggauss(self._N_T)
        # the quadrature in P (cases, panels * nodes)
        p_lo, p_hi = _depth_span(depth, z_lo)
        x, w = np.polynomial.legendre.leggauss(self._N_P)
        edges = p_lo[:, None] + (p_hi - p_lo)[:, None] * np.linspace(0.0, 1.0, self._PANELS + 1)
        half = 0.5 * np.diff(edges, axis=1)
        mid = 0.5 * (edges[:, 1:] + edges[:, :-1])
        self._pq = (mid[..., None] + half[..., None] * x).reshape(self.n, -1)
        q_lo = depth.c0 + depth.c1 * (1.0 - z_lo)
        decay = np.exp(-depth.c1[:, None] * (self._pq - p_lo[:, None]))
        self._pw = (half[..., None] * w).reshape(self.n, -1) * q_lo[:, None] * decay
        self.z0 = self._solve_mass()
        self._delta_q = self._delta(
            self._target(self._pq, np.arange(self.n)[:, None]), np.arange(self.n)[:, None]
        )

    # ------------------------------------------------------------------ the centred profile
    def _G_hat(self, delta: Array, rows: Index) -> tuple[Array, Array]:
        """(hat G(Delta), d hat G/dDelta = s/kappa) of the cases ``rows`` (broadcast with delta)."""
        u_f, s = self.u_f[rows], self._scale[rows]
        form = self.form.take(np.asarray(rows)[..., None])
        t = delta[..., None] * (0.5 * (1.0 + self._t))
        inv = 1.0 / form.kappa(expit(u_f[..., None] + t))
        g = s * (0.5 * delta) * (inv @ self._wt)
        end = self.form.take(rows).kappa(expit(u_f + delta))
        return g, s / end

    def _target(self, p: Array, rows: Index) -> Array:
        return self._scale[rows] * (self.z0[rows] - p)

    def _delta(self, target: Array, rows: Index, guess: Array | None = None) -> Array:
        """Delta with hat G(Delta) = target (Newton, halving a step that does not reduce the
        residual for a closure of unknown shape; -inf/+inf where the target is)."""
        target = np.asarray(target, dtype=float)
        fin = np.isfinite(target)
        tgt = np.where(fin, target, 0.0)
        x = np.where(fin, tgt if guess is None else guess, 0.0)
        x = np.broadcast_to(x, tgt.shape).copy()
        g, slope = self._G_hat(x, rows)
        res = g - tgt
        for _ in range(60):
            step = res / slope
            trial = x - step
            g, slope_t = self._G_hat(trial, rows)
            new = g - tgt
            if self._damped:
                for _ in range(30):
                    worse = np.abs(new) > np.abs(res)
                    if not np.any(worse):
                        break
                    step = np.where(worse, 0.5 * step, step)
                    trial = np.where(worse, x - step, trial)
                    g, slope_t = self._G_hat(trial, rows)
                    new = g - tgt
            x, res, slope = trial, new, slope_t
            if np.all(np.abs(step) <= 2e-15 * np.abs(x)):
                break
        return np.where(fin, x, target)

    def _u(self, z: Array, rows: Index, guess: Array | None = None) -> Array:
        start = None if guess is None else np.asarray(guess) - self.u_f[rows]
        return self.u_f[rows] + self._delta_at(z, rows, start)

    def _delta_at(self, z: Array, rows: Index, guess: Array | None = None) -> Array:
        """u - logit K_f at heights z of the cases ``rows`` (broadcast together)."""
        return self._delta(self._target(self.depth.take(rows).Pi(z), rows), rows, guess)

    def _phi_p(self, p: Array, rows: Index) -> Array:
        r = rows[:, None]
        delta = self._delta(self._target(p, r), r)
        return self.k_f[r] + _deviation(delta, self.k_f[r])[0]

    def _phi(self, z: Array, rows: Index) -> Array:
        """phi = K_f + (phi - K_f), from u - logit K_f solved for directly (so that Pe -> 0
        gives phi_s = K_f exactly); NaN below z_lo."""
        r = rows[:, None]
        zz = z if z.ndim > 1 else z[None, :]
        delta = self._delta_at(zz, r)
        phi = self.k_f[r] + _deviation(delta, self.k_f[r])[0]
        return np.where(zz >= self.z_lo[r], phi, np.nan)

    # ------------------------------------------------------------------ the mass condition
    def _solve_mass(self) -> Array:
        """theta with int (phi - K_f) dz = 0 (increasing in theta, slope int phi (1 - phi)
        kappa dz) by Newton safeguarded by bisection on the quadrature's range of P."""
        rows = np.arange(self.n)[:, None]
        p, w = self._pq, self._pw
        lo, hi = p[:, 0].copy(), p[:, -1].copy()
        theta = np.sum(w * p, axis=1) / np.sum(w, axis=1)  # the linearised balance
        delta = None
        k_f = self.k_f[:, None]
        for _ in range(100):
            self.z0 = theta
            delta = self._delta(self._target(p, rows), rows, delta)
            d, _, _, phi, one_minus = _deviation(delta, k_f)
            mass = np.sum(w * d, axis=1)
            slope = np.sum(w * phi * one_minus * self.form.take(rows).kappa(phi), axis=1)
            lo, hi = np.where(mass < 0, theta, lo), np.where(mass > 0, theta, hi)
            with np.errstate(divide="ignore", invalid="ignore"):
                new = np.where(slope > 0, theta - mass / slope, theta)
            new = np.where((new < lo) | (new > hi), 0.5 * (lo + hi), new)
            new = np.where((mass == 0) | (slope == 0), theta, new)
            done = np.all(np.abs(new - theta) <= 1e-15 * (1.0 + np.abs(theta)))
            theta = new
            if done:
                break
        return theta

    @cached_property
    def S_inf(self) -> Array:
        """Var(phi)/(K(1-K)) over the whole layer: the flowing part's moments about K_f by
        quadrature (Var = int (phi - K)^2 dz - (mean - K)^2), plus a static base."""
        k_f, w = self.k_f[:, None], self._pw
        d = _deviation(self._delta_q, k_f)[0]
        m1, m2 = np.sum(w * d, axis=1), np.sum(w * d * d, axis=1)
        # about K: int (phi - K)^2 = m2 + 2 (K_f - K) m1 + L (K_f - K)^2 (zero shift without a base)
        shift = self.k_f - self.k
        second = m2 + 2.0 * shift * m1 + (1.0 - self.z_lo) * shift**2
        first = m1 + (1.0 - self.z_lo) * shift
        for i in np.flatnonzero(self.z_lo > 0):
            base = self.frozen[i]
            if base is not None:
                part = _length_below(base.size, self.z_lo[i])
                first[i] += float(np.sum(part * (base - self.k[i])))
                second[i] += float(np.sum(part * (base - self.k[i]) ** 2))
        return np.clip((second - first**2) / (self.k * (1.0 - self.k)), 0.0, 1.0)


# ---------------------------------------------------------------------- the solver
_UNIFORM = "uniform: Pe = 0 (R_d = 1), nothing segregates and phi_s = K"
_NONE = (
    "none: the shear rate vanishes inside the flowing layer, so each flowing part keeps its own "
    "initial mass"
)
#: the largest Pe(phi) at p0 that the separable quadrature resolves: its panels (2 kappa_max of
#: them, at most 200000) must be finer than the interface, about 1/kappa_max thick
_QUADRATURE_PE_MAX = 1e5
#: the largest Pe(phi) of any steady state here: products of two such numbers stay finite
_PE_MAX = 1e150
#: the largest max/min of Pe(phi) over phi (1 + E (R_d - 1) for eq. (Peclet)): G and the
#: moments lose about log10 of it in digits, as the poles phi = 1 and c/b of 1/g meet
_PE_RATIO_MAX = 1e6


_PHI_SAMPLES = np.linspace(0.0, 1.0, 33)


def _refusal(closure: Closure) -> str | None:
    """Why no steady state of ``closure`` can be computed (a ``"none: ..."`` reason), or None.

    Pe(phi) at p0 must be finite, and positive for every phi unless it vanishes for all (R_d = 1):
    inputs whose product or quotient over- or underflows (B = 1e308, A = 1e-308, E = 1e308, ...)
    leave nothing to solve. It must stay below ``_PE_MAX`` (1e150) and vary over phi by less
    than ``_PE_RATIO_MAX`` (1e6); the separable quadrature resolves Pe up to
    ``_QUADRATURE_PE_MAX`` (1e5), the closed form any Pe below 1e150.
    """
    with np.errstate(all="ignore"):
        kap = np.asarray(closure.peclet_form().kappa(_PHI_SAMPLES), dtype=float)
        lo, hi = float(kap.min()), float(kap.max())  # NaN if any is
    if not (math.isfinite(lo) and math.isfinite(hi) and (lo > 0.0 or hi == 0.0)):
        return (
            f"none: Pe(phi_s) at p0 is not a finite positive number for every phi_s in [0, 1] "
            f"(it is {kap[0]:.3g} at phi_s = 0 and {kap[-1]:.3g} at phi_s = 1): the inputs of Pe "
            "over- or underflow"
        )
    if hi > _PE_MAX:
        return (
            f"none: Pe(phi_s) at p0 reaches {hi:.3g}, beyond {_PE_MAX:g} (the profile is a step "
            "to within 1e-150 of the layer's height, and products of Pe overflow)"
        )
    if hi > _PE_RATIO_MAX * lo:
        return (
            f"none: Pe(phi_s) at p0 varies from {lo:.3g} to {hi:.3g} over phi_s, a factor beyond "
            f"{_PE_RATIO_MAX:g} (for eq. (Peclet) the factor is 1 + E (R_d - 1)): the steady "
            "profile's antiderivative G would lose its digits"
        )
    if not closure.has_closed_form_steady_state and hi > _QUADRATURE_PE_MAX:
        return (
            f"none: Pe(phi_s) at p0 up to {hi:.3g} is beyond what the quadrature of the exact "
            f"steady state resolves ({_QUADRATURE_PE_MAX:g}): its interface, about 1/Pe thick, "
            "would be thinner than the quadrature's panels"
        )
    return None


class SteadyStates:
    """The exact steady states of many closures (first axis = cases), solved together.

    Parameters
    ----------
    closures
        One closure per case.
    phi0
        The initial cell averages of each case (None, or None for a case): needed where the
        shear profile leaves a static base (its cells keep them).

    Attributes
    ----------
    reason
        Per case, what the state is: ``"closed form: ..."``, ``"separable: ..."``,
        ``"uniform: ..."`` or ``"none: ..."`` (no single steady state, or one that cannot be
        computed: Pe not finite, too large or too uneven; its results are NaN).
    """

    def __init__(
        self, closures: Sequence[Closure], phi0: Sequence[ArrayLike | None] | None = None
    ) -> None:
        self.closures = list(closures)
        self.n = len(self.closures)
        starts = [None] * self.n if phi0 is None else list(phi0)
        if len(starts) != self.n:
            raise ValueError(f"{len(starts)} initial profiles for {self.n} closures")
        self.small_fraction = np.array([c.params.small_fraction for c in self.closures])
        self.reason: list[str] = [""] * self.n
        closed: list[int] = []
        groups: dict[tuple[object, bool], list[tuple[int, float, float, Array | None]]] = {}
        for i, c in enumerate(self.closures):
            refusal = _refusal(c)
            if refusal is not None:
                self.reason[i] = refusal
            elif not c.segregates:
                self.reason[i] = _UNIFORM
            elif not c.has_exact_steady_state:
                self.reason[i] = _NONE
            elif c.has_closed_form_steady_state:
                self.reason[i] = "closed form: Pe = a + b (1 - phi) at uniform pressure"
                closed.append(i)
            else:
                part = self._flowing_part(c, starts[i])
                near = _near_uniform(c, part[0], part[1])
                groups.setdefault((c.peclet_form().stack_key, near), []).append((i, *part))
        self._closed_rows = np.array(closed, dtype=int)
        self._closed = None
        if closed:
            forms = [self.closures[i].peclet_form() for i in closed]
            self._closed = _ClosedForm(LinearPeclet.stack(forms), self.small_fraction[closed])
        self._groups: list[tuple[Array, _Separable]] = []
        for (_, near), members in groups.items():
            rows = np.array([m[0] for m in members])
            core = (_NearUniform if near else _Separable).of(
                [self.closures[i] for i in rows],
                [m[1] for m in members],
                [m[2] for m in members],
                [m[3] for m in members],
            )
            self._groups.append((rows, core))
            for i, z_lo in zip(rows, core.z_lo, strict=True):
                above = f" on the flowing part above z_hat = {z_lo:.4g}" if z_lo > 0 else ""
                how = " about phi_s = K (nearly uniform)" if near else ""
                self.reason[i] = "separable: G(phi) = z0 - Pi(z_hat), by quadrature" + how + above

    def _flowing_part(
        self, closure: Closure, phi0: ArrayLike | None
    ) -> tuple[float, float, Array | None]:
        """(mass of the flowing part, its bottom z_lo, the frozen base or None)."""
        shear = closure.shear_profile
        if not shear.has_static_base:
            return closure.params.small_fraction, 0.0, None
        z_lo = shear.z_static
        if phi0 is None:
            raise ValueError(
                f"shear={closure.params.shear} leaves a static base below z_hat = {z_lo:.4g}; its "
                "steady state depends on the initial profile (pass phi0)"
            )
        base = np.asarray(phi0, dtype=float)
        above = 1.0 / base.size - _length_below(base.size, z_lo)
        return float(np.sum(above * base)), z_lo, base

    def __len__(self) -> int:
        return self.n

    def _fill(
        self,
        uniform: Callable[[float], ArrayLike],
        closed: Callable[[_ClosedForm], Array],
        separable: Callable[[_Separable, Index], Array],
        shape: tuple[int, ...] = (),
    ) -> Array:
        """One result for every case: NaN where there is no steady state."""
        out = np.full((self.n, *shape), np.nan)
        for i, why in enumerate(self.reason):
            if why == _UNIFORM:
                out[i] = uniform(self.small_fraction[i])
        if self._closed is not None:
            out[self._closed_rows] = closed(self._closed)
        for rows, core in self._groups:
            out[rows] = separable(core, np.arange(rows.size))
        return out

    @cached_property
    def S_inf(self) -> Array:
        """Exact steady degree of segregation S = Var(phi)/(K(1-K)) (0 for R_d = 1)."""
        return self._fill(lambda k: 0.0, lambda c: c.S_inf, lambda s, r: s.S_inf)

    @cached_property
    def _edges(self) -> Array:
        return self._fill(
            lambda k: (0.0, 1.0, 1.0),
            lambda c: np.stack(c.edges, axis=1),
            lambda s, r: np.stack(s.edges, axis=1),
            (3,),
        )

    def mixing_layer(self) -> tuple[Array, Array, Array]:
        """(z1, z2, delta_m) of every case by the curvature method (0, 1, 1 for R_d = 1)."""
        e = self._edges
        return e[:, 0], e[:, 1], e[:, 2]

    def profile(self, z_hat: ArrayLike) -> Array:
        """phi_s at heights z_hat (1-D), shape (cases, heights)."""
        z = np.atleast_1d(np.asarray(z_hat, dtype=float))
        return self._fill(
            lambda k: k, lambda c: c.profile(z), lambda s, r: s.profile(z, r), z.shape
        )

    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid, shape (cases, nz)."""
        return self._fill(
            lambda k: k,
            lambda c: c.cell_averages(nz, n_gauss),
            lambda s, r: s.cell_averages(nz, r, n_gauss),
            (nz,),
        )

    def __getitem__(
        self, i: int
    ) -> ExactSteadyState | SeparableSteadyState | UniformSteadyState | None:
        """Case i as a view: :class:`ExactSteadyState` (closed form), :class:`SeparableSteadyState`,
        :class:`UniformSteadyState` (R_d = 1), or None where there is no steady state."""
        i = int(i)
        if self.reason[i] == _UNIFORM:
            return UniformSteadyState(float(self.small_fraction[i]))
        if self._closed is not None and i in self._closed_rows:
            j = int(np.flatnonzero(self._closed_rows == i)[0])
            c = self._closed
            return ExactSteadyState(
                float(c.form.a[j]), float(c.form.b[j]), float(c.k[j]), float(c.z_k[j])
            )
        for rows, core in self._groups:
            if i in rows:
                return SeparableSteadyState._view(
                    core, int(np.flatnonzero(rows == i)[0]), self.closures[i]
                )
        return None


# ---------------------------------------------------------------------- views of one case
@dataclass(frozen=True)
class ExactSteadyState:
    """The steady profile phi(z_hat) with Pe(phi) = a + b (1 - phi) and depth mean K, in closed
    form (a view of one case of the solver).

    Attributes
    ----------
    a, b
        Pe at phi = 1 and the increase of Pe from phi = 1 to phi = 0.
    small_fraction
        K.
    z_k
        The height z_hat where phi_s = K, in (0, 1) (solved from the mass condition), so that
        z_hat = z_k - [G(u) - G(logit K)]: well conditioned for every Pe, unlike the offset
        :attr:`z0`.
    """

    a: float
    b: float
    small_fraction: float
    z_k: float

    @property
    def z0(self) -> float:
        """Offset with z_hat = z0 - G(u), z0 = z_k + G(logit K). It grows like ln(Pe)/Pe as
        Pe -> 0, where z0 - G(u) loses every digit of z_hat: the solver holds z_k instead."""
        k = self.small_fraction
        return self.z_k + float(self.G(np.array(math.log(k) - math.log1p(-k))))

    @cached_property
    def _form(self) -> LinearPeclet:
        return LinearPeclet(np.array(self.a), np.array(self.b))

    @cached_property
    def _core(self) -> _ClosedForm:
        return _ClosedForm(
            LinearPeclet(np.array([self.a]), np.array([self.b])),
            np.array([self.small_fraction]),
            np.array([self.z_k]),
        )

    @property
    def c(self) -> float:
        return self.a + self.b

    # ------------------------------------------------------------------ G and its inverse
    def G(self, u: Array) -> Array:
        """G as a function of u = logit(phi) (:meth:`~granmix.closures.LinearPeclet.G`)."""
        return self._form.G(np.asarray(u, dtype=float))

    def _H(self, u: Array) -> Array:
        return self._form.mass_antiderivative(np.asarray(u, dtype=float))

    def logit(self, z_hat: ArrayLike) -> Array:
        """u = logit(phi) at z_hat (:func:`invert_G`)."""
        z = np.asarray(z_hat, dtype=float)
        return self._core.logit(z.ravel())[0].reshape(z.shape)

    def profile(self, z_hat: ArrayLike) -> Array:
        """phi_s(z_hat) at steady state."""
        z = np.asarray(z_hat, dtype=float)
        return self._core.profile(z.ravel())[0].reshape(z.shape)

    def wall_values(self) -> tuple[float, float]:
        """(phi at z_hat = 0, phi at z_hat = 1)."""
        phi0, phi1 = self._core.wall_values()
        return float(phi0[0]), float(phi1[0])

    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid (Gauss-Legendre in each cell)."""
        return self._core.cell_averages(nz, n_gauss)[0]

    # ------------------------------------------------------------------ diagnostics
    @property
    def S_inf(self) -> float:
        """Exact steady degree of segregation S = Var(phi)/(K(1-K)) (eq. (SPe) for b = 0, K = 1/2),
        from the closed-form variance where S_inf < 1/2, else :func:`steady_segregation`."""
        return float(self._core.S_inf[0])

    def mixing_layer(self) -> tuple[float, float, float]:
        """Exact curvature edges (z1, z2, delta_m), with the same wall rule as the discrete one."""
        z1, z2, d = self._core.edges
        return float(z1[0]), float(z2[0]), float(d[0])


class SeparableSteadyState:
    """Exact steady state for Pe = kappa(phi) pi(z)^m on the flowing interval [z_lo, 1] (a view
    of one case of the solver).

    Parameters
    ----------
    closure
        The closure (gives kappa, G and the depth factor).
    mass
        int_{z_lo}^1 phi dz_hat that the steady state must hold.
    z_lo
        Bottom of the flowing region (0 unless the shear profile leaves a static base).
    frozen
        Cell averages of the initial state (kept below z_lo), or None.
    """

    def __init__(
        self, closure: Closure, mass: float, z_lo: float = 0.0, frozen: Array | None = None
    ) -> None:
        base = None if frozen is None else np.asarray(frozen, dtype=float)
        core = _NearUniform if _near_uniform(closure, mass, z_lo) else _Separable
        self._bind(core.of([closure], [mass], [z_lo], [base]), 0, closure)

    @classmethod
    def _view(cls, core: _Separable, row: int, closure: Closure) -> SeparableSteadyState:
        view = cls.__new__(cls)
        view._bind(core, row, closure)
        return view

    def _bind(self, core: _Separable, row: int, closure: Closure) -> None:
        self._core, self._rows = core, np.array([row])
        self.closure = closure
        self.mass = float(core.mass[row])
        self.z_lo = float(core.z_lo[row])
        self.frozen = core.frozen[row]
        self.z0 = float(core.z0[row])

    def logit(self, z_hat: ArrayLike) -> Array:
        """u = logit(phi) on the flowing part (NaN below z_lo)."""
        z = np.asarray(z_hat, dtype=float)
        return self._core.logit(z.ravel(), self._rows)[0].reshape(z.shape)

    def profile(self, z_hat: ArrayLike) -> Array:
        """phi_s(z_hat) at steady state; below z_lo the initial cell averages (if given)."""
        z = np.asarray(z_hat, dtype=float)
        return self._core.profile(z.ravel(), self._rows)[0].reshape(z.shape)

    def wall_values(self) -> tuple[float, float]:
        """(phi at the bottom of the flowing region, phi at z_hat = 1)."""
        phi = self.profile(np.array([self.z_lo, 1.0]))
        return float(phi[0]), float(phi[1])

    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid (the finite-volume solution's unknowns)."""
        return self._core.cell_averages(nz, self._rows, n_gauss)[0]

    @property
    def S_inf(self) -> float:
        """Exact steady degree of segregation Var(phi)/(K(1-K)) over the whole layer."""
        return float(self._core.S_inf[self._rows[0]])

    def mixing_layer(self) -> tuple[float, float, float]:
        """Exact curvature edges (z1, z2, delta_m) (the wall rule of
        :func:`~granmix.diagnostics.edge_or_wall`)."""
        z1, z2, d = self._core.edges
        i = self._rows[0]
        return float(z1[i]), float(z2[i]), float(d[i])


@dataclass(frozen=True)
class UniformSteadyState:
    """The steady state when nothing segregates (Pe = 0, R_d = 1): phi_s = K everywhere, S_inf = 0,
    and the mixing layer spans the layer (delta_m = 1)."""

    small_fraction: float

    def logit(self, z_hat: ArrayLike) -> Array:
        k = self.small_fraction
        return np.full(np.shape(z_hat), np.log(k) - np.log1p(-k))

    def profile(self, z_hat: ArrayLike) -> Array:
        return np.full(np.shape(z_hat), self.small_fraction)

    def wall_values(self) -> tuple[float, float]:
        return self.small_fraction, self.small_fraction

    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        return np.full(nz, self.small_fraction)

    @property
    def S_inf(self) -> float:
        return 0.0

    def mixing_layer(self) -> tuple[float, float, float]:
        return 0.0, 1.0, 1.0


def exact_steady_state(
    closure: Closure, phi0: ArrayLike | None = None
) -> ExactSteadyState | SeparableSteadyState | None:
    """The exact steady state of ``closure``, or ``None`` when there is none to give.

    :class:`ExactSteadyState` (all in closed form) for the a + b (1 - phi) closures at uniform
    pressure; :class:`SeparableSteadyState` for depth-dependent pressure and other closures.
    ``None`` when R_d = 1 (uniform phi = K, :class:`UniformSteadyState` in :class:`SteadyStates`),
    or when the shear rate vanishes inside the layer (each flowing segment would keep its own
    initial mass). With a static base (e.g. ``shear=mu_i``), ``phi0`` (the initial cell averages)
    is needed: the base keeps them. A batch of one of :class:`SteadyStates`.

    Parameters
    ----------
    closure : Closure
        The closure (with its pressure and shear profiles).
    phi0 : array_like, optional
        Initial cell averages; needed only with a static base.

    Returns
    -------
    ExactSteadyState or SeparableSteadyState or None
        The steady state (``profile(z_hat)``, ``S_inf``, ``delta_m``, ...), or None.
    """
    state = SteadyStates([closure], None if phi0 is None else [phi0])[0]
    return None if isinstance(state, UniformSteadyState) else state
