r"""The semi-discrete segregation–remixing equation: face fluxes, right-hand side, Jacobian.

In the diffusive time t_D = t D_ref / h^2 and height z_hat = z/h, eq. (phi_nu) for the small grains
reads

.. math::
    \partial_{t_D}\phi = \partial_{\hat z} Q, \qquad
    Q = s(\phi,\hat z)\,\phi(1-\phi) + d(\phi,\hat z)\,\partial_{\hat z}\phi,
    \qquad s = h f_{sl}/D_{ref}, \quad d = D_{sl}/D_{ref},

with Q = 0 on both walls (zero total flux; Q is minus the upward flux of small grains). On the
cell-centred grid, Q is evaluated on the faces with the central face value
phi_f = (phi_i + phi_{i+1})/2, so the scheme is conservative (mass is kept to round-off) and second
order. Central face values stay within [0, 1] only while the cell Peclet number P_f = Pe_max(z_f)
dz <= 2 (Pe_max(z_f): the largest local Pe over phi at that face); where the pressure is bounded,
coarser grids are refused with the nz that would work.

Lithostatic pressure (p -> 0 at the top) makes Pe ~ 1/(1 - z_hat): the cell Peclet number of the
k-th face below the top is about kappa_max/(beta k) whatever nz, so no grid is fine enough
there. On such faces (and only there) the segregation flux is blended with the two-phase upwind
flux s phi_{i+1} (1 - phi_i) (small grains taken from the cell above, large grains from the cell
below),

.. math::  Q_f = (1 - \theta_f)\, s\, \phi_f (1 - \phi_f) + \theta_f\, s\, \phi_{i+1}(1 - \phi_i)
           + d\, (\phi_{i+1} - \phi_i)/\Delta z, \qquad \theta_f = \max(0, 1 - 2/P_f),

the smallest upwind weight that keeps the scheme monotone (phi stays in [0, 1]); theta_f = 0,
the central scheme, on every face with P_f <= 2. The blended faces lie within
kappa_max dz / (2 beta) of the top, where the exact phi_s ~ (1 - z_hat)^(kappa/beta) is tiny;
their number is :attr:`SegregationModel.upwind_faces`.

The model knows no integrator: :class:`SegregationModel` exposes ``rhs``, ``jacobian`` and the face
quantities that the variance budget needs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, NamedTuple, overload

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .closures import Closure, make_closure
from .grid import NZ_MAX, Grid
from .params import ParameterError, Parameters
from .profiles import ShearData

__all__ = ["SegregationModel", "FastForm", "CELL_PECLET_LIMIT", "required_nz", "static_cells"]

Array = NDArray[np.float64]


class FastForm(NamedTuple):
    """The model on the interior faces in the compiled engine's nondimensional form
    (:mod:`granmix.solvers.extrap`): s = a_s (1 - chi_s phi)^2 [w0 + w1 (1 - phi)],
    d = a_d (1 - chi_d phi)^2, with the upwind weights theta.

    One case: arrays over the faces and floats. Many (:meth:`stack`): a first axis of cases on
    every field. The kernels take the fields as separate arguments, in this order.
    """

    a_s: Array  #: segregation coefficient h f_sl/D_ref without its phi-factors, per face
    a_d: Array  #: diffusivity D_sl/D_ref without its phi-factor, per face
    theta: Array  #: upwind weight of each face (zero except near a p = 0 top)
    chi_s: float | Array
    chi_d: float | Array
    w0: float | Array
    w1: float | Array

    @classmethod
    def stack(cls, forms: Sequence[FastForm]) -> FastForm:
        """Many cases in one (first axis = cases), as ``integrate_batch`` takes them."""
        return cls(*(np.array([f[k] for f in forms]) for k in range(len(cls._fields))))


#: Largest cell Peclet number Pe_max * dz for which central face values keep 0 <= phi <= 1.
CELL_PECLET_LIMIT = 2.0


def required_nz(params: Parameters, at_least: int = 250) -> int:
    """The smallest nz >= ``at_least`` whose faces all have cell Peclet number <= 2.

    With lithostatic pressure (p = 0 at the top) no grid achieves that near the top, which the
    model handles by upwind blending; there only the bounded part, Pe at z_hat = 1/2, counts.

    Parameters
    ----------
    params : Parameters
        The parameters (closure and pressure set the largest local Pe).
    at_least : int
        The smallest grid to return (default: the paper's 250).

    Returns
    -------
    int
        nz.
    """
    if not isinstance(params, Parameters):
        raise ParameterError(f"params must be a granmix.Parameters, got a {type(params).__name__}")
    closure = make_closure(params.replace(shear="uniform"))  # the shear rate cancels from Pe
    if closure.unbounded_peclet:
        pe = closure.kappa_max() * float(closure.depth_factor(0.5))
    else:
        pe = closure.pe_max()
    if not pe / CELL_PECLET_LIMIT < NZ_MAX:
        raise ParameterError(
            f"Pe up to {pe:.3g} needs nz > {pe / CELL_PECLET_LIMIT:.3g} cells for cell Peclet "
            f"numbers <= {CELL_PECLET_LIMIT:g}, beyond the largest grid ({NZ_MAX}): segregation "
            "this strong against diffusion (size_ratio, B/A, E, p0) leaves a layer thinner than "
            "can be resolved"
        )
    return max(int(at_least), math.floor(pe / CELL_PECLET_LIMIT) + 1)


class SegregationModel:
    """Finite-volume right-hand side and tridiagonal Jacobian of eq. (phi_s_ndl) in t_D units.

    Parameters
    ----------
    params
        Physical parameters.
    grid
        The grid (default nz = 250, as the paper).
    closure
        Overrides the closure named by ``params.closure``.
    shear_profile
        User data for ``shear=profile`` (ignored when ``closure`` is given).
    """

    def __init__(
        self,
        params: Parameters,
        grid: Grid | None = None,
        closure: Closure | None = None,
        shear_profile: ShearData | None = None,
    ) -> None:
        self.params = params
        self.grid = grid or Grid()
        self.closure = closure or make_closure(params, shear_profile)
        self.D_ref = self.closure.D_ref
        self._s_scale = params.layer_height / self.D_ref
        self._zf = self.grid.interior_faces
        face_pe = self.closure.kappa_max() * self.closure.depth_factor(self._zf)
        cell = face_pe * self.grid.dz
        self.cell_peclet = float(np.max(cell)) if cell.size else 0.0
        if self.cell_peclet > CELL_PECLET_LIMIT and not self.closure.unbounded_peclet:
            need = self.closure.pe_max() / CELL_PECLET_LIMIT
            advice = (
                f"use nz >= {math.floor(need) + 1}"
                if need < NZ_MAX
                else f"that needs nz > {need:.3g}, beyond the largest grid ({NZ_MAX}): segregation "
                "this strong against diffusion (size_ratio, B/A, E, p0) leaves a layer thinner "
                "than can be resolved"
            )
            raise ParameterError(
                f"nz={self.grid.nz} is too coarse for size_ratio={params.size_ratio:g}: the cell "
                f"Peclet number Pe_max*dz = {self.cell_peclet:.3g} exceeds {CELL_PECLET_LIMIT:g}, "
                f"so central face values would make phi_s leave [0, 1]; {advice}"
            )
        #: upwind weight theta_f of each interior face (zero except near a p = 0 top)
        self.theta = np.where(
            cell > CELL_PECLET_LIMIT, 1.0 - CELL_PECLET_LIMIT / np.maximum(cell, 1e-300), 0.0
        )
        self.upwind_faces = int(np.count_nonzero(self.theta))

    # ------------------------------------------------------------------ coefficients on faces
    @overload
    def _face_coefficients(
        self, phi_f: Array, derivatives: Literal[True] = ...
    ) -> tuple[Array, Array, Array, Array]: ...
    @overload
    def _face_coefficients(
        self, phi_f: Array, derivatives: Literal[False]
    ) -> tuple[Array, None, Array, None]: ...
    def _face_coefficients(
        self, phi_f: Array, derivatives: bool = True
    ) -> tuple[Array, Array | None, Array, Array | None]:
        """s, ds/dphi, d, dd/dphi at the interior faces (last axis); derivatives on request."""
        f, df, dd, ddd = self.closure.coefficients(phi_f, self._zf, derivatives)
        s, d = self._s_scale * f, dd / self.D_ref
        if not derivatives:
            return s, None, d, None
        assert df is not None and ddd is not None  # asked for
        return s, self._s_scale * df, d, ddd / self.D_ref

    def face_terms(self, phi: Array) -> tuple[Array, Array, Array]:
        """Segregation flux (central, blended with upwind where theta_f > 0), diffusivity d and
        gradient on interior faces."""
        phi_f = 0.5 * (phi[..., 1:] + phi[..., :-1])
        grad = np.diff(phi, axis=-1) / self.grid.dz
        s, _, d, _ = self._face_coefficients(phi_f, derivatives=False)
        seg = phi_f * (1.0 - phi_f)
        if self.upwind_faces:
            th = self.theta
            seg = (1.0 - th) * seg + th * phi[..., 1:] * (1.0 - phi[..., :-1])
        return s * seg, d, grad

    def flux(self, phi: Array) -> Array:
        """Total face flux Q on all nz + 1 faces (zero on the walls)."""
        seg, d, grad = self.face_terms(phi)
        q = np.zeros(phi.shape[:-1] + (phi.shape[-1] + 1,))
        q[..., 1:-1] = seg + d * grad
        return q

    def rhs(self, phi: Array) -> Array:
        """d phi / d t_D for cell averages phi (last axis is z)."""
        return np.diff(self.flux(phi), axis=-1) / self.grid.dz

    def jacobian_bands(self, phi: Array) -> tuple[Array, Array, Array]:
        """Sub-, main and super-diagonal of d rhs / d phi (lengths nz - 1, nz, nz - 1)."""
        dz = self.grid.dz
        phi_f = 0.5 * (phi[1:] + phi[:-1])
        grad = np.diff(phi) / dz
        s, ds, d, dd = self._face_coefficients(phi_f)
        th = self.theta
        up = phi[1:] * (1.0 - phi[:-1])
        # dQ_f/dphi_f (through the face value), then split onto the two neighbours; the upwind
        # part s phi_{i+1} (1 - phi_i) adds its own one-sided derivatives
        seg = (1.0 - th) * phi_f * (1.0 - phi_f) + th * up
        half = 0.5 * (ds * seg + (1.0 - th) * s * (1.0 - 2.0 * phi_f) + dd * grad)
        dq_left = half - th * s * phi[1:] - d / dz  # dQ_{i+1/2} / dphi_i
        dq_right = half + th * s * (1.0 - phi[:-1]) + d / dz  # dQ_{i+1/2} / dphi_{i+1}
        main = np.zeros(phi.shape[-1])
        main[:-1] += dq_left
        main[1:] -= dq_right
        upper = dq_right / dz
        lower = -dq_left / dz
        return lower, main / dz, upper

    def jacobian(self, phi: Array) -> sp.csc_matrix:
        """The tridiagonal Jacobian as a sparse matrix (for implicit integrators)."""
        lower, main, upper = self.jacobian_bands(phi)
        return sp.diags([lower, main, upper], [-1, 0, 1], format="csc")

    def fast_form(self) -> FastForm | None:
        """The model in the compiled engine's form (:class:`FastForm`); None if the closure has
        another form."""
        form = self.closure.fast_form(self._zf)
        if form is None:
            return None
        shape = self._zf.shape
        return FastForm(
            a_s=np.ascontiguousarray(np.broadcast_to(self._s_scale * form.F, shape), float),
            a_d=np.ascontiguousarray(np.broadcast_to(form.D / self.D_ref, shape), float),
            theta=np.ascontiguousarray(self.theta, float),
            chi_s=float(form.chi_s),
            chi_d=float(form.chi_d),
            w0=float(form.w0),
            w1=float(form.w1),
        )

    # ------------------------------------------------------------------ time units
    @property
    def seconds_per_t_diff(self) -> float:
        """h^2 / D_ref [s]: one unit of t_D."""
        return self.params.layer_height**2 / self.D_ref

    @property
    def t_hat_per_t_diff(self) -> float:
        """t_hat / t_D = h f_ref / D_ref = Pe(K) (zero when R_d = 1)."""
        return self.closure.f_ref * self.params.layer_height / self.D_ref


def static_cells(model: SegregationModel) -> int:
    """Cells at the base that never move: every face below them lies in the static base of the
    shear profile (:attr:`~granmix.profiles.ShearProfile.z_static`, e.g. ``shear=mu_i`` below
    its yield surface); 0 when the whole layer flows, nz when no interior face moves."""
    faces = model.grid.interior_faces
    still = int(np.searchsorted(faces, model.closure.shear_profile.z_static, side="right"))
    return model.grid.nz if still == faces.size else still
