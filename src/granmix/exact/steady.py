r"""Exact steady states of the phi-dependent closure at uniform pressure, without time stepping.

At steady state the zero-flux condition gives, with Pe(phi) = a + b (1 - phi) = c - b phi
(eq. (Peclet) at uniform pressure: a = P0 (R_d - 1), b = P0 E (R_d - 1)^2, c = a + b,
P0 = B rho g h / (A p0)),

.. math::
    \frac{d\phi}{d\hat z} = -g(\phi), \qquad g(\phi) = (c - b\phi)\,\phi(1-\phi).

It separates: z_hat = z0 - G(phi) with the partial fractions

.. math::
    G(\phi) = \frac{1}{c}\ln\phi - \frac{1}{a}\ln(1-\phi) + \frac{b}{ac}\ln(c - b\phi).

Writing u = logit(phi), dG/du = 1/(c - b phi) lies in [1/c, 1/a] and G is convex in u, so Newton
on u inverts G from any start, with no loss of precision where phi is within 1e-300 of 0 or 1. The
mass condition int phi dz = K is also closed form, int phi dz = H(phi_0) - H(phi_1) with
H = (1/a) ln[(c - b phi)/(1 - phi)], and so is int phi(1 - phi) dz = (1/b) ln[(c - b phi_1)/(c - b
phi_0)], which gives S_inf. With b = 0 the profile is the logistic of eq. (phisan).

The curvature edges of Section 4 are where d^3 phi/dz^3 = -(g'^2 + g g'') g vanishes, i.e. the
roots in phi of the quartic (g^2)'' = 0, mapped to z_hat through G.

Depth-dependent pressure and other closures (:class:`SeparableSteadyState`). Every closure of the
registry has Pe(phi, z) = kappa(phi) pi(z)^m (see :mod:`granmix.closures`), so zero flux gives
d phi/dz = -pi^m kappa(phi) phi (1 - phi), which still separates:

.. math::  G(\phi) = z_0 - \Pi(\hat z), \qquad G = \int \frac{d\phi}{\kappa\,\phi(1-\phi)},
           \qquad \Pi(\hat z) = \int_0^{\hat z} \pi^m\, dz'.

G comes from the closure in closed form (``Closure.steady_G``) and Pi from the pressure profile
(overburden: Pi = ln[(1 + beta)/(1 + beta (1 - z))]/beta; lithostatic: Pi = -ln(1 - z)/beta,
infinite at the top, where phi_s = 0 exactly). The mass condition and S_inf are integrals of the
closed-form profile, done by Gauss-Legendre quadrature on panels finer than the interface; the
curvature edges are the zeros of the third derivative
phi_zzz = -pi'' g + 3 pi pi' g g' - pi^3 g (g'^2 + g g'') (m = 1; pi = 1 for m = 0), found on a
fine grid and refined by bracketing.

The shear profile cancels from Pe, so it changes nothing here, except where it vanishes: with
``shear=mu_i`` and depth-increasing pressure the grains below the yield surface z_y do not move,
so they keep their initial values and the steady state above z_y holds the initial mass found
there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import expit

from ..closures import Closure

__all__ = ["ExactSteadyState", "SeparableSteadyState", "exact_steady_state"]

Array = NDArray[np.float64]


def _log1p_over_x(x: float) -> float:
    return 1.0 if abs(x) < 1e-12 else float(np.log1p(x) / x)


@dataclass(frozen=True)
class ExactSteadyState:
    """The steady profile phi(z_hat) with Pe(phi) = a + b (1 - phi) and depth mean K.

    Attributes
    ----------
    a, b
        Pe at phi = 1 and the increase of Pe from phi = 1 to phi = 0.
    small_fraction
        K.
    z0
        Offset with z_hat = z0 - G(phi) (solved from the mass condition).
    """

    a: float
    b: float
    small_fraction: float
    z0: float

    @property
    def c(self) -> float:
        return self.a + self.b

    # ------------------------------------------------------------------ G and its inverse
    def G(self, u: Array) -> Array:
        """G as a function of u = logit(phi)."""
        a, b, c = self.a, self.b, self.c
        log_phi = -np.logaddexp(0.0, -u)
        log_1mphi = -np.logaddexp(0.0, u)
        return log_phi / c - log_1mphi / a + (b / (a * c)) * np.log(c - b * expit(u))

    def _H(self, u: Array) -> Array:
        return (np.log(self.c - self.b * expit(u)) + np.logaddexp(0.0, u)) / self.a

    def logit(self, z_hat: ArrayLike) -> Array:
        """u = logit(phi) at z_hat, by Newton on the convex, increasing G(u) = z0 - z_hat."""
        w = self.z0 - np.asarray(z_hat, dtype=float)
        a, c = self.a, self.c
        u = np.where(w > 0, a * w, c * w)  # the asymptotes of G
        for _ in range(200):
            du = (self.G(u) - w) * (c - self.b * expit(u))
            u = u - du
            if np.all(np.abs(du) <= 1e-14 * (1.0 + np.abs(u))):
                break
        return u

    def profile(self, z_hat: ArrayLike) -> Array:
        """phi_s(z_hat) at steady state."""
        return expit(self.logit(z_hat))

    def wall_values(self) -> tuple[float, float]:
        """(phi at z_hat = 0, phi at z_hat = 1)."""
        u = self.logit(np.array([0.0, 1.0]))
        return float(expit(u[0])), float(expit(u[1]))

    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid (Gauss-Legendre in each cell)."""
        x, w = np.polynomial.legendre.leggauss(n_gauss)
        zq = (np.arange(nz)[:, None] + 0.5 + 0.5 * x) / nz
        return 0.5 * (self.profile(zq.ravel()).reshape(nz, n_gauss) @ w)

    # ------------------------------------------------------------------ diagnostics
    @property
    def S_inf(self) -> float:
        """Exact steady degree of segregation S = Var(phi)/(K(1-K))."""
        phi0, phi1 = self.wall_values()
        k = self.small_fraction
        x = self.b * (phi0 - phi1) / (self.c - self.b * phi0)
        mixed = (phi0 - phi1) / (self.c - self.b * phi0) * _log1p_over_x(x)  # int phi(1-phi)
        return 1.0 - mixed / (k * (1.0 - k))

    def mixing_layer(self) -> tuple[float, float, float]:
        """Exact curvature edges (z1, z2, delta_m), with the same wall rule as the discrete one."""
        b, c = self.b, self.c
        # g(phi) = (c - b phi)(phi - phi^2) as a polynomial in phi (increasing powers)
        g = P.polymul([c, -b], [0.0, 1.0, -1.0])
        gp = P.polyder(g)
        quartic = P.polyder(P.polymul(g, g), 2)
        roots = [r.real for r in P.polyroots(quartic) if abs(r.imag) < 1e-12 and 0 < r.real < 1]
        steep = [r.real for r in P.polyroots(gp) if abs(r.imag) < 1e-12 and 0 < r.real < 1]
        phi_c = max(steep, key=lambda r: P.polyval(r, g))
        phi0, phi1 = self.wall_values()

        def curvature(phi: float) -> float:  # |phi''| = |g g'|
            return abs(P.polyval(phi, g) * P.polyval(phi, gp))

        def z_of(phi: float) -> float:
            return float(self.z0 - self.G(np.log(phi) - np.log1p(-phi)))

        # lower edge: phi between phi_c and phi0 (bottom wall); upper: between phi1 and phi_c
        z1, z2 = 0.0, 1.0
        lower = [r for r in roots if phi_c < r < phi0]
        if lower:
            r = max(lower, key=curvature)
            if curvature(r) > curvature(phi0):
                z1 = z_of(r)
        upper = [r for r in roots if phi1 < r < phi_c]
        if upper:
            r = max(upper, key=curvature)
            if curvature(r) > curvature(phi1):
                z2 = z_of(r)
        return z1, z2, z2 - z1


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


