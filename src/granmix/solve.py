"""Time integrators for the semi-discrete model, with a steady-state stop and honest status.

A :class:`Solver` is a small immutable description of *how* to integrate (method, tolerances,
stopping rule); :func:`integrate` runs it on a :class:`~granmix.model.SegregationModel`. The loop
steps one of scipy's adaptive integrators itself, so that it can

- stop when the state is steady, i.e. when ``max |d phi / d t_fast| < steady_tol``, measured as the
  secant rate max |phi(t) - phi(t')| / (t - t') over the last step (implicit methods) or over at
  least the last tenth of the elapsed time (explicit methods, whose stiff modes are noisy), where
  t_fast is
  the faster of the two transport time scales, h/f_ref (segregation, the t_hat unit) and h^2/D_ref
  (diffusion, the t_D unit). For Pe >= 1 this is the rate per unit t_hat, for Pe < 1 (and for
  R_d = 1, where nothing segregates) the rate per unit t_D;
- keep a bounded, uniformly spaced sample of the state from the per-step dense output, whatever
  the number of steps (the paper's RK45 takes ~10^5 steps: storing them all would cost GBs);
- record S and its exact rate dS/dt on every accepted step (the diagnostics interpolate them as a
  cubic Hermite dense output of S), and call an optional observer there;
- report failure (non-finite state, step-size underflow, too many steps, no steady state by
  ``t_max``) as a status with a message, never as a good-looking result.

Time inside the solver is the diffusive time t_D = t D_ref / h^2.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate as si
from numpy.typing import NDArray

from .model import SegregationModel
from .params import ParameterError

__all__ = ["METHODS", "Solver", "Trajectory", "integrate"]

Array = NDArray[np.float64]

#: Implicit methods use the model's analytic tridiagonal Jacobian. RK45 is the paper's method.
#: EXTRAP is granmix's compiled engine (:mod:`granmix.fast`), not a scipy class.
METHODS = {"EXTRAP": None, "BDF": si.BDF, "Radau": si.Radau, "RK45": si.RK45}
_IMPLICIT = {"BDF", "Radau"}
_FSAL = {"RK45"}

Observer = Callable[[float, Array, Array], tuple[float, ...]]


@dataclass(frozen=True)
class Solver:
    """How to integrate.

    Parameters
    ----------
    method
        ``"EXTRAP"`` (default; granmix's compiled extrapolated linearly implicit Euler, order 5,
        analytic Jacobian, :mod:`granmix.fast`), ``"BDF"`` (scipy's variable-order implicit BDF
        with the analytic Jacobian), ``"Radau"`` (scipy, implicit, 5th order) or ``"RK45"``
        (explicit Dormand–Prince, the paper's method: stable steps only,
        about 10^5 steps to steady state at R_d = 2, nz = 250).
    rtol, atol
        Local error tolerances of the adaptive step control.
    steady_tol
        Steady when max |d phi/d t_fast| < steady_tol (see the module docstring).
    max_steps
        Give up after this many accepted steps.
    t_max_diff
        When running to steady state, give up at this t_D (units of h^2/D_ref).
    n_out
        Number of output samples when ``t_end`` is given; when running to steady state the
        sample is uniformly spaced with between ``n_out`` and ``2 n_out`` points.
    """

    method: str = "EXTRAP"
    rtol: float = 1e-6
    atol: float = 1e-9
    steady_tol: float = 1e-8
    max_steps: int = 5_000_000
    t_max_diff: float = 1e3
    n_out: int = 201

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ParameterError(
                f"method={self.method!r} is not known; choose one of: {', '.join(METHODS)}"
            )
        for name in ("rtol", "atol", "steady_tol", "t_max_diff"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{name}={v!r} is outside the accepted range (0, inf)")
        if not (1e-14 <= self.rtol < 1):
            raise ParameterError(f"rtol={self.rtol:g} is outside the accepted range [1e-14, 1)")
        if int(self.max_steps) < 1:
            raise ParameterError(
                f"max_steps={self.max_steps} is outside the accepted range [1, inf)"
            )
        if int(self.n_out) < 3:
            raise ParameterError(f"n_out={self.n_out} is outside the accepted range [3, inf)")
        # canonical types, so equal settings spelled 10 or 10.0 give equal case ids
        for name in ("rtol", "atol", "steady_tol", "t_max_diff"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("max_steps", "n_out"):
            object.__setattr__(self, name, int(getattr(self, name)))


@dataclass
class Trajectory:
    """Raw integration output (times in t_D)."""

    t: Array  #: sample times
    phi: Array  #: states at the sample times, shape (len(t), nz)
    t_steps: Array  #: accepted step ends (t = 0 included)
    observed: Array  #: observer values at t_steps, shape (len(t_steps), k)
    S_steps: Array  #: degree of segregation at t_steps
    dS_steps: Array  #: its exact rate dS/dt_D at t_steps (a Hermite dense output with S_steps)
    status: str  #: "steady", "t_end" or "failed"
    message: str
    n_steps: int
    n_rhs: int
    n_jac: int
    n_lu: int
    wall_time: float
    d2S_steps: Array | None = None  #: d2S/dt_D^2 at t_steps (compiled engine; quintic Hermite)
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status != "failed"


def _segregation_and_rate(y: Array, f: Array, k_mean: float) -> tuple[float, float]:
    """S = Var(phi)/(K(1-K)) and dS/dt = 2 mean((phi - mean) f)/(K(1-K)) (mean is conserved)."""
    sigma2 = k_mean * (1.0 - k_mean)
    dev = y - np.mean(y)
    return float(np.mean(dev * dev) / sigma2), float(2.0 * np.mean(dev * f) / sigma2)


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


_MESSAGES = {
    "steady": "steady state (max rate < {tol:g})",
    "t_end": "reached t_end",
    "max_steps": "maximum number of steps ({max_steps}) reached at t_D={t:.6g}; increase max_steps",
    "step_underflow": "step size underflow at t_D={t:.6g}: the problem is too stiff or "
    "ill-posed for the tolerances",
    "non_finite": "non-finite phi_s at t_D={t:.6g}",
    "no_steady": "no steady state by t_D={t:.6g}; raise t_max_diff or loosen steady_tol",
}


def _integrate_compiled(
    model: SegregationModel,
    phi0: Array,
    solver: Solver,
    t_end: float | None,
    observer: Observer | None,
    rate_scale: float,
) -> Trajectory:
    from .fast import integrate_one

    form = model.fast_form()
    if form is None:
        raise ParameterError(
            f"method='EXTRAP' supports the built-in closures only, not {model.closure.name!r}; "
            "use method='BDF'"
        )
    max_steps = min(int(solver.max_steps), 200_000)
    start = time.perf_counter()
    out = integrate_one(
        phi0,
        form,
        model.params.small_fraction,
        t_end or 0.0,
        solver.t_max_diff,
        solver.rtol,
        solver.atol,
        solver.steady_tol,
        rate_scale,
        max_steps,
    )
    wall = time.perf_counter() - start
    status = out["status"]
    t_nodes = out["t"]
    t_last = float(t_nodes[-1])
    message = _MESSAGES[status].format(tol=solver.steady_tol, max_steps=max_steps, t=t_last)
    if status not in ("steady", "t_end"):
        status = "failed"
    if status == "failed":
        t_s, y_s = t_nodes, out["y"]
    else:
        t_s = np.linspace(0.0, t_last, solver.n_out)
        y_s = hermite_states(t_nodes, out["y"], out["f"], t_s)
        y_s[0], y_s[-1] = out["y"][0], out["y"][-1]
    obs = []
    if observer is not None:
        obs = [
            observer(float(t), y, f) for t, y, f in zip(t_nodes, out["y"], out["f"], strict=True)
        ]
    return Trajectory(
        t=np.asarray(t_s),
        phi=np.asarray(y_s),
        t_steps=t_nodes,
        observed=np.asarray(obs, dtype=float).reshape(len(t_nodes), -1),
        S_steps=out["S"],
        dS_steps=out["dS"],
        status=status,
        message=message,
        n_steps=out["n_steps"],
        n_rhs=out["n_rhs"],
        n_jac=out["n_steps"],
        n_lu=4 * out["n_steps"],
        wall_time=wall,
        d2S_steps=out["d2S"],
    )


class _NonFinite(ArithmeticError):
    pass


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


def integrate(
    model: SegregationModel,
    phi0: Array,
    solver: Solver | None = None,
    t_end: float | None = None,
    observer: Observer | None = None,
) -> Trajectory:
    """Integrate the model from ``phi0`` to ``t_end`` (t_D units) or, if ``None``, to steady state.

    Parameters
    ----------
    model
        The semi-discrete model.
    phi0
        Initial cell averages.
    solver
        Method and stopping rule; default :class:`Solver()`.
    t_end
        Final time in t_D, or ``None`` to stop at steady state.
    observer
        Called as ``observer(t, phi, dphi_dt)`` on t = 0 and every accepted step; its tuple of
        floats is stored in :attr:`Trajectory.observed`.
    """
    solver = solver or Solver()
    if t_end is not None and not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end={t_end!r} is outside the accepted range (0, inf)")
    phi0 = np.asarray(phi0, dtype=float)
    rate_scale = min(1.0, 1.0 / model.t_hat_per_t_diff) if model.t_hat_per_t_diff > 0 else 1.0
    if solver.method == "EXTRAP":
        return _integrate_compiled(model, phi0, solver, t_end, observer, rate_scale)
    t_bound = t_end if t_end is not None else solver.t_max_diff

    def fun(t: float, y: Array) -> Array:
        out = model.rhs(y)
        if not np.all(np.isfinite(out)):
            # scipy's explicit step control loops forever on a NaN error norm: stop here
            raise _NonFinite(f"non-finite right-hand side at t_D={t:.6g}")
        return out

    kwargs = {}
    if solver.method in _IMPLICIT:
        kwargs["jac"] = lambda _t, y: model.jacobian(y)
    start = time.perf_counter()
    if not np.all(np.isfinite(model.rhs(phi0))):
        raise ParameterError("the initial profile gives a non-finite right-hand side")
    ode = METHODS[solver.method](
        fun, 0.0, phi0, t_bound, rtol=solver.rtol, atol=solver.atol, **kwargs
    )
    if t_end is not None:
        sampler = _Sampler(t_end / (solver.n_out - 1), None)
    else:
        sampler = _Sampler(1e-6, solver.n_out)
    sampler.add_step(0.0, lambda _t: phi0.copy())

    t_steps = [0.0]
    dydt0 = model.rhs(phi0)
    obs = [observer(0.0, phi0, dydt0)] if observer else []
    k_mean = model.params.small_fraction
    seg = [_segregation_and_rate(phi0, dydt0, k_mean)]
    status, message, n_extra = "failed", "", 1
    n_steps = 0
    y_check, t_check, rate = phi0.copy(), 0.0, np.inf
    while True:
        try:
            err = ode.step()
        except _NonFinite as exc:
            message = f"{exc} after {n_steps} steps"
            break
        if err is not None or ode.status == "failed":
            message = f"{solver.method} failed at t_D={ode.t:.6g}: {err or 'step failed'}"
            break
        n_steps += 1
        y = ode.y
        if not np.all(np.isfinite(y)):
            message = f"non-finite phi_s at t_D={ode.t:.6g} after {n_steps} steps"
            break
        if sampler.wants(ode.t):
            sampler.add_step(ode.t, ode.dense_output())
        # explicit Runge-Kutta methods keep f(t, y) of the step end (FSAL); BDF does not
        dydt = getattr(ode, "f", None) if solver.method in _FSAL else None
        if dydt is None:
            dydt = model.rhs(y)
            n_extra += 1
        # The steady test uses a secant rate, not rhs(y): the Newton iterates of an implicit
        # method, and an explicit method running at its stability limit, leave a noise of a few
        # 1e-9 in the stiff modes that the Jacobian (||J|| ~ 4 nz^2) amplifies into a floor of
        # |rhs(y)| far above steady_tol. The secant over at least a tenth of the elapsed time
        # (one step for an implicit method near steady state) averages that noise away.
        if ode.t - t_check >= max(0.1 * ode.t, 0.0) or solver.method in _IMPLICIT:
            rate = np.max(np.abs(y - y_check)) / (ode.t - t_check) * rate_scale
            y_check, t_check = y.copy(), ode.t
        t_steps.append(ode.t)
        seg.append(_segregation_and_rate(y, dydt, k_mean))
        if observer:
            obs.append(observer(ode.t, y, dydt))
        if t_end is None and rate < solver.steady_tol:
            status, message = "steady", f"steady state (max rate < {solver.steady_tol:g})"
            break
        if ode.status == "finished":
            if t_end is None:
                message = (
                    f"no steady state by t_D={solver.t_max_diff:g} (max rate "
                    f"{rate:.3g} >= steady_tol="
                    f"{solver.steady_tol:g}); raise t_max_diff or loosen steady_tol"
                )
            else:
                status, message = "t_end", "reached t_end"
            break
        if n_steps >= solver.max_steps:
            message = (
                f"maximum number of steps ({solver.max_steps}) reached at t_D={ode.t:.6g}; "
                "increase max_steps or use an implicit method"
            )
            break
    wall = time.perf_counter() - start
    t_s = list(sampler.t)
    y_s = list(sampler.y)
    if status != "failed" and (not t_s or t_s[-1] < ode.t * (1 - 1e-12)):
        t_s.append(ode.t)
        y_s.append(ode.y.copy())
    return Trajectory(
        t=np.asarray(t_s),
        phi=np.asarray(y_s),
        t_steps=np.asarray(t_steps),
        observed=np.asarray(obs, dtype=float).reshape(len(t_steps), -1),
        S_steps=np.asarray(seg)[:, 0],
        dS_steps=np.asarray(seg)[:, 1],
        status=status,
        message=message,
        n_steps=n_steps,
        n_rhs=int(ode.nfev) + n_extra,
        n_jac=int(getattr(ode, "njev", 0)),
        n_lu=int(getattr(ode, "nlu", 0)),
        wall_time=wall,
    )
