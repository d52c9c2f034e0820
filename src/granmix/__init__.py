"""granmix: shear-driven mixing and size segregation in dense bidisperse granular flows.

The public API, re-exported by name::

    import granmix as gm
    run = gm.simulate(gm.Parameters(size_ratio=2.0), ic="unstable")
    ds = run.to_dataset()          # xarray.Dataset, the same contract as `granmix run --out`
"""

__version__ = "0.1.0"

from . import diagnostics, theory  # noqa: E402
from .closures import CLOSURE_REGISTRY, Closure, ConstantClosure, Trewhela2021, make_closure  # noqa: E402
from .colehopf import cole_hopf_profile, cole_hopf_segregation  # noqa: E402
from .diagnostics import (  # noqa: E402
    degree_of_mixing,
    degree_of_segregation,
    mixing_layer,
    tau_max_mixing,
    variance_budget,
)
from .grid import Grid  # noqa: E402
from .initial import INITIAL_CONDITIONS, initial_profile  # noqa: E402
from .io import open_dataset, run_to_dataset, write_netcdf  # noqa: E402
from .model import SegregationModel  # noqa: E402
from .params import ParameterError, Parameters  # noqa: E402
from .simulation import Run, SolverError, simulate  # noqa: E402
from .solve import METHODS, Solver, Trajectory, integrate  # noqa: E402
from .steady import ExactSteadyState, exact_steady_state  # noqa: E402

__all__ = [
    "__version__",
    "CLOSURE_REGISTRY",
    "Closure",
    "ConstantClosure",
    "ExactSteadyState",
    "Grid",
    "INITIAL_CONDITIONS",
    "METHODS",
    "ParameterError",
    "Parameters",
    "Run",
    "SegregationModel",
    "Solver",
    "SolverError",
    "Trajectory",
    "Trewhela2021",
    "cole_hopf_profile",
    "cole_hopf_segregation",
    "degree_of_mixing",
    "degree_of_segregation",
    "diagnostics",
    "exact_steady_state",
    "initial_profile",
    "integrate",
    "make_closure",
    "mixing_layer",
    "open_dataset",
    "run_to_dataset",
    "simulate",
    "tau_max_mixing",
    "theory",
    "variance_budget",
    "write_netcdf",
]