class SeparableSteadyState:
    """Exact steady state for Pe = kappa(phi) pi(z)^m on the flowing interval [z_lo, 1].

    Parameters
    ----------
    closure
        The closure (gives kappa, G and the depth factor).
    mass
        int_{z_lo}^1 phi dz_hat that the steady state must hold.
    z_lo
        Bottom of the flowing region (0 unless ``shear=mu_i`` leaves a static base).
    frozen
        Cell averages of the initial state (kept below z_lo), or None.
    """

    def __init__(
        self, closure: Closure, mass: float, z_lo: float = 0.0, frozen: Array | None = None
    ) -> None:
        self.closure = closure
        self.mass = float(mass)
        self.z_lo = float(z_lo)
        self.frozen = None if frozen is None else np.asarray(frozen, dtype=float)
        kap = closure.kappa(np.array([0.0, 1.0]))
        self._k0, self._k1 = float(kap[0]), float(kap[1])
        self._pe_max = closure.kappa_max()
        n_panels = int(min(max(400, 2.0 * self._pe_max), 200_000))
        self._zq, self._wq = _gauss_panels(self.z_lo, 1.0, n_panels)
        self._pi_q = closure.depth_integral(self._zq)
        self._u_q: Array | None = None
        self.z0 = self._solve_mass()

    # ------------------------------------------------------------------ profile
    def _logit_of_w(self, w: ArrayLike, guess: Array | None = None) -> Array:
        """u with G(u) = w (Newton, damped so that |G(u) - w| never grows)."""
        c = self.closure
        w = np.asarray(w, dtype=float)
        fin = np.isfinite(w)
        if guess is None:
            # start from the asymptotes G ~ u/kappa(1) (u -> inf), u/kappa(0) (u -> -inf)
            g0 = float(c.steady_G(np.array([0.0]))[0])
            u = np.where(w > g0, self._k1 * (w - g0), self._k0 * (w - g0))
        else:
            u = guess.copy()
        u = np.where(fin, u, w)  # w = -inf (p = 0 at the top): phi = 0
        uf, wf = u[fin], w[fin]
        res = c.steady_G(uf) - wf
        for _ in range(100):
            step = res * c.kappa(expit(uf))
            trial = uf - step
            new = c.steady_G(trial) - wf
            worse = np.abs(new) > np.abs(res)
            for _ in range(40):
                if not np.any(worse):
                    break
                step = np.where(worse, 0.5 * step, step)
                trial = np.where(worse, uf - step, trial)
                new = np.where(worse, c.steady_G(trial) - wf, new)
                worse = np.abs(new) > np.abs(res)
            uf, res = trial, new
            if np.all(np.abs(step) <= 1e-14 * (1.0 + np.abs(uf))):
                break
        u[fin] = uf
        return u

    def logit(self, z_hat: ArrayLike) -> Array:
        """u = logit(phi) on the flowing part (NaN below z_lo)."""
        z = np.asarray(z_hat, dtype=float)
        u = self._logit_of_w(self.z0 - self.closure.depth_integral(z))
        return np.where(z >= self.z_lo, u, np.nan)

    def profile(self, z_hat: ArrayLike) -> Array:
        """phi_s(z_hat) at steady state; below z_lo the initial cell averages (if given)."""
        z = np.asarray(z_hat, dtype=float)
        phi = expit(self.logit(z))
        if self.frozen is not None and self.z_lo > 0:
            n = self.frozen.size
            idx = np.clip((z * n).astype(int), 0, n - 1)
            phi = np.where(z < self.z_lo, self.frozen[idx], phi)
        return phi

    def wall_values(self) -> tuple[float, float]:
        """(phi at the bottom of the flowing region, phi at z_hat = 1)."""
        phi = self.profile(np.array([self.z_lo, 1.0]))
        return float(phi[0]), float(phi[1])

    def _mass_of(self, z0: float) -> float:
        u = self._logit_of_w(z0 - self._pi_q, self._u_q)
        self._u_q = np.where(np.isfinite(u), u, -745.0)
        return float(np.sum(self._wq * expit(u)))

    def _solve_mass(self) -> float:
        length = 1.0 - self.z_lo
        tol = 1e-13 * length
        if self.mass <= tol or self.mass >= length - tol:
            # the flowing region holds one species only: phi = 0 or 1 there, nothing moves
            if not (-tol <= self.mass <= length + tol):
                raise ValueError(f"flowing-region mass {self.mass:g} outside [0, {length:g}]")
            return -math.inf if self.mass <= tol else math.inf

        def err(z0: float) -> float:
            return self._mass_of(z0) - self.mass

        lo, hi = -1.0, 2.0
        while err(lo) > 0:
            lo *= 2.0
        while err(hi) < 0:
            hi *= 2.0
        z0 = float(brentq(err, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500))
        self._mass_of(z0)  # leave the quadrature state at the solution
        return z0

    # ------------------------------------------------------------------ diagnostics
    def cell_averages(self, nz: int, n_gauss: int = 8) -> Array:
        """Exact cell averages on an nz grid (the finite-volume solution's unknowns)."""
        x, w = np.polynomial.legendre.leggauss(n_gauss)
        dz = 1.0 / nz
        a = np.maximum(np.arange(nz) * dz, self.z_lo)
        b = np.maximum((np.arange(nz) + 1) * dz, self.z_lo)
        zq = 0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * x
        flowing = 0.5 * (b - a) * (self.profile(zq.ravel()).reshape(nz, n_gauss) @ w)
        if self.z_lo > 0:
            frac = _length_below(nz, self.z_lo)
            base = self.frozen if self.frozen is not None else np.full(nz, np.nan)
            if base.size != nz:
                raise ValueError(f"the frozen base is on {base.size} cells, not {nz}")
            flowing = flowing + frac * base
        return flowing / dz

    @property
    def S_inf(self) -> float:
        """Exact steady degree of segregation Var(phi)/(K(1-K)) over the whole layer."""
        phi = expit(self._logit_of_w(self.z0 - self._pi_q, self._u_q))
        m1 = float(np.sum(self._wq * phi))
        m2 = float(np.sum(self._wq * phi**2))
        if self.z_lo > 0 and self.frozen is not None:
            part = _length_below(self.frozen.size, self.z_lo)
            m1 += float(np.sum(part * self.frozen))
            m2 += float(np.sum(part * self.frozen**2))
        k = self.closure.params.small_fraction
        return (m2 - m1**2) / (k * (1.0 - k))

    def _g_derivs(self, phi: Array) -> tuple[Array, Array, Array]:
        # g = kappa phi (1 - phi); kappa is a low-order rational function, differenced in phi
        c = self.closure
        h = 1e-4
        k = c.kappa(phi)
        kp = (c.kappa(phi + h) - c.kappa(phi - h)) / (2 * h)
        kpp = (c.kappa(phi + h) - 2 * k + c.kappa(phi - h)) / h**2
        q, qp = phi * (1 - phi), 1 - 2 * phi
        return k * q, kp * q + k * qp, kpp * q + 2 * kp * qp - 2.0 * k

    def _derivatives(self, z: Array) -> tuple[Array, Array, Array]:
        """(phi', phi'', phi''') of the exact profile at z (flowing part)."""
        c = self.closure
        phi = self.profile(z)
        g, gp, gpp = self._g_derivs(phi)
        if c.pressure_exponent:
            p, pp, ppp = c.pressure_profile.pi_derivatives(z)
        else:
            p, pp, ppp = np.ones_like(z), np.zeros_like(z), np.zeros_like(z)
        d1 = -p * g
        d2 = -pp * g + p**2 * g * gp
        d3 = -ppp * g + 3 * p * pp * g * gp - p**3 * g * (gp**2 + g * gpp)
        return d1, d2, d3

    def mixing_layer(self) -> tuple[float, float, float]:
        """Exact curvature edges (z1, z2, delta_m): the extrema of phi'' of largest magnitude
        either side of the steepest point, with the wall rule of
        :func:`~granmix.diagnostics.mixing_layer` (an edge weaker than the wall's curvature sits
        on the wall)."""
        if not math.isfinite(self.z0):  # one species only: a sharp interface at z_lo
            return self.z_lo, self.z_lo, 0.0
        top = 1.0 - 1e-9 if self.closure.pressure_profile.singular_top else 1.0
        n = int(min(max(4000, 40.0 * self._pe_max), 400_000))
        z = np.linspace(self.z_lo, top, n)
        d1, _, d3 = self._derivatives(z)
        j = int(np.argmax(np.abs(d1)))
        if j in (0, z.size - 1):  # steepest at a wall: a boundary layer, the layer spans
            return self.z_lo, 1.0, 1.0 - self.z_lo
        z_c = z[j]

        def third(x: float) -> float:
            return float(self._derivatives(np.array([x]))[2][0])

        def curv(x: float) -> float:
            return abs(float(self._derivatives(np.array([x]))[1][0]))

        sign = np.sign(d3)
        roots = [
            brentq(third, z[i], z[i + 1], xtol=1e-14)
            for i in np.flatnonzero(sign[:-1] * sign[1:] < 0)
        ]
        edges = []
        for side, wall, wall_z in (
            ([r for r in roots if r < z_c], z[0], self.z_lo),
            ([r for r in roots if r > z_c], z[-1], 1.0),
        ):
            if not side:
                edges.append(wall_z)
                continue
            r = max(side, key=curv)
            edges.append(r if curv(r) > curv(wall) else wall_z)
        return edges[0], edges[1], edges[1] - edges[0]


