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
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from ..grid import Grid
from ..initial import INITIAL_CONDITIONS
from ..io.config import RUN_KEYS
from ..mixture import BIDISPERSE_FIELDS, MIXTURE_FIELDS, Mixture
from ..mixture_closures import MIXTURE_CLOSURE_REGISTRY, make_mixture_closure
from ..mixture_model import MixtureModel
from ..params import ParameterError, Parameters
from ..runs.mixture import mixture_parameters
from ..solvers import Solver
from .cases import (
    SHEAR_PROFILE_REFUSED,
    canonical_id,
    check_sweep_entry,
    check_sweep_grid,
    checked_exact,
    checked_ic,
    checked_method,
    checked_nz,
    checked_t_end,
    grid_point_label,
    located,
    refuse_shear_profile,
    solver_canonical,
    sweep_table,
)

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
        if not isinstance(self.closure, str) or self.closure not in MIXTURE_CLOSURE_REGISTRY:
            raise ParameterError(
                f"closure={self.closure!r} has no N-species form; choose one of: "
                f"{', '.join(MIXTURE_CLOSURE_REGISTRY)}"
            )
        checked_ic(self.ic, [s for s in INITIAL_CONDITIONS if s != "user"])
        # checked here: a sweep file or a caller may give any value
        object.__setattr__(self, "nz", checked_nz(self.nz))
        object.__setattr__(self, "t_end", checked_t_end(self.t_end))
        checked_exact(self.exact)

    def validate(self) -> None:
        """Raise ParameterError now if the case cannot run (naming the case)."""
        try:
            if self.params.shear == "profile":
                raise ParameterError(SHEAR_PROFILE_REFUSED)
            self.model()
        except ParameterError as exc:
            raise ParameterError(f"case {self.label()}: {exc}") from None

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
    names = [*Parameters.field_names(), *MIXTURE_FIELDS]
    closures = tuple(MIXTURE_CLOSURE_REGISTRY)
    check_sweep_entry(base, where, "[parameters]", names=names, closures=closures)
    out: dict[str, MixtureCase] = {}
    bidisperse: list[str] = []
    alone: list[set[str]] = []  # the errors of [parameters] on its own, found once

    def base_errors() -> set[str]:
        if not alone:
            alone.append(_errors_alone(base))
        return alone[0]

    def resolve(
        values: Mapping[str, Any], layers: Sequence[tuple[str, Mapping[str, Any]]]
    ) -> tuple[Parameters, Mixture | None, str]:
        """The case's parameters; an error names the table that set the value it names."""
        try:
            return _resolve({k: v for _, layer in reversed(layers) for k, v in layer.items()})
        except ParameterError as exc:
            label = _blame(str(exc), layers, base_errors())
            raise ParameterError(located(where, label, str(exc))) from None

    def add(
        resolved: tuple[Parameters, Mixture | None, str],
        run: Mapping[str, Any],
        label: str,
        layers: Sequence[tuple[str, Mapping[str, Any]]],
    ) -> None:
        params, mixture, closure = resolved
        if mixture is None:
            bidisperse.append(label)
            return
        refuse_shear_profile(params, where, layers)
        try:
            method = checked_method(run.get("method", "EXTRAP"))
            checked_nz(run.get("nz", 250), grid=True)
            case = MixtureCase(
                params,
                mixture,
                closure,
                run.get("ic", "stable"),
                run.get("nz", 250),
                Solver(method=method),
                run.get("t_end"),
                run.get("exact", True),
            )
        except ParameterError as exc:
            raise ParameterError(located(where, label, str(exc))) from None
        out.setdefault(case.id, case)

    spec = raw.get("sweep")
    if spec is not None:
        starts = [s for s in INITIAL_CONDITIONS if s != "user"]
        st = sweep_table(spec, where, extra=("exact",), starts=starts)
        grid, t_end = st.grid, st.t_end
        try:
            exact = checked_exact(st.extra.get("exact", True))
        except ParameterError as exc:
            raise ParameterError(f"{where}: [sweep] {exc}") from None
        for name, column in grid.items():
            if name in MIXTURE_FIELDS and not all(isinstance(v, list) for v in column):
                raise ParameterError(
                    f"{where}: [sweep.grid] {name} must be a list of lists, one list per grid "
                    f"point (e.g. {name} = [[0.2, 0.3, 0.5], [0.4, 0.3, 0.3]]), got {column!r}"
                )
        check_sweep_grid(grid, where, names=names, closures=closures)
        columns = list(grid)
        for point in itertools.product(*(grid[n] for n in columns)):
            values = dict(zip(columns, point, strict=True))
            label = grid_point_label(values)
            layers = [(label, values), ("[parameters]", base)]
            resolved = resolve(values, layers)
            if not st.has_grid:  # the one point of a [sweep] without [sweep.grid]
                label = _NO_GRID
            for ic, nz, method in itertools.product(st.ic, st.nz, st.method):
                run = {"ic": ic, "nz": nz, "method": method, "t_end": t_end, "exact": exact}
                add(resolved, run, label, layers)
    settings = (*RUN_KEYS, "exact")
    for number, entry in enumerate(raw.get("cases", []), 1):
        label = f"[[cases]] entry {number}"
        if not isinstance(entry, dict):
            raise ParameterError(f"{where}: {label} must be a table")
        check_sweep_entry(entry, where, label, settings, names=names, closures=closures)
        run = {k: entry[k] for k in entry if k in settings}
        values = {k: v for k, v in entry.items() if k not in settings}
        layers = [(label, values), ("[parameters]", base)]
        add(resolve(values, layers), run, label, layers)
    if bidisperse and not out:
        raise ParameterError(
            f"{where}: no N-species cases ({bidisperse[0]} gives no diameters/fractions)"
        )
    if bidisperse and out:
        first = bidisperse[0]
        if first == _NO_GRID:
            raise ParameterError(
                f"{where}: [sweep] has no [sweep.grid], so it adds one case of the [parameters] "
                "values, which name no diameters/fractions: a bidisperse case, while the "
                "[[cases]] are N-species (a sweep file holds one kind of case). [[cases]] "
                "entries do not take [sweep]'s settings: give ic, nz, method, t_end, exact in "
                "each entry and remove [sweep], or give diameters and fractions in [parameters]"
            )
        raise ParameterError(
            f"{where}: {first} is a bidisperse case (no diameters/fractions) while "
            "other cases are N-species: a sweep file holds one kind of case; write two files "
            "(or give the bidisperse one as diameters/fractions)"
        )
    if not out:
        raise ParameterError(f"{where}: no cases (give a [sweep] table or [[cases]])")
    return list(out.values())


