"""Steady-state quantities only (exact S_inf, delta_m and profile, no time stepping) for many
parameter sets with the vectorised exact solution.

Run by hand:  python benchmarks/bench_steady.py [--n 10000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import best_of, header

import granmix as gm
from granmix import steady_batch


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    args = ap.parse_args()
    header(f"exact steady states for {args.n} parameter sets")
    rng = np.random.default_rng(2)
    params = [
        gm.Parameters(size_ratio=float(r), small_fraction=float(k), E=float(e))
        for r, k, e in zip(
            rng.uniform(1.0, 5.0, args.n),
            rng.uniform(0.2, 0.8, args.n),
            rng.uniform(0.0, 3.0, args.n),
            strict=True,
        )
    ]
    steady_batch(params[:10])
    best, med, ds = best_of(lambda: steady_batch(params), 3)
    print(
        f"steady_batch: best {best:.3f} s, median {med:.3f} s for {args.n} sets "
        f"(profile on 250 cells each)"
    )
    # the scalar path for comparison, on a subset
    sub = params[:200]
    t0 = time.perf_counter()
    for p in sub:
        ex = gm.exact_steady_state(gm.make_closure(p))
        ex.S_inf, ex.mixing_layer(), ex.profile(gm.Grid(250).centres)
    per = (time.perf_counter() - t0) / len(sub)
    print(
        f"one-at-a-time ExactSteadyState: {per * 1e3:.2f} ms per set -> "
        f"{per * args.n:.1f} s for {args.n} (extrapolated from {len(sub)}); "
        f"ratio {per * args.n / best:.0f}x"
    )


if __name__ == "__main__":
    main()
