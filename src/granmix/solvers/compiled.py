"""Drive the compiled EXTRAP engine (:mod:`granmix.solvers.extrap`) for one model."""

from __future__ import annotations

import time

import numpy as np

from ..model import SegregationModel
from ..params import ParameterError
from .base import _MESSAGES, Array, Observer, Solver, Trajectory
from .dense import T_REF_FAST, _Sampler, hermite_states

#: memory for the compiled engine's per-step records of one run (states and rates) [bytes]
RECORD_BYTES = 2**30


def integrate_compiled(
    model: SegregationModel,
    phi0: Array,
    solver: Solver,
    t_end: float | None,
    observer: Observer | None,
    rate_scale: float,
) -> Trajectory:
    from .extrap import integrate_one

    form = model.fast_form()
    if form is None:
        raise ParameterError(
            f"method='EXTRAP' supports the built-in closures only, not {model.closure.name!r}; "
            "use method='BDF'"
        )
    # the engine keeps every step's state and rate (for dense output): 2 x 8 bytes per cell per
    # step, held within RECORD_BYTES; steps beyond what fits end the run with a plain message
    records = max(RECORD_BYTES // (16 * model.grid.nz) - 2, 1)
    max_steps = min(int(solver.max_steps), 200_000, records)
    start = time.perf_counter()
    out = integrate_one(
        phi0,
        form,
        model.params.small_fraction,
        t_end or 0.0,
        solver.t_max_diff,
        solver.rtol,
        solver.atol,
        solver.steady_tol,
        rate_scale,
        max_steps,
    )
    wall = time.perf_counter() - start
    status = out["status"]
    t_nodes = out["t"]
    t_last = float(t_nodes[-1])
    message = _MESSAGES[status].format(tol=solver.steady_tol, max_steps=max_steps, t=t_last)
    if status == "max_steps" and max_steps == records < int(solver.max_steps):
        message = (
            f"the step records are full at t_D={t_last:.6g}: {max_steps} steps of nz = "
            f"{model.grid.nz} cells fill the {RECORD_BYTES / 2**30:g} GiB that EXTRAP keeps for "
            "its dense output; use method='BDF' (no per-step states) or a coarser grid"
        )
    if status not in ("steady", "t_end"):
        status = "failed"
    if status == "failed":
        t_s, y_s = t_nodes, out["y"]
    else:
        # sampled as in the step loop, the states from the cubic Hermite dense output
        sampler = _Sampler(solver.n_out, t_end, T_REF_FAST * rate_scale)
        sampler.start(out["y"][0], float(out["S"][0]), float(out["dS"][0]))
        sampler.add_steps(
            t_nodes[1:],
            out["S"][1:],
            out["dS"][1:],
            lambda t: hermite_states(t_nodes, out["y"], out["f"], t),
        )
        t_s, y_s = sampler.samples((t_last, out["y"][-1]))
    obs = []
    if observer is not None:
        obs = [
            observer(float(t), y, f) for t, y, f in zip(t_nodes, out["y"], out["f"], strict=True)
        ]
    return Trajectory(
        t=np.asarray(t_s),
        phi=np.asarray(y_s),
        t_steps=t_nodes,
        observed=np.asarray(obs, dtype=float).reshape(len(t_nodes), -1),
        S_steps=out["S"],
        dS_steps=out["dS"],
        status=status,
        message=message,
        n_steps=out["n_steps"],
        n_rhs=out["n_rhs"],
        n_jac=out["n_steps"],
        n_lu=4 * out["n_steps"],
        wall_time=wall,
        d2S_steps=out["d2S"],
    )
