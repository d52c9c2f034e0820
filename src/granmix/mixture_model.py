r"""The semi-discrete N-species segregation–remixing equation on the finite-volume grid.

In the diffusive time t_D = t D_ref/h^2 and z_hat = z/h, species i obeys

.. math::
    \partial_{t_D}\phi_i = \partial_{\hat z} Q_i, \qquad
    Q_i = \frac{h}{D_{ref}} \sum_j f_{ij}\phi_i\phi_j + \frac{D}{D_{ref}}\,\partial_{\hat z}\phi_i,

with Q_i = 0 on both walls; Q_i is minus the upward flux F_i of :mod:`granmix.mixture_closures`.
For N = 2 this is eq. (phi_nu) for phi_0 = phi_s and the scheme below is
:class:`~granmix.model.SegregationModel`'s, term by term.

Discretisation (the bidisperse model's, per pair): central face values
phi_f = (phi_k + phi_{k+1})/2, the rates f_ij and D evaluated at the face composition, so the
scheme is conservative and second order. Where the cell Peclet number h dz max|f_ij|/D (bounded
over all compositions by the closure's ``peclet_bound``) exceeds 2 — only near a p = 0 top —
each pair's product is blended with its upwind product
(the sinking species of the pair from the cell above, the rising one from the cell below) with the
bidisperse weight theta_f = max(0, 1 - 2/P_f); elsewhere a grid that coarse is refused.

Sum phi_i = 1 exactly: the model evolves species 0 .. N-2 (the state ``y``, shape (N-1, nz)) and
the last listed species is phi_{N-1} = 1 - sum of the others. Its mass is conserved because the
others' are (every Q_i vanishes on the walls, so each evolved species' mass is kept to round-off),
and the pair fluxes sum to zero over species on every face, so its evolution is the one the
equations give.

The Jacobian is block tridiagonal ((N-1) x (N-1) blocks); :meth:`MixtureModel.jacobian` builds it
by finite differences with a 3 (N-1) colouring of its columns (3 (N-1) right-hand sides).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from .grid import NZ_MAX, Grid
from .mixture import Mixture
from .mixture_closures import MixtureClosure, segregation_order
from .model import CELL_PECLET_LIMIT
from .params import ParameterError, Parameters
from .profiles import ShearData, ShearProfile, make_pressure, make_shear

__all__ = ["MixtureModel", "mixture_required_nz"]

Array = NDArray[np.float64]


class MixtureModel:
    """Right-hand side, Jacobian and scales of the N-species equation in t_D units.

    Parameters
    ----------
    params
        Material, wall and closure coefficients (its composition fields are ignored).
    mixture
        Diameters, depth-mean fractions and densities.
    closure
        The N-species closure.
    grid
        The grid (default nz = 250).
    shear_profile
        User data for ``shear=profile``.
    """

    def __init__(
        self,
        params: Parameters,
        mixture: Mixture,
        closure: MixtureClosure,
        grid: Grid | None = None,
        shear_profile: ShearData | None = None,
    ) -> None:
        self.params = params
        self.mixture = mixture
        self.closure = closure
        self.grid = grid or Grid()
        self._shear_data = shear_profile
        self.n = mixture.n
        self.d = mixture.d
        self.rho = mixture.rho(params.rho_grain)
        if not closure.uses_density and np.ptp(self.rho) > 0:
            given = ",".join(f"{r:g}" for r in self.rho)
            raise ParameterError(
                f"densities={given} differ, but closure={closure.name!r} models size "
                "segregation only; give equal densities or a size-and-density closure "
                "(closure=log_size_density or duan2021)"
            )
        closure.check_species(self.d, self.rho)
        carrier = mixture.carrier_parameters(params)
        self.h = params.layer_height
        self.g = params.g
        self.pressure = pressure = make_pressure(carrier)
        self.shear_profile: ShearProfile = make_shear(carrier, pressure, shear_profile)
        zf = self.grid.interior_faces
        self._p_f = pressure(zf)
        self._gdot_f = np.asarray(self.shear_profile(zf), dtype=float)
        k = mixture.K
        self.D_ref = float(closure.diffusivity(k, self.d, params.shear_rate))
        f_ref = closure.pair_rates(k, self.d, self.rho, params.shear_rate, params.p0, self.g)
        #: reference pair rate max |f_ij| at phi = K, p = p0, gdot = u0/h [m s-1]
        self.f_ref = float(np.max(np.abs(f_ref)))
        #: bottom-up steady order of the species (the closure's order at phi = K)
        self.order = segregation_order(f_ref)
        #: whether the species of each pair adjacent in that order segregate from one another
        #: (f_ab != 0 at phi = K or at one of 8 seeded compositions: False for two species of
        #: the same diameter and density, True for a pair whose rate happens to vanish at K)
        x = np.column_stack([k, np.random.default_rng(0).dirichlet(np.ones(self.n), 8).T])
        f_any = closure.pair_rates(x, self.d, self.rho, params.shear_rate, params.p0, self.g)
        lo, hi = self.order[:-1], self.order[1:]
        self.pair_segregates = np.any(f_any[lo, hi] != 0.0, axis=-1)
        self._s_scale = self.h / self.D_ref
        bound = closure.peclet_bound(self.d, self.rho, self._gdot_f, self._p_f, self.g)
        cell = np.asarray(bound, dtype=float) * self.h * self.grid.dz
        self.cell_peclet = float(np.max(cell)) if cell.size else 0.0
        unbounded = pressure.singular_top and closure.pressure_exponent > 0
        if self.cell_peclet > CELL_PECLET_LIMIT and not unbounded:
            need = self.cell_peclet * self.grid.nz / CELL_PECLET_LIMIT
            advice = (
                f"use nz >= {math.floor(need) + 1}"
                if need < NZ_MAX
                else f"that needs nz > {need:.3g}, beyond the largest grid ({NZ_MAX}): segregation "
                "this strong against diffusion (the size and density ratios, B/A, E, p0) leaves "
                "layers thinner than can be resolved"
            )
            raise ParameterError(
                f"nz={self.grid.nz} is too coarse for this mixture: the cell Peclet number "
                f"{self.cell_peclet:.3g} exceeds {CELL_PECLET_LIMIT:g}, so central face values "
                f"could leave [0, 1]; {advice}"
            )
        self.theta = np.where(
            cell > CELL_PECLET_LIMIT, 1.0 - CELL_PECLET_LIMIT / np.maximum(cell, 1e-300), 0.0
        )
        self.upwind_faces = int(np.count_nonzero(self.theta))
        self._colours: list[NDArray[np.intp]] | None = None

    # ------------------------------------------------------------------ state <-> fractions
    def on_grid(self, grid: Grid) -> MixtureModel:
        """The same model (parameters, mixture, closure, shear data) on another grid."""
        return MixtureModel(self.params, self.mixture, self.closure, grid, self._shear_data)

    def full(self, y: Array) -> Array:
        """All N fractions (N, nz) from the state (N-1, nz) (or flat)."""
        y = np.asarray(y, dtype=float).reshape(self.n - 1, -1)
        return np.concatenate([y, 1.0 - np.sum(y, axis=0, keepdims=True)], axis=0)

    def flux(self, phi: Array) -> Array:
        """Q_i on all nz + 1 faces (zero on the walls), shape (N, nz + 1)."""
        phi_f = 0.5 * (phi[:, 1:] + phi[:, :-1])
        grad = np.diff(phi, axis=1) / self.grid.dz
        f = self.closure.pair_rates(phi_f, self.d, self.rho, self._gdot_f, self._p_f, self.g)
        dcoef = self.closure.diffusivity(phi_f, self.d, self._gdot_f) / self.D_ref
        prod = phi_f[:, None, :] * phi_f[None, :, :]
        if self.upwind_faces:
            # pair (i, j) with f_ij > 0: i sinks, taken from the cell above, j from below
            above, below = phi[:, 1:], phi[:, :-1]
            up = np.where(
                f > 0,
                above[:, None, :] * below[None, :, :],
                below[:, None, :] * above[None, :, :],
            )
            th = self.theta
            prod = (1.0 - th) * prod + th * up
        seg = np.sum(f * prod, axis=1)
        q = np.zeros((self.n, phi.shape[1] + 1))
        q[:, 1:-1] = self._s_scale * seg + dcoef * grad
        return q

    def rhs_full(self, phi: Array) -> Array:
        """d phi_i/d t_D for all N species, shape (N, nz)."""
        return np.diff(self.flux(phi), axis=1) / self.grid.dz

    def rhs(self, t: float, y: Array) -> Array:
        """d y/d t_D as a flat vector (the integrator's right-hand side)."""
        return self.rhs_full(self.full(y))[:-1].ravel()

    # ------------------------------------------------------------------ Jacobian
    def _colouring(self) -> list[NDArray[np.intp]]:
        if self._colours is None:
            nz, m = self.grid.nz, self.n - 1
            cell = np.tile(np.arange(nz), m)
            species = np.repeat(np.arange(m), nz)
            colour = (cell % 3) * m + species
            self._colours = [np.flatnonzero(colour == c) for c in range(3 * m)]
        return self._colours

    def sparsity(self) -> sp.csr_matrix:
        """The block-tridiagonal pattern of the Jacobian (state ordered species-major)."""
        nz, m = self.grid.nz, self.n - 1
        tri = sp.diags([np.ones(nz - 1), np.ones(nz), np.ones(nz - 1)], [-1, 0, 1])
        return sp.kron(np.ones((m, m)), tri, format="csr")

    def jacobian(self, t: float, y: Array) -> sp.csc_matrix:
        """d rhs/d y by coloured forward differences (block tridiagonal, sparse)."""
        y = np.asarray(y, dtype=float).ravel()
        base = self.rhs(t, y)
        nz, m = self.grid.nz, self.n - 1
        rows, cols, vals = [], [], []
        eps = 1e-7
        for group in self._colouring():
            yp = y.copy()
            yp[group] += eps
            diff = (self.rhs(t, yp) - base) / eps
            cell = group % nz
            for target in range(m):
                for off in (-1, 0, 1):
                    c = cell + off
                    ok = (c >= 0) & (c < nz)
                    r = target * nz + c[ok]
                    rows.append(r)
                    cols.append(group[ok])
                    vals.append(diff[r])
        size = nz * m
        return sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(size, size),
        )

    def steady_state(
        self, guess: Array | None = None, tol: float = 1e-13, max_iter: int = 50
    ) -> Array:
        """The discrete steady state (N, nz) by Newton's method, without time stepping: rhs = 0
        on every cell but the top one of each evolved species, whose equation is replaced by its
        mass condition mean(phi_i) = K_i (the rhs rows of a species sum to zero, so one is
        redundant).

        With no ``guess``, Newton starts from the end of a pseudo-transient march from the mixed
        state (backward-Euler steps growing 3x from t_D = 1e-4, each solved by Newton), which
        reaches the basin of the steady state whatever the Peclet number.
        """
        nz, m = self.grid.nz, self.n - 1
        k = self.mixture.K[:-1]
        if guess is None:
            y = self._march(np.repeat(k, nz))
        else:
            y = np.asarray(guess, dtype=float)[:-1].ravel().copy()
        top = np.arange(m) * nz + nz - 1
        keep = np.ones(nz * m, bool)
        keep[top] = False
        mass = sp.kron(sp.eye(m), np.full((1, nz), 1.0 / nz), format="csr")
        order = np.concatenate([np.flatnonzero(keep), top])
        for _ in range(max_iter):
            r = self.rhs(0.0, y)
            r[top] = y.reshape(m, nz).mean(axis=1) - k
            a = sp.vstack([self.jacobian(0.0, y).tocsr()[keep], mass]).tocsc()
            step = spla.spsolve(a, r[order])
            y -= step
            if np.max(np.abs(step)) < tol:
                return self.full(y)
        raise RuntimeError(f"Newton did not converge in {max_iter} iterations")

    def _march(self, y: Array, dt: float = 1e-4, dt_end: float = 1e6) -> Array:
        eye = sp.eye(y.size, format="csc")
        while dt < dt_end:
            new = y.copy()
            for _ in range(8):
                r = new - y - dt * self.rhs(0.0, new)
                step = spla.spsolve((eye - dt * self.jacobian(0.0, new)).tocsc(), r)
                new -= step
                if np.max(np.abs(step)) < 1e-10:
                    y, dt = new, 3.0 * dt
                    break
            else:
                dt /= 4.0
                if dt < 1e-12:
                    raise RuntimeError("pseudo-transient march to steady state failed")
        return y

    # ------------------------------------------------------------------ time units
    @property
    def seconds_per_t_diff(self) -> float:
        """h^2 / D_ref [s]: one unit of t_D."""
        return self.h**2 / self.D_ref

    @property
    def t_hat_per_t_diff(self) -> float:
        """t_hat / t_D = h f_ref / D_ref (Pe at the mean composition)."""
        return self.f_ref * self.h / self.D_ref


