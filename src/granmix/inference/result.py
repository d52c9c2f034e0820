"""The result of a fit: estimates, intervals, identifiability, the data and the model there.

:meth:`FitResult.to_dataset` is the file contract of ``fit.nc``: coordinate ``parameter`` (the
fitted names, then any identifiable combination such as ``B_over_A``); variables ``estimate``,
``std_error``, ``ci_low``, ``ci_high`` (95 %), ``identifiable`` (1/0), ``correlation``
(parameter x parameter_j); on the ``point`` axis the data (``t_data``, ``z_data``,
``phi_s_data``, ``sigma_data``, ``dz_data``, ``experiment``), the best-fit model ``phi_s_model``
and the ``residual``; attributes ``chi2``, ``dof``, ``chi2_per_dof``, ``p_value``, ``method``,
``granmix_version``, the fixed parameters and the notes; with ``method="mcmc"`` also
``mcmc_converged`` (1/0) and ``autocorr_time`` [steps, NaN: not available].

With ``method="mcmc"`` the estimates and intervals are quantiles of a Markov chain, and mean
something only when the chain is long enough (:mod:`granmix.inference.mcmc`: at least 50
autocorrelation times after burn-in). When it is not, ``converged`` is False, the first note
starts ``NOT CONVERGED`` and the summary's identifiable column reads ``unconverged`` instead of
``yes``. ``identifiable`` itself keeps saying what the least-squares analysis (rank of the
sensitivity matrix, profile likelihood) found the data determine; in ``fit.nc`` read it together
with ``mcmc_converged``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from .._version import __version__
from ..params import Parameters
from ..variables import variable
from .data import FitData
from .quality import POOR_FIT_P

__all__ = ["FitResult"]

Array = NDArray[np.float64]


@dataclass
class FitResult:
    """What :func:`granmix.fit` found (see the module docstring for the file contract).

    Attributes
    ----------
    names : list of str
        The rows: the fitted names, then the identifiable combinations (e.g. ``B_over_A``).
    fitted : tuple of str
        The fitted canonical parameter names.
    estimate, std_error, ci_low, ci_high : ndarray
        Per row: the least-squares (or posterior-median) estimate, its Gauss-Newton standard
        error and the 95 % interval (profile likelihood; infinite ends where the profile stays
        flat).
    identifiable : ndarray of bool
        Per row: whether the data fix it (rank of the sensitivity matrix, profile likelihood).
    correlation : ndarray
        The correlation matrix of the fitted names.
    data : FitData
        The data fitted.
    model, sigma : ndarray
        The best-fit phi_s at the data rows and the sigma used per row.
    chi2, dof, p_value, runs_p : float, int, float, float
        The misfit, its degrees of freedom, P(chi^2 >= chi2) (NaN when sigma was estimated) and
        the runs test's p-value on the residual signs.
    method : str
        ``"lsq"`` or ``"mcmc"``.
    params : dict of str to Parameters
        The best-fit parameters of each experiment.
    samples : ndarray or None
        Posterior samples (samples, fitted) with ``method="mcmc"``.
    converged : bool or None
        With ``method="mcmc"``: whether the chain after burn-in is at least 50 autocorrelation
        times long (emcee's rule); when False the estimates, standard errors and intervals are
        not reliable. None with ``method="lsq"`` (no chain).
    autocorr_time : float or None
        With ``method="mcmc"``: the longest integrated autocorrelation time of the chain
        [steps], NaN where it cannot be estimated. None with ``method="lsq"``.
    """

    names: list[str]  #: the rows: fitted names, then identifiable combinations
    fitted: tuple[str, ...]  #: the fitted names
    estimate: Array
    std_error: Array
    ci_low: Array
    ci_high: Array
    identifiable: NDArray[np.bool_]
    correlation: Array
    data: FitData
    model: Array  #: best-fit phi_s at the data rows
    sigma: Array  #: the sigma used per row (given or estimated)
    chi2: float
    dof: int
    p_value: float  #: P(chi^2 >= chi2) (NaN when sigma was estimated)
    runs_p: float  #: runs test on the residual signs (small: systematic residuals)
    method: str
    params: dict[str, Parameters]  #: best-fit parameters of each experiment
    sigma_estimated: float | None = None
    notes: list[str] = field(default_factory=list)
    #: posterior samples of the fitted names (``method="mcmc"``), shape (samples, fitted)
    samples: Array | None = None
    #: mcmc: whether the chain is long enough to trust (None: lsq, no chain)
    converged: bool | None = None
    #: mcmc: the longest autocorrelation time [steps] (NaN: not available; None: lsq)
    autocorr_time: float | None = None
    n_model_runs: int = 0
    wall_time: float = 0.0

    @property
    def residual(self) -> Array:
        return self.data.phi_s - self.model

    @property
    def chi2_per_dof(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def poor_fit(self) -> bool:
        """True when chi^2 (sigma given) or the runs test (sigma estimated) rejects the model."""
        p = self.p_value if self.sigma_estimated is None else self.runs_p
        return bool(np.isfinite(p) and p < POOR_FIT_P)

    def verdict(self, i: int) -> str:
        """The summary's identifiable column of row ``i``: ``yes``, ``NO``, or ``unconverged``
        (identifiable, but the chain that gave its numbers is too short to trust)."""
        if not self.identifiable[i]:
            return "NO"
        return "unconverged" if self.converged is False else "yes"

    def __getitem__(self, name: str) -> float:
        """The estimate of ``name`` (a fitted name or a combination row)."""
        return float(self.estimate[self.names.index(name)])

    def to_dataset(self) -> xr.Dataset:
        """The fit as a dataset (the ``fit.nc`` contract)."""
        d = self.data
        rows: dict[str, xr.Variable] = {
            "estimate": variable("estimate", self.estimate),
            "std_error": variable("std_error", self.std_error),
            "ci_low": variable("ci_low", self.ci_low),
            "ci_high": variable("ci_high", self.ci_high),
            "identifiable": variable("identifiable", self.identifiable.astype(np.int8), dtype=None),
            "correlation": variable("correlation", self.correlation),
            "t_data": variable("t_data", d.t),
            "z_data": variable("z_data", d.z),
            "phi_s_data": variable("phi_s_data", d.phi_s),
            "sigma_data": variable("sigma_data", self.sigma),
            "dz_data": variable("dz_data", d.dz),
            "experiment": variable("experiment", d.experiment.astype(str), dtype=None),
            "phi_s_model": variable("phi_s_model", self.model),
            "residual": variable("residual", self.residual),
        }
        if self.samples is not None:
            rows["posterior"] = variable("posterior", self.samples)
        first = next(iter(self.params.values()))
        attrs = {
            "chi2": self.chi2,
            "dof": self.dof,
            "chi2_per_dof": self.chi2_per_dof,
            "p_value": self.p_value,
            "runs_test_p": self.runs_p,
            "method": self.method,
            "granmix_version": __version__,
            "data_source": d.source,
            "sigma": "given" if self.sigma_estimated is None else "estimated",
            "notes": "\n".join(self.notes),
            "n_model_runs": self.n_model_runs,
            "wall_time": self.wall_time,
            **{
                f"fixed_{k}": v
                for k, v in first.to_dict().items()
                if k not in self.fitted and len({p.to_dict()[k] for p in self.params.values()}) == 1
            },
        }
        if self.sigma_estimated is not None:
            attrs["sigma_estimated"] = self.sigma_estimated
        if self.converged is not None:
            attrs["mcmc_converged"] = int(self.converged)
            attrs["autocorr_time"] = (
                float("nan") if self.autocorr_time is None else float(self.autocorr_time)
            )
        coords = {
            "parameter": variable("parameter", np.array(self.names), dtype=None),
            "parameter_j": variable("parameter_j", np.array(self.names), dtype=None),
        }
        if self.samples is not None:
            coords["fitted"] = variable("fitted", np.array(self.fitted), dtype=None)
        return xr.Dataset(rows, coords=coords, attrs=attrs)

    def summary(self) -> str:
        """A one-screen summary: the table, the fit quality, and what cannot be determined."""
        d = self.data
        n_steady = int(np.count_nonzero(d.steady))
        kinds = f"{n_steady} steady, {len(d) - n_steady} transient"
        lines = [
            f"fit ({self.method}) of {', '.join(self.fitted)} to {len(d)} values ({kinds}; "
            f"{len(d.experiments)} experiment(s)) from {d.source}",
            f"  {'parameter':14s} {'estimate':>12s} {'std_error':>11s} "
            f"{'95% low':>11s} {'95% high':>11s}  identifiable",
        ]
        for i, name in enumerate(self.names):
            lines.append(
                f"  {name:14s} {self.estimate[i]:12.5g} {self.std_error[i]:11.4g} "
                f"{self.ci_low[i]:11.4g} {self.ci_high[i]:11.4g}  {self.verdict(i)}"
            )
        lines.append(
            f"  chi2 = {self.chi2:.5g}, dof = {self.dof}, chi2/dof = {self.chi2_per_dof:.4g}"
            + (
                f", p = {self.p_value:.3g}"
                if self.sigma_estimated is None
                else f" (sigma estimated: {self.sigma_estimated:.4g})"
            )
        )
        if self.poor_fit:
            why = (
                f"chi2/dof = {self.chi2_per_dof:.3g} (p = {self.p_value:.2g})"
                if self.sigma_estimated is None
                else f"the residuals are systematic (runs test p = {self.runs_p:.2g})"
            )
            lines.append(
                f"  POOR FIT: {why}: the model (closure={first_closure(self.params)}) does not "
                "describe these data within their errors; the intervals assume it does"
            )
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


def first_closure(params: dict[str, Parameters]) -> str:
    """The closure name(s) of the experiments, for messages."""
    return ",".join(sorted({p.closure for p in params.values()}))
