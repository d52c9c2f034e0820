"""SUNDIALS' CVODE (variable-order BDF, orders 1-5) through scikit-sundae: a trusted cross-check.

Method ``"CVODE"``, the optional extra ``pip install 'granmix[cvode]'``. CVODE gets the model's
analytic tridiagonal Jacobian (:meth:`~granmix.model.SegregationModel.jacobian_bands`) through
its banded direct solver (bandwidths 1 and 1). :class:`CvodeStepper` advances it one internal
step at a time (``onestep`` mode, stopping exactly at the end time) for granmix's own loop
(:func:`~granmix.solvers.scipy_loop.integrate_stepped`): the same steady-state stop, samples,
records of S and dS/dt, status and messages as scipy's integrators. The samples between step
ends are CVODE's own interpolating polynomial (of the order of the step).
"""

from __future__ import annotations

import numpy as np

from .base import Array, Solver
from .scipy_loop import Problem

__all__ = ["CvodeStepper"]

_TSTOP_RETURN = 1  # CVODE's flag: the stop time was reached


class CvodeStepper:
    """CVODE (BDF, banded analytic Jacobian) as a :class:`~granmix.solvers.scipy_loop.Stepper`."""

    def __init__(self, problem: Problem, solver: Solver) -> None:
        from sksundae.cvode import CVODE

        phi0 = np.asarray(problem.phi0, dtype=float)
        idx = np.arange(phi0.size)

        def rhsfn(t: float, y: Array, yp: Array) -> None:
            yp[:] = problem.fun(t, y)

        def jacfn(_t: float, y: Array, _yp: Array, jj: Array) -> None:
            lower, main, upper = problem.model.jacobian_bands(y)
            jj[idx, idx] = main
            jj[idx[1:], idx[:-1]] = lower
            jj[idx[:-1], idx[1:]] = upper

        self.t_bound = float(problem.t_bound)
        self.cv = CVODE(
            rhsfn,
            method="BDF",
            rtol=solver.rtol,
            atol=solver.atol,
            linsolver="band",
            lband=1,
            uband=1,
            jacfn=jacfn,
        )
        self.cv.init_step(0.0, phi0)
        self.t, self.y = 0.0, phi0.copy()
        self.finished = False
        self.nfev = self.njev = self.nlu = 0  # scikit-sundae does not report LU factorisations

    def step(self) -> str | None:
        res = self.cv.step(self.t_bound, method="onestep", tstop=self.t_bound)
        if res.success and float(res.t) <= self.t:
            # after output interpolated inside the last step, CVODE's next one-step call only
            # returns the step end it is at; the call after takes the step
            res = self.cv.step(self.t_bound, method="onestep", tstop=self.t_bound)
        self.nfev, self.njev = int(res.nfev), int(res.njev)
        if not res.success:
            return f"CVODE failed at t_D={self.t:.6g}: {res.message}"
        self.t, self.y = float(res.t), np.array(res.y, dtype=float)
        self.finished = res.status == _TSTOP_RETURN or self.t >= self.t_bound * (1 - 1e-14)
        return None

    def dense(self, times: Array) -> Array:
        # inside the last step CVODE interpolates (its Nordsieck polynomial); no step is taken
        return np.array([self.cv.step(float(t)).y for t in np.minimum(times, self.t)])

    def rate(self) -> Array | None:
        return None
