r"""Depth profiles of pressure p(z) and shear rate gdot(z) through the layer.

The closures (:mod:`granmix.closures`) take the pressure and shear rate from these objects, so a
profile is a choice of parameter, not a change of model. All profiles are functions of the
nondimensional height z_hat = z/h in [0, 1] (z = 0 the bottom wall, z = h the top).

Pressure models (``Parameters.pressure``)
    ``uniform``
        p = p0, the paper's simulations.
    ``overburden``
        p = p0 + rho_* Phi g (h - z) = p0 [1 + beta (1 - z_hat)] with beta = rho_* Phi g h / p0
        (= mu_w/mu1 - 1 with the layer height of Section 2): the top wall's pressure plus the
        weight of the grains above.
    ``lithostatic``
        p = rho_* Phi g h (1 - z_hat) = beta p0 (1 - z_hat), the free-surface profile behind the
        paper's eq. (Pe(z)). It vanishes at the top, where Pe diverges; see
        :class:`~granmix.model.SegregationModel` for what the top cells do.

Every segregation velocity of the registry scales as 1/p or not at all, so the local Peclet
number factorises as Pe(phi, z) = kappa(phi) pi(z_hat)^m with pi = p0/p; :class:`DepthFactor`
(pi, its derivatives and its integral Pi, for one case or many) is what the exact steady states
need, and :attr:`PressureProfile.depth` is the pressure profile's.

Shear-rate models (``Parameters.shear``); each satisfies int_0^h gdot dz = u0, and each says where
the grains do not move: :attr:`ShearProfile.z_static` (the top of a static base, 0 if none) and
:attr:`ShearProfile.flows_above_base` (False where the shear rate vanishes inside the layer)
    ``uniform``
        gdot = u0/h (the paper).
    ``band``
        gdot = C exp(-(h - z)/lambda), an exponential shear band of width lambda =
        ``shear_band_width`` [m] under the moving top wall, C = u0 / [lambda (1 - exp(-h/lambda))].
    ``profile``
        A user-supplied shape (an array or a function of z in metres; see :class:`UserShear`),
        rescaled so that its integral is u0: the data fix the shape, u0 the magnitude.
    ``mu_i``
        Plane shear with the mu(I) rheology of Table 1 (:class:`MuIShear`).

The reference scales of the time units (f_ref, D_ref) always use p0 and u0/h, so t_hat and t_D mean
the same thing for every profile and a slower profile shows up as a longer time in those units.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import brentq

from .params import ParameterError, Parameters, real_array

__all__ = [
    "DepthFactor",
    "PressureProfile",
    "ShearProfile",
    "UniformShear",
    "BandShear",
    "UserShear",
    "MuIShear",
    "ShearData",
    "make_pressure",
    "make_shear",
]

Array = NDArray[np.float64]
#: integer positions of cases in a stacked form (see :meth:`DepthFactor.take`)
Index = NDArray[np.intp]
#: what ``shear=profile`` accepts: samples on [0, h], (z [m], gdot) pairs, or gdot(z [m])
ShearData = ArrayLike | Callable[[Array], ArrayLike]


# ---------------------------------------------------------------------------- pressure
@dataclass(frozen=True)
class DepthFactor:
    r"""pi(z_hat) = p0/p = 1/q for a linear pressure q = c0 + c1 (1 - z_hat), and its integral.

    The z-factor of Pe(phi, z) = kappa(phi) pi(z)^m (eq. (Pe(z)) for lithostatic pressure); a
    closure whose f_sl ignores pressure (m = 0) has the uniform factor c0 = 1, c1 = 0. ``c0`` and
    ``c1`` are arrays: 0-d for one case, or one value per case (first axis) for many, which
    broadcast against the heights.
    """

    c0: NDArray[np.float64]
    c1: NDArray[np.float64]

    @classmethod
    def uniform(cls) -> DepthFactor:
        """pi = 1 everywhere (uniform pressure, or a closure with m = 0)."""
        return cls(np.array(1.0), np.array(0.0))

    @classmethod
    def stack(cls, factors: Sequence[DepthFactor]) -> DepthFactor:
        """Many cases in one (first axis = cases)."""
        return cls(np.array([f.c0 for f in factors]), np.array([f.c1 for f in factors]))

    def take(self, index: Index) -> DepthFactor:
        """The cases at ``index`` (of a stacked factor; any shape, to broadcast with heights)."""
        return DepthFactor(self.c0[index], self.c1[index])

    @property
    def is_uniform(self) -> bool:
        """True when pi = 1 (every case)."""
        return float(self.c1) == 0.0 if np.ndim(self.c1) == 0 else not np.any(self.c1)

    @property
    def is_bounded(self) -> bool:
        """True when p > 0 at the top (every case), so pi and Pi are finite on [0, 1]."""
        return bool(np.all(self.c0 > 0.0))

    def pi(self, z_hat: ArrayLike) -> Array:
        """pi = 1/q (``inf`` where q = 0: the top under lithostatic pressure)."""
        q = self.c0 + self.c1 * (1.0 - np.asarray(z_hat, dtype=float))
        with np.errstate(divide="ignore"):
            return np.where(q > 0.0, 1.0 / np.where(q > 0.0, q, 1.0), np.inf)

    def pi_derivatives(self, z_hat: ArrayLike) -> tuple[Array, Array, Array]:
        """(pi, d pi/dz_hat, d2 pi/dz_hat2); q is linear, so pi' = c1 pi^2, pi'' = 2 c1^2 pi^3."""
        p = self.pi(z_hat)
        return p, self.c1 * p**2, 2.0 * self.c1**2 * p**3

    def Pi(self, z_hat: ArrayLike) -> Array:
        """Pi(z_hat) = int_0^z_hat pi dz' = ln(q(0)/q(z_hat))/c1 (z_hat itself where c1 = 0;
        ``inf`` where q = 0)."""
        z = np.asarray(z_hat, dtype=float)
        c0, c1 = self.c0, self.c1
        if not np.ndim(c1) and c1 == 0.0:
            return np.broadcast_to(z, np.broadcast(z, c0).shape).copy()
        q0, q = c0 + c1, c0 + c1 * (1.0 - z)
        with np.errstate(divide="ignore", invalid="ignore"):
            lin = (np.log(q0) - np.log(np.where(q > 0, q, 1.0))) / np.where(c1 != 0.0, c1, 1.0)
        return np.where(c1 == 0.0, z, np.where(q > 0.0, lin, np.inf))


