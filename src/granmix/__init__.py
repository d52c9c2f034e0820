"""granmix: shear-driven mixing and size segregation in dense bidisperse granular flows.

The public API, re-exported by name::

    import granmix as gm
    run = gm.simulate(gm.Parameters(size_ratio=2.0), ic="unstable")
    ds = run.to_dataset()          # xarray.Dataset: the run file's contract (gm.write_netcdf)
"""

from typing import TYPE_CHECKING

from . import diagnostics, theory
from ._version import __version__
from .closures import (
    CLOSURE_REGISTRY,
    Closure,
    ConstantClosure,
    Schlick2015,
    Trewhela2021,
    make_closure,
)
from .diagnostics import (
    degree_of_mixing,
    degree_of_segregation,
    mixing_layer,
    tau_max_mixing,
    tau_segregation,
    variance_budget,
)
from .exact.colehopf import cole_hopf_profile, cole_hopf_segregation
from .exact.steady import ExactSteadyState, exact_steady_state
from .grid import Grid
from .initial import INITIAL_CONDITIONS, initial_profile
from .io.netcdf import open_dataset, run_to_dataset, write_netcdf
from .model import SegregationModel, required_nz
from .params import ParameterError, Parameters
from .runs.batch import simulate_batch, steady_batch
from .runs.single import Run, SolverError, simulate
from .solvers import METHODS, Solver, Trajectory, integrate
from .study.cases import Case, SweepResult, grid_cases, run_sweep

if TYPE_CHECKING:  # imported on first use (see _LAZY); named here for type checkers
    from .figures.paper import make_figures
    from .figures.run import plot_run

__all__ = [
    "__version__",
    "CLOSURE_REGISTRY",
    "Case",
    "Closure",
    "ConstantClosure",
    "ExactSteadyState",
    "Grid",
    "INITIAL_CONDITIONS",
    "METHODS",
    "ParameterError",
    "Parameters",
    "Run",
    "Schlick2015",
    "SegregationModel",
    "Solver",
    "SolverError",
    "SweepResult",
    "Trajectory",
    "Trewhela2021",
    "cole_hopf_profile",
    "cole_hopf_segregation",
    "degree_of_mixing",
    "degree_of_segregation",
    "diagnostics",
    "exact_steady_state",
    "grid_cases",
    "initial_profile",
    "integrate",
    "make_figures",
    "make_closure",
    "mixing_layer",
    "open_dataset",
    "plot_run",
    "required_nz",
    "run_sweep",
    "run_to_dataset",
    "simulate",
    "simulate_batch",
    "steady_batch",
    "tau_max_mixing",
    "tau_segregation",
    "theory",
    "variance_budget",
    "write_netcdf",
]

_LAZY = {  # names whose modules pull in matplotlib: imported on first use
    "plot_run": ("granmix.figures.run", "plot_run"),
    "make_figures": ("granmix.figures.paper", "make_figures"),
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'granmix' has no attribute {name!r}")
