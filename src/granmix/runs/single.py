"""One run: parameters -> model -> solver -> diagnostics, collected in a :class:`Run`.

Time units (all three are in every result):

- ``t`` in seconds;
- ``t_hat = t f_ref / h`` with f_ref = f_sl at phi_s = K (and dbar at K): the segregation time
  used in the paper's Figs 2-3. The paper does not say at which phi its f_sl is evaluated; K is
  our choice. It is zero when R_d = 1 (nothing segregates);
- ``t_diff = t D_ref / h^2 = t_hat / Pe``: the diffusive time of Section 5.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import theory
from ..diagnostics import (
    degree_of_segregation,
    mixing_layer_above,
    stalled,
    tau_max_mixing,
    tau_segregation,
    variance_budget,
)
from ..exact.steady import (
    ExactSteadyState,
    SeparableSteadyState,
    SteadyStates,
    UniformSteadyState,
)
from ..grid import Grid
from ..initial import INITIAL_CONDITIONS, check_initial_profile, initial_profile
from ..model import SegregationModel, required_nz, static_cells
from ..params import ParameterError, Parameters, real_number, whole_number
from ..profiles import ShearData
from ..solvers import Solver, Trajectory, integrate
from ..solvers.base import t_end_diff
from .dataset import run_to_dataset
from .view import RunView

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["Run", "SolverError", "simulate"]

Array = NDArray[np.float64]


class SolverError(RuntimeError):
    """The integration failed; the message says where and what to try.

    Parameters
    ----------
    message : str
        The solver's status and message, and what to try.
    """


@dataclass
class Run(RunView):
    """The result of :func:`simulate`: samples, diagnostics and solver statistics.

    Attributes
    ----------
    params, ic, model, solver
        What was run: the parameters, the start (``"user"`` for an array), the model (closure
        and grid) and the solver settings.
    trajectory : Trajectory
        The raw integration output (times in t_D) and the solver's counts and status.
    phi0 : numpy.ndarray
        The initial cell averages.
    exact
        The exact steady state of the closure, or None (then ``exact_reason`` says why).
    t, t_hat, t_diff, z, z_hat, phi, S, M, production, dissipation
        The samples (properties), in the units of the file contract.
    Pe, S_inf, S_inf_theory, S_inf_exact, delta_m, delta_m_theory, delta_m_exact
        The scalar results (properties; NaN where not defined).
    tau_m, tau_m_hat, tau_m_diff, tau_seg, tau_seg_hat, tau_seg_diff
        The timescales in seconds, t_hat and t_D (properties).
    """

    params: Parameters
    ic: str
    model: SegregationModel
    solver: Solver
    trajectory: Trajectory
    phi0: Array
    #: the exact steady state of the closure (None where there is none: see ``exact_reason``)
    exact: ExactSteadyState | SeparableSteadyState | UniformSteadyState | None = field(repr=False)
    #: what ``exact`` is, or why there is none (``"none: ..."``): the file attribute
    #: ``exact_steady_state``
    exact_reason: str = ""

    # ------------------------------------------------------------------ axes

    @property
    def phi(self) -> Array:
        """phi_s at the sample times, shape (time, z)."""
        return self.trajectory.phi

    # ------------------------------------------------------------------ time series
    @cached_property
    def S(self) -> Array:
        return degree_of_segregation(self.phi, self.params.small_fraction)

    @cached_property
    def _budget(self) -> tuple[Array, Array]:
        prod, diss = variance_budget(self.model, self.phi, self.params.small_fraction)
        per_s = 1.0 / self.model.seconds_per_t_diff
        return prod * per_s, diss * per_s

    @property
    def production(self) -> Array:
        """Production of S by segregation, first term of eq. (evolution-eq-seg-2) [s-1]."""
        return self._budget[0]

    @property
    def dissipation(self) -> Array:
        """Destruction of S by diffusive remixing, second term of eq. (evolution-eq-seg-2) [s-1]."""
        return self._budget[1]

    @property
    def mass(self) -> Array:
        return np.mean(self.phi, axis=-1)

    @property
    def mass_drift(self) -> float:
        """max ``|mean(phi) - mean(phi0)|`` over the samples."""
        return float(np.max(np.abs(self.mass - np.mean(self.phi0))))

    # ------------------------------------------------------------------ scalars
    @property
    def Pe(self) -> float:
        return self.model.closure.Pe

    @property
    def S_inf(self) -> float:
        """S of the final state if it is steady, else NaN."""
        return float(self.S[-1]) if self.steady else float("nan")

    @property
    def S_inf_theory(self) -> float:
        """eq. (SPe) at Pe(K) (its K-generalisation when K != 1/2)."""
        return theory.segregation_steady_logistic(self.Pe, self.params.small_fraction)

    @property
    def S_inf_exact(self) -> float:
        """S_inf of the exact steady state (NaN where there is none, see ``exact_reason``)."""
        return float("nan") if self.exact is None else self.exact.S_inf

    @property
    def static_cells(self) -> int:
        """Number of cells at the base that never move (``shear=mu_i`` below its yield
        surface: every face under them has zero shear rate); 0 when the whole layer flows."""
        return static_cells(self.model)

    @cached_property
    def mixing_layer(self) -> tuple[float, float, float]:
        """(z1, z2, delta_m) of the final profile (NaN if not steady).

        With a static base (``shear=mu_i``) the curvature method is applied to the flowing
        cells only (the base keeps its initial state and the jump at the yield surface is not a
        mixing layer); z1 = the yield face then plays the bottom wall.
        """
        if not self.steady:
            return (float("nan"),) * 3
        return mixing_layer_above(self.phi_final, self.static_cells)

    @property
    def delta_m(self) -> float:
        return self.mixing_layer[2]

    @property
    def delta_m_theory(self) -> float:
        return float(theory.delta_m_theory(self.Pe)) if self.Pe > 0 else 1.0

    @cached_property
    def mixing_layer_exact(self) -> tuple[float, float, float]:
        """(z1, z2, delta_m) of the exact steady state (NaN where there is none)."""
        return (float("nan"),) * 3 if self.exact is None else self.exact.mixing_layer()

    @property
    def delta_m_exact(self) -> float:
        return self.mixing_layer_exact[2]

    @cached_property
    def tau_m_diff(self) -> float:
        """Time to maximum mixing in t_D units (see :func:`~granmix.diagnostics.tau_max_mixing`).

        For a stable start, M_inf is the run's own steady value when it reached steady state,
        otherwise the exact steady value (NaN when there is none).
        """
        tr = self.trajectory
        s_inf = self.S_inf if self.steady else self.S_inf_exact
        return tau_max_mixing(
            tr.t_steps, tr.S_steps, tr.dS_steps, self.ic, s_inf, d2S_dt2=tr.d2S_steps
        )

    @cached_property
    def tau_seg_diff(self) -> float:
        """Segregation time in t_D units (see :func:`~granmix.diagnostics.tau_segregation`).

        NaN unless the run reached steady state (S_inf is the run's own steady value).
        """
        tr = self.trajectory
        return tau_segregation(
            tr.t_steps, tr.S_steps, tr.dS_steps, self.ic, self.S_inf, d2S_dt2=tr.d2S_steps
        )

    @property
    def tau_seg(self) -> float:
        return self.tau_seg_diff * self.model.seconds_per_t_diff

    @property
    def tau_seg_hat(self) -> float:
        return self.tau_seg_diff * self.model.t_hat_per_t_diff

    def to_dataset(self) -> xr.Dataset:
        """The run as a labelled :class:`xarray.Dataset` (the NetCDF file contract)."""
        return run_to_dataset(self)


def _check_steady(traj: Trajectory, states: SteadyStates, model: SegregationModel) -> Trajectory:
    """Report a "steady" stop of a state that has not moved (:func:`~granmix.diagnostics.stalled`)
    as a failure, with the distance to the exact steady state."""
    exact = float(states.S_inf[0])  # NaN where no exact steady state exists
    if traj.status != "steady":
        return traj
    s_end = float(degree_of_segregation(traj.phi[-1], model.params.small_fraction))
    s_start = float(degree_of_segregation(traj.phi[0], model.params.small_fraction))
    if not stalled(s_start, s_end, exact):
        return traj
    t_hat = float(traj.t[-1]) * model.t_hat_per_t_diff
    message = (
        f"the rate fell below steady_tol at t_hat={t_hat:.3g} after {traj.n_steps} steps, but "
        f"S = {s_end:.4g} is {abs(s_end - exact):.3g} from the exact steady S_inf = {exact:.4g}: "
        "part of the layer evolves far more slowly than the reference time (where the shear "
        "rate nearly vanishes); run to a t_end or widen the shear band"
    )
    return dataclasses.replace(traj, status="failed", message=message)


def simulate(
    params: Parameters | None = None,
    ic: str | ArrayLike = "stable",
    nz: int | None = None,
    method: str = "EXTRAP",
    t_end: float | None = None,
    solver: Solver | None = None,
    throw: bool = True,
    shear_profile: ShearData | None = None,
) -> Run:
    """Simulate the segregation–remixing equation (eq. phi_nu) from a segregated or mixed start.

    Parameters
    ----------
    params
        Physical parameters (default: Table 1 with R_d = 2).
    ic
        ``"stable"`` (small grains at the bottom), ``"unstable"`` (small grains on top),
        ``"mixed"``, or an array of initial cell averages (finite, in [0, 1], one per cell);
        with an array, K (``small_fraction``) is taken from its mean.
    nz
        Number of cells. ``None`` (default): the paper's 250, or more where the cell Peclet number
        needs it (:func:`~granmix.model.required_nz`); with an array ``ic``, its length (an
        explicit ``nz`` must then match it).
    method
        ``"EXTRAP"`` (default, compiled), ``"BDF"``, ``"Radau"``, ``"RK45"`` (the paper's
        method) or ``"CVODE"`` (SUNDIALS, the ``cvode`` extra); ignored if
        ``solver`` is given.
    t_end
        Final time in seconds; ``None`` runs until steady.
    solver
        Full control over tolerances and stopping.
    throw
        Raise :class:`SolverError` on failure (default); with ``False`` return the failed run
        (``run.status == "failed"``, ``run.trajectory.message`` says why).
    shear_profile
        The shear-rate data for ``params.shear == "profile"`` (see
        :class:`~granmix.profiles.UserShear`).
    """
    params = Parameters() if params is None else params
    if not isinstance(params, Parameters):
        raise ParameterError(
            f"params must be a granmix.Parameters, got {params!r}; build one with "
            "Parameters(...) or Parameters.from_mapping({...})"
        )
    if solver is not None and not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a granmix.Solver, got {solver!r}")
    if not isinstance(throw, (bool, np.bool_)):
        raise ParameterError(f"throw must be True or False, got {throw!r}")
    solver = solver or Solver(method=method)
    if nz is not None:
        nz = whole_number("nz", nz)
    if t_end is not None:
        t_end = real_number("t_end", t_end, finite=False)
        if not (np.isfinite(t_end) and t_end > 0):
            raise ParameterError(f"t_end={t_end!r} s is outside the accepted range (0, inf)")
    if ic is None or isinstance(ic, (bool, int, float, complex, np.number)):
        raise ParameterError(
            f"ic must be one of {', '.join(INITIAL_CONDITIONS)} or an array of initial cell "
            f"averages, got {ic!r}"
        )
    if not isinstance(ic, str):
        phi0 = check_initial_profile(ic, nz)
        nz = phi0.size
        params = params.replace(small_fraction=float(np.mean(phi0)))
        ic_name = "user"
    else:
        ic_name = ic
        if nz is None:
            nz = required_nz(params)
    model = SegregationModel(params, Grid(nz), shear_profile=shear_profile)
    if ic_name != "user":
        phi0 = initial_profile(ic_name, model.grid, params.small_fraction)
    if t_end is not None:
        t_end = t_end_diff(t_end, model.seconds_per_t_diff)
    traj = integrate(model, phi0, solver, t_end)
    states = SteadyStates([model.closure], [phi0])
    traj = _check_steady(traj, states, model)
    if throw and not traj.success:
        raise SolverError(traj.message)
    return Run(params, ic_name, model, solver, traj, phi0, states[0], states.reason[0])
