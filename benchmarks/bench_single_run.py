"""One R_d = 2 run to steady state at nz = 250: EXTRAP (default) and scipy BDF/Radau vs the paper's
RK45.

Run by hand:  python benchmarks/bench_single_run.py [--ic stable|unstable] [--repeat N]

Prints the wall time of each method measured side by side in this one process, their ratio,
step and RHS counts, and how far apart their S_inf and tau_m are.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import granmix as gm


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ic", default="stable", choices=["stable", "unstable"])
    ap.add_argument("--size-ratio", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=5, help="repeats of the fast method")
    args = ap.parse_args()
    p = gm.Parameters(size_ratio=args.size_ratio)
    print(f"granmix {gm.__version__}, Python {platform.python_version()}, {platform.machine()}")
    print(f"R_d = {args.size_ratio:g}, ic = {args.ic}, nz = 250, to steady state (steady_tol 1e-8)")
    rows = {}
    gm.simulate(p, ic=args.ic, method="EXTRAP")  # compile outside the timing
    for method, repeat in (
        ("EXTRAP", args.repeat),
        ("BDF", args.repeat),
        ("Radau", 1),
        ("RK45", 1),
    ):
        wall, run = timed(lambda m=method: gm.simulate(p, ic=args.ic, method=m), repeat)
        rows[method] = (wall, run)
        tr = run.trajectory
        print(
            f"{method:6s} wall {wall:8.3f} s  steps {tr.n_steps:7d}  rhs {tr.n_rhs:8d}  "
            f"S_inf {run.S_inf:.10f}  tau_m_hat {run.tau_m_hat:.6f}  t_hat_end {run.t_hat[-1]:.2f}"
        )
    base = rows["RK45"][0]
    for method in ("EXTRAP", "BDF", "Radau"):
        wall, run = rows[method]
        ref = rows["RK45"][1]
        print(
            f"RK45 / {method}: {base / wall:7.1f}x   |dS_inf| {abs(run.S_inf - ref.S_inf):.2e}  "
            f"|dtau_m|/tau_m {abs(run.tau_m - ref.tau_m) / ref.tau_m:.2e}"
        )


if __name__ == "__main__":
    main()