def exact_steady_state(
    closure: Closure, phi0: ArrayLike | None = None
) -> ExactSteadyState | SeparableSteadyState | None:
    """The exact steady state of ``closure``, or ``None`` when there is none to give.

    :class:`ExactSteadyState` (all in closed form) for the a + b (1 - phi) closures at uniform
    pressure; :class:`SeparableSteadyState` for depth-dependent pressure and other closures.
    ``None`` when R_d = 1 (uniform phi = K), or when a user shear profile vanishes somewhere
    (each flowing segment would keep its own initial mass). With ``shear=mu_i`` and a static
    base, ``phi0`` (the initial cell averages) is needed: the base keeps them.
    """
    params = closure.params
    if closure.kappa_max() <= 0.0:
        return None  # R_d = 1: no segregation, the steady state is uniform phi = K
    if params.shear == "profile" and np.min(closure.shear_rate(np.linspace(0, 1, 2049))) <= 0:
        return None
    z_lo = float(getattr(closure.shear_profile, "z_yield", 0.0))
    uniform = closure.pressure_exponent == 0 or params.pressure == "uniform"
    if uniform and z_lo == 0.0 and closure.name in ("trewhela2021", "constant"):
        return _closed_form(closure)
    if z_lo == 0.0:
        return SeparableSteadyState(closure, params.small_fraction)
    if phi0 is None:
        raise ValueError(
            f"shear=mu_i leaves a static base below z_hat = {z_lo:.4g}; its steady state "
            "depends on the initial profile (pass phi0)"
        )
    phi0 = np.asarray(phi0, dtype=float)
    above = 1.0 / phi0.size - _length_below(phi0.size, z_lo)
    return SeparableSteadyState(closure, float(np.sum(above * phi0)), z_lo, phi0)


def _closed_form(closure: Closure) -> ExactSteadyState:
    a, b = closure.peclet_coefficients()
    mid = float(closure.kappa(np.array([0.5]))[0])
    if not np.isclose(mid, a + 0.5 * b, rtol=1e-12, atol=1e-300):
        raise NotImplementedError(f"closure {closure.name!r} is not of the form a + b (1 - phi)")
    k = closure.params.small_fraction
    trial = ExactSteadyState(a, b, k, 0.0)

    def mass_error(z0: float) -> float:
        st = ExactSteadyState(a, b, k, z0)
        u = st.logit(np.array([0.0, 1.0]))
        return float(st._H(u[0]) - st._H(u[1])) - k

    # z0 = G(phi_0); bracket it between the asymptotes of G
    lo, hi = float(trial.G(np.array(-60.0 - 2 * (a + b)))), float(trial.G(np.array(60.0 + 2 * a)))
    lo, hi = min(lo, -1.0), max(hi, 2.0)
    z0 = brentq(mass_error, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500)
    return ExactSteadyState(a, b, k, float(z0))
