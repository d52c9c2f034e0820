"""Initial small-grain profiles: stably or unstably segregated, or mixed, for any mean K."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .grid import Grid
from .params import ParameterError, real_array, real_number

__all__ = [
    "INITIAL_CONDITIONS",
    "initial_profile",
    "check_initial_profile",
    "mixture_initial_profile",
    "check_mixture_profile",
]

#: ``stable`` is the paper's "normally graded" start (small grains at the bottom, large on top);
#: ``unstable`` its "inversely graded" start (small grains on top); ``mixed`` is uniform.
INITIAL_CONDITIONS: tuple[str, ...] = ("stable", "unstable", "mixed")


def _fraction_below(grid: Grid, level: float) -> NDArray[np.float64]:
    """Fraction of each cell lying below z_hat = level (exact cell average of H(level - z))."""
    lo = grid.faces[:-1]
    return np.clip((level - lo) / grid.dz, 0.0, 1.0)


def initial_profile(ic: str, grid: Grid, small_fraction: float = 0.5) -> NDArray[np.float64]:
    """Cell averages of the initial phi_s for the named start, with depth mean K exactly.

    Parameters
    ----------
    ic
        ``"stable"``: phi_s = 1 for z_hat < K (small grains fill the bottom fraction K);
        ``"unstable"``: phi_s = 1 for z_hat > 1 - K; ``"mixed"``: phi_s = K everywhere.
    grid
        The finite-volume grid.
    small_fraction
        K in (0, 1).
    """
    k = real_number("small_fraction", small_fraction)
    if not 0.0 < k < 1.0:
        raise ParameterError(f"small_fraction={k:g} is outside the accepted range (0, 1)")
    if ic == "stable":
        return _fraction_below(grid, k)
    if ic == "unstable":
        return 1.0 - _fraction_below(grid, 1.0 - k)
    if ic == "mixed":
        return np.full(grid.nz, float(k))
    raise ParameterError(f"ic={ic!r} is not known; choose one of: {', '.join(INITIAL_CONDITIONS)}")


def check_initial_profile(phi0: ArrayLike, nz: int | None = None) -> NDArray[np.float64]:
    """Validate a user-supplied initial profile (cell averages, bottom to top).

    It must be one-dimensional, of length ``nz`` when given (at least 8 cells), finite, within
    [0, 1], and not uniformly 0 or 1 (its mean is K, which must lie in (0, 1)).
    """
    arr = real_array(phi0, "initial profile")
    if arr.ndim != 1:
        raise ParameterError(f"initial profile must be one-dimensional, got shape {arr.shape}")
    if nz is not None and arr.size != nz:
        raise ParameterError(f"initial profile has {arr.size} values but the grid has nz={nz}")
    if arr.size < 8:
        raise ParameterError(f"initial profile has {arr.size} values; give at least 8 cells")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ParameterError(
            f"initial profile has {bad.size} non-finite value(s) (NaN or inf), first at cell "
            f"{bad[0]}"
        )
    if arr.min() < 0.0 or arr.max() > 1.0:
        raise ParameterError(
            f"initial profile must lie within [0, 1]; got min {arr.min():g}, max {arr.max():g}"
        )
    k = float(np.mean(arr))
    if not 0.0 < k < 1.0:
        raise ParameterError(
            f"initial profile has mean K = {k:g}; K must lie in (0, 1) (some small and some "
            "large grains)"
        )
    return arr


def mixture_initial_profile(
    ic: str, grid: Grid, fractions: ArrayLike, order: ArrayLike
) -> NDArray[np.float64]:
    """Cell averages (N, nz) of the named N-species start, each species with depth mean K_i.

    ``"stable"``: layers of thickness K_i stacked bottom-up in the closure's segregation
    ``order`` (for size segregation: smallest at the bottom); ``"unstable"``: the same layers in
    reverse; ``"mixed"``: phi_i = K_i everywhere. For N = 2 (small, large) these are
    :func:`initial_profile`'s starts.
    """
    k = np.asarray(fractions, dtype=float)
    idx = np.asarray(order, dtype=int)
    if ic == "mixed":
        return np.repeat(k[:, None], grid.nz, axis=1)
    if ic not in ("stable", "unstable"):
        raise ParameterError(
            f"ic={ic!r} is not known; choose one of: {', '.join(INITIAL_CONDITIONS)}"
        )
    stack = idx if ic == "stable" else idx[::-1]
    phi = np.zeros((k.size, grid.nz))
    level = 0.0
    below = np.zeros(grid.nz)
    for m, i in enumerate(stack):
        level += float(k[i])
        top = np.ones(grid.nz) if m == stack.size - 1 else _fraction_below(grid, level)
        phi[i] = top - below
        below = top
    return phi


def check_mixture_profile(phi0: ArrayLike, n: int, nz: int | None = None) -> NDArray[np.float64]:
    """Validate a user-supplied N-species start (N, nz): finite, in [0, 1], columns summing to 1
    within 1e-9, every species present (mean in (0, 1)). An (nz, N) table (one column per
    species, as in a file) is transposed; a square one (nz = N) is read as (N, nz), one row per
    species, since its orientation cannot be told from its shape."""
    arr = real_array(phi0, "initial profile")
    if arr.ndim == 2 and arr.shape[0] != n and arr.shape[1] == n:
        arr = arr.T
    if arr.ndim != 2 or arr.shape[0] != n:
        raise ParameterError(
            f"initial profile must have one column (or row) per species ({n}), got shape "
            f"{arr.shape}"
        )
    if nz is not None and arr.shape[1] != nz:
        raise ParameterError(f"initial profile has {arr.shape[1]} cells but the grid has nz={nz}")
    if arr.shape[1] < 8:
        raise ParameterError(f"initial profile has {arr.shape[1]} cells; give at least 8")
    if not np.all(np.isfinite(arr)):
        raise ParameterError("initial profile has non-finite values (NaN or inf)")
    if arr.min() < 0.0 or arr.max() > 1.0:
        raise ParameterError(
            f"initial profile must lie within [0, 1]; got min {arr.min():g}, max {arr.max():g}"
        )
    worst = float(np.max(np.abs(arr.sum(axis=0) - 1.0)))
    if worst > 1e-9:
        raise ParameterError(
            f"initial profile: the species fractions of a cell must sum to 1 (within 1e-9); "
            f"off by up to {worst:.3g}"
        )
    k = arr.mean(axis=1)
    if not np.all((k > 0.0) & (k < 1.0)):
        raise ParameterError("initial profile: every species needs a depth mean in (0, 1)")
    return arr
