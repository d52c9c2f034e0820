r"""Closures: the segregation velocity f_sl and the diffusivity D_sl as functions of (phi_s, z).

A closure turns a :class:`~granmix.params.Parameters` into two functions of the local small-grain
concentration ``phi`` and height ``z_hat = z/h``, each returned with its derivative in ``phi`` (the
model's analytic Jacobian needs it). Pressure and shear rate enter only through the profiles of
:mod:`granmix.profiles` (``Parameters.pressure`` and ``Parameters.shear``), so depth-dependent
pressure or non-uniform shear is a parameter, not a rewrite of the model.

Every closure here has a local Peclet number that factorises,

.. math::  Pe(\phi, \hat z) = \frac{h f_{sl}}{D_{sl}} = \kappa(\phi)\,\pi(\hat z)^m,
           \qquad \pi = p_0 / p(\hat z),

with m = 1 when f_sl scales as 1/p (Trewhela 2021, constant) and m = 0 when it does not
(Schlick 2015); the shear rate cancels. :mod:`granmix.exact.steady` uses this to give exact steady
states for every pressure and shear profile.

Reference scales: f_ref and D_ref (which define t_hat = t f_ref/h and t_D = t D_ref/h^2) are the
closure at phi_s = K with p = p0 and gdot = u0/h, whatever the profiles.

A closure says what it can do: :meth:`Closure.peclet_form` (kappa and the steady antiderivative G
in a form the exact solver stacks over cases; :class:`LinearPeclet` for Pe = a + b (1 - phi),
whose steady state is closed form), :meth:`Closure.depth_form` (pi^m), the properties
:attr:`~Closure.segregates`, :attr:`~Closure.has_exact_steady_state`,
:attr:`~Closure.has_closed_form_steady_state` and :attr:`~Closure.follows_eq_peclet`, and
:meth:`Closure.fast_form` (the compiled engine's form, or None). Nothing dispatches on names.

The registry (:data:`CLOSURE_REGISTRY`) is the list every test runs over; a new closure is a small
subclass with ``_velocity``, ``_diffusivity``, ``fast_form`` and ``steady_G`` (or
``_peclet_form``).

This module is the one place where the physics formulas of Section 2 live.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal, NamedTuple, cast, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from .params import ParameterError, Parameters
from .profiles import (
    DepthFactor,
    PressureProfile,
    ShearData,
    ShearProfile,
    make_pressure,
    make_shear,
)

__all__ = [
    "peclet_prefactor",
    "FastClosure",
    "PecletForm",
    "LinearPeclet",
    "SchlickPeclet",
    "Closure",
    "Trewhela2021",
    "ConstantClosure",
    "Schlick2015",
    "CLOSURE_REGISTRY",
    "make_closure",
]

Array = NDArray[np.float64]
#: integer positions of cases in a stacked form (see :meth:`PecletForm.take`)
Index = NDArray[np.intp]


def peclet_prefactor(params: Parameters) -> float:
    """P0 = B rho_* g h / (A p0); at uniform pressure eq. (Peclet) is P0 [(R-1) + E (1-phi)(R-1)^2].

    With h from Section 2, P0 = B (mu_w/mu1 - 1)/(A Phi) does not depend on g, p0 or rho_*.
    """
    return params.B * params.rho_grain * params.g * params.layer_height / (params.A * params.p0)


class FastClosure(NamedTuple):
    """A closure in the compiled engine's form: f_sl = F (1 - chi_s phi)^2 [w0 + w1 (1 - phi)],
    D_sl = D (1 - chi_d phi)^2 (see :class:`~granmix.model.FastForm`)."""

    F: Array  #: velocity scale F(z) [m s-1] at the heights asked for
    D: Array  #: diffusivity scale D(z) [m2 s-1]
    chi_s: float
    chi_d: float
    w0: float
    w1: float


# ------------------------------------------------------------------ Peclet forms
def _log_phi(u: Array) -> tuple[Array, Array]:
    """(ln phi, phi) at u = logit(phi), from one exp and one log1p (no overflow for any u)."""
    e = np.exp(-np.abs(u))
    return np.minimum(u, 0.0) - np.log1p(e), np.where(u >= 0, 1.0, e) / (1.0 + e)


class PecletForm(ABC):
    r"""kappa(phi) of Pe = kappa(phi) pi(z)^m and the steady antiderivative G, for one case or many.

    At steady state the zero-flux condition is d phi/dz = -pi^m kappa(phi) phi (1 - phi), so
    with u = logit(phi), du/dz = -pi^m kappa and the profile is G(u) = z0 - Pi(z) with

    .. math::  G(u) = \int \frac{du}{\kappa(\phi(u))}, \qquad \frac{dG}{du} = \frac{1}{\kappa}.

    The parameters of a form are arrays, 0-d for one case or one value per case (first axis);
    :meth:`take` picks cases (with any index shape, to broadcast against the arguments) and
    :meth:`stack` joins forms with equal :attr:`stack_key`.
    """

    #: kappa = a + b (1 - phi): the steady mass, S_inf and mixing-layer edges are closed forms
    closed_form: ClassVar[bool] = False
    #: kappa is monotone in phi, so G is convex or concave in u and plain Newton converges from
    #: any start (otherwise the exact solver damps its steps)
    monotone: ClassVar[bool] = True

    @abstractmethod
    def G(self, u: Array) -> Array:
        """G(u), u = logit(phi)."""

    @abstractmethod
    def kappa(self, phi: ArrayLike) -> Array:
        """kappa(phi) = h f_sl / D_sl at p = p0."""

    def G_kappa(self, u: Array) -> tuple[Array, Array]:
        """(G(u), kappa(phi(u))): a Newton step for G(u) = w is (G - w) kappa."""
        return self.G(u), self.kappa(expit(u))

    def kappa_derivatives(self, phi: Array) -> tuple[Array, Array, Array]:
        """(kappa, dkappa/dphi, d2kappa/dphi2) (default: central differences, h = 1e-4)."""
        h = 1e-4
        k, up, down = self.kappa(phi), self.kappa(phi + h), self.kappa(phi - h)
        return k, (up - down) / (2 * h), (up - 2 * k + down) / h**2

    def kappa_max(self) -> Array:
        """max of kappa over phi in [0, 1] (sampled at 33 points; kappa is monotone for the
        registry, so the ends are the extremes)."""
        phi = np.linspace(0.0, 1.0, 33).reshape((33,) + (1,) * np.ndim(self.kappa(0.5)))
        return np.max(self.kappa(phi), axis=0)

    @abstractmethod
    def take(self, index: Index) -> PecletForm:
        """The cases at ``index`` of a stacked form."""

    @classmethod
    @abstractmethod
    def stack(cls, forms: Sequence[PecletForm]) -> PecletForm:
        """Many cases in one (first axis = cases); all of ``forms`` share :attr:`stack_key`."""

    @property
    def stack_key(self) -> object:
        """Forms with equal keys can be stacked into one."""
        return type(self)


@dataclass(frozen=True)
class LinearPeclet(PecletForm):
    r"""kappa(phi) = a + b (1 - phi), c = a + b = kappa(0): eq. (Peclet) at p = p0, with
    a = P0 (R_d - 1) and b = P0 E (R_d - 1)^2 (b = 0 for the constant closure).

    Its steady state at uniform pressure is closed form (:mod:`granmix.exact.steady`).
    """

    a: Array
    b: Array
    closed_form: ClassVar[bool] = True

    def G(self, u: Array) -> Array:
        r"""The steady antiderivative, the logit of eq. (phisan) with the E feedback:

        .. math::  G = \frac{\ln\phi}{c} - \frac{\ln(1-\phi)}{a} + \frac{b}{ac}\ln(c - b\phi)
                 = \frac{u}{a} + \frac{b}{ac}\left[\ln(c - b\phi) - \ln\phi\right],

        which is u/a when b = 0 (then Pe is constant and the profile is eq. (phisan)). dG/du
        lies in [1/c, 1/a] and G is convex in u.
        """
        return self.G_kappa(u)[0]

    def G_kappa(self, u: Array) -> tuple[Array, Array]:
        a, b = self.a, self.b
        c = a + b
        log_phi, phi = _log_phi(u)
        kap = c - b * phi
        return u * (1.0 / a) + (b / (a * c)) * (np.log(kap) - log_phi), kap

    def kappa(self, phi: ArrayLike) -> Array:
        return self.a + self.b * (1.0 - np.asarray(phi, dtype=float))

    def kappa_derivatives(self, phi: Array) -> tuple[Array, Array, Array]:
        k = self.kappa(phi)
        return k, np.broadcast_to(-self.b, k.shape), np.zeros_like(k)

    def kappa_max(self) -> Array:
        return np.maximum(self.a, self.a + self.b)

    def mass_antiderivative(self, u: Array) -> Array:
        r"""H(u) = (1/a) ln[(c - b phi)/(1 - phi)]: int phi dz = H(u(0)) - H(u(1))."""
        return (np.log(self.a + self.b - self.b * expit(u)) + np.logaddexp(0.0, u)) / self.a

    def mixed_integral(self, phi0: Array, phi1: Array) -> Array:
        r"""int_0^1 phi (1 - phi) dz = (1/b) ln[(c - b phi1)/(c - b phi0)] between the wall values
        phi0 = phi(0), phi1 = phi(1) (because phi' = -kappa phi (1 - phi)), written without
        cancellation as (phi0 - phi1)/(c - b phi0) ln(1 + x)/x, x = b (phi0 - phi1)/(c - b phi0)
        (= (phi0 - phi1)/a when b = 0, the logistic)."""
        den = self.a + self.b - self.b * phi0
        x = self.b * (phi0 - phi1) / den
        ratio = np.where(np.abs(x) < 1e-12, 1.0, np.log1p(x) / np.where(x == 0, 1.0, x))
        return (phi0 - phi1) / den * ratio

    def take(self, index: Index) -> LinearPeclet:
        return LinearPeclet(self.a[index], self.b[index])

    @classmethod
    def stack(cls, forms: Sequence[PecletForm]) -> LinearPeclet:
        same = cast("Sequence[LinearPeclet]", forms)  # one stack_key: all are LinearPeclet
        return cls(np.array([f.a for f in same]), np.array([f.b for f in same]))


@dataclass(frozen=True)
class SchlickPeclet(PecletForm):
    r"""kappa(phi) = P / (1 - chi phi)^2 with P = h C_s d_s ln(R_d)/(A d_l^2) and chi = chi_d."""

    P: Array
    chi: Array

    def G(self, u: Array) -> Array:
        r"""1/kappa = (1 - chi phi)^2/P and (1 - chi phi)^2/(phi (1 - phi)) = 1/phi
        + (1 - chi)^2/(1 - phi) - chi^2, so

        .. math::  G = [\ln\phi - (1 - \chi)^2 \ln(1 - \phi) - \chi^2 \phi] / P.
        """
        log_phi, phi = _log_phi(u)
        chi = self.chi
        return (log_phi - (1.0 - chi) ** 2 * (log_phi - u) - chi**2 * phi) / self.P

    def kappa(self, phi: ArrayLike) -> Array:
        return self.P / (1.0 - self.chi * np.asarray(phi, dtype=float)) ** 2

    def kappa_derivatives(self, phi: Array) -> tuple[Array, Array, Array]:
        inv = 1.0 / (1.0 - self.chi * phi)
        k = self.P * inv**2
        return k, 2.0 * self.chi * k * inv, 6.0 * self.chi**2 * k * inv**2

    def take(self, index: Index) -> SchlickPeclet:
        return SchlickPeclet(self.P[index], self.chi[index])

    @classmethod
    def stack(cls, forms: Sequence[PecletForm]) -> SchlickPeclet:
        same = cast("Sequence[SchlickPeclet]", forms)  # one stack_key: all are SchlickPeclet
        return cls(np.array([f.P for f in same]), np.array([f.chi for f in same]))


class ClosurePeclet(PecletForm):
    """A closure's own ``kappa`` and ``steady_G`` as a form of one case (a closure that gives no
    stackable form of its own); the exact solver damps its Newton steps."""

    monotone: ClassVar[bool] = False

    def __init__(self, closure: Closure) -> None:
        self.closure = closure

    def G(self, u: Array) -> Array:
        return self.closure.steady_G(u)

    def kappa(self, phi: ArrayLike) -> Array:
        return self.closure.kappa(phi)

    def take(self, index: Index) -> ClosurePeclet:
        return self

    @classmethod
    def stack(cls, forms: Sequence[PecletForm]) -> PecletForm:
        if len(forms) != 1:
            raise ValueError("a closure's own form holds one case")
        return forms[0]

    @property
    def stack_key(self) -> object:
        return id(self.closure)


class Closure(ABC):
    """Base class: f_sl(phi, z) [m s-1] and D_sl(phi, z) [m2 s-1] with their phi-derivatives.

    Parameters
    ----------
    params
        The parameters (their ``pressure`` and ``shear`` name the profiles).
    shear_profile
        User data for ``shear=profile`` (see :class:`~granmix.profiles.UserShear`).
    """

    name: ClassVar[str]
    #: Pe scales as (p0/p)^pressure_exponent (1: f_sl ~ 1/p; 0: no pressure dependence)
    pressure_exponent: ClassVar[int] = 1
    #: True when Pe(phi = K) at p = p0 is eq. (Peclet), P0 [(R_d - 1) + E (1 - K)(R_d - 1)^2], so
    #: that the critical size ratio solves the quadratic eq. (Rc)
    follows_eq_peclet: ClassVar[bool] = False

    def __init__(self, params: Parameters, shear_profile: ShearData | None = None) -> None:
        self.params = params
        self.pressure_profile: PressureProfile = make_pressure(params)
        self.shear_profile: ShearProfile = make_shear(params, self.pressure_profile, shear_profile)

    # ------------------------------------------------------------------ profiles
    def pressure(self, z_hat: ArrayLike) -> Array:
        """Pressure p(z) [Pa] (``Parameters.pressure``)."""
        return self.pressure_profile(z_hat)

    def shear_rate(self, z_hat: ArrayLike) -> Array:
        """Shear rate gdot(z) [s-1] (``Parameters.shear``)."""
        return self.shear_profile(z_hat)

    # ------------------------------------------------------------------ local physics
    @abstractmethod
    def _velocity(self, phi: Array, p: ArrayLike, gdot: ArrayLike) -> tuple[Array, Array]:
        """f_sl and d f_sl/d phi at local pressure p [Pa] and shear rate gdot [s-1]."""

    @abstractmethod
    def _diffusivity(self, phi: Array, gdot: ArrayLike) -> tuple[Array, Array]:
        """D_sl and d D_sl/d phi at local shear rate gdot [s-1]."""

    def velocity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        """Segregation velocity scale f_sl [m s-1] and d f_sl / d phi."""
        phi = np.asarray(phi, dtype=float)
        return self._velocity(phi, self.pressure(z_hat), self.shear_rate(z_hat))

    def diffusivity(self, phi: ArrayLike, z_hat: ArrayLike) -> tuple[Array, Array]:
        """Diffusivity D_sl [m2 s-1] and d D_sl / d phi."""
        phi = np.asarray(phi, dtype=float)
        return self._diffusivity(phi, self.shear_rate(z_hat))

    @overload
    def coefficients(
        self, phi: ArrayLike, z_hat: ArrayLike, derivatives: Literal[True] = ...
    ) -> tuple[Array, Array, Array, Array]: ...
    @overload
    def coefficients(
        self, phi: ArrayLike, z_hat: ArrayLike, derivatives: Literal[False]
    ) -> tuple[Array, None, Array, None]: ...
    @overload
    def coefficients(
        self, phi: ArrayLike, z_hat: ArrayLike, derivatives: bool
    ) -> tuple[Array, Array | None, Array, Array | None]: ...
    def coefficients(
        self, phi: ArrayLike, z_hat: ArrayLike, derivatives: bool = True
    ) -> tuple[Array, Array | None, Array, Array | None]:
        """(f_sl, d f_sl/d phi, D_sl, d D_sl/d phi); the derivatives are None if not asked for.

        The model calls this once per right-hand side, with the profiles evaluated once.
        """
        phi = np.asarray(phi, dtype=float)
        gdot = self.shear_rate(z_hat)
        f, df = self._velocity(phi, self.pressure(z_hat), gdot)
        d, dd = self._diffusivity(phi, gdot)
        return (f, df, d, dd) if derivatives else (f, None, d, None)

    @abstractmethod
    def fast_form(self, z_hat: ArrayLike) -> FastClosure | None:
        """The closure at heights ``z_hat`` in the compiled engine's form (:class:`FastClosure`:
        f_sl = F (1 - chi_s phi)^2 [w0 + w1 (1 - phi)], D_sl = D (1 - chi_d phi)^2); None for a
        closure of another form (the compiled engine then refuses it)."""

    # ------------------------------------------------------------------ Peclet number
    def kappa(self, phi: ArrayLike) -> Array:
        """The phi-factor of Pe: h f_sl / D_sl at p = p0 (any shear rate: it cancels)."""
        phi = np.asarray(phi, dtype=float)
        f, _ = self._velocity(phi, self.params.p0, 1.0)
        d, _ = self._diffusivity(phi, 1.0)
        return self.params.layer_height * f / d

    def peclet_form(self) -> PecletForm:
        """kappa and G as a :class:`PecletForm` (made once per closure by :meth:`_peclet_form`;
        the default is the closure's own ``kappa`` and ``steady_G``, one case)."""
        form = self.__dict__.get("_form")
        if form is None:
            form = self.__dict__["_form"] = self._peclet_form()
        return form

    def _peclet_form(self) -> PecletForm:
        return ClosurePeclet(self)

    def depth_form(self) -> DepthFactor:
        """pi(z)^m as a :class:`~granmix.profiles.DepthFactor`: the pressure profile's pi for
        m = 1, uniform for m = 0."""
        if self.pressure_exponent == 0:
            return DepthFactor.uniform()
        if self.pressure_exponent == 1:
            return self.pressure_profile.depth
        raise NotImplementedError(
            f"closure {self.name!r}: Pe ~ pi^{self.pressure_exponent} has no steady depth form"
        )

    @property
    def segregates(self) -> bool:
        """False when Pe = 0 for every phi (R_d = 1): nothing segregates, phi_s = K for ever."""
        return self.kappa_max() > 0.0

    @property
    def has_exact_steady_state(self) -> bool:
        """True when the grains flow on one interval [z_static, 1], so that zero flux there and
        the mass it holds fix the steady state; False where the shear rate vanishes inside it
        (each flowing part would keep its own mass)."""
        return self.shear_profile.flows_above_base

    @property
    def has_closed_form_steady_state(self) -> bool:
        """True when the steady state is closed form: kappa = a + b (1 - phi)
        (:class:`LinearPeclet`) with pi^m = 1 and the whole layer flowing."""
        shear = self.shear_profile
        return (
            self.peclet_form().closed_form
            and self.depth_form().is_uniform
            and shear.flows_above_base
            and not shear.has_static_base
        )

    def depth_factor(self, z_hat: ArrayLike) -> Array:
        """The z-factor of Pe, pi(z_hat)^m with pi = p0/p (``inf`` where p = 0)."""
        if self.pressure_exponent == 0:
            return np.ones(np.shape(z_hat))
        return self.pressure_profile.pi(z_hat) ** self.pressure_exponent

    @property
    def unbounded_peclet(self) -> bool:
        """True when Pe diverges at the top (p = 0 there and f_sl ~ 1/p): lithostatic pressure."""
        return self.pressure_profile.singular_top and self.pressure_exponent > 0

    def depth_integral(self, z_hat: ArrayLike) -> Array:
        """int_0^z_hat of :meth:`depth_factor` (the steady state's height coordinate)."""
        return self.depth_form().Pi(z_hat)

    def peclet(self, phi: ArrayLike, z_hat: ArrayLike = 0.5) -> Array:
        """Local Peclet number Pe = h f_sl / D_sl = kappa(phi) pi(z)^m, eq. (Peclet)/(Pe(z))."""
        return self.kappa(phi) * self.depth_factor(z_hat)

    def steady_G(self, u: Array) -> Array:
        """G(u) = int du / kappa(phi(u)), u = logit(phi): the steady state is G = z0 - Pi(z).

        A closure gives either this or a :meth:`_peclet_form` of its own (which then defines it).
        """
        form = self.peclet_form()
        if isinstance(form, ClosurePeclet):
            raise NotImplementedError(f"closure {self.name!r} gives neither steady_G nor a form")
        return form.G(np.asarray(u, dtype=float))

    @property
    def f_ref(self) -> float:
        """Reference segregation velocity f_sl(phi = K; p0, u0/h) [m s-1]: t_hat = t f_ref/h."""
        k = np.array([self.params.small_fraction])
        return float(self._velocity(k, self.params.p0, self.params.shear_rate)[0][0])

    @property
    def D_ref(self) -> float:
        """Reference diffusivity D_sl(phi = K; u0/h) [m2 s-1]: t_D = t D_ref / h^2."""
        k = np.array([self.params.small_fraction])
        return float(self._diffusivity(k, self.params.shear_rate)[0][0])

    @property
    def Pe(self) -> float:
        """The Peclet number reported for a run: eq. (Peclet) at phi_s = K and p = p0."""
        return float(self.kappa(np.array([self.params.small_fraction]))[0])

    def kappa_max(self) -> float:
        """max of kappa over phi in [0, 1] (:meth:`PecletForm.kappa_max`)."""
        return float(self.peclet_form().kappa_max())

    def pe_max(self, nz: int = 0) -> float:
        """Largest local Peclet number over phi in [0, 1] and the interior faces of an nz grid
        (the whole closed layer when nz = 0; ``inf`` if p = 0 at the top)."""
        z = np.linspace(0.0, 1.0, nz + 1)[1:-1] if nz > 1 else np.linspace(0.0, 1.0, 33)
        return self.kappa_max() * float(np.max(self.depth_factor(z)))


class Trewhela2021(Closure):
    r"""Trewhela, Ancey & Gray (2021) segregation velocity with collisional diffusion (Section 2).

    .. math::
        f_{sl} = \frac{B \rho_* g \dot\gamma \bar d^2}{p}
                 \left[(R_d - 1) + E (1 - \phi_s)(R_d - 1)^2\right], \qquad
        D_{sl} = A \dot\gamma \bar d^2, \qquad \bar d = (1 - \chi_d \phi_s) d_l,

    with chi_d = (R_d - 1)/R_d. Their ratio gives eq. (Peclet) (eq. (Pe(z)) for p(z)).

    Parameters
    ----------
    params : Parameters
        The parameters (``B``, ``E``, ``A`` and the grains; ``pressure``, ``shear``).
    shear_profile : optional
        User data for ``shear=profile``.
    """

    name = "trewhela2021"
    follows_eq_peclet = True

    def _dbar(self, phi: Array) -> tuple[Array, float]:
        p = self.params
        return (1.0 - p.chi_d * phi) * p.d_large, -p.chi_d * p.d_large

    def _velocity(self, phi: Array, p: ArrayLike, gdot: ArrayLike) -> tuple[Array, Array]:
        q = self.params
        r1 = q.size_ratio - 1.0
        w = r1 + q.E * (1.0 - phi) * r1**2
        dw = -q.E * r1**2
        dbar, ddbar = self._dbar(phi)
        pref = q.B * q.rho_grain * q.g * np.asarray(gdot) / np.asarray(p)
        return pref * dbar**2 * w, pref * (2.0 * dbar * ddbar * w + dbar**2 * dw)

    def _diffusivity(self, phi: Array, gdot: ArrayLike) -> tuple[Array, Array]:
        dbar, ddbar = self._dbar(phi)
        gd = self.params.A * np.asarray(gdot)
        return gd * dbar**2, 2.0 * gd * dbar * ddbar

    def kappa(self, phi: ArrayLike) -> Array:
        return self.peclet_form().kappa(phi)

    def peclet_coefficients(self) -> tuple[float, float]:
        """(a, b) with kappa(phi) = a + b (1 - phi)."""
        # eq. (Peclet) at p = p0: Pe = P0 [(R_d-1) + E (R_d-1)^2 (1-phi)]; a test holds this
        # equal to the ratio h f_sl / D_sl of the general path
        p = self.params
        p0, r1 = peclet_prefactor(p), p.size_ratio - 1.0
        return p0 * r1, p0 * p.E * r1**2

    def _peclet_form(self) -> LinearPeclet:
        a, b = self.peclet_coefficients()
        return LinearPeclet(np.array(a), np.array(b))

    def fast_form(self, z_hat: ArrayLike) -> FastClosure | None:
        p = self.params
        r1 = p.size_ratio - 1.0
        gdot = self.shear_rate(z_hat)
        f = p.B * p.rho_grain * p.g * gdot * p.d_large**2 / self.pressure(z_hat)
        return FastClosure(f, p.A * gdot * p.d_large**2, p.chi_d, p.chi_d, r1, p.E * r1**2)


class ConstantClosure(Trewhela2021):
    """Constant coefficients: f_sl and D_sl of :class:`Trewhela2021` frozen at phi_s = K.

    With uniform pressure and shear, the equation becomes viscous Burgers (Gray & Chugunov 2006)
    with Pe = Pe(K), which has exact Cole–Hopf solutions. Setting ``E = 0`` gives the classical
    form Pe = B rho g h (R_d - 1)/(A p0). With pressure or shear profiles the coefficients are
    constant in phi but follow p(z) and gdot(z).

    Parameters
    ----------
    params : Parameters
        The parameters (as :class:`Trewhela2021`; ``small_fraction`` is K).
    shear_profile : optional
        User data for ``shear=profile``.
    """

    name = "constant"

    def _velocity(self, phi: Array, p: ArrayLike, gdot: ArrayLike) -> tuple[Array, Array]:
        shape = np.broadcast(phi, np.asarray(p), np.asarray(gdot)).shape
        k = np.full(shape, self.params.small_fraction)
        f, _ = super()._velocity(k, p, gdot)
        return np.broadcast_to(f, shape).copy(), np.zeros(shape)

    def _diffusivity(self, phi: Array, gdot: ArrayLike) -> tuple[Array, Array]:
        shape = np.broadcast(phi, np.asarray(gdot)).shape
        k = np.full(shape, self.params.small_fraction)
        d, _ = super()._diffusivity(k, gdot)
        return np.broadcast_to(d, shape).copy(), np.zeros(shape)

    def peclet_coefficients(self) -> tuple[float, float]:
        a, b = super().peclet_coefficients()
        return a + b * (1.0 - self.params.small_fraction), 0.0

    def fast_form(self, z_hat: ArrayLike) -> FastClosure | None:
        z = np.asarray(z_hat, dtype=float)
        f, _ = self.velocity(np.zeros_like(z), z)
        d, _ = self.diffusivity(np.zeros_like(z), z)
        return FastClosure(f, d, 0.0, 0.0, 1.0, 0.0)


class Schlick2015(Closure):
    r"""Segregation velocity proportional to the shear rate and ln R_d, with collisional diffusion.

    .. math::
        f_{sl} = C_s\, d_s \ln(R_d)\, \dot\gamma, \qquad
        D_{sl} = A \dot\gamma \bar d^2, \qquad \bar d = (1 - \chi_d \phi_s) d_l.

    The percolation velocity of the small grains is w = -f_sl (1 - phi_s), i.e. the flux
    f_sl phi_s (1 - phi_s) of Section 2: the model of Fan, Schlick, Umbanhowar, Ottino &
    Lueptow (2014, J. Fluid Mech. 741, 252-279), with the segregation coefficient
    S = C_s d_s ln(d_l/d_s) of Schlick, Fan, Isner, Umbanhowar, Ottino & Lueptow (2015, AIChE J.
    61, 1524-1534), fitted there to DEM of heap flows of glass beads; the default
    ``Parameters.C_s = 0.26`` is the value quoted for that fit (it was not re-derived or checked
    against the source here: set ``C_s`` for your material). The diffusivity has the same form as
    in Fan et al. (2014), whose DEM coefficient (about 0.042, likewise quoted, not re-derived) is
    not used: granmix keeps the shared ``A`` (Table 1: 0.108, Utter & Behringer 2004) so that
    switching closures changes only the segregation velocity; set ``A`` to pair them.

    f_sl does not depend on pressure, so Pe = h C_s d_s ln R_d / (A dbar^2) is the same for every
    pressure profile (m = 0), and it is large for the paper's layer (h is ~640 d_l): about 944 at
    R_d = 2, which needs nz >= ~1060.

    Parameters
    ----------
    params : Parameters
        The parameters (``C_s``, ``A`` and the grains; ``shear``; ``pressure`` only sets p(z)
        for the output).
    shear_profile : optional
        User data for ``shear=profile``.
    """

    name = "schlick2015"
    pressure_exponent = 0

    def _coefficient(self) -> float:
        p = self.params
        return p.C_s * p.d_small * np.log(p.size_ratio)

    def _velocity(self, phi: Array, p: ArrayLike, gdot: ArrayLike) -> tuple[Array, Array]:
        shape = np.broadcast(phi, np.asarray(p), np.asarray(gdot)).shape
        f = np.broadcast_to(self._coefficient() * np.asarray(gdot, dtype=float), shape).copy()
        return f, np.zeros(shape)

    def _diffusivity(self, phi: Array, gdot: ArrayLike) -> tuple[Array, Array]:
        p = self.params
        dbar = (1.0 - p.chi_d * phi) * p.d_large
        gd = p.A * np.asarray(gdot)
        return gd * dbar**2, -2.0 * gd * dbar * p.chi_d * p.d_large

    def kappa(self, phi: ArrayLike) -> Array:
        return self.peclet_form().kappa(phi)

    def _peclet_form(self) -> SchlickPeclet:
        p = self.params
        big = p.layer_height * self._coefficient() / (p.A * p.d_large**2)
        return SchlickPeclet(np.array(big), np.array(p.chi_d))

    def fast_form(self, z_hat: ArrayLike) -> FastClosure | None:
        p = self.params
        gdot = self.shear_rate(z_hat)
        return FastClosure(
            self._coefficient() * gdot, p.A * gdot * p.d_large**2, 0.0, p.chi_d, 1.0, 0.0
        )


#: name -> closure class; every closure here is run through the same tests.
CLOSURE_REGISTRY: dict[str, type[Closure]] = {
    Trewhela2021.name: Trewhela2021,
    ConstantClosure.name: ConstantClosure,
    Schlick2015.name: Schlick2015,
}


def make_closure(params: Parameters, shear_profile: ShearData | None = None) -> Closure:
    """The closure named by ``params.closure`` (``shear_profile`` for ``shear=profile``).

    Parameters
    ----------
    params : Parameters
        The parameters; ``params.closure`` picks the class from :data:`CLOSURE_REGISTRY`.
    shear_profile : optional
        User data for ``shear=profile`` (see :class:`~granmix.profiles.UserShear`).

    Returns
    -------
    Closure
        An instance of the registered class.
    """
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"make_closure takes a granmix.Parameters, got {params!r} (a closure name goes in "
            "Parameters(closure=...))"
        )
    return CLOSURE_REGISTRY[params.closure](params, shear_profile)
