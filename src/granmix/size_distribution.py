r"""Binned grain-size distributions: N species (diameters, volume fractions) for N-species runs.

Two sources of a size distribution, each turned into at most :data:`N_BINS_MAX` bins:

- :func:`lognormal_bins`: a volume-based lognormal, :math:`\ln d \sim \mathcal N(\mu, s^2)` with
  :math:`\mu = \ln d_{50}` (d50 the volume median diameter) and :math:`s = \ln\sigma_g`
  (sigma_g the geometric standard deviation), truncated to :math:`\mu \pm n_\sigma s` and cut
  into bins of equal width in ln d;
- :func:`sieve_bins`: a measured sieve curve, the cumulative volume (mass, at one density)
  fraction passing each sieve; each pair of consecutive sieves is a bin.

Both return ``(diameters, fractions)``: 1-D arrays, fractions > 0 summing to 1 (``math.fsum`` of
them is exactly 1.0), diameters increasing. The representative diameter of a bin is its
**volume-weighted geometric mean**, :math:`d_k = \exp(\mathrm{E}[\ln d \mid \text{bin } k])`
under the volume distribution:

- lognormal: with standardised edges :math:`a_k, b_k` (:math:`(\ln d - \mu)/s`),
  :math:`\ln d_k = \mu + s\,[\varphi(a_k) - \varphi(b_k)]/[\Phi(b_k) - \Phi(a_k)]`
  (the mean of a truncated normal), so :math:`\sum_k f_k \ln d_k` equals the (truncated)
  distribution's mean of ln d exactly, and the volume-weighted mean diameter
  :math:`\sum_k f_k d_k` (granmix's d̄ of a uniform mixture) converges to the distribution's at
  second order in the bin width;
- sieve: :math:`d_k = \sqrt{D_k D_{k+1}}` for sieves D_k < D_{k+1}, exact when the passing
  fraction is linear in ln d between two sieves (the usual semi-log reading of a sieve curve).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .params import _HUGE, _TINY, ParameterError, real_array, real_number, whole_number

__all__ = ["N_BINS_MAX", "PASSING_TOL", "lognormal_bins", "sieve_bins"]

Array = NDArray[np.float64]

#: The most bins (species) a distribution may be cut into.
N_BINS_MAX = 50
#: A sieve curve's first and last passing fractions must be within this of 0 and 1.
PASSING_TOL = 1e-9


def _unit_sum(w: Array) -> Array:
    """w / sum(w), with the largest entry corrected so that math.fsum of the result is 1.0."""
    f = w / math.fsum(w)
    k = int(np.argmax(f))
    f[k] = 1.0 - math.fsum(np.delete(f, k))
    return f


def _normal_mass(a: Array, b: Array) -> Array:
    """Phi(b) - Phi(a) for a < b, from the tail that keeps its relative precision."""
    from scipy.special import ndtr

    upper = a >= 0
    return np.where(upper, ndtr(-a) - ndtr(-b), ndtr(b) - ndtr(a))


def lognormal_bins(
    d50: float, sigma_g: float, n_bins: int, *, n_sigma: float = 3.0
) -> tuple[Array, Array]:
    r"""A volume-based lognormal size distribution cut into ``n_bins`` bins.

    The volume fraction of grains with ln d in [x, x + dx] is
    :math:`\varphi((x - \mu)/s)\,dx/s` with :math:`\mu = \ln d_{50}`, :math:`s = \ln\sigma_g`,
    truncated to :math:`|x - \mu| \le n_\sigma s` (the truncated mass is shared out in
    proportion: fractions are renormalised to sum to 1) and cut into bins of equal width
    :math:`2 n_\sigma s / n` in ln d. Bin k has fraction
    :math:`f_k \propto \Phi(b_k) - \Phi(a_k)` and diameter
    :math:`d_k = \exp(\mu + s[\varphi(a_k) - \varphi(b_k)]/[\Phi(b_k) - \Phi(a_k)])`, its
    volume-weighted geometric mean (a_k, b_k the standardised edges).

    Parameters
    ----------
    d50
        Volume median diameter [m], > 0.
    sigma_g
        Geometric standard deviation [-], > 1 (1 would be one size).
    n_bins
        Number of bins, an integer in [1, 50].
    n_sigma
        Half-width of the truncation in units of ln(sigma_g), in (0, 8].

    Returns
    -------
    diameters, fractions
        1-D arrays of length ``n_bins``: diameters [m] increasing, fractions > 0 with
        ``math.fsum(fractions) == 1.0``.
    """
    d50 = real_number("d50", d50)
    if not d50 > 0:
        raise ParameterError(f"d50={d50:g} is outside the accepted range (0, inf) [m]")
    sigma_g = real_number("sigma_g", sigma_g)
    if not sigma_g > 1:
        raise ParameterError(
            f"sigma_g={sigma_g:g} is outside the accepted range (1, inf) (geometric standard"
            " deviation; 1 is a single size: give that size as one species instead)"
        )
    n = whole_number("n_bins", n_bins)
    if not 1 <= n <= N_BINS_MAX:
        raise ParameterError(f"n_bins={n} is outside the accepted range [1, {N_BINS_MAX}]")
    n_sigma = real_number("n_sigma", n_sigma)
    if not 0 < n_sigma <= 8:
        raise ParameterError(f"n_sigma={n_sigma:g} is outside the accepted range (0, 8]")
    mu, s = math.log(d50), math.log(sigma_g)
    edges = np.linspace(-n_sigma, n_sigma, n + 1)  # standardised
    a, b = edges[:-1], edges[1:]
    mass = _normal_mass(a, b)
    pdf = np.exp(-0.5 * edges**2) / math.sqrt(2 * math.pi)
    mean_z = (pdf[:-1] - pdf[1:]) / mass
    with np.errstate(over="ignore", under="ignore"):
        d = np.exp(mu + s * mean_z)
    if not (d[0] >= _TINY and d[-1] <= _HUGE):
        raise ParameterError(
            f"d50={d50:g} m and sigma_g={sigma_g:g} give bin diameters from {d[0]:.3g} to "
            f"{d[-1]:.3g} m, beyond what can be computed [{_TINY:g}, {_HUGE:g}]: narrow sigma_g "
            "or n_sigma"
        )
    return d, _unit_sum(mass)


def sieve_bins(sizes: ArrayLike, passing: ArrayLike) -> tuple[Array, Array]:
    r"""Bins from a measured sieve curve: the volume fraction passing each sieve.

    Bin k lies between sieves D_k < D_{k+1} with fraction
    :math:`f_k = P(D_{k+1}) - P(D_k)` and diameter :math:`d_k = \sqrt{D_k D_{k+1}}` (its
    volume-weighted geometric mean when P is linear in ln d in between). Bins with no material
    (consecutive passing fractions within the tolerance 1e-9 of each other) are dropped, so the
    model never sees a zero (or vanishing) fraction.

    Parameters
    ----------
    sizes
        Sieve apertures D_k [m], strictly increasing (finest first), each > 0; 2 to 51 sieves.
    passing
        Cumulative volume fraction passing each sieve, non-decreasing in [0, 1], starting at 0
        (nothing passes the finest sieve: add the pan's lower size if needed) and ending at 1
        (everything passes the coarsest), each within 1e-9.

    Returns
    -------
    diameters, fractions
        1-D arrays, one entry per non-empty bin: diameters [m] increasing, fractions > 0 with
        ``math.fsum(fractions) == 1.0``.
    """
    dd = real_array(sizes, "sizes (sieve apertures)", "a 1-D array of sizes [m]")
    pp = real_array(passing, "passing (fraction passing)", "a 1-D array of fractions")
    if dd.ndim != 1 or pp.ndim != 1 or dd.size != pp.size:
        raise ParameterError(
            f"sizes and passing must be 1-D arrays of one length (one passing fraction per"
            f" sieve), got shapes {dd.shape} and {pp.shape}"
        )
    if not 2 <= dd.size <= N_BINS_MAX + 1:
        raise ParameterError(
            f"{dd.size} sieves is outside the accepted range [2, {N_BINS_MAX + 1}]"
            f" (at most {N_BINS_MAX} bins)"
        )
    if not (np.isfinite(dd) & (dd > 0)).all():
        raise ParameterError("sizes must be finite and in the range (0, inf) [m]")
    if not (np.diff(dd) > 0).all():
        raise ParameterError("sizes must be strictly increasing (list the finest sieve first)")
    if not np.isfinite(pp).all() or (pp < 0).any() or (pp > 1).any():
        raise ParameterError("passing must be finite and in the range [0, 1]")
    if (np.diff(pp) < 0).any():
        k = int(np.argmax(np.diff(pp) < 0))
        raise ParameterError(
            f"passing must be non-decreasing: passing[{k + 1}]={pp[k + 1]:g} <"
            f" passing[{k}]={pp[k]:g}"
        )
    if abs(pp[0]) > PASSING_TOL or abs(pp[-1] - 1) > PASSING_TOL:
        raise ParameterError(
            f"passing must start at 0 and end at 1 (got {pp[0]:g} and {pp[-1]:g}): add the"
            " size below which nothing passes and the size that everything passes"
        )
    ends = pp.copy()
    ends[0], ends[-1] = 0.0, 1.0  # within PASSING_TOL of these: take them as exact
    mass = np.diff(ends)
    keep = mass > PASSING_TOL  # within the curve's tolerance of empty: no material
    mid = np.sqrt(dd[:-1] * dd[1:])
    return mid[keep], _unit_sum(mass[keep])
