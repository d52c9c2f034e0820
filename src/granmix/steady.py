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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import expit

from .closures import Closure

__all__ = ["ExactSteadyState", "exact_steady_state"]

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


def exact_steady_state(closure: Closure) -> ExactSteadyState | None:
    """The exact steady state of ``closure`` (uniform pressure), or ``None`` when R_d = 1.

    Raises ``NotImplementedError`` for a closure whose Pe is not of the form a + b (1 - phi)
    (checked at phi = 1/2).
    """
    a, b = closure.peclet_coefficients()
    mid = float(closure.peclet(np.array([0.5]))[0])
    if not np.isclose(mid, a + 0.5 * b, rtol=1e-12, atol=1e-300):
        raise NotImplementedError(f"closure {closure.name!r} has no closed-form steady state")
    k = closure.params.small_fraction
    if a <= 0.0:
        return None  # R_d = 1: no segregation, the steady state is uniform phi = K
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
