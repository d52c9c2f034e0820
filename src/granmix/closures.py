"""Closures: the segregation velocity f_sl and the diffusivity D_sl as functions of (phi_s, z).

A closure turns a :class:`~granmix.params.Parameters` into two functions of the local small-grain
concentration ``phi`` and height ``z_hat = z/h``, each returned with its derivative in ``phi`` (the
model's analytic Jacobian needs it). Pressure and shear rate enter only through
:meth:`Closure.pressure` and :meth:`Closure.shear_rate`, so depth-dependent pressure or non-uniform
shear is a new closure (or profile), not a rewrite of the model.

This module is the one place where the physics formulas of Section 2 live.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import Parameters

__all__ = [
    "peclet_prefactor",
    "Closure",
    "Trewhela2021",
    "ConstantClosure",
    "CLOSURE_REGISTRY",
    "make_closure",
]

Array = NDArray[np.float64]


def peclet_prefactor(params: Parameters) -> float:
    """P0 = B rho_* g h / (A p0); at uniform pressure eq. (Peclet) is P0 [(R-1) + E (1-phi)(R-1)^2].

    With h from Section 2, P0 = B (mu_w/mu1 - 1)/(A Phi) does not depend on g, p0 or rho_*.
    """
    return params.B * params.rho_grain * params.g * params.layer_height / (params.A * params.p0)


class Closure(ABC):
    """Base class: f_sl(phi, z) [m s-1] and D_sl(phi, z) [m2 s-1] with their phi-derivatives."""

    name: ClassVar[str]
    #: True when, at uniform pressure, Pe(phi) = a + b (1 - phi) (see :meth:`peclet_coefficients`).
    exact_steady_state: ClassVar[bool] = True

    def __init__(self, params: Parameters) -> None:
        self.params = params

    # Profiles: uniform in the paper's runs (p = p0, gdot = u0/h).
    def pressure(self, z_hat: ArrayLike) -> Array:
        """Pressure p(z) [Pa]; uniform p0 (the paper's simulations)."""
        return np.full(np.shape(z_hat), self.params.p0)

    def shear_rate(self, z_hat: ArrayLike) -> Array:
        """Shear rate gdot(z) [s-1]; uniform u0/h (the paper's simulations)."""
        return np.full(np.shape(z_hat), self.params.shear_rate)

    @abstractmethod
    def velocity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        """Segregation velocity scale f_sl [m s-1] and d f_sl / d phi."""

    @abstractmethod
    def diffusivity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        """Diffusivity D_sl [m2 s-1] and d D_sl / d phi."""

    def coefficients(
        self, phi: ArrayLike, z_hat: ArrayLike, derivatives: bool = True
    ) -> tuple[Array, Array | None, Array, Array | None]:
        """(f_sl, d f_sl/d phi, D_sl, d D_sl/d phi); the derivatives are None if not asked for.

        The model calls this once per right-hand side; closures may fuse the two evaluations.
        """
        f, df = self.velocity(phi, z_hat)
        d, dd = self.diffusivity(phi, z_hat)
        return (f, df, d, dd) if derivatives else (f, None, d, None)

    def fast_form(self, z_hat: ArrayLike) -> tuple[Array, Array, float, float, float] | None:
        """(F(z), D(z), chi, w0, w1) such that f_sl = F (1 - chi phi)^2 [w0 + w1 (1 - phi)] and
        D_sl = D (1 - chi phi)^2, for the compiled engine; None if the closure has another form.
        """
        return None

    # ------------------------------------------------------------------ derived
    def peclet(self, phi: ArrayLike, z_hat: ArrayLike = 0.5) -> Array:
        """Local Peclet number Pe = h f_sl / D_sl, eq. (Peclet)."""
        f, _ = self.velocity(phi, z_hat)
        d, _ = self.diffusivity(phi, z_hat)
        return self.params.layer_height * f / d

    @property
    def f_ref(self) -> float:
        """Reference segregation velocity f_sl(phi = K) [m s-1], which defines t_hat = t f_ref/h."""
        k = self.params.small_fraction
        return float(self.velocity(np.array([k]), np.array([0.5]))[0][0])

    @property
    def D_ref(self) -> float:
        """Reference diffusivity D_sl(phi = K) [m2 s-1], which defines t_D = t D_ref / h^2."""
        k = self.params.small_fraction
        return float(self.diffusivity(np.array([k]), np.array([0.5]))[0][0])

    @property
    def Pe(self) -> float:
        """The Peclet number reported for a run: eq. (Peclet) at phi_s = K."""
        return float(self.peclet(np.array([self.params.small_fraction]))[0])

    def peclet_coefficients(self) -> tuple[float, float]:
        """(a, b) with Pe(phi) = a + b (1 - phi) at uniform pressure (the exact steady state)."""
        pe0 = float(self.peclet(np.array([1.0]))[0])
        pe1 = float(self.peclet(np.array([0.0]))[0])
        b = pe1 - pe0
        # a b of round-off size (E = 0) would make the exact state's polynomials ill-posed
        return pe0, 0.0 if abs(b) <= 1e-12 * abs(pe0) else b

    def pe_max(self, nz: int = 0) -> float:
        """Largest local Peclet number over phi in [0, 1] and the layer (sets the cell Peclet)."""
        z = np.linspace(0.0, 1.0, max(nz + 1, 33))
        phi = np.linspace(0.0, 1.0, 33)
        pz, pp = np.meshgrid(z, phi)
        return float(np.max(self.peclet(pp, pz)))


class Trewhela2021(Closure):
    r"""Trewhela, Ancey & Gray (2021) segregation velocity with collisional diffusion (Section 2).

    .. math::
        f_{sl} = \frac{B \rho_* g \dot\gamma \bar d^2}{p}
                 \left[(R_d - 1) + E (1 - \phi_s)(R_d - 1)^2\right], \qquad
        D_{sl} = A \dot\gamma \bar d^2, \qquad \bar d = (1 - \chi_d \phi_s) d_l,

    with chi_d = (R_d - 1)/R_d. Their ratio gives eq. (Peclet).
    """

    name = "trewhela2021"

    def _dbar(self, phi: Array) -> tuple[Array, float]:
        p = self.params
        return (1.0 - p.chi_d * phi) * p.d_large, -p.chi_d * p.d_large

    def velocity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        p = self.params
        phi = np.asarray(phi, dtype=float)
        r1 = p.size_ratio - 1.0
        w = r1 + p.E * (1.0 - phi) * r1**2
        dw = -p.E * r1**2
        dbar, ddbar = self._dbar(phi)
        pref = p.B * p.rho_grain * p.g * self.shear_rate(z_hat) / self.pressure(z_hat)
        f = pref * dbar**2 * w
        df = pref * (2.0 * dbar * ddbar * w + dbar**2 * dw)
        return f, df

    def diffusivity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        p = self.params
        phi = np.asarray(phi, dtype=float)
        dbar, ddbar = self._dbar(phi)
        gd = p.A * self.shear_rate(z_hat)
        return gd * dbar**2, 2.0 * gd * dbar * ddbar

    def peclet_coefficients(self) -> tuple[float, float]:
        # eq. (Peclet) at uniform pressure: Pe = P0 [(R_d-1) + E (R_d-1)^2 (1-phi)]; a test holds
        # this equal to the ratio h f_sl / D_sl of the general path
        p = self.params
        p0, r1 = peclet_prefactor(p), p.size_ratio - 1.0
        return p0 * r1, p0 * p.E * r1**2

    def fast_form(self, z_hat: ArrayLike) -> tuple[Array, Array, float, float, float] | None:
        p = self.params
        r1 = p.size_ratio - 1.0
        gdot = self.shear_rate(z_hat)
        f = p.B * p.rho_grain * p.g * gdot * p.d_large**2 / self.pressure(z_hat)
        return f, p.A * gdot * p.d_large**2, p.chi_d, r1, p.E * r1**2

    def coefficients(
        self, phi: ArrayLike, z_hat: ArrayLike, derivatives: bool = True
    ) -> tuple[Array, Array | None, Array, Array | None]:
        # fused: one dbar^2 and one evaluation of the profiles (the rhs hot path)
        if derivatives or type(self) is not Trewhela2021:
            return super().coefficients(phi, z_hat, derivatives)
        p = self.params
        phi = np.asarray(phi, dtype=float)
        r1 = p.size_ratio - 1.0
        gdot = self.shear_rate(z_hat)
        dbar2 = ((1.0 - p.chi_d * phi) * p.d_large) ** 2
        d = (p.A * gdot) * dbar2
        f = (p.B * p.rho_grain * p.g * gdot / self.pressure(z_hat)) * dbar2
        f *= r1 + (p.E * r1**2) * (1.0 - phi)
        return f, None, d, None


class ConstantClosure(Trewhela2021):
    """Constant coefficients: f_sl and D_sl of :class:`Trewhela2021` frozen at phi_s = K.

    With uniform pressure and shear, the equation becomes viscous Burgers (Gray & Chugunov 2006)
    with Pe = Pe(K), which has exact Cole–Hopf solutions. Setting ``E = 0`` gives the classical
    form Pe = B rho g h (R_d - 1)/(A p0).
    """

    name = "constant"

    def velocity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        shape = np.broadcast(np.asarray(phi), np.asarray(z_hat)).shape
        k = np.full(shape, self.params.small_fraction)
        f, _ = super().velocity(k, np.broadcast_to(z_hat, shape))
        return f, np.zeros(shape)

    def diffusivity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        shape = np.broadcast(np.asarray(phi), np.asarray(z_hat)).shape
        k = np.full(shape, self.params.small_fraction)
        d, _ = super().diffusivity(k, np.broadcast_to(z_hat, shape))
        return d, np.zeros(shape)

    def peclet_coefficients(self) -> tuple[float, float]:
        a, b = super().peclet_coefficients()
        return a + b * (1.0 - self.params.small_fraction), 0.0

    def fast_form(self, z_hat: ArrayLike) -> tuple[Array, Array, float, float, float] | None:
        z = np.asarray(z_hat, dtype=float)
        f, _ = self.velocity(np.zeros_like(z), z)
        d, _ = self.diffusivity(np.zeros_like(z), z)
        return f, d, 0.0, 1.0, 0.0


#: name -> closure class; every closure here is run through the same tests.
CLOSURE_REGISTRY: dict[str, type[Closure]] = {
    Trewhela2021.name: Trewhela2021,
    ConstantClosure.name: ConstantClosure,
}


def make_closure(params: Parameters) -> Closure:
    """The closure named by ``params.closure``."""
    return CLOSURE_REGISTRY[params.closure](params)
