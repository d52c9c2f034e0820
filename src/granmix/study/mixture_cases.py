"""N-species sweep cases: :class:`MixtureCase` and the cases of a sweep file.

A :class:`MixtureCase` is one fully resolved N-species run (parameters,
:class:`~granmix.mixture.Mixture`, N-species closure, start, grid, solver, end time, whether to
compute ``S_inf_exact``); its id is a hash of its canonical JSON (the densities resolved, the
bidisperse composition names left out), so a finished case is never run again.
:func:`load_mixture_sweep` reads the N-species cases of a sweep file
(:func:`~granmix.study.jobs.load_sweep_config` hands it every file that names ``diameters``,
``fractions`` or ``densities``), :func:`mixture_grid_cases` builds them in Python. A sweep file
holds bidisperse or N-species cases, not both: a file that mixes them is refused in one line
naming a case of each kind (write two files).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ..grid import Grid
from ..initial import INITIAL_CONDITIONS
from ..io.config import RUN_KEYS
from ..mixture import BIDISPERSE_FIELDS, MIXTURE_FIELDS, Mixture
from ..mixture_closures import MIXTURE_CLOSURE_REGISTRY, make_mixture_closure
from ..mixture_model import MixtureModel
from ..params import ParameterError, Parameters
from ..runs.mixture import mixture_parameters
from ..solvers import Solver
from .cases import canonical_id, solver_canonical, sweep_table

__all__ = ["MixtureCase", "has_mixture_names", "load_mixture_sweep", "mixture_grid_cases"]

#: parameters that do not enter an N-species case (its composition is the Mixture's)
_NOT_MIXTURE = (*BIDISPERSE_FIELDS, "closure")


def _param_names() -> list[str]:
    return [n for n in Parameters.field_names() if n not in _NOT_MIXTURE]


@dataclass(frozen=True)
class MixtureCase:
    """One fully resolved N-species run.

    Parameters
    ----------
    params : Parameters
        Material, wall and closure coefficients (its composition fields are not used).
    mixture : Mixture
        Diameters, fractions, densities.
    closure : str
        The N-species closure (:data:`~granmix.mixture_closures.MIXTURE_CLOSURE_REGISTRY`).
    ic : str
        ``"stable"``, ``"unstable"`` or ``"mixed"``.
    nz : int
        Grid cells.
    solver : Solver
        Integrator settings.
    t_end : float or None
        End time in seconds; None runs to steady state.
    exact : bool
        Compute ``S_inf_exact`` (the closed form for additive rates, else the shooting
        reference: about 1 s a case, 10-40x the run at nz = 100); False leaves it NaN.
    """

    params: Parameters
    mixture: Mixture
    closure: str = "trewhela2021"
    ic: str = "stable"
    nz: int = 250
    solver: Solver = field(default_factory=Solver)
    t_end: float | None = None
    exact: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.params, Parameters):
            raise ParameterError(f"params must be a Parameters, got {self.params!r}")
        if not isinstance(self.mixture, Mixture):
            raise ParameterError(f"mixture must be a Mixture, got {self.mixture!r}")
        if not isinstance(self.solver, Solver):
            raise ParameterError(f"solver must be a Solver, got {self.solver!r}")
        if self.closure not in MIXTURE_CLOSURE_REGISTRY:
            raise ParameterError(
                f"closure={self.closure!r} has no N-species form; choose one of: "
                f"{', '.join(MIXTURE_CLOSURE_REGISTRY)}"
            )
        if self.ic not in INITIAL_CONDITIONS or self.ic == "user":
            starts = [s for s in INITIAL_CONDITIONS if s != "user"]
            raise ParameterError(f"ic={self.ic!r} is not known; choose one of: {', '.join(starts)}")
        nz: Any = self.nz
        integral = isinstance(nz, float) and nz.is_integer()
        if isinstance(nz, bool) or not (isinstance(nz, (int, np.integer)) or integral):
            raise ParameterError(f"nz={nz!r} must be a whole number of cells")
        object.__setattr__(self, "nz", int(nz))
        if self.t_end is not None:
            bad = isinstance(self.t_end, (bool, str))
            t_end = math.nan if bad else float(self.t_end)
            if not (math.isfinite(t_end) and t_end > 0):
                raise ParameterError(
                    f"t_end={self.t_end!r} is outside the accepted range (0, inf) seconds"
                )
            object.__setattr__(self, "t_end", t_end)
        if not isinstance(self.exact, bool):
            raise ParameterError(f"exact={self.exact!r} must be true or false")

    @property
    def n_species(self) -> int:
        return self.mixture.n

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the result, as plain JSON types."""
        p = self.params.to_dict()
        mix = self.mixture
        return {
            "kind": "mixture",
            "params": {k: v for k, v in p.items() if k not in _NOT_MIXTURE},
            "mixture": {
                "diameters": list(mix.diameters),
                "fractions": list(mix.fractions),
                "densities": [float(r) for r in mix.rho(self.params.rho_grain)],
            },
            "closure": self.closure,
            "ic": self.ic,
            "nz": self.nz,
            "t_end": self.t_end,
            "exact": self.exact,
            "solver": solver_canonical(self.solver),
        }

    @cached_property
    def id(self) -> str:
        """First 16 hex digits of the SHA-256 of the canonical JSON."""
        return canonical_id(self.canonical())

    def model(self) -> MixtureModel:
        """The discretised model of this case (raises ParameterError where it cannot run)."""
        law = make_mixture_closure(self.closure, self.params, self.mixture.K)
        return MixtureModel(self.params, self.mixture, law, Grid(self.nz))

    def validate(self) -> None:
        """Raise ParameterError now if the case cannot run (naming the case)."""
        try:
            self.model()
        except ParameterError as exc:
            raise ParameterError(f"case {self.label()}: {exc}") from None

    def composition(self) -> str:
        """``d=...;K=...[;rho=...]``: the mixture in one label (a group in the figures)."""
        mix = self.mixture
        text = "d=" + ",".join(f"{v:.4g}" for v in mix.d) + " K="
        text += ",".join(f"{v:.4g}" for v in mix.K)
        if mix.densities is not None:
            text += " rho=" + ",".join(f"{v:.4g}" for v in mix.densities)
        return text

    def label(self) -> str:
        """N, closure, start, grid, method and composition, then the changed parameters."""
        defaults = Parameters().to_dict()
        changed = [
            f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
            for k, v in self.params.to_dict().items()
            if k not in _NOT_MIXTURE and v != defaults[k]
        ]
        text = f"N={self.n_species} {self.closure} {self.ic} nz={self.nz} {self.solver.method}"
        text += "" if self.exact else " exact=false"
        return " ".join([text, self.composition(), *changed])


