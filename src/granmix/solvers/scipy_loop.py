"""granmix's step loop around an adaptive integrator: steady-state stop, samples, honest status.

A :class:`Solver` is a small immutable description of *how* to integrate (method, tolerances,
stopping rule); :func:`integrate_stepped` runs it on a :class:`~granmix.model.SegregationModel`
with any integrator that can take one step at a time (a :class:`Stepper`: scipy's BDF, Radau
and RK45 here, SUNDIALS' CVODE in :mod:`.cvode`). Stepping the integrator itself, the loop can

- stop when the state is steady, i.e. when ``max |d phi / d t_fast| < steady_tol``, measured as the
  secant rate max |phi(t) - phi(t')| / (t - t') over the last step (implicit methods) or over at
  least the last tenth of the elapsed time (explicit methods, whose stiff modes are noisy), where
  t_fast is
  the faster of the two transport time scales, h/f_ref (segregation, the t_hat unit) and h^2/D_ref
  (diffusion, the t_D unit). For Pe >= 1 this is the rate per unit t_hat, for Pe < 1 (and for
  R_d = 1, where nothing segregates) the rate per unit t_D;
- keep a bounded sample of the state from the per-step dense output, whatever the number of
  steps (the paper's RK45 takes ~10^5 steps: storing them all would cost GBs), dense in the
  early transient (:class:`~granmix.solvers.dense._Sampler`);
- record S and its exact rate dS/dt on every accepted step (the diagnostics interpolate them as a
  cubic Hermite dense output of S), and call an optional observer there;
- report failure (non-finite state, step-size underflow, too many steps, no steady state by
  ``t_max``) as a status with a message, never as a good-looking result.

Time inside the solver is the diffusive time t_D = t D_ref / h^2.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple, Protocol

import numpy as np
import scipy.integrate as si

from ..model import SegregationModel
from ..params import ParameterError
from .base import (
    METHODS,
    Array,
    Method,
    Observer,
    Solver,
    Trajectory,
    _segregation_and_rate,
)
from .dense import T_REF_FAST, _Sampler

__all__ = ["Problem", "ScipyStepper", "Stepper", "integrate_stepped"]

_SCIPY = {"BDF": si.BDF, "Radau": si.Radau, "RK45": si.RK45}


class _NonFinite(ArithmeticError):
    pass


class Problem(NamedTuple):
    """What a stepper integrates: phi' = fun(t, phi) from phi0 at t_D = 0 to t_bound (``fun`` is
    the model's rhs, raising on a non-finite value; the model also gives the Jacobian)."""

    fun: Callable[[float, Array], Array]
    model: SegregationModel
    phi0: Array
    t_bound: float


class Stepper(Protocol):
    """One adaptive integrator, advanced one accepted step at a time by :func:`integrate_stepped`.

    ``t``, ``y``: the last step end; ``finished``: it has reached its end time; ``nfev``,
    ``njev``, ``nlu``: its counts of rhs calls, Jacobians and LU factorisations so far.
    """

    t: float
    y: Array
    finished: bool
    nfev: int
    njev: int
    nlu: int

    def step(self) -> str | None:
        """Take one step; an error message if it failed."""

    def dense(self, times: Array) -> Array:
        """States at ``times`` within the last step, shape (len(times), nz)."""

    def rate(self) -> Array | None:
        """f(t, y) at the step end if the method keeps it (FSAL), else None."""


#: Builds a stepper (a :class:`Stepper` class is one).
StepperFactory = Callable[[Problem, Solver], Stepper]


class ScipyStepper:
    """scipy's BDF, Radau or RK45 as a :class:`Stepper` (the implicit ones with the Jacobian)."""

    def __init__(self, problem: Problem, solver: Solver) -> None:
        self.method = METHODS[solver.method]
        kwargs = {}
        if self.method.uses_jacobian:
            kwargs["jac"] = lambda _t, y: problem.model.jacobian(y)
        self.ode = _SCIPY[solver.method](
            problem.fun,
            0.0,
            problem.phi0,
            problem.t_bound,
            rtol=solver.rtol,
            atol=solver.atol,
            **kwargs,
        )

    t = property(lambda self: float(self.ode.t))
    y = property(lambda self: self.ode.y)
    finished = property(lambda self: self.ode.status == "finished")
    nfev = property(lambda self: int(self.ode.nfev))
    njev = property(lambda self: int(getattr(self.ode, "njev", 0)))
    nlu = property(lambda self: int(getattr(self.ode, "nlu", 0)))

    def step(self) -> str | None:
        err = self.ode.step()
        if err is not None or self.ode.status == "failed":
            return f"{self.method.name} failed at t_D={self.ode.t:.6g}: {err or 'step failed'}"
        return None

    def dense(self, times: Array) -> Array:
        return np.atleast_2d(self.ode.dense_output()(times).T)

    def rate(self) -> Array | None:
        # explicit Runge-Kutta methods keep f(t, y) of the step end (FSAL); BDF does not
        return getattr(self.ode, "f", None) if self.method.fsal else None


