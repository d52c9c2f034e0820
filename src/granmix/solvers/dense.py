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


#: Weight of the curvature of S in the progress coordinate of the to-steady-state samples (see
#: :class:`_Sampler`).
CURVATURE_WEIGHT = 3.0
#: Origin of the logarithmic part of that coordinate, in units of the faster transport time.
T_REF_FAST = 1e-4
#: Sub-intervals per step on which the progress coordinate is evaluated.
_SUB = 4


class _Lattice:
    """Samples at u_k = k du (k = 0, 1, ...) of a non-decreasing coordinate u(t) of the run.

    With a ``cap`` it never holds more than 2 cap + 1 points: when the next points would make it
    overflow, it keeps every other point (those at even k) and doubles du, as often as needed.
    The points it holds therefore do not depend on how the run is fed to it (one step at a time
    or all steps at once).
    """

    def __init__(self, du: float, cap: int | None) -> None:
        self.du, self.cap = du, cap
        self.t: list[float] = []
        self.y: list[Array] = []

    def due(self, u_end: float) -> Array:
        """The coordinates of the points in (last point, ``u_end``] (after thinning for them)."""
        while True:
            n_total = int(np.floor(u_end / self.du * (1 + 1e-14))) + 1
            if self.cap is None or n_total <= 2 * self.cap + 1:
                break
            self.t, self.y = self.t[::2], self.y[::2]
            self.du *= 2.0
        return np.arange(len(self.t), n_total, dtype=np.float64) * self.du

    def add(self, t: Array, y: Array) -> None:
        self.t.extend(float(v) for v in t)
        self.y.extend(y)


