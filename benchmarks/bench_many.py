"""Many transient runs with the batch API: 1 000 and 10 000 cases (S(t) on 200 times, final
profile, tau_m), time and peak memory, to show the cost is linear in the number of runs.

Run by hand:  python benchmarks/bench_many.py [--sizes 1000 10000]

Cases: R_d uniform in [1.1, 5], K uniform in [0.3, 0.7], A and B within +-10 % of Table 1 (an
uncertainty study), stable and unstable starts alternating; nz = 250, default tolerances.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np
from _common import header

import granmix as gm
from granmix import simulate_batch


def cases(n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    params = [
        gm.Parameters(size_ratio=float(r), small_fraction=float(k), A=float(a), B=float(b))
        for r, k, a, b in zip(
            rng.uniform(1.1, 5.0, n),
            rng.uniform(0.3, 0.7, n),
            0.108 * rng.uniform(0.9, 1.1, n),
            0.374 * rng.uniform(0.9, 1.1, n),
            strict=True,
        )
    ]
    ics = ["stable" if i % 2 == 0 else "unstable" for i in range(n)]
    return params, ics


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    args = ap.parse_args()
    header("many transient runs (batch API, EXTRAP)")
    simulate_batch(*cases(8))  # compile outside the timing
    results = []
    for n in args.sizes:
        params, ics = cases(n)
        t0 = time.perf_counter()
        ds = simulate_batch(params, ics)
        wall = time.perf_counter() - t0
        ok = int((ds["status"] == "steady").sum())
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        results.append((n, wall))
        print(
            f"{n:6d} runs: {wall:7.2f} s ({1e3 * wall / n:.2f} ms/run), {ok} steady, "
            f"{int(ds['n_steps'].sum())} steps, peak RSS so far {peak:.0f} MiB, "
            f"S shape {ds['S'].shape}"
        )
    if len(results) > 1:
        (n0, w0), (n1, w1) = results[0], results[-1]
        print(f"cost ratio {n1}/{n0} runs: {w1 / w0:.2f} (linear: {n1 / n0:.2f})")


if __name__ == "__main__":
    main()
