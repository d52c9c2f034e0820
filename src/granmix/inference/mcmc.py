"""A Bayesian posterior with ``emcee`` (the optional extra ``mcmc``).

The likelihood is Gaussian with the fit's sigma (given, or the level the least-squares fit
estimated: it is then held fixed, not sampled). The prior is flat in the fitting coordinates
(:mod:`.space`: log-uniform for the positive parameters) on the box theta_hat +- MAX_SPAN around
the least-squares estimate, so a direction the data do not constrain fills that box rather than
looking determined. The walkers of one step are evaluated as one batch of the forward model
(``vectorize=True``: one ``simulate_batch`` or ``SteadyStates`` call per step).

Convergence. The first third of the steps is dropped (burn-in); the integrated autocorrelation
time tau of each fitting coordinate is estimated on the rest with emcee's estimator
(``get_autocorr_time(tol=0)``: Sokal's automatic window, c = 5). Following emcee's own
reliability rule, the chain counts as converged only when the steps kept are at least
:data:`TAU_TOL` (50) x tau for every coordinate, tau taken as at least one step (no chain mixes
faster than independent draws; on a chain of a few steps the estimate collapses towards 0,
because the sample autocorrelations of a finite series sum to zero). The estimate is *not
available* when it is not finite (a walker that never moved) or when it is below one step on a
chain shorter than 50 steps. A chain that meets the rule also meets emcee's advice on burn-in:
the third dropped is half as long as the steps kept, so at least 25 autocorrelation times, far
more than the few a chain needs to forget its start.

An unconverged chain is not an error, but it is never silent: :func:`sample_posterior` issues a
:class:`ConvergenceWarning`, :func:`granmix.fit` puts a note starting ``NOT CONVERGED`` first in
the result's notes, ``FitResult.converged`` is False (``mcmc_converged = 0`` in ``fit.nc``) and
the summary's identifiable column says ``unconverged`` instead of ``yes``: the quantiles of a
chain that has not forgotten its start (a small ball around the least-squares estimate) can be
far too narrow.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..params import ParameterError
from ..solvers import Solver
from .lsq import _PENALTY, MAX_SPAN, LeastSquares

__all__ = [
    "ConvergenceWarning",
    "Posterior",
    "TAU_TOL",
    "check_ensemble",
    "convergence",
    "sample_posterior",
    "SAMPLING_SOLVER",
]

#: tolerances of the transient runs while sampling (the run defaults)
SAMPLING_SOLVER = Solver()

#: emcee's reliability rule: a chain is trusted when it is at least this many autocorrelation
#: times long (the ``tol`` of ``emcee.autocorr.integrated_time``)
TAU_TOL = 50

Array = NDArray[np.float64]


class ConvergenceWarning(UserWarning):
    """The Markov chain is too short for its quantiles to mean anything (see the module)."""


@dataclass(frozen=True)
class Posterior:
    """Posterior samples in the fitting coordinates, after burn-in, and whether to trust them."""

    theta: Array  #: (samples, fitted)
    acceptance: float  #: mean acceptance fraction of the walkers
    #: integrated autocorrelation time of each coordinate [steps], on the steps kept (NaN where
    #: it cannot be estimated)
    tau: Array
    n_model_runs: int
    walkers: int
    steps: int
    burn: int
    #: True when the steps kept are >= TAU_TOL x tau for every coordinate (module docstring)
    converged: bool = False
    #: what the result says about convergence (the note of :func:`granmix.fit`)
    diagnosis: str = ""

    @property
    def kept(self) -> int:
        """Steps per walker after burn-in."""
        return self.steps - self.burn

    @property
    def autocorr_time(self) -> float:
        """The longest autocorrelation time [steps]; NaN where it is not available."""
        return _worst(self.tau, self.kept)


def _worst(tau: Array, kept: int) -> float:
    """max(tau), or NaN where it is not available: not finite, or below one step on a chain
    shorter than TAU_TOL steps (the finite-series artefact of the module docstring)."""
    tau = np.asarray(tau, dtype=float)
    worst = float(np.max(tau)) if tau.size else math.nan
    if not np.isfinite(worst) or (worst < 1.0 and kept < TAU_TOL):
        return math.nan
    return worst


def _count(value: object, name: str, option: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{name} ({option}) must be a whole number, got {value!r}")
    return int(value)


def check_ensemble(walkers: int, steps: int, fitted: int) -> None:
    """Refuse an ensemble emcee cannot run: walkers even and >= 2 x fitted, steps >= 3.

    Raises
    ------
    ParameterError
        Naming ``walkers`` or ``steps`` and the accepted values.
    """
    walkers = _count(walkers, "walkers", "--walkers")
    steps = _count(steps, "steps", "--steps")
    if walkers < 2 * fitted or walkers % 2:
        raise ParameterError(
            f"walkers={walkers} must be even and >= 2 x {fitted} (the number of fitted names) "
            f"= {2 * fitted}: emcee's stretch move needs that many walkers (--walkers)"
        )
    if steps < 3:
        raise ParameterError(f"steps={steps} is outside the accepted range [3, inf) (--steps)")


def convergence(tau: Array, kept: int) -> tuple[bool, str]:
    """(converged, diagnosis) of a chain of ``kept`` steps whose autocorrelation times are
    ``tau`` (one per coordinate), by emcee's rule ``kept >= TAU_TOL x tau`` (module docstring).

    Parameters
    ----------
    tau
        Integrated autocorrelation time of each fitting coordinate [steps].
    kept
        Steps per walker after burn-in.

    Returns
    -------
    tuple of (bool, str)
        Whether the chain is long enough, and a sentence saying so (with ``NOT CONVERGED`` at
        the start when it is not, and the steps needed where tau could be estimated).
    """
    worst = _worst(tau, kept)
    if not np.isfinite(worst):
        return False, (
            f"NOT CONVERGED: the autocorrelation time cannot be estimated from {kept} steps "
            "after burn-in (too short, or a walker never moved); the estimates, standard errors "
            "and intervals of this chain are not reliable: run many more --steps (at least "
            f"{math.ceil(1.5 * TAU_TOL)}, {TAU_TOL} steps of one autocorrelation time each after "
            "the third burned in)"
        )
    need = TAU_TOL * max(worst, 1.0)
    if kept >= need:
        return True, (
            f"converged: {kept} steps after burn-in >= {TAU_TOL} x the autocorrelation time "
            f"{worst:.3g} steps"
        )
    total = math.ceil(1.5 * need)  # the first third is burn-in
    return False, (
        f"NOT CONVERGED: {kept} steps after burn-in are fewer than {TAU_TOL} autocorrelation "
        f"times ({TAU_TOL} x {worst:.3g} steps, a rough estimate on a chain this short; emcee's "
        f"reliability rule); the estimates, standard errors and intervals of this chain are not "
        f"reliable: run at least --steps {total}"
    )


def sample_posterior(
    ls: LeastSquares, walkers: int = 32, steps: int = 300, seed: int = 0
) -> Posterior:
    """Run emcee from a small ball around the least-squares estimate; drop the first third.

    Parameters
    ----------
    ls
        A finished :class:`~granmix.inference.lsq.LeastSquares` fit (its estimate, covariance
        and sigma).
    walkers, steps
        Ensemble size (>= 2 x fitted, even) and steps; walkers x steps model evaluations.
    seed
        Seed of the walkers' moves and start.

    Returns
    -------
    Posterior
        The samples kept, the autocorrelation times and the convergence verdict.

    Warns
    -----
    ConvergenceWarning
        When the chain kept is shorter than :data:`TAU_TOL` autocorrelation times, or tau
        cannot be estimated (:func:`convergence`).
    """
    try:
        import emcee
    except ImportError:
        raise ParameterError(
            "--method mcmc needs the optional package 'emcee': pip install 'granmix[mcmc]'"
        ) from None
    k = ls.theta.size
    check_ensemble(walkers, steps, k)
    centre = ls.theta
    scale2 = ls.scale2

    def log_prob(theta: Array) -> Array:
        out = np.full(theta.shape[0], -np.inf)
        inside = np.all(np.abs(theta - centre) <= MAX_SPAN, axis=1)
        if np.any(inside):
            r = ls.residuals(theta[inside])
            lp = -0.5 * np.sum(r**2, axis=1) / scale2
            lp[r[:, 0] == _PENALTY] = -np.inf
            out[inside] = lp
        return out

    rng = np.random.default_rng(seed)
    se = np.sqrt(np.clip(np.diag(ls.cov), 0.0, None))
    width = np.where((se > 0) & np.isfinite(se), np.minimum(se, 1.0), 0.1) * 0.1
    start = centre + width * rng.standard_normal((walkers, k))
    sampler = emcee.EnsembleSampler(walkers, k, log_prob, vectorize=True)
    sampler.random_state = np.random.RandomState(seed).get_state()
    runs_before = ls.forward.n_runs + ls.forward.n_steady
    # no finite differences here: the run default tolerance (1e-6, far below any measurement
    # noise) is enough, and about 2.5 x cheaper than the fit's
    fit_solver, ls.forward.solver = ls.forward.solver, SAMPLING_SOLVER
    try:
        sampler.run_mcmc(start, steps, progress=False)
    finally:
        ls.forward.solver = fit_solver
    burn = steps // 3  # steps >= 3 (check_ensemble): at least two steps are kept
    # tol=0: the estimate itself, never an error or a log line; the rule is applied below
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.asarray(sampler.get_autocorr_time(discard=burn, tol=0), dtype=float)
    converged, diagnosis = convergence(tau, steps - burn)
    if not converged:
        warnings.warn(f"mcmc: {diagnosis}", ConvergenceWarning, stacklevel=2)
    return Posterior(
        theta=sampler.get_chain(discard=burn, flat=True),
        acceptance=float(np.mean(sampler.acceptance_fraction)),
        tau=tau,
        n_model_runs=ls.forward.n_runs + ls.forward.n_steady - runs_before,
        walkers=walkers,
        steps=steps,
        burn=burn,
        converged=converged,
        diagnosis=diagnosis,
    )
