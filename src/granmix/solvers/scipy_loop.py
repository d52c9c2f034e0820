"""scipy's adaptive integrators stepped by granmix's own loop: steady-state stop, honest status.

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

import numpy as np

from ..model import SegregationModel
from ..params import ParameterError
from .base import (
    _FSAL,
    _IMPLICIT,
    METHODS,
    Array,
    Observer,
    Solver,
    Trajectory,
    _segregation_and_rate,
)
from .dense import _Sampler


class _NonFinite(ArithmeticError):
    pass


def integrate_scipy(
    model: SegregationModel,
    phi0: Array,
    solver: Solver,
    t_end: float | None,
    observer: Observer | None,
    rate_scale: float,
) -> Trajectory:
    """Step one of scipy's integrators (``solver.method``) with the steady-state stop."""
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