# ---------------------------------------------------------------------------- sweep files
def has_mixture_names(raw: Mapping[str, Any]) -> bool:
    """Whether a sweep file's tables name an N-species composition anywhere.

    Parameters
    ----------
    raw : mapping
        The parsed TOML (``parameters``, ``sweep``, ``cases``).

    Returns
    -------
    bool
    """
    tables: list[Any] = [raw.get("parameters"), (raw.get("sweep") or {}).get("grid")]
    tables += list(raw.get("cases") or [])
    return any(isinstance(t, dict) and any(n in t for n in MIXTURE_FIELDS) for t in tables)


def _resolve(values: Mapping[str, Any]) -> tuple[Parameters, Mixture | None, str]:
    params, mixture, closure = mixture_parameters(values)
    return params, mixture, closure or params.closure


def load_mixture_sweep(raw: Mapping[str, Any], where: str) -> list[MixtureCase]:
    """The N-species cases of a parsed sweep file (the tables of
    :func:`~granmix.study.jobs.load_sweep_config`).

    ``[parameters]`` and ``[[cases]]`` take ``diameters``, ``fractions``, ``densities`` (TOML
    arrays) and the N-species closures; ``[sweep.grid]`` may sweep any scalar parameter, and the
    list-valued ones as lists of lists (``fractions = [[0.2, 0.3, 0.5], [0.4, 0.3, 0.3]]``).

    Parameters
    ----------
    raw : mapping
        The parsed TOML, its tables already checked to be tables.
    where : str
        How errors name the file.

    Returns
    -------
    list of MixtureCase
        The grid's cases (in product order), then the ``[[cases]]``; duplicates removed.

    Raises
    ------
    ParameterError
        A bad value, a bidisperse name with an N-species one in one case, or a file holding
        bidisperse and N-species cases.
    """
    base = dict(raw.get("parameters", {}))
    out: dict[str, MixtureCase] = {}
    bidisperse: list[str] = []

    def add(values: dict[str, Any], run: Mapping[str, Any], what: str) -> None:
        try:
            case = _case(values, run)
        except ParameterError as exc:
            raise ParameterError(f"{where}: {what}: {exc}") from None
        if case is None:
            bidisperse.append(what)
        else:
            out.setdefault(case.id, case)

    def _case(values: dict[str, Any], run: Mapping[str, Any]) -> MixtureCase | None:
        params, mixture, closure = _resolve(values)
        if mixture is None:
            return None
        return MixtureCase(
            params,
            mixture,
            closure,
            run.get("ic", "stable"),
            run.get("nz", 250),
            Solver(method=run.get("method", "EXTRAP")),
            run.get("t_end"),
            run.get("exact", True),
        )

    spec = raw.get("sweep")
    if spec is not None:
        st = sweep_table(spec, where, extra=("exact",))
        grid, t_end, exact = st.grid, st.t_end, st.extra.get("exact", True)
        lists = {"ic": st.ic, "nz": st.nz, "method": st.method}
        for name, column in grid.items():
            if name in MIXTURE_FIELDS and not all(isinstance(v, list) for v in column):
                raise ParameterError(
                    f"{where}: [sweep.grid] {name} must be a list of lists, one list per grid "
                    f"point (e.g. {name} = [[0.2, 0.3, 0.5], [0.4, 0.3, 0.3]]), got {column!r}"
                )
        names = list(grid)
        for point in itertools.product(*(grid[n] for n in names)):
            values = {**base, **dict(zip(names, point, strict=True))}
            for ic, nz, method in itertools.product(lists["ic"], lists["nz"], lists["method"]):
                run = {"ic": ic, "nz": nz, "method": method, "t_end": t_end}
                run["exact"] = exact
                add(values, run, "a [sweep.grid] point")
    for number, entry in enumerate(raw.get("cases", []), 1):
        if not isinstance(entry, dict):
            raise ParameterError(f"{where}: [[cases]] entry {number} must be a table")
        keys = (*RUN_KEYS, "exact")
        run = {k: entry[k] for k in entry if k in keys}
        values = {**base, **{k: v for k, v in entry.items() if k not in keys}}
        add(values, run, f"[[cases]] entry {number}")
    if bidisperse and not out:
        raise ParameterError(
            f"{where}: no N-species cases ({bidisperse[0]} gives no diameters/fractions)"
        )
    if bidisperse and out:
        raise ParameterError(
            f"{where}: {bidisperse[0]} is a bidisperse case (no diameters/fractions) while "
            "other cases are N-species: a sweep file holds one kind of case; write two files "
            "(or give the bidisperse one as diameters/fractions)"
        )
    if not out:
        raise ParameterError(f"{where}: no cases (give a [sweep] table or [[cases]])")
    return list(out.values())


