"""Verification figures quoted in the notes: spatial order of the steady state against the exact
solution, S(t) against the exact Cole–Hopf transient, mass drift and bounds.

Run by hand:  python benchmarks/convergence.py
"""

from __future__ import annotations

import numpy as np

import granmix as gm
from granmix.closures import peclet_prefactor


def order(nzs, errs):
    return np.polyfit(np.log(nzs), -np.log(errs), 1)[0]


def main() -> None:
    nzs = [125, 250, 500, 1000, 2000]
    for r in (2.0, 3.2):
        errs = []
        for nz in nzs:
            run = gm.simulate(gm.Parameters(size_ratio=r), ic="stable", nz=nz)
            ex = run.exact
            cell_avg = -np.diff(ex._H(ex.logit(run.grid.faces))) / run.grid.dz
            errs.append(np.abs(run.phi_final - cell_avg).max())
        print(
            f"steady state R_d = {r:g}: max |phi - exact cell averages| "
            f"{', '.join(f'{e:.3e}' for e in errs)} at nz = {nzs}; order {order(nzs, errs):.3f}"
        )
    base = gm.Parameters(E=0.0, closure="constant")
    p = base.replace(size_ratio=1 + 10 / peclet_prefactor(base))
    t_hat = np.array([0.05, 0.25, 1.0, 3.0])
    nzs = [100, 200, 400, 800]
    for ic in ("unstable", "stable"):
        exact = gm.cole_hopf_segregation(t_hat, 10.0, ic)
        errs = []
        for nz in nzs:
            m = gm.SegregationModel(p)
            sec = m.seconds_per_t_diff / m.t_hat_per_t_diff
            run = gm.simulate(
                p, ic=ic, nz=nz, t_end=3 * sec, solver=gm.Solver(rtol=1e-10, atol=1e-13, n_out=61)
            )
            idx = np.searchsorted(run.t_hat, t_hat - 1e-9)
            errs.append(np.abs(run.S[idx] - exact).max())
        print(
            f"Cole-Hopf Pe = 10 {ic}: exact S = {np.round(exact, 6)} at t_hat = {t_hat}; "
            f"max error {', '.join(f'{e:.2e}' for e in errs)} at nz = {nzs}; "
            f"order {order(nzs, errs):.3f}"
        )
    drift, lo, hi = 0.0, 1.0, 0.0
    for r in (1.0, 1.1, 2.0, 3.2, 5.0):
        for ic in ("stable", "unstable", "mixed"):
            run = gm.simulate(gm.Parameters(size_ratio=r), ic=ic)
            drift, lo, hi = (
                max(drift, run.mass_drift),
                min(lo, run.phi.min()),
                max(hi, run.phi.max()),
            )
    print(
        f"15 runs (R_d 1..5 x 3 starts, EXTRAP): max mass drift {drift:.2e}, min phi {lo:.2e}, "
        f"max phi - 1 {hi - 1:.2e}"
    )


if __name__ == "__main__":
    main()
