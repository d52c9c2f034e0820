"""N-species targets of issue 12, measured side by side in one process.

Run by hand:  python benchmarks/bench_mixtures.py [--cases 62]

1. A ternary version of the paper's 62-run study (nz = 250, to steady state): for each of the
   paper's (R_d, start) cases, species d_l/R_d, d_l/sqrt(R_d), d_l with fractions 1/4, 1/4, 1/2
   (so the small-of-the-pair total is the paper's K = 1/2), through ``simulate_mixture_batch``
   (the compiled engine, the cases over numba's threads); against the bidisperse batch
   (``simulate_batch``, compiled EXTRAP) on the same 62 cases. Target: within 4x the bidisperse
   batch cost.
2. A 10-bin lognormal size distribution (median 100 um, geometric sd 1.3, bins over +-2 sd), one
   run at nz = 250 to steady state (``simulate_mixture``, best of 5). Target: <= 50 ms.

Both N-species figures are printed for each compiled scheme side by side (RODAS4, the default
NDF of ``granmix.solvers.mixture_bdf``, and ROS2), with each scheme's steps.
With ``--cases n`` the ternary study runs the first n cases only and the time is extrapolated
to 62 by its mean per case (the script says so).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from _common import best_of, header, paper_study

import granmix as gm
import granmix.solvers.mixture_compiled as mc
from granmix import Mixture, simulate_batch, simulate_mixture, simulate_mixture_batch


def lognormal_bins(n: int, median: float, gsd: float) -> tuple[np.ndarray, np.ndarray]:
    """n bins of equal width in ln d over +-2 ln(gsd) around ln(median); fractions from the
    lognormal density at the bin centres (normalised)."""
    s = np.log(gsd)
    centres = np.log(median) + np.linspace(-2 * s, 2 * s, n)
    w = np.exp(-0.5 * ((centres - np.log(median)) / s) ** 2)
    return np.exp(centres), w / w.sum()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=62)
    args = ap.parse_args()
    header("N-species targets (issue 12)")
    params, ics = paper_study()
    simulate_batch(params, ics)  # compile outside the timing
    best, med, _ = best_of(lambda: simulate_batch(params, ics), 3)
    print(f"bidisperse batch (EXTRAP), 62 runs:          best {best:.3f} s, median {med:.3f} s")
    n = min(args.cases, len(params))
    mixes = [
        Mixture([p.d_large / p.size_ratio, p.d_large / np.sqrt(p.size_ratio), p.d_large],
                [0.25, 0.25, 0.5])
        for p in params[:n]
    ]  # fmt: skip
    for code in SCHEMES.values():
        with _scheme(code):
            simulate_mixture_batch(params[:2], mixes[:2], ic=ics[:2], nz=250)  # compile outside
    note = "" if n == len(params) else f" (extrapolated from {n} cases)"
    for name, code in SCHEMES.items():
        with _scheme(code):
            t_tern, _, runs = best_of(
                lambda: simulate_mixture_batch(params[:n], mixes, ic=ics[:n], nz=250),
                3 if code != mc.ROS2 else 1,
            )
        t_tern *= len(params) / n
        steps = sum(r.trajectory.n_steps for r in runs)
        print(
            f"ternary study (batch, {name:6s}), 62 runs:  best {t_tern:.3f} s{note}, {steps} steps,"
            f" ratio {t_tern / best:.2f}x (target <= 4x), all steady {all(r.steady for r in runs)}"
        )
    d, k = lognormal_bins(10, 100e-6, 1.3)
    mix = Mixture(d, k)
    p = gm.Parameters()
    for name, code in SCHEMES.items():
        with _scheme(code):
            simulate_mixture(p, mix, nz=250)  # warm-up (imports, caches)
            best10, med10, run = best_of(lambda: simulate_mixture(p, mix, nz=250), 5)
        print(
            f"10-bin lognormal, nz = 250, one run ({name:6s}): best {1e3 * best10:.1f} ms, median "
            f"{1e3 * med10:.1f} ms (target <= 50 ms); {run.trajectory.n_steps} steps, "
            f"{run.trajectory.n_rhs} rhs, {run.trajectory.n_jac} Jacobians, status {run.status}"
        )


#: the compiled schemes, by name
SCHEMES = {"RODAS4": mc.RODAS4, "NDF": mc.NDF, "ROS2": mc.ROS2}


@contextmanager
def _scheme(code: int) -> Iterator[None]:
    """Run the compiled N-species engine with the scheme ``code`` inside the block."""
    saved = mc.DEFAULT_SCHEME
    mc.DEFAULT_SCHEME = code
    try:
        yield
    finally:
        mc.DEFAULT_SCHEME = saved


if __name__ == "__main__":
    main()
