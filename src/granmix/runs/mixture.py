"""One N-species run: :func:`simulate_mixture` and its result :class:`MixtureRun`.

The N-species sibling of :func:`granmix.simulate` (kept separate so that ``simulate`` and its
``Run`` mean exactly what they meant for bidisperse users). For N = 2 with
``Mixture.from_parameters(params)`` it solves the same equations on the same grid: the
right-hand side equals :class:`~granmix.model.SegregationModel`'s to round-off.

The run file (:meth:`MixtureRun.to_dataset`): ``phi(t, species, z)`` with coordinates ``species``
(input order), ``diameter(species)``, ``density(species)``, ``fraction(species)``; ``dbar(t, z)``,
``S(t)`` (sum_i Var(phi_i)/sum_i K_i (1 - K_i)), ``S_species(t, species)``, ``M(t)``; the scalars
``S_inf``, ``S_inf_exact`` (NaN where there is none), ``tau_m`` (and ``tau_m_hat``,
``tau_m_diff``); ``delta_m_pair(pair)`` with ``z1_pair``, ``z2_pair``, ``pair_lower``,
``pair_upper`` between species adjacent in the steady order; ``phi_exact(species, z)``.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import warnings
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from .._version import __version__
from ..diagnostics import tau_max_mixing
from ..exact.mixture_steady import MixtureSteadyState, mixture_steady_state
from ..grid import Grid
from ..initial import check_mixture_profile, mixture_initial_profile
from ..mixture import MIXTURE_FIELDS, Mixture, split_mixture_mapping
from ..mixture_closures import (
    MIXTURE_CLOSURE_REGISTRY,
    MixtureClosure,
    ill_posed_fraction,
    make_mixture_closure,
)
from ..mixture_diagnostics import (
    mixing_layers,
    mixture_segregation,
    mixture_segregation_rate,
    species_segregation,
)
from ..mixture_model import MixtureModel, mixture_required_nz
from ..params import CLOSURES, ParameterError, Parameters, real_number, whole_number
from ..profiles import ShearData
from ..solvers.base import Array, Solver, t_end_diff
from ..solvers.mixture import MixtureTrajectory, integrate_mixture
from ..solvers.mixture_compiled import (
    can_compile,
    integrate_mixture_batch,
    integrate_mixture_compiled,
)
from ..variables import variable
from .single import SolverError
from .view import RunView

__all__ = ["MixtureRun", "simulate_mixture", "simulate_mixture_batch", "mixture_parameters"]


def mixture_parameters(
    values: Mapping[str, Any], base: Parameters | None = None
) -> tuple[Parameters, Mixture | None, str | None]:
    """(Parameters, Mixture or None, N-species closure name or None) from NAME=VALUE pairs.

    The N-species names (``diameters``, ``fractions``, ``densities``) become the mixture
    (refused together with a bidisperse composition name); a ``closure`` that only has an
    N-species form (``schlick2016``) is taken out of the ``Parameters`` names.
    """
    rest, mixture = split_mixture_mapping(values)
    unknown = sorted(set(rest) - set(Parameters.field_names()))
    if unknown:
        names = (*Parameters.field_names(), *MIXTURE_FIELDS)
        raise ParameterError(
            f"unknown parameter {unknown[0]!r}; accepted names: {', '.join(names)}"
        )
    closure = None
    name = rest.get("closure")
    if (
        mixture is not None
        and "closure" in rest
        and (not isinstance(name, str) or name.strip() not in MIXTURE_CLOSURE_REGISTRY)
    ):
        raise ParameterError(
            f"closure={name!r} has no N-species form; choose one of: "
            f"{', '.join(MIXTURE_CLOSURE_REGISTRY)}"
        )
    if isinstance(name, str) and name.strip() in MIXTURE_CLOSURE_REGISTRY:
        if name.strip() not in CLOSURES:
            if mixture is None:
                raise ParameterError(
                    f"closure={name.strip()!r} is an N-species closure: give diameters and "
                    "fractions"
                )
            rest = {k: v for k, v in rest.items() if k != "closure"}
        closure = name.strip()
    return Parameters.from_mapping(rest, base), mixture, closure


@dataclass
class MixtureRun(RunView):
    """The result of :func:`simulate_mixture` (times in seconds unless named otherwise).

    Attributes
    ----------
    params : Parameters
        The layer's parameters (pressure, shear, A, B, E, ...).
    mixture : Mixture
        The species: diameters, depth-mean fractions, densities.
    ic : str
        The start: ``"stable"``, ``"unstable"``, ``"mixed"`` or ``"user"``.
    model : MixtureModel
        The discretised model (grid, closure, fluxes).
    solver : Solver
        The integrator that ran.
    trajectory : MixtureTrajectory
        The saved states, times and status.
    phi0 : ndarray
        The initial fractions, shape (species, z).
    """

    params: Parameters
    mixture: Mixture
    ic: str
    model: MixtureModel
    solver: Solver
    trajectory: MixtureTrajectory
    phi0: Array

    @property
    def phi(self) -> Array:
        """(t, species, z) cell averages."""
        return self.trajectory.phi

    @property
    def dbar(self) -> Array:
        """(t, z) local mean diameter [m]."""
        return np.einsum("k,tkz->tz", self.mixture.d, self.phi)

    @cached_property
    def S(self) -> Array:
        """(t,) the segregation index of the saved states (computed once: at nz = 10^5 each
        pass over phi costs about 0.5 s)."""
        return mixture_segregation(self.phi, self.mixture.K)

    @property
    def S_species(self) -> Array:
        return species_segregation(self.phi, self.mixture.K)

    @property
    def mass(self) -> Array:
        """(t, species) depth means (conserved: the K_i)."""
        return np.mean(self.phi, axis=-1)

    @property
    def S_inf(self) -> float:
        """S of the final state when the run reached steady state, else NaN."""
        return float(self.S[-1]) if self.steady else math.nan

    @cached_property
    def exact(self) -> MixtureSteadyState | None:
        """The steady state: closed form for additive rates, else the shooting reference; None
        (with a warning) where the shooting does not meet the mass conditions, e.g. when a
        species' wall fraction lies below the smallest double (about 1e-308) in the discrete
        start it is given."""
        try:
            return mixture_steady_state(self.model)
        except RuntimeError as exc:
            warnings.warn(f"no reference steady state: {exc}", stacklevel=2)
            return None

    @property
    def S_inf_exact(self) -> float:
        return math.nan if self.exact is None else self.exact.S_inf

    @cached_property
    def tau_m_diff(self) -> float:
        """Time to maximum mixing in t_D (:func:`~granmix.diagnostics.tau_max_mixing`)."""
        tr = self.trajectory
        s_inf = self.S_inf if self.steady else self.S_inf_exact
        return tau_max_mixing(tr.t_steps, tr.S_steps, tr.dS_steps, self.ic, s_inf)

    @cached_property
    def mixing_layers(self) -> Array:
        """(N - 1, 3) (z1, z2, delta_m) between species adjacent in the steady order (NaN for
        a pair that does not segregate: :func:`~granmix.mixture_diagnostics.mixing_layers`)."""
        return mixing_layers(self.phi_final, self.model.order, self.model.pair_segregates)

    def to_dataset(self) -> xr.Dataset:
        """The run file (module docstring)."""
        mix, model = self.mixture, self.model
        sec = model.seconds_per_t_diff
        z_hat = self.grid.centres
        order = model.order
        n = mix.n
        exact = np.full((n, self.grid.nz), np.nan) if self.exact is None else self.exact.phi_cells
        layers = self.mixing_layers
        coords = {
            "t": variable("t", self.t),
            "t_hat": variable("t_hat", self.trajectory.t * model.t_hat_per_t_diff),
            "t_diff": variable("t_diff", self.trajectory.t),
            "z": variable("z", z_hat * model.h),
            "z_hat": variable("z_hat", z_hat),
            "species": variable("species", np.arange(n), dtype=None),
            # coordinates on species, so that every per-species variable carries them
            "diameter": variable("diameter", mix.d),
            "density": variable("density", model.rho),
            "fraction": variable("fraction", mix.K),
            "pair": variable("pair", np.arange(n - 1), dtype=None),
        }
        data = {
            "phi": variable("phi", self.phi),
            "phi_exact": variable("phi_exact", exact),
            "dbar": variable("dbar", self.dbar),
            "S": variable("S", self.S, spec="S_mixture"),
            "S_species": variable("S_species", self.S_species),
            "M": variable("M", self.M),
            "S_inf": variable("S_inf", self.S_inf),
            "S_inf_exact": variable("S_inf_exact", self.S_inf_exact),
            "tau_m": variable("tau_m", self.tau_m),
            "tau_m_hat": variable("tau_m_hat", self.tau_m_hat),
            "tau_m_diff": variable("tau_m_diff", self.tau_m_diff),
            "pair_lower": variable("pair_lower", order[:-1], dtype=None),
            "pair_upper": variable("pair_upper", order[1:], dtype=None),
            "z1_pair": variable("z1_pair", layers[:, 0]),
            "z2_pair": variable("z2_pair", layers[:, 1]),
            "delta_m_pair": variable("delta_m_pair", layers[:, 2]),
            "pressure": variable("pressure", model.pressure(z_hat), model=self.params.pressure),
            "shear_rate": variable(
                "shear_rate", model.shear_profile(z_hat), model=self.params.shear
            ),
            "t_step": variable("t_step", self.trajectory.t_steps * sec),
            "S_step": variable("S_step", self.trajectory.S_steps),
            "dS_dt_step": variable("dS_dt_step", self.trajectory.dS_steps / sec),
        }
        tr = self.trajectory
        attrs: dict[str, Any] = {
            "title": "granmix N-species run",
            "granmix_version": __version__,
            "n_species": n,
            "closure": model.closure.name,
            "ic": self.ic,
            "nz": self.grid.nz,
            "method": self.solver.method,
            "engine": tr.engine,
            "rtol": self.solver.rtol,
            "atol": self.solver.atol,
            "steady_tol": self.solver.steady_tol,
            "solver_status": tr.status,
            "solver_message": tr.message,
            "n_steps": tr.n_steps,
            "n_rhs": tr.n_rhs,
            "wall_time_s": tr.wall_time,
            "layer_height_m": model.h,
            "upwind_faces": model.upwind_faces,
            "steady_order": ",".join(str(int(i)) for i in order),
            "exact_steady_state": "none" if self.exact is None else self.exact.method,
        }
        for name, value in self.params.to_dict().items():
            if name not in ("size_ratio", "d_large", "small_fraction", "closure"):
                attrs[name] = value
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _closure(
    closure: str | MixtureClosure | None, params: Parameters, mixture: Mixture
) -> MixtureClosure:
    if isinstance(closure, MixtureClosure):
        return closure
    name = params.closure if closure is None else closure
    if not isinstance(name, str):
        raise ParameterError(f"closure must be a name or a MixtureClosure, got {closure!r}")
    return make_mixture_closure(name, params, mixture.K)


def simulate_mixture(
    params: Parameters | None = None,
    mixture: Mixture | None = None,
    ic: str | ArrayLike = "stable",
    nz: int | None = None,
    method: str = "EXTRAP",
    t_end: float | None = None,
    solver: Solver | None = None,
    throw: bool = True,
    shear_profile: ShearData | None = None,
    closure: str | MixtureClosure | None = None,
    progress: bool = False,
) -> MixtureRun:
    """Simulate the N-species segregation–remixing equation (:mod:`granmix.mixture_model`).

    Parameters
    ----------
    params
        Material, wall and closure coefficients (default: Table 1). Its composition fields
        (``size_ratio``, ``d_large``, ``small_fraction``) are used only when ``mixture`` is None.
    mixture
        Diameters, fractions and densities; ``None``: the bidisperse mixture of ``params``
        (:meth:`~granmix.mixture.Mixture.from_parameters`).
    ic
        ``"stable"`` (layers of thickness K_i h stacked in the closure's segregation order),
        ``"unstable"`` (reversed), ``"mixed"``, or an array (N, nz) (or (nz, N): one column per
        species) of initial cell averages whose columns sum to 1; its means replace the
        mixture's fractions. A square array (nz = N) is read as (N, nz).
    nz
        Number of cells (default 250, or more where the cell Peclet number needs it).
    method
        ``"EXTRAP"`` (default): granmix's compiled engine, for N species the variable-order
        NDF of :mod:`granmix.solvers.mixture_bdf` (the scheme
        :data:`granmix.solvers.mixture_compiled.DEFAULT_SCHEME`; RODAS4 and ROS2 are the
        others), where the closure has no compiled form or the grid has upwind-blended faces:
        scipy's BDF; ``"BDF"`` or
        ``"Radau"``: scipy, with the block-tridiagonal Jacobian by coloured differences.
    t_end
        Final time in seconds; ``None`` runs until steady.
    solver
        Tolerances, stopping and method (EXTRAP, BDF or Radau).
    throw
        Raise :class:`~granmix.runs.single.SolverError` on failure (default).
    shear_profile
        Data for ``params.shear == "profile"``.
    closure
        An N-species closure name (:data:`~granmix.mixture_closures.MIXTURE_CLOSURE_REGISTRY`)
        or object; default ``params.closure``.
    progress
        Show a status line on stderr (the model time reached, and the share of ``t_end``) for
        a compiled run that lasts over 2 s (:class:`_RunProgress`); scipy's methods show none.
    """
    if not isinstance(throw, (bool, np.bool_)):
        raise ParameterError(f"throw must be True or False, got {throw!r}")
    if not isinstance(progress, (bool, np.bool_)):
        raise ParameterError(f"progress must be True or False, got {progress!r}")
    case = _prepare(params, mixture, ic, nz, method, t_end, solver, shear_profile, closure, False)
    if _uses_compiled(case):
        # the ill-posedness check (numpy, ~4 ms for ten species) runs in this thread while the
        # compiled loop (which releases the GIL) runs in its own: on a second core it costs no
        # wall time; its warning is given when both are done
        bad: list[float] = []
        check = lambda: bad.append(_ill_posed(case.model))  # noqa: E731
        report = _RunProgress(case.model.seconds_per_t_diff, t_end) if progress else None
        try:
            traj = integrate_mixture_compiled(case.model, case.phi0, case.solver, None,
                                              case.t_diff, meanwhile=check,
                                              progress=report)  # fmt: skip
        finally:
            if report is not None:
                report.close()
        _warn_ill_posed(case.model, bad[0])
    else:
        _warn_ill_posed(case.model, _ill_posed(case.model))
        traj = _integrate_scipy(case)
    return _finish(case, traj, throw)


class _RunProgress:
    """A status line on stderr (tqdm, shown once a run has lasted :attr:`DELAY` s, removed at
    the end): the model time reached in seconds, with a bar of ``t_end`` [s] where given.
    Called with the loop's time in t_D units."""

    DELAY = 2.0

    def __init__(self, seconds_per_t_diff: float, t_end: float | None) -> None:
        from tqdm import tqdm

        self.scale = float(seconds_per_t_diff)
        if t_end is None:
            fmt = "granmix run: t = {n:.4g} s, to steady state [{elapsed}]"
        else:
            fmt = "granmix run: {percentage:3.0f}%|{bar}| t = {n:.4g} of {total:.4g} s [{elapsed}]"
        self.bar = tqdm(total=t_end, delay=self.DELAY, leave=False, bar_format=fmt)

    def __call__(self, t_diff: float) -> None:
        t = t_diff * self.scale
        if self.bar.total is not None:
            t = min(t, float(self.bar.total))
        if t > self.bar.n:
            self.bar.update(t - self.bar.n)

    def close(self) -> None:
        self.bar.close()


#: :func:`_ill_posed`'s answers by their inputs, the most recent last (at most
#: :data:`_ILL_POSED_KEEP`): the cases of a sweep, a batch or the app that share closure,
#: species, shear rate and pressure check once (ten species: ~4.5 ms a check)
_ILL_POSED: OrderedDict[tuple, float] = OrderedDict()
_ILL_POSED_KEEP = 1024
_ILL_POSED_LOCK = threading.Lock()


def _value_key(obj: object) -> object | None:
    """A hashable key equal for equal values, or None: numbers, strings, None, tuples of them,
    and instances of frozen dataclasses of them (keyed with their class, which must itself be
    declared a frozen dataclass). Anything else (an array, a mutable object, a subclass that
    may hold more state) is not keyed."""
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    if isinstance(obj, tuple):
        keys = tuple(_value_key(v) for v in obj)
        bad = any(k is None and v is not None for k, v in zip(keys, obj, strict=True))
        return None if bad else keys
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        # its own class frozen, as a dataclass (a plain subclass of one may hold more state)
        own = type(obj).__dict__.get("__dataclass_params__")
        if own is None or not own.frozen:
            return None
        values = _value_key(tuple(getattr(obj, f.name) for f in dataclasses.fields(obj)))
        return None if values is None else (type(obj), values)
    return None


def _ill_posed(model: MixtureModel) -> float:
    """:func:`~granmix.mixture_closures.ill_posed_fraction` of the model's closure and species
    at the layer's reference shear rate and pressure, kept by its inputs where the closure is
    a value (:func:`_value_key`; the check is seeded, so the same inputs give the same
    answer)."""
    p = model.params
    args = (
        model.closure,
        tuple(float(v) for v in model.mixture.d),
        tuple(float(v) for v in np.ravel(model.rho)),
        float(p.shear_rate),
        float(p.p0),
        float(p.g),
    )
    closure_key = _value_key(model.closure)
    if closure_key is None:
        return ill_posed_fraction(*args)
    key = (closure_key, *args[1:])
    with _ILL_POSED_LOCK:
        if key in _ILL_POSED:
            _ILL_POSED.move_to_end(key)
            return _ILL_POSED[key]
    bad = ill_posed_fraction(*args)
    with _ILL_POSED_LOCK:
        _ILL_POSED[key] = bad
        while len(_ILL_POSED) > _ILL_POSED_KEEP:
            _ILL_POSED.popitem(last=False)
    return bad


def _warn_ill_posed(model: MixtureModel, bad: float, stacklevel: int = 3) -> None:
    """Gray & Ancey's warning when a share ``bad`` > 0 of compositions is not hyperbolic (given
    at the level of the caller of :func:`simulate_mixture` or :func:`simulate_mixture_batch`)."""
    if bad > 0:
        warnings.warn(
            f"the inviscid N-species system of closure {model.closure.name!r} is not hyperbolic "
            f"at {100 * bad:.3g}% of sampled compositions (complex characteristic speeds, Gray & "
            "Ancey 2011): without diffusion it would be ill-posed, and the solution may depend on "
            "the grid",
            stacklevel=stacklevel,
        )


@dataclass
class _Case:
    """One case set up for integration (the shared part of the single and batch paths)."""

    params: Parameters
    mixture: Mixture
    ic: str
    model: MixtureModel
    solver: Solver
    phi0: Array
    t_diff: float | None


def _uses_compiled(case: _Case) -> bool:
    return case.solver.method == "EXTRAP" and can_compile(case.model)


def _integrate_scipy(case: _Case) -> MixtureTrajectory:
    k = case.mixture.K

    def observe(phi: Array, rate: Array) -> tuple[float, float]:
        return float(mixture_segregation(phi, k)), float(mixture_segregation_rate(phi, rate, k))

    solver = case.solver
    if solver.method == "EXTRAP":  # no fast form, or upwind faces: scipy's BDF
        solver = dataclasses.replace(solver, method="BDF")
    return integrate_mixture(case.model, case.phi0, solver, observe, case.t_diff)


def _finish(case: _Case, traj: MixtureTrajectory, throw: bool) -> MixtureRun:
    if throw and not traj.success:
        raise SolverError(traj.message)
    return MixtureRun(case.params, case.mixture, case.ic, case.model, case.solver, traj, case.phi0)


def _prepare(  # noqa: PLR0913
    params: Parameters | None,
    mixture: Mixture | None,
    ic: str | ArrayLike,
    nz: int | None,
    method: str,
    t_end: float | None,
    solver: Solver | None,
    shear_profile: ShearData | None,
    closure: str | MixtureClosure | None,
    check: bool = True,
) -> _Case:
    """One case set up; ``check``: give the ill-posedness warning here (else the caller does,
    with :func:`_ill_posed` and :func:`_warn_ill_posed`)."""
    params = Parameters() if params is None else params
    if not isinstance(params, Parameters):
        raise ParameterError(f"params must be a granmix.Parameters, got {params!r}")
    mixture = Mixture.from_parameters(params) if mixture is None else mixture
    if not isinstance(mixture, Mixture):
        raise ParameterError(f"mixture must be a granmix.Mixture, got {mixture!r}")
    if solver is not None and not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a granmix.Solver, got {solver!r}")
    solver = solver or Solver(method=method)
    if nz is not None:
        nz = whole_number("nz", nz)
    if t_end is not None:
        t_end = real_number("t_end", t_end, finite=False)
        if not (np.isfinite(t_end) and t_end > 0):
            raise ParameterError(f"t_end={t_end!r} s is outside the accepted range (0, inf)")
    phi_user = None
    if not isinstance(ic, str):
        phi_user = check_mixture_profile(ic, mixture.n, nz)
        nz = phi_user.shape[1]
        mixture = Mixture(mixture.diameters, tuple(phi_user.mean(axis=1)), mixture.densities)
        ic_name = "user"
    else:
        ic_name = ic
    law = _closure(closure, params, mixture)
    if nz is None:
        nz = mixture_required_nz(params, mixture, law, shear_profile)
    model = MixtureModel(params, mixture, law, Grid(nz), shear_profile)
    phi0 = (
        phi_user
        if phi_user is not None
        else mixture_initial_profile(ic_name, model.grid, mixture.K, model.order)
    )
    phi0 = model.full(phi0[:-1])
    if check:
        _warn_ill_posed(model, _ill_posed(model), stacklevel=5)  # via the batch's listcomp
    t_diff = None if t_end is None else t_end_diff(t_end, model.seconds_per_t_diff)
    return _Case(params, mixture, ic_name, model, solver, phi0, t_diff)


def _per_case(value: Any, n: int, name: str, single: tuple[type, ...]) -> list[Any]:
    if value is None or isinstance(value, single):
        return [value] * n
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        kinds = " or ".join(f"granmix.{t.__name__}" for t in single)
        raise ParameterError(
            f"{name} must be one {kinds} or a list of them (one per case), got a "
            f"{type(value).__name__}"
        )
    out = list(value)
    if len(out) != n:
        raise ParameterError(f"{name}: expected one value or {n} values, got {len(out)}")
    return out


def simulate_mixture_batch(
    params: Parameters | Sequence[Parameters] | None = None,
    mixtures: Mixture | Sequence[Mixture] | None = None,
    ic: str | ArrayLike | Sequence[str | ArrayLike] = "stable",
    nz: int | None = None,
    t_end: float | None = None,
    solver: Solver | None = None,
    throw: bool = False,
    closure: str | MixtureClosure | None = None,
) -> list[MixtureRun]:
    """Many N-species runs, the compiled ones in one compiled call; one :class:`MixtureRun`
    per case, each the run :func:`simulate_mixture` gives for that case.

    Cases that share the number of species and of cells (the same grid) are integrated together
    by :func:`granmix.solvers.mixture_compiled.integrate_mixture_batch`, one after another inside
    one compiled loop; a case the compiled engine does not take (no fast form, upwind faces, or
    ``solver.method`` other than ``"EXTRAP"``) runs alone through scipy, as in
    :func:`simulate_mixture`. Every case runs the same method with the same step control as
    alone, so its result equals the single run's to round-off.

    Parameters
    ----------
    params
        One parameter set for all cases, or one per case (default: Table 1).
    mixtures
        One mixture for all cases, or one per case; ``None``: each case's bidisperse mixture
        of its ``params``. The number of cases is the longest of ``params``, ``mixtures``
        and a list ``ic``.
    ic
        One start for all cases (a name or an (N, nz) array) or a list with one per case;
        as :func:`simulate_mixture`'s ``ic``.
    nz
        Number of cells for every case (default: each case's :func:`simulate_mixture` default).
    t_end
        Final time in seconds for every case; ``None`` runs each until steady.
    solver
        Tolerances, stopping and method, shared by the cases (default ``Solver()``: EXTRAP).
    throw
        Raise :class:`~granmix.runs.single.SolverError` at the first failed case; by default
        a failure is left in that case's ``status`` and ``trajectory.message``.
    closure
        An N-species closure name or object for every case; default each ``params.closure``.

    Returns
    -------
    list of MixtureRun
        One run per case, in input order.
    """
    if not isinstance(throw, (bool, np.bool_)):
        raise ParameterError(f"throw must be True or False, got {throw!r}")
    many = [
        x for x in (params, mixtures) if x is not None and not isinstance(x, (Parameters, Mixture))
    ]
    ics_many = isinstance(ic, (list, tuple)) and all(
        isinstance(v, str) or np.ndim(v) == 2 for v in ic
    )
    sizes = {len(list(x)) for x in many} | ({len(ic)} if ics_many else set())  # type: ignore[arg-type]
    if len(sizes) > 1:
        raise ParameterError(f"params, mixtures and ic give different numbers of cases: {sizes}")
    n = sizes.pop() if sizes else 1
    ps = _per_case(params, n, "params", (Parameters,))
    ms = _per_case(mixtures, n, "mixtures", (Mixture,))
    ics: list[Any] = list(ic) if ics_many else [ic] * n  # type: ignore[arg-type]
    cases = [
        _prepare(ps[b], ms[b], ics[b], nz, "EXTRAP", t_end, solver, None, closure) for b in range(n)
    ]
    trajs: list[MixtureTrajectory | None] = [None] * n
    groups: dict[tuple[int, int], list[int]] = {}
    for b, case in enumerate(cases):
        if _uses_compiled(case):
            groups.setdefault((case.model.n, case.model.grid.nz), []).append(b)
        else:
            trajs[b] = _integrate_scipy(case)
    for members in groups.values():
        got = integrate_mixture_batch(
            [cases[b].model for b in members],
            [cases[b].phi0 for b in members],
            cases[members[0]].solver,
            None if t_end is None else [cases[b].t_diff for b in members],  # type: ignore[misc]
        )
        for b, traj in zip(members, got, strict=True):
            trajs[b] = traj
    return [_finish(case, traj, throw) for case, traj in zip(cases, trajs, strict=True) if traj]
