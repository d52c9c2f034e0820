"""Sweeps through the chunked store against the batch engine's bare compute, side by side.

Run by hand:  python benchmarks/bench_sweep_store.py [--big] [--dask N [--dask-only]] [--rounds N]

1. A 2000-case sweep (40 R_d x 25 p0 x both starts, nz = 250): ``granmix sweep --no-figures``
   end to end (a fresh process: import, compute, store, sweep.nc, summary.csv), and the same
   job in this (warm) process, against ``simulate_batch`` of the same cases in this process;
   the bytes per case on disk (target: end to end <= 1.3x the compute, <= 20 kB a case).
2. ``granmix reproduce --no-figures`` (164 cases on three grids) against ``simulate_batch`` of
   those cases (target <= 10x), and with figures (target: at most 3 s more); ``--rounds N``
   alternates the two N times (fresh folders) and prints the medians, the spread and the load,
   then the figure phase alone in this process (``make_figures`` on the study written, in one
   process and in two, alternated: wall and CPU time, the forked child's CPU included, the
   matplotlib import apart), which other jobs on the machine disturb less.
3. Linear cost: the in-process sweep of 10^3 cases and (``--big``) 10^4 cases, per case.
4. ``--dask N``: N transient cases (the issue asks 10^5) through a dask LocalCluster of 2
   workers: wall time, cases per second per worker, peak memory of the process tree (summed
   over its processes, sampled every 0.2 s, split into the main process and the workers, and
   after the cluster closed; target <= 2 GB), bytes per case on disk. ``--dask-only``: that alone
   (``--dask 100000 --dask-only`` is the issue's target run).

Every ratio is measured in this one run. The machine may be shared: the figures printed say how
loaded it was only through the baseline measured beside them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from _common import header

import granmix as gm
from granmix.study.cases import grid_cases
from granmix.study.jobs import sweep
from granmix.study.paper import convergence_cases, lithostatic_cases, paper_cases

RD = [round(1.1 + 0.1 * i, 1) for i in range(40)]


def sweep_config(path: Path, n_p0: int, n_rd: int = 40) -> Path:
    p0 = np.geomspace(200.0, 5000.0, n_p0)
    rd = np.linspace(1.1, 5.0, n_rd)
    path.write_text(
        "[sweep]\nic = ['stable', 'unstable']\nnz = [250]\n[sweep.grid]\n"
        f"size_ratio = [{', '.join(f'{r:.6g}' for r in rd)}]\n"
        f"p0 = [{', '.join(f'{p:.6g}' for p in p0)}]\n"
    )
    return path


def cases_of(config: Path) -> list[gm.Case]:
    from granmix.study.jobs import load_sweep_config

    return load_sweep_config(config)


def batch_compute(cases: list[gm.Case]) -> float:
    """simulate_batch of the cases, one call per grid, in this process [s]."""
    by_nz: dict[int, list[gm.Case]] = {}
    for c in cases:
        by_nz.setdefault(c.nz, []).append(c)
    t0 = time.perf_counter()
    for nz, group in by_nz.items():
        gm.simulate_batch([c.params for c in group], [c.ic for c in group], nz=nz)
    return time.perf_counter() - t0


def cli(*args: str) -> float:
    """Wall time of ``granmix ARGS`` in a fresh process [s]."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "granmix.cli", *args], check=True)
    return time.perf_counter() - t0


