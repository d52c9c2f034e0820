"""Solver settings (:class:`Solver`), raw output (:class:`Trajectory`) and status messages.

Time inside every solver is the diffusive time t_D = t D_ref / h^2.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..params import ParameterError, real_number, whole_number

__all__ = ["METHODS", "Method", "Observer", "Solver", "T_END_DIFF_MAX", "Trajectory", "t_end_diff"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Method:
    """What an integrator is: enough to dispatch it, to run its steady test and to test its order.

    Parameters
    ----------
    name
        The name of ``Solver(method=...)`` and ``--method``.
    engine
        Who steps it: ``"compiled"`` (:mod:`.extrap`), ``"scipy"`` or ``"cvode"`` (both through
        granmix's step loop, :mod:`.scipy_loop`).
    order
        Order of the formula (for the variable-order BDF methods, the highest order used).
    implicit
        Implicit (or linearly implicit): stable on the stiff diffusive modes.
    uses_jacobian
        Takes the model's analytic tridiagonal Jacobian.
    fixed_order
        False for the variable-order methods (BDF, CVODE: orders 1 to ``order``).
    fsal
        Keeps f(t, y) of the step end (first-same-as-last), so no extra rhs call is needed there.
    module, extra
        The optional package that provides it and the pip extra that installs that package
        (``pip install 'granmix[<extra>]'``); ``None`` for the always-installed methods.
    """

    name: str
    engine: str
    order: int
    implicit: bool
    uses_jacobian: bool
    fixed_order: bool = True
    fsal: bool = False
    module: str | None = None
    extra: str | None = None

    def missing(self) -> str | None:
        """None if the method can run here, else why not (the package and extra to install)."""
        if self.module is None:
            return None
        try:
            importlib.import_module(self.module)
        except ImportError:
            return (
                f"method={self.name!r} needs the optional package {self.module!r}: "
                f"pip install 'granmix[{self.extra}]'"
            )
        return None


#: The integrators. Implicit methods use the model's analytic tridiagonal Jacobian; RK45 is the
#: paper's method. EXTRAP is granmix's compiled engine (:mod:`granmix.solvers.extrap`); CVODE is
#: SUNDIALS' variable-order BDF (scikit-sundae, the ``cvode`` extra), a trusted cross-check.
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("EXTRAP", "compiled", 5, implicit=True, uses_jacobian=True),
        Method("BDF", "scipy", 5, implicit=True, uses_jacobian=True, fixed_order=False),
        Method("Radau", "scipy", 5, implicit=True, uses_jacobian=True),
        Method("RK45", "scipy", 5, implicit=False, uses_jacobian=False, fsal=True),
        Method(
            "CVODE",
            "cvode",
            5,
            implicit=True,
            uses_jacobian=True,
            fixed_order=False,
            module="sksundae",
            extra="cvode",
        ),
    )
}

Observer = Callable[[float, Array, Array], tuple[float, ...]]


@dataclass(frozen=True)
class Solver:
    """How to integrate.

    Parameters
    ----------
    method
        ``"EXTRAP"`` (default; granmix's compiled extrapolated linearly implicit Euler, order 5,
        analytic Jacobian, :mod:`.extrap`), ``"BDF"`` (scipy's variable-order implicit BDF
        with the analytic Jacobian), ``"Radau"`` (scipy, implicit, 5th order) or ``"RK45"``
        (explicit Dormand–Prince, the paper's method: stable steps only,
        about 10^5 steps to steady state at R_d = 2, nz = 250) or ``"CVODE"`` (SUNDIALS'
        variable-order BDF with the analytic banded Jacobian, through scikit-sundae: the
        optional extra ``pip install 'granmix[cvode]'``). What each one is: :data:`METHODS`.
    rtol, atol
        Local error tolerances of the adaptive step control.
    steady_tol
        Steady when max ``|d phi/d t_fast|`` < steady_tol (see the module docstring).
    max_steps
        Give up after this many accepted steps.
    t_max_diff
        When running to steady state, give up at this t_D (units of h^2/D_ref).
    n_out
        About this many output samples (states phi_s(t, z), taken from the dense output).
        With ``t_end``: exactly ``n_out``, at t_end k/(n_out - 1), the same times for every
        method. To steady state: t = 0, the end, a uniform grid in t with between n_out/2 and
        n_out points and, where it is finer, a grid uniform in
        log10(1 + t/t_ref) + 3 int sqrt|d2S/dt2| dt (t_ref = 1e-4 of the faster transport
        time) with at most n_out points, which crowds where S bends: the early transient and
        the minimum of S (:class:`~granmix.solvers.dense._Sampler`). Over the paper's 62 runs
        that is 1.0-1.7 n_out samples (median 1.3 n_out), and S interpolated linearly between
        them is within 3.4e-4 of its dense output everywhere (EXTRAP, BDF and CVODE alike).
    """

    method: str = "EXTRAP"
    rtol: float = 1e-6
    atol: float = 1e-9
    steady_tol: float = 1e-8
    max_steps: int = 5_000_000
    t_max_diff: float = 1e3
    n_out: int = 201

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ParameterError(
                f"method={self.method!r} is not known; choose one of: {', '.join(METHODS)}"
            )
        missing = METHODS[self.method].missing()
        if missing:
            raise ParameterError(missing)
        # canonical types (numpy scalars welcome), so equal settings spelled 10 or 10.0 give
        # equal case ids
        for name in ("rtol", "atol", "steady_tol", "t_max_diff"):
            given = getattr(self, name)
            v = real_number(name, given, finite=False)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{name}={given!r} is outside the accepted range (0, inf)")
            object.__setattr__(self, name, v)
        for name in ("max_steps", "n_out"):
            object.__setattr__(self, name, whole_number(name, getattr(self, name)))
        if not (1e-14 <= self.rtol < 1):
            raise ParameterError(f"rtol={self.rtol:g} is outside the accepted range [1e-14, 1)")
        if self.max_steps < 1:
            raise ParameterError(
                f"max_steps={self.max_steps} is outside the accepted range [1, inf)"
            )
        if self.n_out < 3:
            raise ParameterError(f"n_out={self.n_out} is outside the accepted range [3, inf)")


@dataclass
class Trajectory:
    """Raw integration output (times in t_D).

    Attributes
    ----------
    t, phi
        Sample times and the states there, shape (len(t), nz).
    t_steps, S_steps, dS_steps, d2S_steps
        Accepted step ends (t = 0 included) with S and its exact first (and, from the compiled
        engine, second) time derivative: a Hermite dense output of S.
    observed
        Observer values at ``t_steps``.
    status, message
        ``"steady"``, ``"t_end"`` or ``"failed"``, and why.
    n_steps, n_rhs, n_jac, n_lu, wall_time
        The solver's counts and its wall time [s].
    """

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

    @property
    def success(self) -> bool:
        return self.status != "failed"


#: the latest t_end accepted, in diffusion times h^2/D_ref: every layer is steady long before
#: (the paper's runs take a few), and far beyond it the step control cannot resolve t (1e300 s
#: ended in a step-size underflow or the step limit, with no word of t_end)
T_END_DIFF_MAX = 1e12


def t_end_diff(t_end: float, seconds_per_t_diff: float) -> float:
    """A final time ``t_end`` [s] in t_D, refused beyond :data:`T_END_DIFF_MAX` diffusion times.

    Parameters
    ----------
    t_end
        Final time [s], already checked finite and positive.
    seconds_per_t_diff
        Seconds per diffusion time h^2/D_ref of the model.

    Returns
    -------
    float
        t_end in t_D.
    """
    if not (math.isfinite(seconds_per_t_diff) and seconds_per_t_diff > 0.0):
        raise ParameterError(
            f"the diffusion time h^2/D = {seconds_per_t_diff:g} s is outside what can be "
            "computed (0, inf): check A and the grain sizes, u0 and the inputs of h"
        )
    t_diff = t_end / seconds_per_t_diff
    if not t_diff <= T_END_DIFF_MAX:
        raise ParameterError(
            f"t_end={t_end:g} s is outside the accepted range (0, "
            f"{T_END_DIFF_MAX * seconds_per_t_diff:.3g}] s ({T_END_DIFF_MAX:g} diffusion times "
            f"h^2/D of {seconds_per_t_diff:.3g} s each): the layer is steady long before; to run "
            "until steady, leave t_end out"
        )
    return t_diff


def _segregation_and_rate(y: Array, f: Array, k_mean: float) -> tuple[float, float]:
    """S = Var(phi)/(K(1-K)) and dS/dt = 2 mean((phi - mean) f)/(K(1-K)) (mean is conserved)."""
    sigma2 = k_mean * (1.0 - k_mean)
    dev = y - np.mean(y)
    return float(np.mean(dev * dev) / sigma2), float(2.0 * np.mean(dev * f) / sigma2)


_MESSAGES = {
    "steady": "steady state (max rate < {tol:g})",
    "t_end": "reached t_end",
    "max_steps": "maximum number of steps ({max_steps}) reached at t_D={t:.6g}; increase max_steps",
    "step_underflow": "step size underflow at t_D={t:.6g}: the problem is too stiff or "
    "ill-posed for the tolerances",
    "non_finite": "non-finite phi_s at t_D={t:.6g}",
    "no_steady": "no steady state by t_D={t:.6g}; raise t_max_diff or loosen steady_tol",
}
