"""The paper's closed-form results, one function per formula (equation named in each docstring)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from .closures import make_closure, peclet_prefactor
from .params import ParameterError, Parameters, real_array, real_number

__all__ = [
    "PE_CRITICAL",
    "peclet_critical",
    "critical_size_ratio",
    "segregation_steady",
    "segregation_steady_logistic",
    "logistic_centre",
    "logistic_profile",
    "delta_m_theory",
    "peclet_effective_lithostatic",
    "delta_m_lithostatic",
    "peclet",
    "peclet_max",
    "lithostatic_pressure",
    "tau_seg_scaling",
]

Array = NDArray[np.float64]


def peclet_critical() -> float:
    """Pe_c = 2 ln(2 + sqrt 3) ~= 2.634: the Pe at which eq. (delta_m) gives delta_m = 1."""
    return 2.0 * math.log(2.0 + math.sqrt(3.0))


PE_CRITICAL = peclet_critical()


def critical_size_ratio(params: Parameters) -> tuple[float, float]:
    """Both roots R_c of eq. (Rc): Pe(phi = K; R_c) = Pe_c (the positive root is the physical one).

    eq. (Rc) is written for K = 1/2 ("1/2 E"); here the factor is (1 - K), which reduces to it.
    Returns ``(R_c, R_c_negative)``. For a closure whose Pe(K) is not that quadratic in R_d - 1
    (``Closure.follows_eq_peclet`` is False, e.g. ``schlick2015``) the root of
    Pe(K; R_c) = Pe_c is found numerically on (1, 100] and the negative root is NaN (there is
    none).
    """
    params_pe = params.replace(shear="uniform")  # the shear rate cancels from Pe
    if not make_closure(params_pe).follows_eq_peclet:
        from scipy.optimize import brentq

        def excess(r: float) -> float:
            return make_closure(params_pe.replace(size_ratio=r)).Pe - PE_CRITICAL

        if excess(100.0) < 0:
            return float("nan"), float("nan")
        return float(brentq(excess, 1.0, 100.0, xtol=1e-13, rtol=1e-13)), float("nan")
    p0 = peclet_prefactor(params)
    qa = p0 * params.E * (1.0 - params.small_fraction)
    qb = p0
    if qa == 0.0:
        x = PE_CRITICAL / qb
        return 1.0 + x, float("nan")
    disc = math.sqrt(qb * qb + 4.0 * qa * PE_CRITICAL)
    x_pos = 2.0 * PE_CRITICAL / (qb + disc)  # = (-qb + disc)/(2 qa) without cancellation
    x_neg = (-qb - disc) / (2.0 * qa)
    return 1.0 + x_pos, 1.0 + x_neg


#: |x| = Pe/4 up to which eq. (SPe) is summed as a series of positive terms (16 reach 1e-18)
_SPE_SERIES_X, _SPE_TERMS = 2.0, 16


def segregation_steady(pe: ArrayLike) -> Array:
    r"""S_inf = 1 - (4/Pe) tanh(Pe/4), eq. (SPe) (constant Pe, K = 1/2); S_inf(0) = 0.

    With x = Pe/4, S_inf = (x cosh x - sinh x)/(x cosh x): its numerator is the series
    sum_{n >= 1} 2n x^(2n+1)/(2n+1)! of positive terms, summed for x <= 2, so that the small-Pe
    limit S_inf = Pe^2/48 - Pe^4/1920 + ... keeps every digit (1 - tanh(x)/x would cancel to
    nothing: it gave 0 or 1e-16-sized noise below Pe ~ 1e-4); above, 1 - tanh(x)/x >= 1/2
    is well conditioned. Even in Pe.

    Parameters
    ----------
    pe : array_like
        Peclet number(s), eq. (Peclet).

    Returns
    -------
    numpy.ndarray
        S_inf, same shape as ``pe``.
    """
    x = np.abs(real_array(pe, "pe", "a Peclet number or an array of them")) / 4.0
    small = x <= _SPE_SERIES_X
    xs = np.where(small, x, 0.0)
    total, term = np.zeros_like(xs), np.ones_like(xs)
    x2 = xs * xs
    for n in range(1, _SPE_TERMS + 1):
        term = term * x2 / ((2 * n) * (2 * n + 1))  # x^(2n)/(2n+1)!
        total = total + 2 * n * term
    with np.errstate(invalid="ignore", divide="ignore"):
        direct = 1.0 - np.tanh(x) / np.where(small, 1.0, x)
    return np.where(small, total / np.cosh(xs), direct)


def _check_pe(pe: float) -> float:
    value = real_number("pe", pe)
    if value < 0:
        raise ParameterError(f"pe={value!r} is outside the accepted range [0, inf) (Peclet number)")
    return value


def _check_fraction(small_fraction: float) -> float:
    k = real_number("small_fraction", small_fraction)
    if not 0.0 < k < 1.0:
        raise ParameterError(
            f"small_fraction={k!r} is outside the accepted range (0, 1) (depth-mean small-grain "
            "concentration K)"
        )
    return k


def _log_sinhc(y: float) -> float:
    """ln(sinh(y)/y) for y >= 0, as log1p of a positive series below y = 2 (no cancellation)."""
    if y > 2.0:
        return y - math.log(2.0) + math.log1p(-math.exp(-2.0 * y)) - math.log(y)
    total, term = 0.0, 1.0
    for n in range(1, 20):
        term *= y * y / ((2 * n) * (2 * n + 1))  # y^(2n)/(2n+1)!
        total += term
    return math.log1p(total)


def _logistic_logit_at_bottom(pe: float, k: float) -> float:
    """Pe z_c - logit K: the logit of the mean-K logistic at z_hat = 0, minus logit K.

    From exp(Pe z_c) = (e^{Pe K} - 1)/(1 - e^{-Pe (1 - K)}): Pe z_c = logit K + Pe/2
    + ln sinhc(Pe K/2) - ln sinhc(Pe (1 - K)/2), every term accurate as Pe -> 0.
    """
    return 0.5 * pe + _log_sinhc(0.5 * pe * k) - _log_sinhc(0.5 * pe * (1.0 - k))


def logistic_centre(pe: float, small_fraction: float = 0.5) -> float:
    """Centre z_c of the constant-Pe steady logistic whose depth mean is exactly K.

    eq. (phisan) centres the profile at K, which conserves mass only for K = 1/2 (or Pe -> inf).
    The mass condition gives exp(Pe z_c) = (e^{Pe K} - 1)/(1 - e^{-Pe (1 - K)}), written as
    z_c = 1/2 + [logit K + ln sinhc(Pe K/2) - ln sinhc(Pe (1 - K)/2)]/Pe (sinhc y = sinh(y)/y),
    which neither overflows at large Pe (R_d >= 14) nor cancels at small Pe. Pe = 0 gives K
    (the uniform profile has no centre).

    Parameters
    ----------
    pe : float
        Peclet number, >= 0.
    small_fraction : float
        K, in (0, 1).

    Returns
    -------
    float
        z_c (it lies outside [0, 1] where Pe is small and K != 1/2).
    """
    pe, k = _check_pe(pe), _check_fraction(small_fraction)
    if pe == 0:
        return k
    u_k = math.log(k) - math.log1p(-k)
    return (u_k + _logistic_logit_at_bottom(pe, k)) / pe


def logistic_profile(z_hat: ArrayLike, pe: float, small_fraction: float = 0.5) -> Array:
    """The steady profile for constant Pe, eq. (phisan), centred so that its mean is K.

    Parameters
    ----------
    z_hat : array_like
        Heights.
    pe : float
        Peclet number, >= 0 (0: phi_s = K).
    small_fraction : float
        K, in (0, 1).

    Returns
    -------
    numpy.ndarray
        phi_s at ``z_hat``.
    """
    pe, k = _check_pe(pe), _check_fraction(small_fraction)
    z = np.asarray(z_hat, dtype=float)
    if pe == 0:
        return np.full(z.shape, k)
    u_k = math.log(k) - math.log1p(-k)
    return expit(u_k + _logistic_logit_at_bottom(pe, k) - pe * z)


def _logistic_deviation(t: Array, k: float) -> Array:
    """expit(logit K + t) - K without cancellation or overflow, for any t."""
    e = np.exp(-np.abs(t))
    em = -np.expm1(-np.abs(t))
    return np.where(
        t >= 0, k * (1 - k) * em / (k + (1 - k) * e), -k * (1 - k) * em / (1 - k + k * e)
    )


#: the largest Pe for which segregation_steady_logistic integrates the variance (Pe/2 panels)
_LOGISTIC_QUADRATURE_PE = 1e4


def segregation_steady_logistic(pe: float, small_fraction: float = 0.5) -> float:
    r"""S_inf of the constant-Pe logistic with mean K; equals eq. (SPe) when K = 1/2.

    int phi (1 - phi) dz = (phi(0) - phi(1))/Pe because phi' = -Pe phi (1 - phi), so
    S_inf = 1 - (phi(0) - phi(1))/(Pe K (1 - K)): used where that is >= 1/2. Below, it would
    be the difference of two nearly equal terms (S_inf ~ Pe^2/48 at small Pe: it gave 6e-9 for
    the true 2e-18 at Pe = 1e-8), and the variance is integrated instead: with u = Pe (z_c - z)
    uniform on its range [u(1), u(0)], Var = mean of (expit(u) - K)^2 - (its mean deviation)^2,
    by Gauss-Legendre on panels of width <= 2 in u (the integrand is analytic within pi of the
    real axis), each deviation written without cancellation. For Pe > 1e4 with S_inf < 1/2 (a
    composition within about 1/Pe of 0 or 1) the first form is kept, to about 1e-16/S_inf.

    Parameters
    ----------
    pe : float
        Peclet number, >= 0.
    small_fraction : float
        K, in (0, 1).

    Returns
    -------
    float
        S_inf in [0, 1]; 0 at Pe = 0.
    """
    pe, k = _check_pe(pe), _check_fraction(small_fraction)
    if pe == 0:
        return 0.0
    bottom = _logistic_logit_at_bottom(pe, k)  # u(0) - logit K; u(1) = that - Pe
    u_k = math.log(k) - math.log1p(-k)
    mixed = (expit(u_k + bottom) - expit(u_k + bottom - pe)) / pe
    direct = 1.0 - mixed / (k * (1.0 - k))
    if direct >= 0.5 or pe > _LOGISTIC_QUADRATURE_PE:
        return float(np.clip(direct, 0.0, 1.0))
    x, w = np.polynomial.legendre.leggauss(16)
    panels = max(1, math.ceil(pe / 2.0))
    edges = bottom - pe + pe * np.linspace(0.0, 1.0, panels + 1)
    half = 0.5 * np.diff(edges)
    t = (0.5 * (edges[1:] + edges[:-1]))[:, None] + half[:, None] * x
    weight = half[:, None] * w / pe
    d = _logistic_deviation(t, k)
    m1, m2 = float(np.sum(weight * d)), float(np.sum(weight * d * d))
    return float(np.clip((m2 - m1 * m1) / (k * (1.0 - k)), 0.0, 1.0))


def delta_m_theory(pe: ArrayLike, saturate: bool = True) -> Array:
    """delta_m = 2 ln(2 + sqrt 3)/Pe ~= 2.634/Pe, eqs. (delta_m) and (delta_Pe_ctn).

    With ``saturate`` the value is capped at 1: below Pe_c the edges of eq. (z1z2_mix) fall
    outside the layer and the mixing layer spans it (Section 4).
    """
    pe = np.asarray(pe, dtype=float)
    with np.errstate(divide="ignore"):
        d = PE_CRITICAL / pe
    return np.minimum(d, 1.0) if saturate else d


def peclet_effective_lithostatic(params: Parameters) -> float:
    """Pe_eff = B (R_d-1) [1 + E (R_d-1)/2] / (A Phi (1 - K)), eq. (Pe_eff_feedback2).

    eq. (Pe(z)) at z_hat = K and phi_s = 1/2, i.e. lithostatic pressure p = rho Phi g h (1 - z).
    """
    r1 = params.size_ratio - 1.0
    return (
        params.B
        * r1
        * (1.0 + 0.5 * params.E * r1)
        / (params.A * params.phi_solid * (1.0 - params.small_fraction))
    )


def delta_m_lithostatic(params: Parameters, saturate: bool = True) -> float:
    """delta_m ~= 2 A Phi (1-K) ln(2+sqrt3) / (B (R_d-1)[1 + E (R_d-1)/2]), eq. (delta_m_Pe_eff)."""
    pe = peclet_effective_lithostatic(params)
    return float(delta_m_theory(pe, saturate)) if pe > 0 else 1.0


def peclet(params: Parameters, phi: float | None = None) -> float:
    """Pe = h f_sl / D_sl at phi_s = ``phi`` (default K) and p = p0, eq. (Peclet).

    Through the closure of ``params`` (:func:`granmix.closures.make_closure`), so it holds for
    every closure; for ``trewhela2021`` it is B rho_* g h/(A p0) [(R_d-1) + E (1-phi)(R_d-1)^2].
    """
    from .closures import make_closure

    closure = make_closure(params)
    if phi is None:
        return closure.Pe
    value = real_number("phi", phi)
    if not 0.0 <= value <= 1.0:
        raise ParameterError(
            f"phi={value!r} is outside the accepted range [0, 1] (small-grain concentration phi_s)"
        )
    return float(closure.kappa(np.array([value]))[0])


def peclet_max(params: Parameters) -> float:
    """Largest local Pe(phi_s, z) of eq. (Peclet)/(Pe(z)) over phi_s in [0, 1] and the layer
    (phi_s -> 0 where the E term is largest; ``inf`` under lithostatic pressure)."""
    from .closures import make_closure

    return make_closure(params).pe_max()


def lithostatic_pressure(params: Parameters, z_hat: ArrayLike) -> Array:
    """p = rho_* Phi g h (1 - z_hat) [Pa]: the lithostatic pressure behind eq. (Pe(z)).

    At z_hat = K it is the pressure at which eq. (delta_m_Pe_eff) evaluates the layer, so
    delta_m_lithostatic / delta_m_theory = p(K)/p0 for the uncapped eqs.
    """
    z = np.asarray(z_hat, dtype=float)
    return params.rho_grain * params.phi_solid * params.g * params.layer_height * (1.0 - z)


def tau_seg_scaling(pe: ArrayLike) -> Array:
    """tau_seg ~ Pe^-1 in diffusive time h^2/D: Section 5's segregation time over a unit height,
    from eq. (nl_phi_nu-2) (the segregation flux carries the factor Pe). Unit prefactor: the paper
    gives the scaling only; in t_hat = Pe t_D units it is tau_seg_hat ~ const."""
    return 1.0 / np.asarray(pe, dtype=float)
