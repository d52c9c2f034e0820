"""Dense output: states between step ends, in bounds and mass-conserving, and bounded samples."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .base import Array


def hermite_states(t_nodes: Array, y: Array, f: Array, t: Array) -> Array:
    """Cubic Hermite dense output of states from values and derivatives at step ends.

    Written y0 + h01 (y1 - y0) + h (h10 f0 + h11 f1), so a cell that does not move (y1 = y0,
    f = 0) is reproduced bit for bit. The cubic can overshoot [0, 1] between two in-bounds step
    states; a sample where it would is pulled towards the linear interpolant (a convex
    combination: in bounds) just far enough to stay in bounds. Both conserve mass, so the blend
    does too.
    """
    k = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, t_nodes.size - 2)
    h = (t_nodes[k + 1] - t_nodes[k])[:, None]
    s = np.clip((t - t_nodes[k]) / h[:, 0], 0.0, 1.0)[:, None]
    h10 = s * (1 - s) ** 2
    h01 = s**2 * (3 - 2 * s)
    h11 = s**2 * (s - 1)
    y0, y1 = y[k], y[k + 1]
    out = y0 + h01 * (y1 - y0) + h * (h10 * f[k] + h11 * f[k + 1])
    # the bounds, widened where a step state is out and by a round-off allowance of 1e-12
    lo = np.minimum(np.minimum(y0, y1), 0.0) - 1e-12
    hi = np.maximum(np.maximum(y0, y1), 1.0) + 1e-12
    bad = np.flatnonzero(np.any((out < lo) | (out > hi), axis=1))
    if bad.size:
        # the largest blend lin + lam (cubic - lin), lam in [0, 1], that stays in bounds; both
        # conserve mass, so every blend does
        lin = y0[bad] + s[bad] * (y1[bad] - y0[bad])
        d = out[bad] - lin
        room = np.where(d > 0, hi[bad] - lin, np.where(d < 0, lo[bad] - lin, np.inf))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            frac = np.where(d != 0, room / d, np.inf)
        lam = np.clip(np.min(frac, axis=1), 0.0, 1.0)[:, None]
        out[bad] = lin + lam * d
    return out


class _Sampler:
    """Uniformly spaced samples from per-step dense output; halves itself when it grows too big."""

    def __init__(self, dt: float, cap: int | None) -> None:
        self.dt, self.cap = dt, cap
        self.t: list[float] = []
        self.y: list[Array] = []
        self.k_next = 0

    def wants(self, t_new: float) -> bool:
        return self.k_next * self.dt <= t_new * (1 + 1e-14)

    def add_step(self, t_new: float, dense: Callable[[Array], Array]) -> None:
        while self.k_next * self.dt <= t_new * (1 + 1e-14):
            self.t.append(self.k_next * self.dt)
            self.y.append(dense(self.k_next * self.dt))
            self.k_next += 1
            if self.cap is not None and len(self.t) > 2 * self.cap:
                self.t, self.y = self.t[::2], self.y[::2]
                self.dt *= 2.0
                self.k_next = len(self.t)

