"""The paper's closed-form results, one function per formula (equation named in each docstring)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

from .closures import make_closure, peclet_prefactor
from .params import Parameters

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


def segregation_steady(pe: ArrayLike) -> Array:
    """S_inf = 1 - (4/Pe) tanh(Pe/4), eq. (SPe) (constant Pe, K = 1/2); S_inf(0) = 0."""
    pe = np.asarray(pe, dtype=float)
    safe = np.where(pe > 1e-8, pe, 1.0)
    return np.where(pe > 1e-8, 1.0 - 4.0 / safe * np.tanh(safe / 4.0), pe**2 / 48.0)


def logistic_centre(pe: float, small_fraction: float = 0.5) -> float:
    """Centre z_c of the constant-Pe steady logistic whose depth mean is exactly K.

    eq. (phisan) centres the profile at K, which conserves mass only for K = 1/2 (or Pe -> inf).
    The mass condition gives exp(Pe z_c) = (e^{Pe K} - 1)/(1 - e^{-Pe (1 - K)}).
    """
    k = small_fraction
    if pe <= 0:
        return k
    # in log space: log(e^x - 1) = x + log(1 - e^-x) does not overflow at large Pe (R_d >= 14)
    x = pe * k
    log_num = x + math.log(-math.expm1(-x))
    return (log_num - math.log(-math.expm1(-pe * (1.0 - k)))) / pe


def logistic_profile(z_hat: ArrayLike, pe: float, small_fraction: float = 0.5) -> Array:
    """The steady profile for constant Pe, eq. (phisan), centred so that its mean is K."""
    zc = logistic_centre(pe, small_fraction)
    return expit(pe * (zc - np.asarray(z_hat, dtype=float)))


def segregation_steady_logistic(pe: float, small_fraction: float = 0.5) -> float:
    """S_inf of the constant-Pe logistic with mean K; equals eq. (SPe) when K = 1/2.

    int phi (1 - phi) dz = (phi(0) - phi(1))/Pe because phi' = -Pe phi (1 - phi).
    """
    k = small_fraction
    if pe <= 0:
        return 0.0
    zc = logistic_centre(pe, k)
    mixed = (expit(pe * zc) - expit(pe * (zc - 1.0))) / pe
    # S ~ Pe^2/48 at small Pe is the difference of two nearly equal terms: its rounding error
    # (~1e-11) can put it just below 0, and a variance ratio lies in [0, 1]
    return float(np.clip(1.0 - mixed / (k * (1.0 - k)), 0.0, 1.0))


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
    return float(closure.kappa(np.array([float(phi)]))[0])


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
