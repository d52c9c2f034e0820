r"""Zero-flux steady states of the N-species equation: closed form for additive rates, a tight
boundary-value reference otherwise.

At steady state every species' flux vanishes (:mod:`granmix.mixture_model`):

.. math::  \partial_{\hat z}\ln\phi_i = -\frac{h}{D}\sum_j f_{ij}\phi_j, \qquad i = 0..N-1,

with the N - 1 mass conditions int_0^1 phi_i dz_hat = K_i (sum_i phi_i = 1 is kept by the
equations, because sum_ij f_ij phi_i phi_j = 0).

Additive rates (:func:`additive_steady_state`), f_ij = c (u_i - u_j) (the logarithmic closure of
:class:`~granmix.mixture_closures.Schlick2016`, u_i = -ln d_i; the size-and-density closure
``log_size_density_mean``, u_i = C_rho ln rho_i - C_s ln d_i, whose u the closure's
``additive_form(phi, d, rho, gdot)`` gives with the species densities): the right-hand side
is -lambda (u_i - ubar) with lambda = h c/D and ubar = sum_k phi_k u_k, so in the stretched
coordinate zeta, dzeta/dz_hat = lambda,

.. math::  \phi_i(\zeta) = \frac{a_i e^{-u_i\zeta}}{\sum_k a_k e^{-u_k\zeta}},

closed form, the N-species counterpart of eq. (phisan). lambda depends on dbar(zeta) (and on
gdot, p where they do not cancel), so zeta(z_hat) is one quadrature, dzeta/dz_hat =
lambda(z_hat, dbar(phi(zeta))); the a_i (N - 1 ratios) are fixed by the mass conditions.

Any closure (:func:`reference_steady_state`): shooting in ln phi_i from the bottom wall,
unknowns the N - 1 free bottom fractions (a softmax of N - 1 logarithms), residuals the mass
conditions; DOP853 at rtol 1e-12. For N = 2 the reference is solved about phi = K instead
(unknown: the height where phi_0 = K_0), which stays well conditioned where the profile leaves a
wall exponentially close to a zero of the rate (``duan2021``). The two are different formulations
of the same problem, so each checks the other where both apply.

Both need the whole layer to flow (gdot > 0 everywhere) and a bounded Peclet number (no p = 0 top
for a pressure-dependent closure); :func:`mixture_steady_state` returns None otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, root
from scipy.special import logsumexp

from ..grid import Grid
from ..mixture_model import MixtureModel
from ..model import CELL_PECLET_LIMIT

__all__ = [
    "MixtureSteadyState",
    "additive_steady_state",
    "reference_steady_state",
    "mixture_steady_state",
]

Array = NDArray[np.float64]
_RTOL, _ATOL = 1e-12, 1e-14


@dataclass(frozen=True)
class MixtureSteadyState:
    """A steady state: cumulative masses int_0^z phi_i at the grid faces and the profile's
    int phi_i^2 (for S_inf)."""

    faces: Array  #: z_hat of the faces (nz + 1)
    mass: Array  #: (N, nz + 1) int_0^z phi_i dz_hat at the faces
    phi_bottom: Array  #: (N,) phi_i at z_hat = 0
    square: Array  #: (N,) int_0^1 phi_i^2 dz_hat
    K: Array  #: (N,) the depth means
    method: str  #: "additive" (closed form), "shooting" or "levels" (N = 2 about phi = K)

    @property
    def phi_cells(self) -> Array:
        """Exact cell averages (N, nz)."""
        return np.diff(self.mass, axis=1) / np.diff(self.faces)

    @property
    def S_species(self) -> Array:
        """Var(phi_i) / (K_i (1 - K_i)) of the exact profile (the variance int phi_i^2 - K_i^2
        is clipped at 0: it is non-negative, but rounds to about -1e-16 on a uniform profile)."""
        return np.maximum(self.square - self.K**2, 0.0) / (self.K * (1.0 - self.K))

    @property
    def S_inf(self) -> float:
        """sum_i Var(phi_i) / sum_i K_i (1 - K_i) of the exact profile (variances clipped at 0,
        as in :attr:`S_species`)."""
        var = np.maximum(self.square - self.K**2, 0.0)
        return float(np.sum(var) / np.sum(self.K * (1.0 - self.K)))


def _softmax(v: Array) -> Array:
    e = np.exp(v - np.max(v))
    return e / np.sum(e)


def _profiles(model: MixtureModel, z: float) -> tuple[float, float]:
    zz = np.array([z])
    gdot = float(np.asarray(model.shear_profile(zz), dtype=float)[0])
    return gdot, float(model.pressure(zz)[0])


def _can_solve(model: MixtureModel) -> bool:
    shear = model.shear_profile
    flows = shear.flows_above_base and not shear.has_static_base
    singular = model.pressure.singular_top and model.closure.pressure_exponent > 0
    return bool(flows and not singular)


def _solve_masses(
    model: MixtureModel,
    unknowns0: Array,
    shoot: object,
) -> tuple[Array, object]:
    k = model.mixture.K
    n = model.n

    def residual(v: Array) -> Array:
        sol = shoot(v, None)  # type: ignore[operator]
        return np.asarray(sol.y[n : 2 * n - 1, -1] - k[:-1])

    best = root(residual, unknowns0, method="hybr", options={"xtol": 1e-13})
    if not best.success or np.max(np.abs(residual(best.x))) > 1e-10:
        best = root(residual, best.x, method="lm", options={"xtol": 1e-14, "ftol": 1e-14})
    err = float(np.max(np.abs(residual(best.x))))
    if err > 1e-9:
        raise RuntimeError(f"steady-state mass conditions not met (residual {err:.3g})")
    return best.x, shoot


def _result(model: MixtureModel, sol: object, phi0: Array, method: str) -> MixtureSteadyState:
    n = model.n
    y = np.asarray(sol.y)  # type: ignore[attr-defined]
    mass = y[n : 2 * n]
    mass = np.concatenate([mass[: n - 1], (model.grid.faces - mass[: n - 1].sum(0))[None]], 0)
    square = y[2 * n : 3 * n, -1]
    return MixtureSteadyState(model.grid.faces, mass, phi0, square, model.mixture.K, method)


def additive_steady_state(model: MixtureModel, guess: Array | None = None) -> MixtureSteadyState:
    """The closed-form steady state of an additive closure (module docstring): unknowns
    ln a_i (i < N - 1, ln a_{N-1} = 0), one quadrature for zeta(z_hat).

    Since phi(zeta = 0) = a / sum(a), the unknowns start from bottom-wall fractions: ``guess``
    (if given; entries below 1e-16 start at 1e-16), then the depth means K, and where the mass
    conditions are not met from there, the discrete steady state's fractions extrapolated to the
    wall (as in
    :func:`reference_steady_state`). The result is the closed form's, to rtol 1e-12.
    """
    closure = model.closure
    n, d, h = model.n, model.d, model.h
    _, u = closure.additive_form(model.mixture.K, d, model.rho, 1.0)

    def phi_of(zeta: float, log_a: Array) -> Array:
        return _softmax(log_a - u * zeta)

    def shoot(v: Array, faces: Array | None) -> object:
        log_a = np.append(v, 0.0)

        def rhs(z: float, s: Array) -> Array:
            phi = phi_of(s[0], log_a)
            gdot, _ = _profiles(model, z)
            c, _ = closure.additive_form(phi, d, model.rho, gdot)
            lam = h * float(np.ravel(c)[0]) / float(closure.diffusivity(phi, d, gdot))
            # the species masses are those of the whole set (all N), their squares likewise
            return np.concatenate([[lam], phi, phi**2])

        s0 = np.zeros(1 + 2 * n)
        sol = solve_ivp(rhs, (0.0, 1.0), s0, "DOP853", t_eval=faces, rtol=_RTOL, atol=_ATOL)
        # reorder to the shooting layout: rows n..2n-1 masses, 2n..3n-1 squares
        sol.y = np.concatenate([np.zeros((n, sol.y.shape[1])), sol.y[1:]], axis=0)
        return sol

    def starts():
        if guess is not None:  # a wall value of exactly 0 (round-off) starts at 1e-16
            yield np.log(np.maximum(np.asarray(guess, dtype=float), 1e-16))
        yield np.log(model.mixture.K)  # the depth means K
        yield _discrete_start(model)  # the discrete steady state's wall values

    failure: RuntimeError | None = None
    for log_guess in starts():
        try:
            v, _ = _solve_masses(model, log_guess[:-1] - log_guess[-1], shoot)
            break
        except RuntimeError as exc:
            failure = exc
    else:
        assert failure is not None
        raise failure
    sol = shoot(v, model.grid.faces)
    return _result(model, sol, phi_of(0.0, np.append(v, 0.0)), "additive")


#: the coarsest grid the shooting's start is taken from, when the model's grid is finer (the
#: discrete steady state's cost grows with nz: ten species at nz = 2 10^4, 53 s; the start need
#: only be within discretisation error)
_START_NZ = 250


def _discrete_start(model: MixtureModel) -> Array:
    """ln phi_i at z = 0 of the discrete steady state (:func:`_log_wall_values`), on the
    coarsest grid of at least :data:`_START_NZ` cells whose cell Peclet number is at most half
    the bound :data:`~granmix.model.CELL_PECLET_LIMIT` (a coarse grid near the bound gives a
    discrete steady state that Newton may not reach), or on the model's own grid where that is
    no finer, or where the coarse one's steady state is not found."""
    nz = model.grid.nz
    coarse = max(_START_NZ, math.ceil(nz * model.cell_peclet / (0.5 * CELL_PECLET_LIMIT)))
    if coarse < nz:
        try:
            return _log_wall_values(model.on_grid(Grid(coarse)).steady_state())
        except RuntimeError:
            pass  # the model's own grid
    return _log_wall_values(model.steady_state())


