"""The model at the data points, for many parameter vectors at once.

For each parameter vector and each experiment, the predicted phi_s at every data row:

- steady rows (t = inf): the exact steady state (:class:`~granmix.exact.steady.SteadyStates`,
  closed form for the a + b (1 - phi) closures at uniform pressure), evaluated at the height;
- transient rows: the profile at the row's time from :func:`~granmix.runs.batch.simulate_batch`
  (``t_profile``: the integrator's own states at those times), piecewise linear between the
  cell centres (constant from the outermost centre to the wall).

A row with a slab width dz > 0 is the mean of that model over [z - dz/2, z + dz/2] (Gauss–
Legendre, :data:`SLAB_NODES` nodes). Every vector of a call is one case of a single
``simulate_batch`` (and one ``SteadyStates``) call: the finite-difference Jacobian and the
walkers of a Markov chain cost one batch each.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from ..closures import make_closure
from ..exact.steady import SteadyStates
from ..grid import Grid
from ..initial import INITIAL_CONDITIONS
from ..model import required_nz
from ..params import ParameterError, Parameters, whole_number
from ..runs.batch import simulate_batch
from ..solvers import Solver
from .data import Experiment, FitData
from .space import Space

__all__ = ["ForwardModel", "SLAB_NODES", "FIT_SOLVER"]

Array = NDArray[np.float64]

#: Gauss–Legendre nodes per slab (a slab narrower than the interface is exact to ~1e-10)
SLAB_NODES = 12
#: tighter than the run default, so that finite differences of the runs in the parameters are
#: smooth (the step-size control moves the solution by about rtol)
FIT_SOLVER = Solver(rtol=1e-8, atol=1e-11)


def _where(name: str, exp: Experiment) -> str:
    """Where the conditions of experiment ``name`` were given, for messages."""
    return exp.where or f"experiments[{name!r}]"


class ForwardModel:
    """phi_s at the data rows as a function of the fitted values.

    Parameters
    ----------
    data
        The measurements.
    base
        The fixed parameters (and the starting values of the fitted ones).
    space
        The fitted names.
    experiments
        Conditions per experiment name (canonical values, and ``ic``) over ``base``.
    ic
        Initial state of the transient experiments that do not set their own.
    nz
        Cells of the transient runs (default: :func:`~granmix.model.required_nz` of the start,
        at least 250). A vector that would need more cells is refused (its prediction is NaN).
    solver
        Tolerances of the transient runs (default :data:`FIT_SOLVER`).
    """

    def __init__(
        self,
        data: FitData,
        base: Parameters,
        space: Space,
        experiments: Mapping[str, Experiment] | None = None,
        ic: str = "stable",
        nz: int | None = None,
        solver: Solver | None = None,
    ) -> None:
        experiments = dict(experiments or {})
        if not isinstance(ic, str) or ic not in INITIAL_CONDITIONS:
            shown = repr(ic) if isinstance(ic, str) else f"a {type(ic).__name__}"
            raise ParameterError(
                f"ic={shown} is not known; choose one of: {', '.join(INITIAL_CONDITIONS)} "
                "(the fits' transient runs start from a named start)"
            )
        self.data, self.space, self.solver = data, space, solver or FIT_SOLVER
        self.names = data.experiments
        extra = sorted(set(experiments) - set(self.names))
        if extra:
            known = (
                "the data have no experiment column"
                if self.names == [""]
                else f"experiments in the data: {', '.join(repr(n) for n in self.names)}"
            )
            raise ParameterError(
                f"{_where(extra[0], experiments[extra[0]])}: experiment {extra[0]!r} has no rows "
                f"in the data ({known})"
            )
        self.base: dict[str, Parameters] = {}
        self.ic: dict[str, str] = {}
        for name in self.names:
            exp = experiments.get(name, Experiment({}))
            where = _where(name, exp)
            both = sorted(set(exp.values) & set(space.names))
            if both:
                raise ParameterError(
                    f"{both[0]} is both fitted (--fit) and fixed by {where}; fit it or fix it, "
                    "not both"
                )
            if exp.ic is not None and exp.ic not in INITIAL_CONDITIONS:
                raise ParameterError(
                    f"{where}: ic={exp.ic!r} is not known; choose one of: "
                    f"{', '.join(INITIAL_CONDITIONS)}"
                )
            try:
                self.base[name] = Parameters.from_mapping(exp.values, base)
            except ParameterError as exc:
                raise ParameterError(f"{where}: {exc}") from None
            self.ic[name] = exp.ic or ic
        for name, p in self.base.items():
            if make_closure(p).shear_profile.has_static_base:
                raise ParameterError(
                    f"experiment {name or 'data'}: shear={p.shear} leaves a static base; fitting "
                    "needs a layer that flows throughout"
                )
        data.check_heights(self.base)
        self.start = space.check_start(base)
        need = max(required_nz(p, at_least=1) for p in self.base.values())
        if nz is not None:
            nz = Grid(whole_number("nz", nz)).nz  # a whole number in Grid's range
        self.nz = nz if nz is not None else max(need, 250)
        if self.nz < need:
            raise ParameterError(
                f"nz={self.nz} is too coarse for the starting parameters (cell Peclet number "
                f"above 2); use nz >= {need}"
            )
        # rows by experiment and kind
        steady = data.steady
        self._rows = {n: np.flatnonzero(data.experiment == n) for n in self.names}
        self._steady = {n: r[steady[r]] for n, r in self._rows.items()}
        self._transient = {n: r[~steady[r]] for n, r in self._rows.items()}
        times = data.t[~steady]
        self.times = np.unique(times)  # the profile times of the runs
        self._time_index = np.searchsorted(self.times, data.t)
        nodes, weights = np.polynomial.legendre.leggauss(SLAB_NODES)
        if np.all(data.dz == 0):
            nodes, weights = np.zeros(1), np.full(1, 2.0)
        #: heights [m] of the quadrature nodes of every row, and their weights (sum 1)
        self._z_nodes = data.z[:, None] + 0.5 * data.dz[:, None] * nodes[None, :]
        self._w = 0.5 * weights
        self.n_runs = 0  #: transient model runs so far
        self.n_steady = 0  #: exact steady states so far

    @property
    def transient(self) -> bool:
        """True when some data rows are transient (time scale information)."""
        return bool(self.times.size)

    def parameters(self, x: Array) -> dict[str, Parameters]:
        """The parameters of each experiment at fitted values ``x`` (ParameterError if invalid)."""
        changes = {n: float(v) for n, v in zip(self.space.names, x, strict=True)}
        return {name: p.replace(**changes) for name, p in self.base.items()}

    def _valid(self, x: Array) -> dict[str, Parameters] | None:
        try:
            sets = self.parameters(x)
        except ParameterError:
            return None
        if self.transient:
            try:
                if any(required_nz(p, at_least=1) > self.nz for p in sets.values()):
                    return None  # this grid would leave [0, 1]: outside what can be fitted
            except ParameterError:
                return None
        return sets

    def predict(self, x: Array) -> Array:
        """phi_s at every row for each vector of fitted values ``x`` (shape (m, names)):
        shape (m, rows); NaN rows for vectors outside the parameters' ranges or failed runs."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        m = x.shape[0]
        out = np.full((m, len(self.data)), np.nan)
        sets = [self._valid(xi) for xi in x]
        ok = [i for i, s in enumerate(sets) if s is not None]
        # a search may try extreme values (Pe ~ 1e-270): their results come out non-finite
        # and the vector counts as outside the ranges, without stopping the other vectors
        with np.errstate(all="ignore"):
            steady_cases = [(i, n) for i in ok for n in self.names if self._steady[n].size]
            if steady_cases:
                self._predict_steady(steady_cases, sets, out)
            runs = [(i, n) for i in ok for n in self.names if self._transient[n].size]
            if runs:
                self._predict_transient(runs, sets, out)
        out[~np.all(np.isfinite(out), axis=1)] = np.nan
        return out

    def _z_hat(self, rows: NDArray[np.intp], p: Parameters) -> Array:
        return np.clip(self._z_nodes[rows] / p.layer_height, 0.0, 1.0)

    def _predict_steady(self, cases, sets, out: Array) -> None:
        closures = [make_closure(sets[i][n]) for i, n in cases]
        self.n_steady += len(cases)
        # cases that share the layer height share the nodes: one profile call per height
        heights = np.array([sets[i][n].layer_height for i, n in cases])
        for h in np.unique(heights):
            members = np.flatnonzero(heights == h)
            rows_all = np.unique(np.concatenate([self._steady[cases[k][1]] for k in members]))
            z_hat = np.clip(self._z_nodes[rows_all] / h, 0.0, 1.0)
            states = SteadyStates([closures[k] for k in members])
            prof = states.profile(z_hat.ravel()).reshape(members.size, *z_hat.shape)
            for j, k in enumerate(members):
                i, n = cases[k]
                rows = self._steady[n]
                pos = np.searchsorted(rows_all, rows)
                out[i, rows] = prof[j, pos] @ self._w

    def _predict_transient(self, runs, sets, out: Array) -> None:
        params = [sets[i][n] for i, n in runs]
        ics = [self.ic[n] for _, n in runs]
        ds = simulate_batch(
            params,
            ic=ics,
            nz=self.nz,
            solver=self.solver,
            t_hat=[0.0],
            t_profile=self.times,
            t_end=float(self.times[-1]) if self.times[-1] > 0 else None,
        )
        self.n_runs += len(runs)
        phi = ds["phi_s"].values  # (case, time, cell)
        nz = self.nz
        for c, (i, n) in enumerate(runs):
            rows = self._transient[n]
            s = self._z_hat(rows, params[c]) * nz - 0.5  # position in cell-centre units
            lo = np.clip(np.floor(s).astype(int), 0, nz - 2)
            w = np.clip(s - lo, 0.0, 1.0)
            k = self._time_index[rows][:, None]
            val = (1.0 - w) * phi[c, k, lo] + w * phi[c, k, lo + 1]
            out[i, rows] = val @ self._w