def mixture_grid_cases(
    base: Mapping[str, Any],
    grid: Mapping[str, Sequence[Any]] | None = None,
    ics: Sequence[str] = ("stable",),
    nz: Sequence[int] = (250,),
    methods: Sequence[str] = ("EXTRAP",),
    t_end: float | None = None,
    exact: bool = True,
) -> list[MixtureCase]:
    """The N-species cases of a grid, as a sweep file's ``[parameters]`` and ``[sweep]`` give.

    Parameters
    ----------
    base : mapping
        NAME -> value for every case: ``diameters``, ``fractions`` (and ``densities``) unless
        ``grid`` sweeps them, the N-species ``closure`` and any canonical parameter.
    grid : mapping of str to sequence, optional
        NAME -> the values it takes (lists of lists for ``diameters``, ``fractions``,
        ``densities``).
    ics, nz, methods : sequences
        Starts, grid sizes and integrator names, each combined with every grid point.
    t_end : float, optional
        End time in seconds; None runs to steady state.
    exact : bool
        Compute each case's ``S_inf_exact`` (:class:`MixtureCase`).

    Returns
    -------
    list of MixtureCase
        In product order, duplicates removed.
    """
    sweep: dict[str, Any] = {"ic": list(ics), "nz": list(nz), "method": list(methods)}
    sweep["exact"] = exact
    sweep["grid"] = {k: list(v) for k, v in (grid or {}).items()}
    if t_end is not None:
        sweep["t_end"] = t_end
    return load_mixture_sweep({"parameters": dict(base), "sweep": sweep}, "mixture_grid_cases")