def folder_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def tree_parts(pid: int) -> tuple[int, int, int]:
    """(resident bytes of ``pid`` itself, of its descendants, number of descendants)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    page = os.sysconf("SC_PAGE_SIZE")
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(entry))
        rss[int(entry)] = int(fields[21]) * page
    rest, n, todo = 0, 0, list(children.get(pid, []))
    while todo:
        p = todo.pop()
        rest, n = rest + rss.get(p, 0), n + 1
        todo += children.get(p, [])
    return rss.get(pid, 0), rest, n


def load() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def dask_run(tmp: Path, n_cases: int) -> None:
    """``granmix sweep --scheduler local --workers 2`` of ``n_cases`` transient cases (40 R_d x
    p0 x both starts, nz = 250, EXTRAP to steady state) in a fresh process: wall time, cases per
    second per worker, peak resident memory of the process tree (sampled every 0.2 s: the main
    process with the scheduler and nannies, the workers; while the cluster computes and after,
    while sweep.nc and summary.csv are written), bytes per case on disk."""
    n_p0 = max(1, n_cases // 80)
    cfg = sweep_config(tmp / "dask.toml", n_p0)
    n = 80 * n_p0
    out = tmp / "dask"
    cmd = [sys.executable, "-m", "granmix.cli", "sweep", "--config", str(cfg), "--out", str(out)]
    cmd += ["--no-figures", "--scheduler", "local", "--workers", "2"]
    print(f"\n-- {n} transient cases on a dask LocalCluster of 2 workers")
    print(f"load at start: {load()}", flush=True)
    peak = {"tree": 0, "main": 0, "workers": 0, "tree_after": 0}
    marks: dict[str, float] = {}
    samples: list[tuple[float, int, int]] = []  # (t, main, workers) every 0.2 s
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)

    def watch() -> None:
        seen_workers = False
        while proc.poll() is None:
            main_rss, rest, n_children = tree_parts(proc.pid)
            peak["tree"] = max(peak["tree"], main_rss + rest)
            peak["main"] = max(peak["main"], main_rss)
            peak["workers"] = max(peak["workers"], rest)
            samples.append((time.perf_counter() - t0, main_rss, rest))
            if n_children >= 2:
                seen_workers = True
            elif seen_workers:  # the cluster is closed: writing sweep.nc, summary.csv
                marks.setdefault("cluster_closed", time.perf_counter() - t0)
                peak["tree_after"] = max(peak["tree_after"], main_rss + rest)
            time.sleep(0.2)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    proc.wait()
    t = time.perf_counter() - t0
    thread.join()
    closed = marks.get("cluster_closed", float("nan"))
    gb = 2**30
    print(f"load at end: {load()}")
    print(
        f"wall {t:.1f} s ({1e3 * t / n:.2f} ms a case), {n / t / 2:.1f} cases/s per worker "
        f"end to end; cluster closed at {closed:.1f} s ({n / closed / 2:.1f} cases/s per worker "
        f"to then), exit {proc.returncode}"
    )
    print(
        f"peak memory of the process tree {peak['tree'] / gb:.2f} GB (target <= 2 GB): main "
        f"process (client, scheduler, nannies) {peak['main'] / gb:.2f} GB, its children (the "
        f"workers) {peak['workers'] / gb:.2f} GB; after the cluster closed (sweep.nc, "
        f"summary.csv) {peak['tree_after'] / gb:.2f} GB"
    )
    if samples:  # is the memory flat in the number of cases done? ten moments of the run
        picks = [samples[round(k * (len(samples) - 1) / 10)] for k in range(11)]
        print(
            "memory over the run (t s: main + workers GB): "
            + ", ".join(f"{t:.0f}: {m / gb:.2f} + {w / gb:.2f}" for t, m, w in picks)
        )
    whole = folder_bytes(out)
    print(
        f"bytes per case: store {folder_bytes(out / 'store.zarr') / n:,.0f} B, whole folder "
        f"{whole / n:,.0f} B (sweep.nc {(out / 'sweep.nc').stat().st_size / n:,.0f} B, "
        f"summary.csv {(out / 'summary.csv').stat().st_size / n:,.0f} B)"
    )


def _cpu() -> float:
    """CPU time of this process and of its children that have ended [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def figure_phase(study_nc: Path, out: Path, rounds: int) -> None:
    """``make_figures`` alone in this process, in one process (``processes=1``) and in two (this
    one and a forked child, the default where possible), alternated: wall and CPU time per
    round, the child's CPU included (the first round pays the font caches; the matplotlib
    import is timed apart)."""
    from granmix import open_dataset

    study = open_dataset(study_nc).load()
    t0, c0 = time.perf_counter(), _cpu()
    import matplotlib.pyplot  # noqa: F401

    t_imp, c_imp = time.perf_counter() - t0, _cpu() - c0
    from granmix.figures.paper import make_figures
    from granmix.figures.split import split_processes

    print(f"\n-- the figure phase in this process (import matplotlib.pyplot: wall {t_imp:.2f} s, "
          f"CPU {c_imp:.2f} s); two processes possible here: {split_processes() > 0}")  # fmt: skip
    walls: dict[int, list[float]] = {1: [], 2: []}
    cpus: dict[int, list[float]] = {1: [], 2: []}
    for r in range(max(rounds, 2)):
        for procs in (1, 2):
            t0, c0 = time.perf_counter(), _cpu()
            make_figures(study, out / f"{r}-{procs}", processes=procs)
            walls[procs].append(time.perf_counter() - t0)
            cpus[procs].append(_cpu() - c0)
            print(f"make_figures round {r + 1}, {procs} process(es): wall "
                  f"{walls[procs][-1]:5.2f} s, CPU {cpus[procs][-1]:5.2f} s")  # fmt: skip
    for procs in (1, 2):
        wall, cpu = statistics.median(walls[procs]), statistics.median(cpus[procs])
        print(f"{procs} process(es): median wall {wall:.2f} s, median CPU {cpu:.2f} s")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--big", action="store_true", help="also 10^4 cases for the linear cost")
    ap.add_argument("--dask", type=int, default=0, help="N cases through a 2-worker cluster")
    ap.add_argument("--skip-2000", action="store_true")
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--skip-linear", action="store_true")
    ap.add_argument("--rounds", type=int, default=1, help="reproduce with/without figures N times")
    ap.add_argument("--dask-only", action="store_true", help="only the --dask N run")
    args = ap.parse_args()
    if args.dask_only:
        tmp = Path(tempfile.mkdtemp(prefix="granmix-bench-store-"))
        header("a transient sweep on a 2-worker dask LocalCluster")
        dask_run(tmp, args.dask)
        print(f"\n(outputs left in {tmp})")
        return
    header("sweeps through the chunked store vs the batch engine")
    tmp = Path(tempfile.mkdtemp(prefix="granmix-bench-store-"))
    warm = grid_cases(grid={"size_ratio": [1.5, 2.0]}, nz=[250])
    batch_compute(warm)  # compile / load the kernels outside the timings

    if not args.skip_2000:
        cfg = sweep_config(tmp / "s2000.toml", 25)
        cases = cases_of(cfg)
        n = len(cases)
        t_batch = batch_compute(cases)
        t_cli = cli(
            "sweep", "--config", str(cfg), "--out", str(tmp / "s2000"), "--quiet", "--no-figures"
        )
        t0 = time.perf_counter()
        sweep(cfg, tmp / "s2000-api", progress=False, figures=False, cases=cases)
        t_api = time.perf_counter() - t0
        t_batch2 = batch_compute(cases)  # again after, to see the machine's drift
        store = folder_bytes(tmp / "s2000" / "store.zarr") / n
        whole = folder_bytes(tmp / "s2000") / n
        base = min(t_batch, t_batch2)
        print(f"\n-- {n}-case sweep, nz = 250")
        print(f"simulate_batch compute (this process)   {t_batch:7.2f} s, again {t_batch2:.2f} s")
        print(
            f"granmix sweep --no-figures (fresh proc) {t_cli:7.2f} s   ratio {t_cli / base:5.2f}x"
            "  (target <= 1.3x)"
        )
        print(
            f"jobs.sweep in this process (warm)       {t_api:7.2f} s   ratio {t_api / base:5.2f}x"
        )
        print(
            f"bytes per case: store {store:,.0f} B, whole folder (sweep.nc, summary.csv too) "
            f"{whole:,.0f} B  (target <= 20 kB)"
        )

    if not args.skip_reproduce:
        cases = paper_cases() + convergence_cases() + lithostatic_cases()
        t_batch = batch_compute(cases)
        nofig, fig = [], []
        for r in range(args.rounds):  # alternated, each in a fresh folder
            nofig.append(cli("reproduce", "--out", str(tmp / f"rep{r}"), "--quiet", "--no-figures"))
            fig.append(cli("reproduce", "--out", str(tmp / f"rep-fig{r}"), "--quiet"))
            if args.rounds > 1:
                n, f = nofig[-1], fig[-1]
                print(f"round {r + 1}: --no-figures {n:6.2f} s, with figures {f:6.2f} s "
                      f"({f - n:+.2f} s)   load {os.getloadavg()[0]:.2f}")  # fmt: skip
        t_nofig, t_fig = statistics.median(nofig), statistics.median(fig)
        t_batch2 = batch_compute(cases)
        base = min(t_batch, t_batch2)
        print(f"\n-- granmix reproduce ({len(cases)} cases: nz = 250, 500, 1000)")
        print(f"simulate_batch compute (this process)   {t_batch:7.2f} s, again {t_batch2:.2f} s")
        print(
            f"granmix reproduce --no-figures          {t_nofig:7.2f} s   "
            f"ratio {t_nofig / base:5.2f}x  (target <= 10x)"
        )
        print(
            f"granmix reproduce (with figures)        {t_fig:7.2f} s   "
            f"{t_fig - t_nofig:+.2f} s for the figures (target <= +3 s)"
        )
        if args.rounds > 1:
            extra = [f - n for f, n in zip(fig, nofig, strict=True)]
            print(
                f"over {args.rounds} rounds: --no-figures median {t_nofig:.2f} s "
                f"({min(nofig):.2f} .. {max(nofig):.2f}), with figures median {t_fig:.2f} s "
                f"({min(fig):.2f} .. {max(fig):.2f}); figures add {min(extra):+.2f} .. "
                f"{max(extra):+.2f} s a round; load average {os.getloadavg()}"
            )
        print(
            f"store bytes per case {folder_bytes(tmp / 'rep0' / 'store.zarr') / len(cases):,.0f} B"
            " (two R_d = 2 runs keep their phi_s fields)"
        )
        figure_phase(tmp / "rep0" / "study.nc", tmp / "figs", args.rounds)

    if args.skip_linear:
        print(f"\n(outputs left in {tmp})")
        return

    print("\n-- linear cost (jobs.sweep in this process, no figures)")
    sizes = [(20, 25), (40, 125)] if args.big else [(20, 25)]  # 10^3 and 10^4 cases
    for n_rd, n_p0 in sizes:
        cfg = sweep_config(tmp / f"lin{n_rd * n_p0}.toml", n_p0, n_rd)
        cases = cases_of(cfg)
        t_batch = batch_compute(cases)
        t0 = time.perf_counter()
        sweep(cfg, tmp / f"lin{len(cases)}", progress=False, figures=False, cases=cases)
        t = time.perf_counter() - t0
        print(
            f"{len(cases):6d} cases: sweep {t:7.2f} s = {1e3 * t / len(cases):.2f} ms a case; "
            f"simulate_batch {t_batch:7.2f} s; ratio {t / t_batch:.2f}x"
        )

    if args.dask:
        dask_run(tmp, args.dask)
    print(f"\n(outputs left in {tmp})")


if __name__ == "__main__":
    main()