def _log_wall_values(cells: Array) -> Array:
    """ln phi_i at z = 0 from discrete steady cell averages (N, nz), extrapolated in ln phi from
    the two lowest cells where phi_i > 0 (a fraction below the smallest double at the wall keeps
    its logarithm)."""
    out = np.empty(cells.shape[0])
    for i, row in enumerate(cells):
        pos = np.flatnonzero(row > 1e-300)
        if pos.size < 2:
            out[i] = np.log(1e-300)
            continue
        c0, c1 = pos[0], pos[1]
        slope = (np.log(row[c1]) - np.log(row[c0])) / (c1 - c0)
        out[i] = np.log(row[c0]) - (c0 + 0.5) * slope
    return out


def reference_steady_state(model: MixtureModel, guess: Array | None = None) -> MixtureSteadyState:
    """The steady state of any closure by shooting in ln phi (module docstring); for N = 2
    (without ``guess``) solved about phi = K first (:func:`_two_species_levels`), from the wall
    where that fails.

    ``guess``: bottom-wall fractions to start from (default: those of the discrete steady state,
    :meth:`~granmix.mixture_model.MixtureModel.steady_state`, extrapolated to the wall, on a grid
    of at most :data:`_START_NZ` cells where the cell Peclet number allows
    (:func:`_discrete_start`): a start within discretisation error, so the shooting converges
    in a few iterations; the result is the shooting solution's, to rtol 1e-12, whatever the
    start).
    """
    closure = model.closure
    n, d, h, rho, g = model.n, model.d, model.h, model.rho, model.g
    if n == 2 and guess is None:
        try:
            return _two_species_levels(model)
        except RuntimeError:
            pass  # shoot from the wall instead
    if guess is None:
        log_guess = _discrete_start(model)
    else:
        log_guess = np.log(np.maximum(np.asarray(guess, dtype=float), 1e-300))

    def shoot(v: Array, faces: Array | None) -> object:
        full = np.append(v, 0.0)
        log_phi0 = full - logsumexp(full)

        def rhs(z: float, s: Array) -> Array:
            phi = np.exp(s[:n])
            gdot, p = _profiles(model, z)
            f = closure.pair_rates(phi, d, rho, gdot, p, g)
            dd = float(closure.diffusivity(phi, d, gdot))
            return np.concatenate([-(h / dd) * (f @ phi), phi, phi**2])

        s0 = np.concatenate([log_phi0, np.zeros(2 * n)])
        return solve_ivp(rhs, (0.0, 1.0), s0, "DOP853", t_eval=faces, rtol=_RTOL, atol=_ATOL)

    v0 = log_guess[:-1] - log_guess[-1]
    v, _ = _solve_masses(model, v0, shoot)
    sol = shoot(v, model.grid.faces)
    return _result(model, sol, _softmax(np.append(v, 0.0)), "shooting")