def mixture_required_nz(
    params: Parameters,
    mixture: Mixture,
    closure: MixtureClosure,
    shear_profile: ShearData | None = None,
    at_least: int = 250,
) -> int:
    """The smallest nz >= ``at_least`` whose faces all have cell Peclet number <= 2 (with a p = 0
    top and pressure-dependent rates: the bound at z_hat = 1/2, the rest is upwind-blended)."""
    carrier = mixture.carrier_parameters(params)
    pressure = make_pressure(carrier)
    shear = make_shear(carrier, pressure, shear_profile)
    z = np.linspace(0.0, 1.0, 257)  # the walls included: the supremum over any grid's faces
    if pressure.singular_top and closure.pressure_exponent > 0:
        z = np.array([0.5])
    rho = mixture.rho(params.rho_grain)
    gdot = np.asarray(shear(z), dtype=float)
    pe = float(np.max(closure.peclet_bound(mixture.d, rho, gdot, pressure(z), params.g)))
    pe *= params.layer_height
    if not pe / CELL_PECLET_LIMIT < NZ_MAX:
        raise ParameterError(
            f"Pe up to {pe:.3g} needs nz > {pe / CELL_PECLET_LIMIT:.3g} cells, beyond the largest "
            f"grid ({NZ_MAX})"
        )
    return max(int(at_least), math.floor(pe / CELL_PECLET_LIMIT) + 1)
