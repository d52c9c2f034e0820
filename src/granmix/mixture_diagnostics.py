"""Diagnostics of N-species profiles: the paper's degree of segregation and mixing-layer thickness
generalised, as pure functions of (phi, K).

- S = sum_i Var(phi_i) / sum_i K_i (1 - K_i) (:func:`mixture_segregation`), which for N = 2 is
  Section 3's S = Var(phi_s)/(K (1 - K)) (both species have the same variance and the same
  K (1 - K)); each species' own S_i = Var(phi_i)/(K_i (1 - K_i))
  (:func:`species_segregation`); M = 1 - S.
- The mixing layer between two species a (below) and b (above) adjacent in the steady order
  (:func:`mixing_layers`): Section 4's curvature method
  (:func:`granmix.diagnostics.mixing_layer`) on the relative fraction r = phi_a/(phi_a + phi_b),
  over the cells where the pair makes up at least half of the mixture (for N = 2, everywhere:
  r is phi_s itself). There r is not a ratio of two vanishing fractions, whose round-off
  curvature could place edges anywhere. Species of the same diameter and density count as one
  (their own pairs have no layer), so splitting a species into identical halves leaves every
  layer as it was.

  Limit (measured, not fixed): where layers overlap, a pair's layer is not well defined, and
  the curvature method can pick the neighbouring interface. This happens when a pair
  segregates weakly beside a pair that segregates strongly. Its r then has no single steepest
  point: it is a near-linear ramp with a kink where the neighbouring interface lies. The
  method is ill-conditioned there, and that pair's delta_m can jump between a narrow value
  at the kink and a wide one for a small change of the input. Example: diameters 100, 200 and
  300 um, nz = 150, the 1|2 layer is 0.091 h for fractions (0.3, 0.305, 0.395) and 0.53 h for
  (0.3, 0.31, 0.39). Pairs that segregate strongly (a sigmoid r) are stable, e.g. 0.133 h and
  0.132 h for 50, 100, 200 um at (0.3, 0.3, 0.4), each layer around its own interface.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .diagnostics import mixing_layer

__all__ = [
    "species_segregation",
    "mixture_segregation",
    "mixture_segregation_rate",
    "mixing_layers",
]

Array = NDArray[np.float64]


#: values per temporary in :func:`_variance`: a larger phi (say 201 saved states of 3 species at
#: nz = 10^5, 480 MB) is taken a block of leading rows at a time, not through temporaries of its
#: own size (whose fresh pages cost about 1 s there)
_CHUNK = 1 << 20


def _variance(phi: Array, k: Array) -> Array:
    """mean_z (phi_i - K_i)^2 over the last axis. Each row's mean is numpy's pairwise sum over
    that row, so the blocks give the same values, to the bit, as one pass."""
    n_row = phi.shape[-2] * phi.shape[-1]
    if phi.ndim < 3 or phi.size <= _CHUNK:
        return np.mean((phi - k[:, None]) ** 2, axis=-1)
    flat = phi.reshape(-1, *phi.shape[-2:])
    out = np.empty(flat.shape[:2])
    step = max(1, _CHUNK // n_row)
    for a in range(0, flat.shape[0], step):
        out[a : a + step] = np.mean((flat[a : a + step] - k[:, None]) ** 2, axis=-1)
    return out.reshape(phi.shape[:-1])


def species_segregation(phi: ArrayLike, fractions: ArrayLike) -> Array:
    """S_i = Var(phi_i) / (K_i (1 - K_i)) of a profile phi (..., N, nz) with depth means K_i."""
    k = np.asarray(fractions, dtype=float)
    return _variance(np.asarray(phi, dtype=float), k) / (k * (1.0 - k))


def mixture_segregation(phi: ArrayLike, fractions: ArrayLike) -> Array:
    """S = sum_i Var(phi_i) / sum_i K_i (1 - K_i) (Section 3's S for N = 2)."""
    k = np.asarray(fractions, dtype=float)
    var = _variance(np.asarray(phi, dtype=float), k)
    return np.sum(var, axis=-1) / np.sum(k * (1.0 - k))


def mixture_segregation_rate(phi: ArrayLike, rate: ArrayLike, fractions: ArrayLike) -> Array:
    """dS/dt = 2 sum_i mean((phi_i - K_i) dphi_i/dt) / sum_i K_i (1 - K_i) (the K_i are
    conserved), from a profile and its rate."""
    k = np.asarray(fractions, dtype=float)
    dev = np.asarray(phi, dtype=float) - k[:, None]
    num = 2.0 * np.sum(np.mean(dev * np.asarray(rate, dtype=float), axis=-1), axis=-1)
    return num / np.sum(k * (1.0 - k))


def _groups(order: NDArray[np.intp], segregates: NDArray[np.bool_]) -> list[list[int]]:
    """The steady order cut into groups of consecutive species that do not segregate from one
    another (one group per distinct species)."""
    groups = [[int(order[0])]]
    for m, sep in enumerate(segregates):
        if sep:
            groups.append([])
        groups[-1].append(int(order[m + 1]))
    return groups


def _longest_run(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """(start, stop) of the longest run of True in ``mask`` (the first one on a tie)."""
    best, start = (0, 0), None
    for i, v in enumerate([*mask, False]):
        if v and start is None:
            start = i
        elif not v and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    return best


def mixing_layers(phi: ArrayLike, order: ArrayLike, segregates: ArrayLike | None = None) -> Array:
    """Mixing layers between the species adjacent in the steady order.

    For the pair m of species a = order[m] (below) and b = order[m + 1] (above): Section 4's
    curvature method (:func:`~granmix.diagnostics.mixing_layer`, eq. (delta_m)) on
    r = phi_a/(phi_a + phi_b) over the longest run of cells where phi_a + phi_b >= 1/2, whose
    ends play the walls (an edge no stronger than an end's curvature sits on that end).
    Species of the same diameter and density (``segregates`` False between them) are summed
    into one before, and the pairs inside such a group have no layer (NaN). For N = 2 the run
    is the whole layer and r = phi_a: the bidisperse diagnostics exactly. A run of fewer than
    five cells gives NaN (the method needs five samples). Where layers overlap, a weakly
    segregating pair's value is ill-conditioned (the module docstring's limit).

    Parameters
    ----------
    phi : array_like
        A profile (N, nz) of cell averages on a uniform grid over z_hat in [0, 1].
    order : array_like
        The bottom-up steady order of the species (N,).
    segregates : array_like of bool, optional
        (N - 1,): whether the two species of each adjacent pair segregate from one another (a
        non-zero pair rate). Default: every pair does.

    Returns
    -------
    numpy.ndarray
        (N - 1, 3): (z1, z2, delta_m) of each pair, in units of h.
    """
    phi = np.asarray(phi, dtype=float)
    idx = np.asarray(order, dtype=int)
    nz = phi.shape[-1]
    sep = np.ones(idx.size - 1, dtype=bool) if segregates is None else np.asarray(segregates)
    groups = _groups(idx, sep)
    total = np.array([phi[g].sum(axis=0) for g in groups])
    out = np.full((idx.size - 1, 3), np.nan)
    pairs = np.flatnonzero(sep)  # the pair between group q and q + 1 is pairs[q]
    for q, m in enumerate(pairs):
        lower, upper = total[q], total[q + 1]
        both = lower + upper
        lo, hi = _longest_run(both >= 0.5)
        if hi - lo < 5:
            continue
        r = lower[lo:hi] / both[lo:hi]
        z1, z2, _ = mixing_layer(r)
        width = (hi - lo) / nz
        z1, z2 = lo / nz + z1 * width, lo / nz + z2 * width
        out[m] = (z1, z2, z2 - z1)
    return out