class PressureProfile:
    """p(z_hat) [Pa] of one of :data:`~granmix.params.PRESSURES`.

    Written p = p0 q(z_hat) with q = 1 (uniform), 1 + beta (1 - z_hat) (overburden) or
    beta (1 - z_hat) (lithostatic), beta = rho_* Phi g h / p0.
    """

    def __init__(self, params: Parameters) -> None:
        self.name = params.pressure
        self.p0 = params.p0
        self.beta = params.rho_grain * params.phi_solid * params.g * params.layer_height / params.p0
        # (constant, slope) of q = c0 + c1 (1 - z_hat)
        self._c0, self._c1 = {
            "uniform": (1.0, 0.0),
            "overburden": (1.0, self.beta),
            "lithostatic": (0.0, self.beta),
        }[self.name]
        #: pi = p0/p and its integral (:class:`DepthFactor`)
        self.depth = DepthFactor(np.array(self._c0), np.array(self._c1))

    @property
    def singular_top(self) -> bool:
        """True when p = 0 at the top (lithostatic): Pe is unbounded there."""
        return self._c0 == 0.0

    @property
    def is_uniform(self) -> bool:
        """True when p = p0 everywhere."""
        return self._c1 == 0.0

    def __call__(self, z_hat: ArrayLike) -> Array:
        """p(z_hat) [Pa]."""
        z = np.asarray(z_hat, dtype=float)
        return self.p0 * (self._c0 + self._c1 * (1.0 - z))

    def pi(self, z_hat: ArrayLike) -> Array:
        """pi = p0 / p(z_hat) [-] (``inf`` at the top for lithostatic pressure)."""
        return self.depth.pi(z_hat)

    def pi_derivatives(self, z_hat: ArrayLike) -> tuple[Array, Array, Array]:
        """(pi, d pi/dz_hat, d2 pi/dz_hat2) (:meth:`DepthFactor.pi_derivatives`)."""
        return self.depth.pi_derivatives(z_hat)

    def Pi(self, z_hat: ArrayLike) -> Array:
        """Pi(z_hat) = int_0^z_hat pi dz' (``inf`` at the top for lithostatic pressure)."""
        return self.depth.Pi(z_hat)