#: a level height's mass excess this small is round-off (the mass of species 0 is K_0 <= 1)
_LEVEL_MASS_TOL = 1e-14


def _two_species_levels(model: MixtureModel) -> MixtureSteadyState:
    r"""N = 2 solved about the height z_k where phi_0 = K_0 (the bidisperse exact solution's
    way, :mod:`granmix.exact.steady`): u = ln(phi_0/phi_1) obeys du/dz_hat = -h f_01 / D,
    integrated from z_k down to the bottom and up to the top; z_k in (0, 1) by brentq on the mass
    of species 0. Shooting from a wall cannot resolve a profile that leaves the wall exponentially
    close to a zero of f_01 (a closure whose direction of segregation depends on the
    composition, such as ``duan2021``, has one inside (0, 1)); from phi = K both directions run
    towards the profile's plateaus, which is stable.
    """
    closure, d, h, rho, g = model.closure, model.d, model.h, model.rho, model.g
    k0 = float(model.mixture.K[0])
    u_k = math.log(k0 / (1.0 - k0))
    faces = model.grid.faces

    def rhs(z: float, s: Array) -> Array:
        phi0 = 1.0 / (1.0 + math.exp(-s[0])) if s[0] > -700 else 0.0
        phi = np.array([phi0, 1.0 - phi0])
        gdot, p = _profiles(model, z)
        f01 = float(closure.pair_rates(phi, d, rho, gdot, p, g)[0, 1])
        dd = float(closure.diffusivity(phi, d, gdot))
        return np.array([-(h / dd) * f01, phi0, phi0 * phi0, (1.0 - phi0) ** 2])

    def halves(zk: float, want: bool) -> tuple[object, object]:
        below = faces[faces <= zk][::-1] if want else None
        above = faces[faces > zk] if want else None
        s0 = np.array([u_k, 0.0, 0.0, 0.0])
        kw = {"method": "DOP853", "rtol": _RTOL, "atol": _ATOL}
        return (
            solve_ivp(rhs, (zk, 0.0), s0, t_eval=below, **kw),
            solve_ivp(rhs, (zk, 1.0), s0, t_eval=above, **kw),
        )

    def excess(zk: float) -> float:
        down, up = halves(zk, False)
        return float(up.y[1, -1] - down.y[1, -1]) - k0  # type: ignore[attr-defined]

    lo, hi = 1e-12, 1.0 - 1e-12
    e_lo, e_hi = excess(lo), excess(hi)
    if e_lo * e_hi <= 0:
        zk = brentq(excess, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    elif min(abs(e_lo), abs(e_hi)) <= _LEVEL_MASS_TOL:
        # the level height at a wall, to round-off: a rate that vanishes at phi = K at every
        # height (a neutral composition, such as duan2021's c_l,eq) gives a uniform profile, from
        # any level height in exact arithmetic; but phi = K is then a fixed point of the ODE,
        # unstable one way, where round-off in phi(u_k) grows (e_lo 0.075, e_hi 1e-16 at c_l,eq)
        zk = lo if abs(e_lo) < abs(e_hi) else hi
    else:
        raise RuntimeError("steady-state mass conditions not met (no level height in (0, 1))")
    down, up = halves(zk, True)
    yd, yu = np.asarray(down.y)[:, ::-1], np.asarray(up.y)  # type: ignore[attr-defined]
    bottom = np.asarray(down.y)[:, -1]  # type: ignore[attr-defined]
    cols = np.concatenate([yd, yu], axis=1)  # at the faces, bottom to top
    mass0 = cols[1] - bottom[1]
    top = np.asarray(up.y)[:, -1]  # type: ignore[attr-defined]
    squares = np.array([top[2] - bottom[2], top[3] - bottom[3]])
    phi_bottom = 1.0 / (1.0 + math.exp(-bottom[0])) if bottom[0] > -700 else 0.0
    mass = np.stack([mass0, faces - mass0])
    return MixtureSteadyState(
        faces, mass, np.array([phi_bottom, 1.0 - phi_bottom]), squares, model.mixture.K, "levels"
    )


def mixture_steady_state(model: MixtureModel) -> MixtureSteadyState | None:
    """The closed form where the rates are additive, else the shooting reference; None where
    neither applies (a still part of the layer, or a p = 0 top with pressure-dependent rates)."""
    if not _can_solve(model):
        return None
    if model.closure.has_additive_rates:
        return additive_steady_state(model)
    return reference_steady_state(model)
