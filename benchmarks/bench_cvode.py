"""EXTRAP vs scipy BDF vs SUNDIALS CVODE on the same runs, side by side in one process.

Run by hand:  cd benchmarks && python bench_cvode.py [--repeat 3]
(needs the cvode extra: pip install 'granmix[cvode]')

The paper's 62 runs (nz = 250, to steady state, default solver settings: rtol 1e-6, atol 1e-9,
steady_tol 1e-8), each method through ``granmix.simulate`` one run at a time, so that all three
pay the same per-run overhead (sampling, diagnostics); the best of ``--repeat`` sweeps is
reported. Accuracy is measured against a tight EXTRAP solution (rtol 1e-11, atol 1e-14,
steady_tol 1e-11): max |S_inf error| and max relative tau_m error over the 62 runs.
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import best_of, header, paper_study

import granmix as gm
from granmix import simulate_batch

METHODS = ("EXTRAP", "BDF", "CVODE")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    header("EXTRAP vs BDF vs CVODE: the paper's 62 runs, nz = 250, one at a time")
    params, ics = paper_study()
    cases = list(zip(params, ics, strict=True))
    ref = simulate_batch(params, ics, solver=gm.Solver(rtol=1e-11, atol=1e-14, steady_tol=1e-11))
    s_ref, tau_ref = ref["S_inf"].values, ref["tau_m_hat"].values
    gm.simulate(params[0], ic=ics[0])  # compile outside the timing
    rows = {}
    for method in METHODS:
        best, median, runs = best_of(
            lambda m=method: [gm.simulate(p, ic=ic, method=m) for p, ic in cases], args.repeat
        )
        assert all(r.status == "steady" for r in runs), method
        s_err = np.nanmax(np.abs([r.S_inf for r in runs] - s_ref))
        tau_err = np.nanmax(np.abs(np.array([r.tau_m_hat for r in runs]) / tau_ref - 1))
        steps = sum(r.trajectory.n_steps for r in runs)
        rhs = sum(r.trajectory.n_rhs for r in runs)
        rows[method] = best
        print(
            f"{method:6s} best {best:7.3f} s  median {median:7.3f} s  steps {steps:6d}  "
            f"rhs {rhs:7d}  max|dS_inf| {s_err:.1e}  max rel dtau_m {tau_err:.1e}"
        )
    e, b, c = (rows[m] for m in METHODS)
    print(f"BDF / EXTRAP {b / e:6.1f}x   CVODE / EXTRAP {c / e:6.1f}x   CVODE / BDF {c / b:5.2f}x")


if __name__ == "__main__":
    main()