class _Sampler:
    """Output samples of a run, taken from each step's dense output as the run goes.

    With ``t_end`` (fixed horizon): n_out points t_end k/(n_out - 1) (:class:`_Lattice` in t).
    To steady state (horizon unknown), two self-thinning lattices, both starting at t = 0:

    - uniform in t, at most n_out points;
    - uniform in the progress coordinate u = log10(1 + t/t_ref) + CURVATURE_WEIGHT C(t), at
      most n_out points, where C = int sqrt|d2S/dt2| dt. The first term is geometric in t beyond
      t_ref; the second is the density that equidistributes the error of linear interpolation
      of S (h^2 |S''|/8 = (dC)^2/8 per interval), so the samples crowd where S bends: the
      early sqrt(t) layer and the minimum of an unstable start. C does not depend on the unit
      of time. S'' comes from the cubic Hermite through S and dS/dt at the two ends of each
      step (the same record for every engine), evaluated on _SUB sub-intervals per step.

    :meth:`samples` keeps every point of the uniform grid and the progress points where that
    lattice is the finer one, and ends on the final state.
    """

    def __init__(self, n_out: int, t_end: float | None, t_ref: float) -> None:
        self.t_ref = float(t_ref)
        if t_end is not None:
            self.lin, self.prog = _Lattice(t_end / (n_out - 1), None), None
        else:
            self.lin = _Lattice(1e-6, max(1, n_out // 2))
            self.prog = _Lattice(1e-3, max(1, n_out // 2))
        self.last = (0.0, float("nan"), float("nan"))  # t, S, dS/dt of the last step end
        self.C = 0.0  # int sqrt|S''| dt up to the last step end

    def start(self, y0: Array, S0: float, dS0: float) -> None:
        """The initial state (t = 0: the first point of each lattice), S and dS/dt there."""
        self.last = (0.0, float(S0), float(dS0))
        for lat in (self.lin, self.prog):
            if lat is not None:
                lat.add(np.zeros(1), y0[None, :].copy())

    def _progress(self, t: Array, S: Array, dS: Array) -> tuple[Array, Array]:
        """(w, u) on _SUB sub-intervals of each step between the nodes t (with S, dS/dt)."""
        h = np.diff(t)
        slope = np.diff(S) / h
        # S'' of each step's cubic Hermite, linear from its start to its end
        d2_start = (6.0 * slope - 4.0 * dS[:-1] - 2.0 * dS[1:]) / h
        d2_end = (-6.0 * slope + 2.0 * dS[:-1] + 4.0 * dS[1:]) / h
        frac = np.linspace(0.0, 1.0, _SUB + 1)
        root = np.sqrt(np.abs(d2_start[:, None] + frac * (d2_end - d2_start)[:, None]))
        dC = 0.5 * (root[:, 1:] + root[:, :-1]) * (h[:, None] / _SUB)
        C = self.C + np.concatenate([[0.0], np.cumsum(dC)])
        t_sub = np.concatenate([[t[0]], (t[:-1, None] + frac[1:] * h[:, None]).ravel()])
        w = np.log10(1.0 + t_sub / self.t_ref)
        return w, w + CURVATURE_WEIGHT * C

    def add_steps(self, t: Array, S: Array, dS: Array, dense: Callable[[Array], Array]) -> None:
        """Step ends ``t`` (increasing, after the last one added) with S and dS/dt there;
        ``dense(times)`` gives the states at times in (last end, t[-1]], shape (len(times), nz).
        """
        t0, S0, dS0 = self.last
        t = np.concatenate([[t0], np.asarray(t, dtype=float)])
        times = [self.lin.due(float(t[-1]))]
        if self.prog is not None:
            S = np.concatenate([[S0], np.asarray(S, dtype=float)])
            dS = np.concatenate([[dS0], np.asarray(dS, dtype=float)])
            w, u = self._progress(t, S, dS)
            u_new = self.prog.due(float(u[-1]))
            j = np.clip(np.searchsorted(u, u_new, side="left") - 1, 0, u.size - 2)
            part = np.clip((u_new - u[j]) / (u[j + 1] - u[j]), 0.0, 1.0)  # u strictly increases
            w_new = w[j] + part * (w[j + 1] - w[j])
            times.append(np.clip(self.t_ref * (10.0**w_new - 1.0), t[0], t[-1]))
            self.C = float(u[-1] - w[-1]) / CURVATURE_WEIGHT
            self.last = (float(t[-1]), float(S[-1]), float(dS[-1]))
        else:
            self.last = (float(t[-1]), float("nan"), float("nan"))
        sizes = [a.size for a in times]
        if sum(sizes):
            states = dense(np.concatenate(times))
            self.lin.add(times[0], states[: sizes[0]])
            if self.prog is not None:
                self.prog.add(times[1], states[sizes[0] :])

    def samples(self, final: tuple[float, Array] | None) -> tuple[Array, Array]:
        """Sample times and states from t = 0, ending on the ``final`` (t, state) if given (a
        failed run has none it can trust)."""
        t, y = np.asarray(self.lin.t), list(self.lin.y)
        if self.prog is not None and len(self.prog.t) > 1:
            tp = np.asarray(self.prog.t)
            gaps = np.diff(tp)
            gap = np.minimum(np.r_[gaps, np.inf], np.r_[np.inf, gaps])
            # progress points where they are finer than the uniform grid, and not within a
            # quarter of their own spacing of a uniform point
            k = np.clip(np.searchsorted(t, tp), 1, t.size - 1) if t.size > 1 else None
            near = (
                np.minimum(np.abs(tp - t[k - 1]), np.abs(tp - t[k]))
                if k is not None
                else np.abs(tp - t[0])
            )
            keep = np.flatnonzero((gap < self.lin.du) & (near > 0.25 * gap))
            t = np.concatenate([t, tp[keep]])
            y += [self.prog.y[i] for i in keep]
        order = np.argsort(t, kind="stable")
        t, y = t[order], [y[i] for i in order]
        if final is None:
            return t, np.asarray(y)
        t_final, y_final = final
        if t.size > 1 and t[-1] >= t_final * (1 - 1e-12):  # the last sample is the final state
            t, y = t[:-1], y[:-1]
        return np.append(t, t_final), np.asarray(y + [np.asarray(y_final, dtype=float)])
