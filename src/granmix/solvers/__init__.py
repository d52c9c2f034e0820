"""Time integrators for the semi-discrete model.

- :mod:`.base`: :class:`Solver` (how to integrate), :class:`Trajectory` (raw output), messages;
- :mod:`.driver`: :func:`integrate`, which hands a model to one of the engines below;
- :mod:`.extrap`: the compiled EXTRAP engine (numba kernels, one run and a batch);
- :mod:`.compiled`: one model through the compiled engine;
- :mod:`.scipy_loop`: the step loop, with scipy's BDF, Radau and RK45;
- :mod:`.cvode`: SUNDIALS' CVODE through the same loop (the optional extra ``cvode``);
- :mod:`.dense`: dense output of states and bounded sampling.

:func:`integrate` and :func:`hermite_states` are imported on first use, so that the settings
(:class:`Solver`, ``METHODS``) cost no scipy or numba import (the command line's ``--help``).
"""

import importlib
from typing import TYPE_CHECKING

from .base import METHODS, Method, Solver, Trajectory

if TYPE_CHECKING:
    from .dense import hermite_states
    from .driver import integrate

__all__ = ["METHODS", "Method", "Solver", "Trajectory", "hermite_states", "integrate"]

_HOME = {"hermite_states": ".dense", "integrate": ".driver"}


def __getattr__(name: str) -> object:
    if name not in _HOME:
        raise AttributeError(f"module 'granmix.solvers' has no attribute {name!r}")
    value = getattr(importlib.import_module(_HOME[name], __name__), name)
    globals()[name] = value
    return value
