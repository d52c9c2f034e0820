"""``granmix.fit``: parameters from measured profiles, least squares or a posterior.

The steps: read and check the data (:mod:`.data`), build the forward model at the data points
(:mod:`.forward`), fit by least squares in the fitting coordinates (:mod:`.lsq`), decide what the
data determine (null space of the sensitivity matrix, flat profiles), give 95 % intervals from
the profile likelihood, and with ``method="mcmc"`` replace the estimates and intervals by the
posterior median and 2.5-97.5 % quantiles (:mod:`.mcmc`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..params import ParameterError, Parameters
from ..solvers import Solver
from .data import Experiment, FitData, read_data
from .forward import ForwardModel
from .lsq import MAX_SPAN, LeastSquares, Quantity
from .quality import chi2_p_value, runs_test_p_value
from .result import FitResult
from .space import Space

__all__ = ["fit", "METHODS"]

#: the inference methods of ``method=`` / ``--method``
METHODS = ("lsq", "mcmc")


def _experiments(experiments: Mapping[str, Any] | None) -> dict[str, Experiment]:
    out: dict[str, Experiment] = {}
    if experiments is not None and not isinstance(experiments, Mapping):
        raise ParameterError(
            f"experiments must be a mapping of experiment names to conditions, got {experiments!r}"
        )
    for name, value in (experiments or {}).items():
        if isinstance(value, Experiment):
            out[str(name)] = value
        elif isinstance(value, Mapping):
            values = dict(value)
            ic = values.pop("ic", None)
            out[str(name)] = Experiment(values, ic, where=f"experiments[{str(name)!r}]")
        else:
            raise ParameterError(f"experiments[{name!r}] must be a mapping of canonical names")
    return out


def fit(
    data: FitData | str | os.PathLike,
    names: Sequence[str] | str,
    params: Parameters | None = None,
    experiments: Mapping[str, Any] | None = None,
    ic: str = "stable",
    nz: int | None = None,
    method: str = "lsq",
    solver: Solver | None = None,
    walkers: int = 32,
    steps: int = 300,
    seed: int = 0,
) -> FitResult:
    """Fit canonical parameters to measured phi_s profiles.

    Parameters
    ----------
    data
        A :class:`~granmix.inference.data.FitData`, or the path of a CSV file (columns ``t`` [s,
        ``inf`` = steady], ``z`` [m], ``phi_s``, optional ``sigma``, ``experiment``, ``dz``).
    names
        The parameters to fit: any numeric canonical names (``"A,B,E"`` or a sequence).
    params
        The fixed parameters, and the starting values of the fitted ones (default Table 1).
    experiments
        Per experiment name: canonical values (and ``ic``) that differ from ``params``.
    ic
        Initial state of the transient experiments (``stable``, ``unstable``, ``mixed``).
    nz
        Cells of the transient runs (default: what the start needs, at least 250).
    method
        ``"lsq"`` (least squares, profile-likelihood intervals) or ``"mcmc"`` (emcee posterior,
        started from the least-squares fit; the ``mcmc`` extra).
    solver
        Tolerances of the transient runs (default :data:`~granmix.inference.forward.FIT_SOLVER`).
    walkers, steps, seed
        The ensemble of ``method="mcmc"``: walkers even and >= 2 x the fitted names, steps >= 3
        (the first third is burn-in). A chain shorter than 50 autocorrelation times after
        burn-in (emcee's rule) is flagged: a
        :class:`~granmix.inference.mcmc.ConvergenceWarning`, ``converged=False`` and a note
        starting ``NOT CONVERGED`` in the result.

    Returns
    -------
    FitResult
        Estimates, standard errors, 95 % intervals, identifiability, correlations, the data and
        the model there; ``.to_dataset()`` is the ``fit.nc`` contract, ``.summary()`` one screen.

    Raises
    ------
    ParameterError
        One line for each kind of bad input: names (``--fit``), data, experiments, ensemble.

    Warns
    -----
    granmix.inference.mcmc.ConvergenceWarning
        With ``method="mcmc"``, when the chain is too short to trust (the result says so too).
    """
    start_time = time.perf_counter()
    if not isinstance(method, str) or method not in METHODS:
        raise ParameterError(f"method={method!r} is not known; choose one of: {', '.join(METHODS)}")
    space = Space.of(names)
    if method == "mcmc":
        from .mcmc import check_ensemble

        check_ensemble(walkers, steps, len(space))
    params = Parameters() if params is None else params
    if not isinstance(params, Parameters):
        raise ParameterError(f"params must be a granmix.Parameters, got {params!r}")
    if not isinstance(data, FitData):
        if not isinstance(data, (str, os.PathLike)):
            raise ParameterError(
                f"data must be a CSV file's path or a FitData (FitData.from_arrays(t, z, phi_s)), "
                f"got a {type(data).__name__}"
            )
        data = read_data(data)
    if solver is not None and not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a granmix.Solver, got {solver!r}")
    forward = ForwardModel(data, params, space, _experiments(experiments), ic, nz, solver)
    if len(data) <= len(space):
        raise ParameterError(
            f"{len(data)} data values cannot determine {len(space)} parameters with an error "
            "estimate; give more values or fit fewer parameters"
        )
    ls = LeastSquares(forward, data.phi_s, data.sigma).run(forward.start)
    if not np.all(np.isfinite(forward.predict(space.to_x(ls.theta)))):
        raise ParameterError(
            f"the fit left the range where the model can be computed ({ls.message}); start "
            "closer (--start NAME=VALUE) or fit fewer parameters"
        )
    quantities = ls.quantities()
    notes = _identifiability_notes(ls, quantities, data)
    rows = [_lsq_row(ls, q, space, notes) for q in quantities]
    posterior = None
    if method == "mcmc":
        from .mcmc import sample_posterior

        posterior = sample_posterior(ls, walkers=walkers, steps=steps, seed=seed)
        rows = [
            _posterior_row(posterior.theta, q, space, row[4])
            for q, row in zip(quantities, rows, strict=True)
        ]
        notes.append(
            f"posterior: {walkers} walkers x {steps} steps, first {posterior.burn} dropped, "
            f"acceptance {posterior.acceptance:.2f}, autocorrelation time "
            + (
                f"{posterior.autocorr_time:.3g} steps"
                if np.isfinite(posterior.autocorr_time)
                else "not available"
            )
            + f"; flat prior in the fitting coordinates on +-{MAX_SPAN:g} around the "
            "least-squares estimate"
        )
    estimate, se, lo, hi, ident = (np.array(col) for col in zip(*rows, strict=True))
    model = forward.predict(space.to_x(ls.theta))[0]
    sigma = data.sigma if data.sigma is not None else np.full(len(data), np.sqrt(ls.scale2))
    if data.sigma is None:
        notes.insert(
            0,
            f"no sigma column: one common noise level estimated from the residuals, "
            f"s = {np.sqrt(ls.scale2):.4g} (so chi2/dof = 1 by construction; the runs test on "
            "the residual signs judges the fit)",
        )
    if posterior is not None and not posterior.converged:
        notes.insert(0, posterior.diagnosis)  # first: it qualifies every number above
    groups = [rows_[np.argsort(data.z[rows_])] for rows_ in _profiles(data)]
    return FitResult(
        names=[q.name for q in quantities],
        fitted=space.names,
        estimate=estimate.astype(float),
        std_error=se.astype(float),
        ci_low=lo.astype(float),
        ci_high=hi.astype(float),
        identifiable=ident.astype(bool),
        correlation=_correlation(ls, quantities, ident.astype(bool), posterior),
        data=data,
        model=model,
        sigma=sigma,
        chi2=ls.chi2 / ls.scale2 if data.sigma is None else ls.chi2,
        dof=ls.dof,
        p_value=chi2_p_value(ls.chi2, ls.dof) if data.sigma is not None else float("nan"),
        runs_p=runs_test_p_value(data.phi_s - model, groups),
        method=method,
        params=ls.parameters(),
        sigma_estimated=ls.sigma_estimated,
        notes=notes,
        samples=None if posterior is None else space.to_x(posterior.theta),
        converged=None if posterior is None else posterior.converged,
        autocorr_time=None if posterior is None else posterior.autocorr_time,
        n_model_runs=forward.n_runs + forward.n_steady,
        wall_time=time.perf_counter() - start_time,
    )


def _profiles(data: FitData) -> list[np.ndarray]:
    """Row indices of each measured profile (one experiment at one time)."""
    keys = list(zip(data.experiment.tolist(), data.t.tolist(), strict=True))
    out: dict[tuple[str, float], list[int]] = {}
    for i, key in enumerate(keys):
        out.setdefault(key, []).append(i)
    return [np.array(v, dtype=np.intp) for v in out.values()]


def _value(q: Quantity, space: Space, theta: float) -> float:
    if q.combination:
        with np.errstate(over="ignore"):
            return float(np.exp(theta))
    return space.x_of(q.name, theta)


def _lsq_row(
    ls: LeastSquares, q: Quantity, space: Space, notes: list[str]
) -> tuple[float, float, float, float, bool]:
    """(estimate, std_error, ci_low, ci_high, identifiable) of q in its own units."""
    v0 = float(q.c @ ls.theta)
    est = _value(q, space, v0)
    if not ls.identifiable(q.c):
        return est, np.nan, np.nan, np.nan, False
    var = float(q.c @ ls.cov @ q.c)
    slope = est if q.combination else float(space.derivative(ls.theta)[q.pivot])
    se = abs(slope) * np.sqrt(max(var, 0.0))
    lo, hi = ls.interval(q)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        side = " and ".join(s for s, v in (("below", lo), ("above", hi)) if not np.isfinite(v))
        notes.append(
            f"{q.name}: the profile likelihood stays below the 95 % threshold {side} the "
            f"estimate (to a factor e^{MAX_SPAN:g} in the fitting coordinate): not determined by "
            "these data"
        )
        return est, se, _value(q, space, lo), _value(q, space, hi), False
    return est, se, _value(q, space, lo), _value(q, space, hi), True


def _posterior_row(
    theta: np.ndarray, q: Quantity, space: Space, identifiable: bool
) -> tuple[float, float, float, float, bool]:
    """Posterior median, standard deviation and 2.5-97.5 % quantiles of q in its own units."""
    v = theta @ q.c
    x = np.exp(v) if q.combination else np.array([space.x_of(q.name, t) for t in v])
    lo, med, hi = np.quantile(x, [0.025, 0.5, 0.975])
    return float(med), float(np.std(x)), float(lo), float(hi), identifiable


def _correlation(
    ls: LeastSquares, quantities: list[Quantity], ident: np.ndarray, posterior=None
) -> np.ndarray:
    """Correlation of the reported quantities in the fitting coordinates (NaN for the ones the
    data do not determine)."""
    c = np.array([q.c for q in quantities])
    cov = (
        c @ ls.cov @ c.T if posterior is None else np.atleast_2d(np.cov((posterior.theta @ c.T).T))
    )
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~ident, :] = np.nan
    corr[:, ~ident] = np.nan
    return corr


def _identifiability_notes(
    ls: LeastSquares, quantities: list[Quantity], data: FitData
) -> list[str]:
    """Plain words on what the data cannot determine and why."""
    notes: list[str] = []
    names = ls.forward.space.names
    if ls.null.shape[1]:
        for col in ls.null.T:
            part = [names[j] for j in np.flatnonzero(np.abs(col) > 0.1)]
            combos = [q.name for q in quantities if q.combination]
            if len(part) == 1:
                notes.append(
                    f"not identifiable: the data do not change with {part[0]} near its estimate "
                    "(it went to where it no longer matters, e.g. the edge of its range)"
                )
                continue
            notes.append(
                f"not identifiable: {', '.join(part)} can change together along a direction the "
                "data do not see (rank of the sensitivity matrix "
                f"{ls.rank} < {len(names)} fitted)"
                + (f"; determined instead: {', '.join(combos)}" if combos else "")
            )
    if np.all(data.steady):
        notes.append(
            "all data are steady profiles: they carry no time scale (a steady profile depends "
            "on the Peclet number Pe(phi) = h f_sl/D_sl only, eq. (Peclet))"
        )
    return notes
