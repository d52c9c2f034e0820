r"""Exact no-diffusion (Pe -> infinity) limit of the constant closure from the unstable start.

Problem
-------
With the constant closure (segregation velocity and diffusivity frozen at phi = K) and in the
model's units ``t_hat = t f_ref / h`` and ``z_hat = z / h`` in [0, 1], the segregation-remixing
equation is viscous Burgers (see :mod:`granmix.exact.colehopf`),

.. math::
    \phi_t + F(\phi)_z = Pe^{-1}\phi_{zz}, \qquad F(\phi) = -\phi(1 - \phi),

with zero total flux at z = 0 and z = 1 (small grains, concentration phi, move down). As
Pe -> infinity its solutions tend to the entropy solution of the conservation law
``phi_t + F(phi)_z = 0`` with zero flux at the walls. This module gives that solution, for the
unstable start ``phi = 0`` for ``z < 1/2`` and ``phi = 1`` for ``z > 1/2`` (mean K = 1/2), in
closed form.

Derivation
----------
F is convex (F'' = 2) with characteristic speed ``c(phi) = F'(phi) = 2 phi - 1``: phi = 0 moves
down at speed 1 and phi = 1 moves up at speed 1.  Across a discontinuity between a lower state
``phi_-`` and an upper state ``phi_+`` the Rankine-Hugoniot speed is

.. math::
    \dot s = \frac{F(\phi_+) - F(\phi_-)}{\phi_+ - \phi_-} = \phi_+ + \phi_- - 1,

admissible (Lax) iff ``c(phi_-) > s' > c(phi_+)``, i.e. iff ``phi_- > phi_+`` (more small grains
below).  The zero-flux walls are satisfied by any state with F = 0, i.e. phi = 0 or phi = 1, and
by nothing else.

1. ``0 <= t <= 1/2`` -- rarefaction.  The initial jump has ``phi_- = 0 < phi_+ = 1``: not
   admissible, so it opens into the centred fan ``c(phi) = (z - 1/2)/t``,

   .. math:: \phi = \tfrac12\left(1 + \frac{z - 1/2}{t}\right), \qquad |z - 1/2| \le t,

   with ``phi = 0`` below and ``phi = 1`` above.  The outer states 0 and 1 touch the walls,
   where they carry zero flux, so nothing happens there until the fan edges (speed -1 and +1)
   reach the walls at ``t = 1/2``.  Then

   .. math:: S = 4\int_0^1 (\phi - \tfrac12)^2 dz
             = 4\left[2 (\tfrac12 - t)\tfrac14 + \int_{-t}^{t}\frac{x^2}{4t^2}dx\right]
             = 1 - \frac{4t}{3}.

2. ``1/2 <= t <= 2`` -- two shocks grow wall layers.  For ``t > 1/2`` the fan would give
   ``phi(0) = (1 - 1/(2t))/2 > 0`` at the bottom, with a downward flux F < 0 into the wall: the
   small grains it carries pile up in a layer of ``phi = 1`` (which carries zero flux) on the
   bottom, bounded by a shock ``z = s_b(t)`` with ``phi_- = 1`` and ``phi_+`` the fan value.
   Its speed is ``s_b' = phi_fan(s_b, t) = 1/2 + (s_b - 1/2)/(2t)``, and it is admissible
   (``c(1) = 1 > phi_+ > 2 phi_+ - 1``).  The fan characteristics (speed ``2 phi - 1 < phi``)
   run into the shock from above and the layer's characteristics (speed 1) from below, so the
   fan is not reflected: it keeps its form ``phi = (1 + (z - 1/2)/t)/2`` between the shocks and
   is eaten by them.  The linear ODE with ``s_b(1/2) = 0`` integrates exactly:

   .. math:: s_b(t) = \tfrac12 - w(t), \qquad w(t) = \sqrt{2t} - t.

   By the symmetry ``phi(z, t) -> 1 - phi(1 - z, t)`` a layer of ``phi = 0`` (large grains)
   grows at the top, behind the shock ``s_t = 1/2 + w(t)`` with speed ``phi_fan - 1`` (check:
   ``s_t' = -1 + 1/sqrt(2t) = -1/2 + (s_t - 1/2)/(2t)``).  The solution is

   .. math:: \phi = 1 \ (z < s_b), \qquad \phi = \tfrac12\left(1 + \frac{z - 1/2}{t}\right)
             \ (s_b < z < s_t), \qquad \phi = 0 \ (z > s_t),

   and mass is conserved (the depth mean stays 1/2 by the symmetry), which also follows from
   Rankine-Hugoniot.  Its degree of segregation is

   .. math:: S(t) = 1 - 2w + \frac{2 w^3}{3 t^2}, \qquad w = \sqrt{2t} - t,

   which joins ``1 - 4t/3`` with a continuous first derivative at ``t = 1/2`` (w = 1/2,
   w' = 0, S = 1/3, S' = -4/3).

3. ``t >= 2`` -- segregated.  The shocks meet at ``z = 1/2`` when ``w = 0``, i.e.
   ``sqrt(2t) = t``: **t = 2** exactly, when the fan has been used up.  What is left is
   ``phi = 1`` below ``z = 1/2`` and ``phi = 0`` above, joined by a stationary admissible shock
   (speed ``1 + 0 - 1 = 0``): the stable, fully segregated state, S = 1, reached in finite time.
   S reaches 1 with slope ``S'(2-) = 1`` (a kink: the inviscid S is not smooth at t = 2).

Minimum of S.  With ``t = 2 y^2`` (so ``w = 2 y (1 - y)``, ``y`` in [1/2, 1]),
``S = 1 - 4 y (1 - y) + (4/3)(1 - y)^3 / y``, and ``dS/dy = 0`` reduces to ``4 y^3 = 1``.
Hence, exactly,

.. math:: t_{min} = 2^{-1/3} = 0.79370052598...,
          \qquad S_{min} = 8 y^2 - 3 = 2^{5/3} - 3 = 0.17480210393...,

(using ``1/y = 4 y^2``), which confirms the quoted values t ~ 0.794 and S ~ 0.1748.

Viscous correction.  At finite Pe the exact Cole-Hopf solution (:mod:`granmix.exact.colehopf`)
differs from this limit by a diffusive correction.  On the fan stage it is
``S - (1 - 4t/3) ~ -(2.3..2.8) ln(Pe)/Pe`` (measured for Pe = 250..1400 at t = 0.25..0.45): the
remixing term ``-(8/Pe) int phi_z^2 dz = -4/(Pe t)`` of the variance budget, integrated from
``t ~ 1/Pe``, gives the logarithm.  The minimum moves earlier by ``~ 11/Pe`` and lower by
``~ 3/Pe``.  :mod:`granmix.verify` measures this on the solver at Pe = 1000 and 2000.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "T_FAN_AT_WALLS",
    "T_SEGREGATED",
    "inviscid_minimum",
    "inviscid_profile",
    "inviscid_segregation",
    "shock_positions",
]

Array = NDArray[np.float64]

#: The rarefaction fan reaches both walls at t_hat = 1/2.
T_FAN_AT_WALLS = 0.5
#: The two wall shocks meet at z_hat = 1/2 at t_hat = 2: segregated (S = 1) from then on.
T_SEGREGATED = 2.0


def _check_t(t: ArrayLike) -> Array:
    ta = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(ta) & (ta >= 0)):
        raise ValueError(f"t must be finite and >= 0 (accepted range 0 <= t < inf), got {t!r}")
    return ta


def shock_positions(t: ArrayLike) -> tuple[Array, Array]:
    """Positions of the bottom and top wall shocks, ``s_b = 1/2 - w`` and ``s_t = 1/2 + w``.

    Parameters
    ----------
    t : array_like
        Times ``t_hat >= 0``.

    Returns
    -------
    s_b, s_t : numpy.ndarray
        ``w = sqrt(2 t) - t`` for ``1/2 <= t <= 2``; before ``t = 1/2`` there are no shocks and
        the walls are returned (``s_b = 0``, ``s_t = 1``); after ``t = 2`` both are at 1/2.
    """
    ta = _check_t(t)
    tc = np.clip(ta, T_FAN_AT_WALLS, T_SEGREGATED)
    w = np.sqrt(2.0 * tc) - tc
    return 0.5 - w, 0.5 + w


def inviscid_profile(z: ArrayLike, t: ArrayLike) -> Array:
    """Exact entropy solution ``phi(z, t)`` of the no-diffusion limit, unstable start.

    Parameters
    ----------
    z : array_like
        Heights ``z_hat`` in [0, 1].
    t : array_like
        Times ``t_hat >= 0``; broadcast against ``z``.

    Returns
    -------
    numpy.ndarray
        phi with the broadcast shape of ``z`` and ``t``.  At ``t = 0`` the right-continuous
        initial step (``phi = 1`` for ``z >= 1/2``); on a shock the fan-side value; for
        ``t >= 2`` the segregated state with ``phi(1/2) = 1/2``.
    """
    za = np.asarray(z, dtype=float)
    ta = _check_t(t)
    if not np.all((za >= 0) & (za <= 1)):
        raise ValueError(f"z must lie in [0, 1] (accepted range 0 <= z <= 1), got {z!r}")
    za, ta = np.broadcast_arrays(za, ta)
    x = za - 0.5
    with np.errstate(divide="ignore", invalid="ignore"):
        fan = 0.5 * (1.0 + x / ta)
    # t <= 1/2: phi = 0 below the fan, 1 above (t = 0: the step, right-continuous)
    early = np.where(x < -ta, 0.0, np.where(x > ta, 1.0, fan))
    early = np.where(ta == 0, (x >= 0).astype(float), early)
    # 1/2 < t: phi = 1 below s_b, 0 above s_t, the fan between (t >= 2: w = 0)
    s_b, s_t = shock_positions(ta)
    late = np.where(za < s_b, 1.0, np.where(za > s_t, 0.0, fan))
    late = np.where(ta >= T_SEGREGATED, np.where(x < 0, 1.0, np.where(x > 0, 0.0, 0.5)), late)
    return np.where(ta <= T_FAN_AT_WALLS, early, late)


def inviscid_segregation(t: ArrayLike) -> float | Array:
    """Exact degree of segregation ``S(t) = 4 int_0^1 (phi - 1/2)^2 dz`` of the limit.

    Parameters
    ----------
    t : float or array_like
        Times ``t_hat >= 0``.

    Returns
    -------
    float or numpy.ndarray
        ``1 - 4t/3`` for ``t <= 1/2``; ``1 - 2w + 2 w^3/(3 t^2)`` with ``w = sqrt(2t) - t`` for
        ``1/2 <= t <= 2``; ``1`` for ``t >= 2`` (see the module docstring).
    """
    ta = _check_t(t)
    tc = np.clip(ta, T_FAN_AT_WALLS, T_SEGREGATED)
    w = np.sqrt(2.0 * tc) - tc
    late = 1.0 - 2.0 * w + 2.0 * w**3 / (3.0 * tc * tc)
    s = np.where(ta <= T_FAN_AT_WALLS, 1.0 - 4.0 * ta / 3.0, late)
    return float(s) if s.ndim == 0 else s


def inviscid_minimum() -> tuple[float, float]:
    """Time and value of the minimum of the exact inviscid S(t).

    Returns
    -------
    t_min, S_min : float
        ``t_min = 2**(-1/3) = 0.793700525984...`` and ``S_min = 2**(5/3) - 3 =
        0.174802103936...`` (roots of ``4 y^3 = 1`` with ``t = 2 y^2``; derivation in the
        module docstring).
    """
    return float(2.0 ** (-1.0 / 3.0)), float(2.0 ** (5.0 / 3.0) - 3.0)
