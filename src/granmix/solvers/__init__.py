"""Time integrators for the semi-discrete model.

- :mod:`.base`: :class:`Solver` (how to integrate), :class:`Trajectory` (raw output), messages;
- :mod:`.driver`: :func:`integrate`, which hands a model to one of the engines below;
- :mod:`.extrap`: the compiled EXTRAP engine (numba kernels, one run and a batch);
- :mod:`.compiled`: one model through the compiled engine;
- :mod:`.scipy_loop`: granmix's step loop; scipy's BDF, Radau and RK45 through it;
- :mod:`.cvode`: SUNDIALS' CVODE (scikit-sundae, optional) through the same loop;
- :mod:`.dense`: dense output of states and bounded sampling.
"""

from .base import METHODS, Method, Solver, Trajectory
from .dense import hermite_states
from .driver import integrate

__all__ = ["METHODS", "Method", "Solver", "Trajectory", "hermite_states", "integrate"]
