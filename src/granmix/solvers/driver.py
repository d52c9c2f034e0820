"""Integrate a model: :func:`integrate` hands the work to the compiled engine or the scipy loop."""

from __future__ import annotations

import numpy as np

from ..model import SegregationModel
from ..params import ParameterError
from .base import METHODS, Array, Observer, Solver, Trajectory
from .compiled import integrate_compiled
from .scipy_loop import ScipyStepper, StepperFactory, integrate_stepped

__all__ = ["integrate"]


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
    engine = METHODS[solver.method].engine
    if engine == "compiled":
        return integrate_compiled(model, phi0, solver, t_end, observer, rate_scale)
    stepper: StepperFactory
    if engine == "cvode":
        from .cvode import CvodeStepper  # imports scikit-sundae

        stepper = CvodeStepper
    else:
        stepper = ScipyStepper
    return integrate_stepped(model, phi0, solver, t_end, observer, rate_scale, stepper)