def make_pressure(params: Parameters) -> PressureProfile:
    """The pressure profile named by ``params.pressure``."""
    return PressureProfile(params)


# ---------------------------------------------------------------------------- shear rate
class ShearProfile:
    """gdot(z_hat) [s-1] with int_0^h gdot dz = u0.

    Where the grains move: gdot = 0 on [0, :attr:`z_static`] (a static base, which keeps its
    initial state; 0 when the grains move right down to the base) and, where
    :attr:`flows_above_base`, gdot > 0 everywhere above it.
    """

    name = "uniform"

    def __init__(self, params: Parameters) -> None:
        self.params = params

    def __call__(self, z_hat: ArrayLike) -> Array:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def z_static(self) -> float:
        """Top z_hat of the static base (gdot = 0 below it); 0 when the whole base moves."""
        return 0.0

    @property
    def has_static_base(self) -> bool:
        """True when a layer at the base never moves (:attr:`z_static` > 0)."""
        return self.z_static > 0.0

    @property
    def flows_above_base(self) -> bool:
        """True when gdot > 0 everywhere in (z_static, 1): no still band inside the layer that
        would split it into parts that each keep their own mass."""
        return True

    def describe(self) -> dict[str, float]:
        """Scalars that characterise the profile (stored as file attributes)."""
        return {}


class UniformShear(ShearProfile):
    """gdot = u0/h everywhere (the paper)."""

    name = "uniform"

    def __call__(self, z_hat: ArrayLike) -> Array:
        return np.full(np.shape(z_hat), self.params.shear_rate)


class BandShear(ShearProfile):
    """Exponential shear band below the top wall, gdot = C exp(-(h - z)/lambda).

    C = u0 / [lambda (1 - exp(-h/lambda))] so that int_0^h gdot dz = u0; lambda is
    ``shear_band_width`` [m], at least a large-grain diameter and h/700 (below that
    exp(-h/lambda) underflows and the lower layer is no longer sheared). lambda >> h tends to
    uniform shear.
    """

    name = "band"

    def __init__(self, params: Parameters) -> None:
        super().__init__(params)
        lam, h = params.shear_band_width, params.layer_height
        if lam < params.d_large:
            raise ParameterError(
                f"shear_band_width={lam:g} m is narrower than the largest grain ("
                f"{params.d_large:g} m: d_large, or the largest of diameters): a continuum shear "
                "band is at least a grain wide"
            )
        if h / lam > 700.0:
            raise ParameterError(
                f"shear_band_width={lam:g} m is below h/700 = {h / 700:.3g} m: the shear rate "
                "would underflow to zero in the lower layer, which is then static, not sheared "
                "(for a static base use shear=mu_i)"
            )

    def __call__(self, z_hat: ArrayLike) -> Array:
        p = self.params
        lam, h = p.shear_band_width, p.layer_height
        c = p.u0 / (-lam * math.expm1(-h / lam))
        return c * np.exp(-(1.0 - np.asarray(z_hat, dtype=float)) * h / lam)


