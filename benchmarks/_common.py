"""Shared helpers for the benchmarks (not part of the package)."""

from __future__ import annotations

import platform
import statistics
import time

import granmix as gm
from granmix.study.paper import PAPER_SIZE_RATIOS


def header(title: str) -> None:
    import numba

    print(f"== {title}")
    print(
        f"granmix {gm.__version__}, Python {platform.python_version()}, {platform.machine()}, "
        f"numba threads {numba.get_num_threads()}, {time.strftime('%Y-%m-%d')}"
    )


def paper_study() -> tuple[list[gm.Parameters], list[str]]:
    params, ics = [], []
    for ic in ("stable", "unstable"):
        for r in PAPER_SIZE_RATIOS[ic]:
            params.append(gm.Parameters(size_ratio=float(r)))
            ics.append(ic)
    return params, ics


def best_of(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), out
