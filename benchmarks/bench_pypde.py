"""granmix's engine vs py-pde's solvers on the same problem (R_d = 2, nz = 250, stable start).

py-pde is installed only for this benchmark (``pip install py-pde``); without it the script
skips with a message. Both integrate the *same* semi-discrete system (py-pde is given granmix's
finite-volume right-hand side, since its expression language has no nonlinear zero-flux
condition), so the comparison is of the time steppers: py-pde's adaptive explicit Runge–Kutta
and its scipy wrapper (solve_ivp, BDF without a Jacobian), against granmix's EXTRAP, each to the
time at which granmix finds the state steady. Error: |S(t_end)| and max |phi| differences from
a tight-tolerance granmix solution.

Run by hand:  python benchmarks/bench_pypde.py
"""

from __future__ import annotations

import sys
import time

import numpy as np
from _common import header

import granmix as gm


def main() -> None:
    try:
        import pde
    except ImportError:
        print("py-pde is not installed: pip install py-pde  (skipping this benchmark)")
        return
    header(f"py-pde {pde.__version__} vs granmix")
    p = gm.Parameters(size_ratio=2.0)
    model = gm.SegregationModel(p)
    phi0 = gm.initial_profile("stable", model.grid)
    steady = gm.simulate(p, ic="stable")
    t_end = float(steady.t_diff[-1])
    ref = gm.simulate(p, ic="stable", t_end=steady.t[-1], solver=gm.Solver(rtol=1e-11, atol=1e-14))

    class Segregation(pde.PDEBase):
        def evolution_rate(self, state, t=0):
            return pde.ScalarField(state.grid, model.rhs(state.data))

    grid = pde.CartesianGrid([[0.0, 1.0]], [model.grid.nz])
    eq = Segregation()
    rows = []
    for label, kwargs in (
        (
            "py-pde explicit adaptive (RK)",
            {"solver": "explicit", "adaptive": True, "tolerance": 1e-6, "dt": 1e-7},
        ),
        (
            "py-pde scipy (solve_ivp BDF)",
            {"solver": "scipy", "method": "BDF", "rtol": 1e-6, "atol": 1e-9},
        ),
    ):
        field = pde.ScalarField(grid, phi0.copy())
        t0 = time.perf_counter()
        out = eq.solve(field, t_range=t_end, tracker=None, **kwargs)
        wall = time.perf_counter() - t0
        phi = out.data
        rows.append(
            (
                label,
                wall,
                abs(gm.degree_of_segregation(phi) - ref.S[-1]),
                np.abs(phi - ref.phi_final).max(),
            )
        )
    t0 = time.perf_counter()
    run = gm.simulate(p, ic="stable", t_end=steady.t[-1])
    wall = time.perf_counter() - t0
    rows.append(
        (
            "granmix EXTRAP",
            wall,
            abs(run.S[-1] - ref.S[-1]),
            np.abs(run.phi_final - ref.phi_final).max(),
        )
    )
    print(f"to t_D = {t_end:.4f} (steady state)")
    print(f"{'method':34s} {'wall s':>9s} {'|dS|':>10s} {'max|dphi|':>10s}")
    for label, w, ds, dphi in rows:
        print(f"{label:34s} {w:9.3f} {ds:10.2e} {dphi:10.2e}")
    for label, w, *_ in rows[:-1]:
        print(f"{label} / granmix EXTRAP: {w / rows[-1][1]:.0f}x")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