class UserShear(ShearProfile):
    """A user-supplied shear-rate shape, rescaled so that int_0^h gdot dz = u0.

    ``data`` is one of

    - a 1-D array of n >= 2 values of gdot at n equally spaced heights from z = 0 to z = h;
    - an (n, 2) array of (z [m], gdot) rows, z increasing and covering [0, h] (to 0.1 % of h;
      beyond the data the end values are held);
    - a function gdot(z) of z [m] (vectorised), integrated with adaptive quadrature.

    Arrays are interpolated linearly. Values must be finite and >= 0 with a positive integral;
    only the shape matters (the factor that makes the integral u0 is :attr:`scale`).
    """

    name = "profile"

    def __init__(self, params: Parameters, data: ShearData) -> None:
        super().__init__(params)
        h = params.layer_height
        self._func: Callable[[Array], ArrayLike] | None = None
        # the data are divided by their peak before anything is integrated, so that shapes near
        # 1e308 or 1e-320 (only the shape matters) neither overflow nor underflow
        self._peak = 1.0
        if callable(data):
            self._func = data
            zs = np.linspace(0.0, h, 257)
            sample = self._eval_func(zs)
            self._check_values(sample)
            self._peak = self._peak_of(sample)
            integral = quad(
                lambda z: float(self._eval_func(np.array([z]))[0]),
                0.0,
                h,
                limit=200,
                epsabs=0.0,
                epsrel=1e-12,
            )[0]
        else:
            arr = real_array(
                data,
                "shear_profile",
                "an array of shear rates, an (n, 2) array of (z [m], gdot [s-1]) rows, or a "
                "function of z [m]",
            )
            if arr.ndim == 1:
                if arr.size < 2:
                    raise ParameterError(
                        f"shear_profile has {arr.size} value(s); give at least 2 (equally spaced "
                        "heights from z = 0 to z = h)"
                    )
                z, g = np.linspace(0.0, h, arr.size), arr
            elif arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] >= 2:
                z, g = arr[:, 0], arr[:, 1]
                if not np.all(np.isfinite(z)) or np.any(np.diff(z) <= 0):
                    raise ParameterError("shear_profile heights z must be finite and increasing")
                tol = 1e-3 * h  # heights rounded in a data file; the end values are held
                if z[0] > tol or z[-1] < h - tol:
                    raise ParameterError(
                        f"shear_profile heights span [{z[0]:g}, {z[-1]:g}] m but must cover the "
                        f"layer [0, h] = [0, {h:.6g}] m (to 0.1 % of h)"
                    )
            else:
                raise ParameterError(
                    f"shear_profile has shape {arr.shape}; expected (n,) shear rates or (n, 2) "
                    "rows of (z [m], gdot [s-1])"
                )
            self._check_values(g)
            self._peak = self._peak_of(g)
            g = g / self._peak
            self._z, self._g = z, g
            mask = (z >= 0) & (z <= h)
            zz = np.concatenate(([0.0], z[mask], [h]))
            integral = float(np.trapezoid(np.interp(zz, z, g), zz))
        if not (integral > 0 and math.isfinite(integral)):
            raise ParameterError(
                "shear_profile integrates to zero over the layer; it must be positive somewhere"
            )
        self._norm = params.u0 / integral  # applied to data / peak
        #: factor applied to the data so that int_0^h gdot dz = u0 (may be 0 or inf in floating
        #: point for extreme data; the profile itself is computed from the data over their peak)
        with np.errstate(over="ignore", under="ignore"):
            self.scale = float(np.float64(self._norm) / np.float64(self._peak))
        self._z_static, self._flows = self._where_still()

    def _where_still(self) -> tuple[float, bool]:
        """(z_static, flows_above_base) of the data: gdot = 0 on [0, z_static] and, where the
        second is True, gdot > 0 at every sample height in (z_static, 1).

        Array data are linear between the samples, so their zeros are found exactly; a function
        is sampled at 2049 heights and the top of a static base refined by bisection."""
        h = self.params.layer_height
        if self._func is None:
            z_hat, g = self._z / h, self._g
        else:
            z_hat = np.linspace(0.0, 1.0, 2049)
            g = self._eval_func(z_hat * h)
        first = int(np.flatnonzero(g > 0)[0])  # the integral is positive, so one is
        if first == 0:
            z_s = 0.0
        elif self._func is None:
            z_s = float(np.clip(z_hat[first - 1], 0.0, 1.0))
        else:
            lo, hi = float(z_hat[first - 1]), float(z_hat[first])
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if self._eval_func(np.array([mid * h]))[0] > 0 else (mid, hi)
            z_s = lo
        inside = (z_hat > z_s) & (z_hat < 1.0)
        return z_s, bool(np.all(g[inside] > 0))

    @property
    def z_static(self) -> float:
        """Top of the heights at the base where the data are zero (0 if gdot(0) > 0)."""
        return self._z_static

    @property
    def flows_above_base(self) -> bool:
        """False when the data vanish at a height inside (z_static, 1): a still band."""
        return self._flows

    @staticmethod
    def _peak_of(g: Array) -> float:
        peak = float(np.max(g))
        if not peak > 0:
            raise ParameterError(
                "shear_profile integrates to zero over the layer; it must be positive somewhere"
            )
        return peak

    def _eval_func(self, z: Array) -> Array:
        """The user's function at heights z [m], divided by its peak on a sample."""
        assert self._func is not None
        try:
            out = self._func(z)
        except Exception as exc:  # a user function: report, don't trace back
            raise ParameterError(f"shear_profile function failed at z in [0, h]: {exc}") from None
        g = real_array(out, "shear_profile function values")
        g = np.broadcast_to(g, z.shape) if g.ndim == 0 else g
        if g.shape != z.shape:
            raise ParameterError(
                f"shear_profile function returned shape {g.shape} for {z.shape} heights"
            )
        with np.errstate(under="ignore"):
            return g / self._peak

    @staticmethod
    def _check_values(g: Array) -> None:
        if not np.all(np.isfinite(g)):
            raise ParameterError("shear_profile contains NaN or infinite shear rates")
        if np.any(g < 0):
            raise ParameterError(
                f"shear_profile has negative shear rates (min {np.min(g):g} s-1); shear rates "
                "must be >= 0 (the wall moves one way)"
            )

    def __call__(self, z_hat: ArrayLike) -> Array:
        z = np.asarray(z_hat, dtype=float) * self.params.layer_height
        if self._func is not None:
            g = self._eval_func(np.atleast_1d(z)).reshape(z.shape)
            self._check_values(g)
        else:
            g = np.interp(z, self._z, self._g)
        return self._norm * g

    def describe(self) -> dict[str, float]:
        return {"shear_profile_scale": float(self.scale)}