def integrate_stepped(
    model: SegregationModel,
    phi0: Array,
    solver: Solver,
    t_end: float | None,
    observer: Observer | None,
    rate_scale: float,
    make_stepper: StepperFactory,
) -> Trajectory:
    """Integrate with the stepper ``make_stepper`` builds (:class:`ScipyStepper`, or
    :class:`~granmix.solvers.cvode.CvodeStepper`), with the steady-state stop and samples.

    Parameters as :func:`~granmix.solvers.driver.integrate`; ``rate_scale`` converts a rate per
    t_D into one per unit of the faster transport time.
    """
    method: Method = METHODS[solver.method]
    t_bound = t_end if t_end is not None else solver.t_max_diff

    def fun(t: float, y: Array) -> Array:
        out = model.rhs(y)
        if not np.all(np.isfinite(out)):
            # scipy's explicit step control loops forever on a NaN error norm: stop here
            raise _NonFinite(f"non-finite right-hand side at t_D={t:.6g}")
        return out

    start = time.perf_counter()
    if not np.all(np.isfinite(model.rhs(phi0))):
        raise ParameterError("the initial profile gives a non-finite right-hand side")
    ode = make_stepper(Problem(fun, model, phi0, t_bound), solver)
    sampler = _Sampler(solver.n_out, t_end, T_REF_FAST * rate_scale)

    t_steps = [0.0]
    dydt0 = model.rhs(phi0)
    obs = [observer(0.0, phi0, dydt0)] if observer else []
    k_mean = model.params.small_fraction
    seg = [_segregation_and_rate(phi0, dydt0, k_mean)]
    sampler.start(phi0, *seg[0])
    status, message, n_extra = "failed", "", 1
    n_steps = 0
    y_check, t_check, rate = phi0.copy(), 0.0, np.inf
    while True:
        try:
            err = ode.step()
        except _NonFinite as exc:
            message = f"{exc} after {n_steps} steps"
            break
        if err is not None:
            message = err
            break
        n_steps += 1
        y = ode.y
        if not np.all(np.isfinite(y)):
            message = f"non-finite phi_s at t_D={ode.t:.6g} after {n_steps} steps"
            break
        dydt = ode.rate()
        if dydt is None:
            dydt = model.rhs(y)
            n_extra += 1
        seg.append(_segregation_and_rate(y, dydt, k_mean))
        sampler.add_steps(
            np.array([ode.t]), np.array([seg[-1][0]]), np.array([seg[-1][1]]), ode.dense
        )
        # The steady test uses a secant rate, not rhs(y): the Newton iterates of an implicit
        # method, and an explicit method running at its stability limit, leave a noise of a few
        # 1e-9 in the stiff modes that the Jacobian (||J|| ~ 4 nz^2) amplifies into a floor of
        # |rhs(y)| far above steady_tol. The secant over at least a tenth of the elapsed time
        # (one step for an implicit method near steady state) averages that noise away.
        if ode.t - t_check >= max(0.1 * ode.t, 0.0) or method.implicit:
            rate = np.max(np.abs(y - y_check)) / (ode.t - t_check) * rate_scale
            y_check, t_check = y.copy(), ode.t
        t_steps.append(ode.t)
        if observer:
            obs.append(observer(ode.t, y, dydt))
        if t_end is None and rate < solver.steady_tol:
            status, message = "steady", f"steady state (max rate < {solver.steady_tol:g})"
            break
        if ode.finished:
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
                + (
                    "increase max_steps"
                    if method.implicit
                    else "increase max_steps or use an implicit method"
                )
            )
            break
    wall = time.perf_counter() - start
    t_s, y_s = sampler.samples(None if status == "failed" else (ode.t, ode.y.copy()))
    seg_arr = np.asarray(seg).reshape(len(t_steps), 2)
    return Trajectory(
        t=t_s,
        phi=y_s,
        t_steps=np.asarray(t_steps),
        observed=np.asarray(obs, dtype=float).reshape(len(t_steps), -1),
        S_steps=seg_arr[:, 0],
        dS_steps=seg_arr[:, 1],
        status=status,
        message=message,
        n_steps=n_steps,
        n_rhs=ode.nfev + n_extra,
        n_jac=ode.njev,
        n_lu=ode.nlu,
        wall_time=wall,
    )