#: how the messages name the one case of a [sweep] table without [sweep.grid]
_NO_GRID = "[sweep] (no [sweep.grid]: one case of the [parameters] values)"


def _errors_alone(base: Mapping[str, Any]) -> set[str]:
    """The messages of the errors that the ``[parameters]`` table gives on its own: of its
    canonical parameters, and of its composition where it names both diameters and
    fractions."""
    errors = set()
    scalars = {k: v for k, v in base.items() if k not in MIXTURE_FIELDS}
    name = scalars.get("closure")
    if isinstance(name, str) and name.strip() in MIXTURE_CLOSURE_REGISTRY:
        scalars.pop("closure")  # an N-species closure needs the composition: not alone
    composition = {k: v for k, v in base.items() if k in MIXTURE_FIELDS}
    parts: list[Mapping[str, Any]] = [scalars]
    complete = "diameters" in composition and "fractions" in composition
    if complete or (composition and any(n in base for n in BIDISPERSE_FIELDS)):
        parts.append(base)  # its composition, or the clash of a bidisperse name with it
    for part in parts:
        try:
            _resolve(part)
        except ParameterError as exc:
            errors.add(str(exc))
    return errors


_LEADING_NAME = re.compile(r"([A-Za-z_]\w*)(?=[= \[])")


def _blame(
    message: str, layers: Sequence[tuple[str, Mapping[str, Any]]], base_errors: set[str]
) -> str:
    """The table to name for an error of a case built from ``layers`` (the winning one first,
    ``[parameters]`` last): the grid point or ``[[cases]]`` entry that sets the value the
    message starts with (``E=-1 is outside ...``); else ``[parameters]`` where it gives the
    same error on its own; else the first layer (the values together are refused)."""
    match = _LEADING_NAME.match(message)
    key = match.group(1) if match is not None else None
    for label, values in layers[:-1]:
        if key in values:
            return label
    if message in base_errors:  # what [parameters] gives on its own
        return layers[-1][0]
    return layers[0][0]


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