class MuIShear(ShearProfile):
    r"""Plane shear driven by the top wall at u0 with the mu(I) rheology (Table 1).

    Assumptions: steady simple shear without inertia, so the shear stress tau is uniform
    through the layer; the local friction is mu(z) = tau / p(z); inverting
    mu(I) = mu1 + (mu2 - mu1) / (1 + I0/I) gives I = I0 (mu - mu1)/(mu2 - mu) for
    mu1 < mu < mu2, and gdot = I sqrt(p/rho_*) / dbar with dbar the mean diameter of the
    mixture at phi_s = K (the profile is computed once, for the mean composition; it does not
    follow the evolving concentration). Where mu <= mu1 the grains do not flow (gdot = 0: no
    creep), so with depth-increasing pressure the flow localises under the top wall.

    mu(I) is calibrated for dense flow (I up to ~0.5); the inertial number at the top wall is
    reported as ``mu_i_I_top`` so a user can see when u0 drives the flow beyond that range.

    tau is found so that int_0^h gdot dz = u0 (the integral increases monotonically from 0 at
    tau = mu1 min p to infinity as tau -> mu2 p_top). A solution therefore exists exactly when the
    pressure at the top wall is positive: with ``pressure=lithostatic`` p -> 0 at the free
    surface and mu = tau/p exceeds mu2 there for every tau > 0, which is rejected. With uniform
    pressure mu(I) gives uniform shear (gdot = u0/h).
    """

    name = "mu_i"

    def __init__(self, params: Parameters, pressure: PressureProfile) -> None:
        super().__init__(params)
        if pressure.singular_top:
            raise ParameterError(
                "shear=mu_i has no solution with pressure=lithostatic: p -> 0 at the free "
                "surface, so mu = tau/p exceeds mu2 there for every shear stress tau > 0 and "
                "mu(I) gives no finite shear rate; use pressure=uniform or pressure=overburden"
            )
        self.pressure = pressure
        self.dbar = (1.0 - params.chi_d * params.small_fraction) * params.d_large
        p_top = float(pressure(1.0))
        target = params.u0 / params.layer_height  # the mean of gdot over z_hat
        if pressure.is_uniform:
            # mu, I and gdot are uniform: I = gdot dbar / sqrt(p/rho), tau = mu(I) p0
            inertial = target * self.dbar / math.sqrt(p_top / params.rho_grain)
            mu = params.mu1 + (params.mu2 - params.mu1) / (1.0 + params.I0 / inertial)
            self.tau = mu * p_top
            self.z_yield = 0.0
            return
        # tau = mu2 p_top - (mu2 - mu1) p_top y with y in (0, 1]; the wall speed grows like
        # -log(y) as y -> 0, so solve for log(y)
        span = (params.mu2 - params.mu1) * p_top

        def excess(log_y: float) -> float:
            return self._mean_rate(span * math.exp(log_y)) / target - 1.0

        lo = -700.0
        if excess(lo) < 0:
            raise ParameterError(
                f"shear=mu_i has no solution for u0={params.u0:g} m/s: even a shear stress within "
                "1e-300 of mu2 p_top drives the wall slower; lower u0"
            )
        log_y = brentq(excess, lo, 0.0, xtol=1e-14, rtol=4 * np.finfo(float).eps, maxiter=500)
        gap = span * math.exp(log_y)
        #: the uniform shear stress [Pa]
        self.tau = params.mu2 * p_top - gap
        #: the yield surface z_hat (below it mu <= mu1 and nothing flows); 0 if all flows
        self.z_yield = self._yield(self.tau)

    @property
    def z_static(self) -> float:
        """The yield surface z_y: below it mu <= mu1 and nothing flows."""
        return self.z_yield

    def _yield(self, tau: float) -> float:
        # p(z_y) = tau / mu1 on the linear profile p = p0 (c0 + c1 (1 - z))
        pr = self.pressure
        q_y = tau / (self.params.mu1 * pr.p0)
        return float(np.clip(1.0 - (q_y - pr._c0) / pr._c1, 0.0, 1.0))

    def _rate(self, tau: float, z_hat: Array) -> Array:
        p = self.params
        pres = self.pressure(z_hat)
        mu = tau / pres
        flowing = mu > p.mu1
        inertial = np.zeros_like(mu)
        m = mu[flowing]
        inertial[flowing] = p.I0 * (m - p.mu1) / (p.mu2 - m)
        return inertial * np.sqrt(pres / p.rho_grain) / self.dbar

    def _mean_rate(self, gap: float) -> float:
        r"""int_0^1 gdot dz_hat for tau = mu2 p_top - gap, in closed form (linear p(z)).

        With s = sqrt(p), a^2 = tau/mu2 and dz_hat = -dp / (p0 c1),
        int gdot dz_hat = I0 / (dbar sqrt(rho) p0 c1) int 2 s^2 (tau - mu1 s^2)/(mu2 s^2 - tau) ds
        from s_top to s_yield, whose antiderivative is
        [-2 mu1 s^3/3 + 2 T s + a T ln((s - a)/(s + a))] / mu2 with T = tau (1 - mu1/mu2).
        s_top - a = gap / (mu2 (s_top + a)) is formed without cancellation.
        """
        p, pr = self.params, self.pressure
        p_top = float(pr(1.0))
        tau = p.mu2 * p_top - gap
        a = math.sqrt(tau / p.mu2)
        t_ = tau * (1.0 - p.mu1 / p.mu2)

        def anti(s: float, s_minus_a: float) -> float:
            log = math.log(s_minus_a) - math.log(s + a)
            return (-2.0 * p.mu1 * s**3 / 3.0 + 2.0 * t_ * s + a * t_ * log) / p.mu2

        s_top = math.sqrt(p_top)
        p_y = min(tau / p.mu1, float(pr(0.0)))
        s_y = math.sqrt(p_y)
        top = anti(s_top, gap / (p.mu2 * (s_top + a)))
        bottom = anti(s_y, (p.mu2 * p_y - tau) / (p.mu2 * (s_y + a)))
        return p.I0 / (self.dbar * math.sqrt(p.rho_grain) * pr.p0 * pr._c1) * (bottom - top)

    def __call__(self, z_hat: ArrayLike) -> Array:
        z = np.asarray(z_hat, dtype=float)
        return self._rate(self.tau, np.atleast_1d(z)).reshape(z.shape)

    def inertial_number(self, z_hat: ArrayLike) -> Array:
        """The local inertial number I(z_hat) of the solution."""
        z = np.asarray(z_hat, dtype=float)
        return self(z) * self.dbar / np.sqrt(self.pressure(z) / self.params.rho_grain)

    def describe(self) -> dict[str, float]:
        i_top = float(self.inertial_number(np.array([1.0]))[0])
        return {"mu_i_tau": self.tau, "mu_i_z_yield": self.z_yield, "mu_i_I_top": i_top}


def make_shear(
    params: Parameters, pressure: PressureProfile | None = None, data: ShearData | None = None
) -> ShearProfile:
    """The shear profile named by ``params.shear`` (``data`` only for ``shear=profile``)."""
    pressure = pressure or make_pressure(params)
    if data is not None and params.shear != "profile":
        raise ParameterError(
            f"a shear_profile was given but shear={params.shear!r}; set shear=profile to use it"
        )
    if params.shear == "uniform":
        return UniformShear(params)
    if params.shear == "band":
        return BandShear(params)
    if params.shear == "profile":
        if data is None:
            raise ParameterError(
                "shear=profile needs a shear_profile: an array of shear rates, (z [m], gdot) "
                "rows, or a function of z [m] (CLI: --shear-profile FILE)"
            )
        return UserShear(params, data)
    return MuIShear(params, pressure)
