"""The paper's 62-run study (nz = 250, to steady state): compiled EXTRAP batch vs scipy BDF vs RK45.

Run by hand:  python benchmarks/bench_study.py [--rk45-cases 3]

All methods are timed in this one process. Accuracy is measured against a tight-tolerance EXTRAP
solution (rtol 1e-11): max |S_inf error| and max relative tau_m error over the 62 runs. RK45 (the
paper's method) is timed on a few cases only and extrapolated to 62 by its mean time per case;
the script says so in its output.
"""

from __future__ import annotations

import argparse

import numba
import numpy as np
from _common import best_of, header, paper_study

import granmix as gm
from granmix import simulate_batch


def errors(s_inf, tau, ref):
    s_err = float(np.nanmax(np.abs(np.asarray(s_inf) - ref["S_inf"].values)))
    tau_err = float(np.nanmax(np.abs(np.asarray(tau) / ref["tau_m_hat"].values - 1)))
    return s_err, tau_err


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rk45-cases", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    header("62-run study, nz = 250")
    params, ics = paper_study()
    tight = gm.Solver(rtol=1e-11, atol=1e-14, steady_tol=1e-11)
    ref = simulate_batch(params, ics, solver=tight)
    rows = []
    simulate_batch(params, ics)  # compile outside the timing
    for label, solver, threads in (
        ("EXTRAP batch, rtol 1e-6 atol 1e-9, 2 threads", gm.Solver(), 2),
        ("EXTRAP batch, rtol 1e-6 atol 1e-9, 1 thread", gm.Solver(), 1),
        ("EXTRAP batch, rtol 1e-6 atol 1e-8, 2 threads", gm.Solver(atol=1e-8), 2),
    ):
        numba.set_num_threads(threads)
        best, med, ds = best_of(lambda s=solver: simulate_batch(params, ics, solver=s), args.repeat)
        rows.append((label, best, med, *errors(ds["S_inf"], ds["tau_m_hat"], ref)))
    numba.set_num_threads(2)
    bdf = gm.Solver(method="BDF", rtol=1e-6, atol=1e-9)

    def run_bdf():
        runs = [gm.simulate(p, ic=ic, solver=bdf) for p, ic in zip(params, ics, strict=True)]
        return [r.S_inf for r in runs], [r.tau_m_hat for r in runs]

    best, med, (s_inf, tau) = best_of(run_bdf, 1)
    rows.append(
        ("scipy BDF, analytic Jacobian, rtol 1e-6, serial", best, med, *errors(s_inf, tau, ref))
    )
    print(
        f"{'method':48s} {'best s':>8s} {'median s':>9s} {'max|dS_inf|':>12s} "
        f"{'max rel dtau_m':>15s}"
    )
    for label, b, m, se, te in rows:
        print(f"{label:48s} {b:8.3f} {m:9.3f} {se:12.2e} {te:15.2e}")
    t_bdf = rows[3][1]
    for label, b, *_ in rows[:3]:
        print(f"BDF / ({label}): {t_bdf / b:6.1f}x")
    if args.rk45_cases > 0:
        picks = np.linspace(0, len(params) - 1, args.rk45_cases).round().astype(int)
        rk = gm.Solver(method="RK45", rtol=1e-6, atol=1e-9)
        total = 0.0
        for i in picks:
            b, _, run = best_of(lambda i=i: gm.simulate(params[i], ic=ics[i], solver=rk), 1)
            total += b
            print(
                f"RK45 R_d = {params[i].size_ratio:g} {ics[i]}: {b:.2f} s, "
                f"{run.trajectory.n_steps} steps"
            )
        est = total / len(picks) * len(params)
        print(f"RK45 over 62 runs, EXTRAPOLATED from {len(picks)} timed cases: {est:.0f} s")
        print(f"RK45 (extrapolated) / EXTRAP batch 2 threads: {est / rows[0][1]:.0f}x")


if __name__ == "__main__":
    main()
