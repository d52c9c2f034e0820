"""The composition of an N-species mixture: diameters, depth-mean fractions and densities.

:class:`Mixture` is the frozen, self-validating N-species counterpart of the bidisperse fields
of :class:`~granmix.params.Parameters` (``size_ratio``, ``d_large``, ``small_fraction``). It is a
separate object, not new fields of ``Parameters``, so that a bidisperse parameter set means exactly
what it meant before: the material, wall and closure coefficients (``rho_grain``, ``p0``, ``A``,
``B``, ``E`` ...) stay in ``Parameters`` and the composition of an N-species run is the
``Mixture``. The bidisperse names keep meaning N = 2 (:meth:`Mixture.from_parameters`: species 0
the small grains, species 1 the large ones), and giving both kinds of name at once is refused
(:func:`split_mixture_mapping`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .params import _HUGE, _TINY, ParameterError, Parameters, real_number

__all__ = [
    "FRACTION_SUM_TOL",
    "MIXTURE_FIELDS",
    "MIXTURE_FIELD_DOCS",
    "BIDISPERSE_FIELDS",
    "N_SPECIES_MAX",
    "Mixture",
    "split_mixture_mapping",
]

Array = NDArray[np.float64]

#: |sum(fractions) - 1| must not exceed this (the fractions are then rescaled to sum to 1).
FRACTION_SUM_TOL = 1e-6
#: The most species a mixture may have (each adds a block row to the implicit solve).
N_SPECIES_MAX = 50
#: The N-species names (lists in the API, comma-separated at the CLI, arrays in TOML).
MIXTURE_FIELDS = ("diameters", "fractions", "densities")
#: The bidisperse names that fix the composition; they cannot be given with MIXTURE_FIELDS.
BIDISPERSE_FIELDS = ("size_ratio", "d_large", "small_fraction")

MIXTURE_FIELD_DOCS: dict[str, str] = {
    "diameters": "species diameters d_i [m], each > 0 (N-species runs)",
    "fractions": "species depth-mean volume fractions K_i [-], each in (0, 1), summing to 1",
    "densities": "species intrinsic densities rho_i [kg m-3], each > 0 (default rho_grain)",
}


def _as_list(name: str, value: Any) -> list[float]:
    """A list of finite floats from a list/tuple/array or a comma-separated string."""
    if isinstance(value, str):
        items: Sequence[Any] = [v.strip() for v in value.split(",")]
        if not value.strip():
            raise ParameterError(f"{name} is empty; give comma-separated real numbers")
        for pos, s in enumerate(items):
            if not s:
                raise ParameterError(
                    f"{name} has an empty item at position {pos + 1} in {value!r}: give one "
                    "number between each pair of commas (and none after the last)"
                )
        out = []
        for s in items:
            try:
                out.append(float(s))
            except ValueError:
                raise ParameterError(
                    f"{name} must be comma-separated real numbers, got {value!r}"
                ) from None
        items = out
    elif isinstance(value, (list, tuple, np.ndarray)):
        if isinstance(value, np.ndarray) and value.ndim != 1:
            raise ParameterError(
                f"{name} must be a flat list of real numbers (one per species), got an array of "
                f"shape {value.shape}"
            )
        items = list(value)
    else:
        raise ParameterError(
            f"{name} must be a list of real numbers ({MIXTURE_FIELD_DOCS[name]}), got {value!r}"
        )
    return [real_number(f"{name}[{k}]", v) for k, v in enumerate(items)]


@dataclass(frozen=True)
class Mixture:
    """N species in one sheared layer: diameters, depth-mean volume fractions and densities.

    Parameters
    ----------
    diameters
        d_i [m], each > 0, in the order the species are listed (the order of every output).
    fractions
        K_i, the depth means of phi_i: each in (0, 1), summing to 1 within
        :data:`FRACTION_SUM_TOL` (they are then rescaled to sum to 1 to round-off).
    densities
        rho_i [kg m-3], each > 0; ``None`` (default): every species has ``Parameters.rho_grain``.

    2 <= N <= :data:`N_SPECIES_MAX`; the three lists must have the same length.
    """

    # lists (or arrays) welcome; stored as tuples of floats
    diameters: Sequence[float]
    fractions: Sequence[float]
    densities: Sequence[float] | None = None

    def __post_init__(self) -> None:
        d = _as_list("diameters", self.diameters)
        k = _as_list("fractions", self.fractions)
        rho = None if self.densities is None else _as_list("densities", self.densities)
        n = len(d)
        if not 2 <= n <= N_SPECIES_MAX:
            raise ParameterError(
                f"diameters has {n} value(s); a mixture has N in [2, {N_SPECIES_MAX}] species"
            )
        lengths = {"diameters": n, "fractions": len(k)}
        if rho is not None:
            lengths["densities"] = len(rho)
        if len(set(lengths.values())) > 1:
            got = ", ".join(f"{key} has {v}" for key, v in lengths.items())
            raise ParameterError(
                f"diameters, fractions and densities must have one value per "
                f"species (the same length); {got}"
            )
        for name, values in (("diameters", d), ("densities", rho)):
            for i, v in enumerate(values or []):
                if not v > 0.0:
                    raise ParameterError(
                        f"{name}[{i}]={v:g} is outside the accepted range (0, inf) "
                        f"({MIXTURE_FIELD_DOCS[name]})"
                    )
                if not _TINY <= v <= _HUGE:
                    raise ParameterError(
                        f"{name}[{i}]={v:g} is outside what can be computed "
                        f"[{_TINY:g}, {_HUGE:g}] ({MIXTURE_FIELD_DOCS[name]})"
                    )
        if max(d) / min(d) > _HUGE:
            raise ParameterError(
                f"diameters span a size ratio max/min = {max(d) / min(d):.3g}, beyond what can "
                f"be computed ({_HUGE:g})"
            )
        for i, v in enumerate(k):
            if not 0.0 < v < 1.0:
                raise ParameterError(
                    f"fractions[{i}]={v:g} is outside the accepted range (0, 1) "
                    f"({MIXTURE_FIELD_DOCS['fractions']})"
                )
        total = math.fsum(k)
        if abs(total - 1.0) > FRACTION_SUM_TOL:
            raise ParameterError(
                f"fractions sum to {total:.10g}; they must sum to 1 (within "
                f"{FRACTION_SUM_TOL:g}): {MIXTURE_FIELD_DOCS['fractions']}"
            )
        object.__setattr__(self, "diameters", tuple(d))
        object.__setattr__(self, "fractions", tuple(v / total for v in k))
        object.__setattr__(self, "densities", None if rho is None else tuple(rho))

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_parameters(cls, params: Parameters) -> Mixture:
        """The bidisperse mixture of ``params``: species 0 small (d_s, K), species 1 large
        (d_l, 1 - K), both of density ``rho_grain``."""
        k = params.small_fraction
        return cls((params.d_small, params.d_large), (k, 1.0 - k))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Mixture:
        """From ``diameters``, ``fractions`` (both required) and optional ``densities``."""
        if not isinstance(values, Mapping):
            raise ParameterError(
                f"a mixture is built from a mapping of names to values (diameters, fractions, "
                f"densities), got a {type(values).__name__}"
            )
        missing = [n for n in ("diameters", "fractions") if n not in values]
        if missing:
            raise ParameterError(
                f"an N-species mixture needs both diameters and fractions; {missing[0]} is missing"
            )
        unknown = sorted(set(values) - set(MIXTURE_FIELDS))
        if unknown:
            raise ParameterError(
                f"unknown mixture parameter {unknown[0]!r}; accepted: {', '.join(MIXTURE_FIELDS)}"
            )
        return cls(values["diameters"], values["fractions"], values.get("densities"))

    def to_dict(self) -> dict[str, Any]:
        """Name -> list of values (file attributes, case ids)."""
        out: dict[str, Any] = {"diameters": list(self.diameters), "fractions": list(self.fractions)}
        if self.densities is not None:
            out["densities"] = list(self.densities)
        return out

    # ----------------------------------------------------------------- derived quantities
    @property
    def n(self) -> int:
        """Number of species N."""
        return len(self.diameters)

    @property
    def d(self) -> Array:
        """Diameters as an array [m]."""
        return np.array(self.diameters)

    @property
    def K(self) -> Array:
        """Depth-mean fractions K_i as an array (summing to 1)."""
        return np.array(self.fractions)

    def rho(self, rho_grain: float) -> Array:
        """Densities [kg m-3]: the given ones, or ``rho_grain`` for every species."""
        if self.densities is None:
            return np.full(self.n, float(rho_grain))
        return np.array(self.densities)

    @property
    def d_mean(self) -> float:
        """dbar_K = sum_k K_k d_k [m], the depth-mean local mean diameter."""
        return float(np.dot(self.K, self.d))

    def carrier_parameters(self, params: Parameters) -> Parameters:
        """A bidisperse ``Parameters`` with the mixture's extreme diameters and dbar_K, used where a
        profile needs a grain size (the mu(I) shear profile uses dbar_K; the shear band is at
        least one largest grain wide). For N = 2 it is the bidisperse set itself."""
        d = self.d
        d_lo, d_hi = float(d.min()), float(d.max())
        if not d_hi < params.layer_height:
            raise ParameterError(
                f"diameters: the largest grain, {d_hi:g} m, is not smaller than the layer height "
                f"h = {params.layer_height:.4g} m (set by mu_w, mu1, p0, rho_grain, g, "
                "phi_solid): a continuum layer is many grains deep"
            )
        if self.n == 2 and d[0] <= d[1]:
            k = self.fractions[0]
        elif self.n == 2:
            k = self.fractions[1]
        elif d_hi > d_lo:
            k = float(np.clip((d_hi - self.d_mean) / (d_hi - d_lo), 1e-12, 1 - 1e-12))
        else:
            k = 0.5
        return params.replace(d_large=d_hi, size_ratio=d_hi / d_lo, small_fraction=k)


def split_mixture_mapping(
    values: Mapping[str, Any],
) -> tuple[dict[str, Any], Mixture | None]:
    """Split a NAME=VALUE mapping into the ``Parameters`` names and a :class:`Mixture`.

    Returns the mapping without the mixture names, and the mixture (``None`` when no
    N-species name is given). Giving an N-species name together with a bidisperse one
    (``size_ratio``, ``d_large``, ``small_fraction``) is refused, naming both.
    """
    if not isinstance(values, Mapping):
        raise ParameterError(f"parameters must be a mapping of names to values, got {values!r}")
    mixture_names = [n for n in MIXTURE_FIELDS if n in values]
    rest = {k: v for k, v in values.items() if k not in MIXTURE_FIELDS}
    if not mixture_names:
        return rest, None
    clash = [n for n in BIDISPERSE_FIELDS if n in values]
    if clash:
        raise ParameterError(
            f"{clash[0]} (bidisperse) and {mixture_names[0]} (N species) were both given: "
            "describe the composition either by size_ratio/d_large/small_fraction (N = 2) or by "
            "diameters/fractions[/densities], not both"
        )
    return rest, Mixture.from_mapping({n: values[n] for n in mixture_names})
