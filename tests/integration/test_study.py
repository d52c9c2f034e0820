"""The sweep engine (granmix.study.cases): case ids, grids, resume after a kill, failures,
executors."""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import granmix as gm
from granmix import ParameterError, Parameters, Solver
from granmix.study.cases import Case, grid_cases, run_sweep

ID_RE = re.compile(r"^[0-9a-f]{16}$")
SCALARS = ("Pe", "S_inf", "delta_m", "tau_m", "tau_m_hat")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _finished(runs: Path) -> dict[str, Path]:
    """id -> path of every finished result file (``<id>.nc``, not hidden, not temporary)."""
    return {p.stem: p for p in runs.glob("*.nc") if not p.name.startswith(".")}


def _wait_for(predicate, timeout: float, what: str, proc: subprocess.Popen | None = None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            return predicate()
        time.sleep(0.005)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


# --------------------------------------------------------------------------------- case ids
BASE = Case(Parameters(size_ratio=2.0), ic="stable", nz=100, solver=Solver(), t_end=None)

VARIANTS = {
    "size_ratio": Case(Parameters(size_ratio=2.5), "stable", 100, Solver(), None),
    "small_fraction": Case(
        Parameters(size_ratio=2.0, small_fraction=0.3), "stable", 100, Solver(), None
    ),
    "closure": Case(Parameters(size_ratio=2.0, closure="constant"), "stable", 100, Solver(), None),
    "ic": Case(Parameters(size_ratio=2.0), "unstable", 100, Solver(), None),
    "nz": Case(Parameters(size_ratio=2.0), "stable", 101, Solver(), None),
    "method": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(method="Radau"), None),
    "rtol": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(rtol=1e-7), None),
    "atol": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(atol=1e-10), None),
    "steady_tol": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(steady_tol=1e-9), None),
    "max_steps": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(max_steps=1000), None),
    "t_max_diff": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(t_max_diff=50.0), None),
    "n_out": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(n_out=51), None),
    "t_end": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(), 10.0),
    "t_end_value": Case(Parameters(size_ratio=2.0), "stable", 100, Solver(), 20.0),
}


def test_case_id_equal_for_separately_built_equal_cases():
    a = Case(
        Parameters(size_ratio=2.0, p0=1000.0),
        ic="stable",
        nz=100,
        solver=Solver(method="EXTRAP", rtol=1e-6),
        t_end=None,
    )
    b = Case(
        Parameters.from_mapping({"p0": "1000", "size_ratio": 2}),
        "stable",
        np.int64(100),
        Solver(rtol=1e-6, method="EXTRAP"),
    )
    assert a == b
    assert a.id == b.id == BASE.id
    assert ID_RE.match(a.id)
    # the id is a pure function of the canonical JSON (not of Python's per-process hash)
    text = json.dumps(a.canonical(), sort_keys=True, separators=(",", ":"))
    assert a.id == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert json.loads(json.dumps(a.canonical())) == a.canonical()


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_case_id_changes_with_every_field(name):
    other = VARIANTS[name]
    assert other != BASE
    assert other.id != BASE.id
    assert ID_RE.match(other.id)


def test_case_ids_all_distinct():
    ids = [BASE.id] + [c.id for c in VARIANTS.values()]
    assert len(set(ids)) == len(ids)


@settings(max_examples=50, deadline=None)
@given(st.floats(min_value=1.0, max_value=10.0, allow_nan=False))
def test_case_id_tracks_the_float_value_exactly(r):
    a = Case(Parameters(size_ratio=r))
    assert Case(Parameters(size_ratio=float(repr(r)))).id == a.id
    up = float(np.nextafter(r, np.inf))
    assert Case(Parameters(size_ratio=up)).id != a.id


@pytest.mark.parametrize(
    "a, b",
    [
        (Case(t_end=10), Case(t_end=10.0)),
        (Case(solver=Solver(t_max_diff=1000)), Case(solver=Solver(t_max_diff=1000.0))),
        (Case(solver=Solver(atol=1)), Case(solver=Solver(atol=1.0))),
    ],
    ids=["t_end", "t_max_diff", "atol"],
)
def test_case_id_equal_for_int_and_float_spellings(a, b):
    assert a == b  # dataclass equality: the same case ...
    assert a.id == b.id  # ... must have the same id


def test_grid_cases_is_the_cartesian_product_without_duplicates():
    cases = grid_cases(
        base=Parameters(p0=800.0),
        grid={"size_ratio": [1.5, 2.0, 1.5, "2"], "small_fraction": [0.3, 0.5]},
        ics=("stable", "unstable", "stable"),
        nz=(50, 80),
        methods=("BDF", "Radau", "BDF"),
        solver=Solver(rtol=1e-7),
        t_end=5.0,
    )
    ids = [c.id for c in cases]
    assert len(ids) == len(set(ids))
    assert len(cases) == 2 * 2 * 2 * 2 * 2
    got = {
        (c.params.size_ratio, c.params.small_fraction, c.ic, c.nz, c.solver.method) for c in cases
    }
    want = {
        (r, k, ic, n, m)
        for r in (1.5, 2.0)
        for k in (0.3, 0.5)
        for ic in ("stable", "unstable")
        for n in (50, 80)
        for m in ("BDF", "Radau")
    }
    assert got == want
    for c in cases:
        assert c.params.p0 == 800.0  # the base is kept
        assert c.solver.rtol == 1e-7  # the solver template is kept, only the method varies
        assert c.t_end == 5.0
    # the same grid built again gives the same ids in the same order
    again = grid_cases(
        base=Parameters(p0=800.0),
        grid={"size_ratio": [1.5, 2.0], "small_fraction": [0.3, 0.5]},
        ics=("stable", "unstable"),
        nz=(50, 80),
        methods=("BDF", "Radau"),
        solver=Solver(rtol=1e-7),
        t_end=5.0,
    )
    assert [c.id for c in again] == ids


def test_grid_cases_without_grid_is_one_case_per_start_grid_method():
    cases = grid_cases(ics=("stable", "mixed"), nz=(60,), methods=("BDF",))
    assert [(c.ic, c.nz) for c in cases] == [("stable", 60), ("mixed", 60)]
    assert all(c.params == Parameters() for c in cases)


def test_duplicate_cases_in_a_sweep_run_once(tmp_path):
    c = Case(Parameters(size_ratio=2.0), nz=60)
    res = run_sweep(
        [c, Case(Parameters(size_ratio=2.0), nz=60)], tmp_path, workers=1, progress=False
    )
    assert [o.status for o in res.outcomes] == ["done"]
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == [f"{c.id}.nc"]


# --------------------------------------------------------------------------- resume after kill
KILL_SIZE_RATIOS = [round(1.2 + 0.2 * i, 3) for i in range(16)]
KILL_NZ = 1000

SWEEP_SCRIPT = """
import json, sys
from granmix.study.cases import grid_cases, run_sweep
cases = grid_cases(grid={"size_ratio": json.loads(sys.argv[2])}, nz=[int(sys.argv[3])])
run_sweep(cases, sys.argv[1], workers=2, progress=False)
"""


def _kill_cases() -> list[Case]:
    return grid_cases(grid={"size_ratio": KILL_SIZE_RATIOS}, nz=[KILL_NZ])


def test_resume_after_sigkill_recomputes_only_the_missing_cases(tmp_path):
    cases = _kill_cases()
    all_ids = {c.id for c in cases}
    assert len(all_ids) == len(KILL_SIZE_RATIOS)
    out = tmp_path / "out"
    runs = out / "runs"
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP_SCRIPT)
    log = (tmp_path / "sweep.log").open("w")
    proc = subprocess.Popen(
        [sys.executable, str(script), str(out), json.dumps(KILL_SIZE_RATIOS), str(KILL_NZ)],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        _wait_for(
            lambda: runs.is_dir() and len(_finished(runs)) >= 2, 90, "two finished cases", proc
        )
        still_running = proc.poll() is None
        if still_running:
            os.killpg(proc.pid, signal.SIGKILL)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        log.close()
    assert still_running, (
        "the sweep exited before it was killed:\n" + (tmp_path / "sweep.log").read_text()
    )
    assert proc.returncode == -signal.SIGKILL

    # only complete results or hidden temporaries are left
    finished = _finished(runs)
    leftovers = []
    for p in runs.iterdir():
        if p.name in {f"{cid}.nc" for cid in finished}:
            continue
        m = re.match(r"^\.([0-9a-f]{16})\.nc\..+\.tmp$", p.name)
        assert m, f"unexpected file after the kill: {p.name}"
        assert m.group(1) in all_ids
        leftovers.append((p, m.group(1)))
    assert set(finished) <= all_ids  # ids computed in another process agree
    assert 2 <= len(finished) < len(all_ids), "kill came too late to test resuming"
    print(f"killed with {len(finished)} finished, {len(leftovers)} temporary files left")
    before = {}
    for cid, p in finished.items():
        ds = gm.open_dataset(p)
        assert ds.attrs["case_id"] == cid
        assert np.isfinite(ds["S_inf"].item())
        before[cid] = (p.stat().st_mtime_ns, _sha256(p))

    res = run_sweep(cases, out, workers=2, progress=False)
    assert res.ok, res.summary()
    status = {o.case.id: o.status for o in res.outcomes}
    assert set(status) == all_ids
    assert set(_finished(runs)) == all_ids
    assert {cid for cid, s in status.items() if s == "cached"} == set(before)
    assert {cid for cid, s in status.items() if s == "done"} == all_ids - set(before)
    for _p, cid in leftovers:  # a temporary file never makes a case count as finished
        if cid not in before:
            assert status[cid] == "done"
    for cid, (mtime, digest) in before.items():
        p = runs / f"{cid}.nc"
        assert p.stat().st_mtime_ns == mtime, f"{cid} was rewritten"
        assert _sha256(p) == digest, f"{cid} changed"
    for o in res.outcomes:
        assert o.path == runs / f"{o.case.id}.nc"
        assert gm.open_dataset(o.path).attrs["case_id"] == o.case.id
    # the interrupted sweep's temporary files are gone after the rerun
    assert not list(runs.glob(".*.tmp"))
    # a third run has nothing to do
    res3 = run_sweep(cases, out, workers=2, progress=False)
    assert {o.status for o in res3.outcomes} == {"cached"}


# ------------------------------------------------------------------------------------ failures
GOOD = [Case(Parameters(size_ratio=r), nz=100) for r in (1.5, 2.5)]
BAD = Case(Parameters(size_ratio=2.0), nz=100, solver=Solver(max_steps=3))


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_case_does_not_stop_the_others(tmp_path, workers):
    cases = [GOOD[0], BAD, GOOD[1]]
    runs = tmp_path / "runs"
    res = run_sweep(cases, tmp_path, workers=workers, progress=False)
    assert [o.case.id for o in res.outcomes] == [c.id for c in cases]
    assert [o.status for o in res.outcomes] == ["done", "failed", "done"]
    assert not res.ok
    assert [o.case for o in res.failed] == [BAD]
    assert "maximum number of steps" in res.failed[0].message
    assert res.failed[0].path is None
    summary = res.summary()
    assert "FAILED" in summary and BAD.id in summary and BAD.label() in summary
    assert "1 failed" in summary
    assert len(res.datasets()) == 2
    failed = runs / f"{BAD.id}.failed.json"
    record = json.loads(failed.read_text())
    assert "maximum number of steps" in record["message"]
    assert record["case"] == BAD.canonical()
    assert not (runs / f"{BAD.id}.nc").exists()
    assert set(_finished(runs)) == {c.id for c in GOOD}

    # rerun: the failure is retried (its record rewritten), the finished cases are not rerun
    failed.write_text(json.dumps({"case": {}, "message": "sentinel"}))
    stamps = {
        c.id: ((runs / f"{c.id}.nc").stat().st_mtime_ns, _sha256(runs / f"{c.id}.nc")) for c in GOOD
    }
    res2 = run_sweep(cases, tmp_path, workers=workers, progress=False)
    assert [o.status for o in res2.outcomes] == ["cached", "failed", "cached"]
    assert "maximum number of steps" in json.loads(failed.read_text())["message"]
    for c in GOOD:
        p = runs / f"{c.id}.nc"
        assert (p.stat().st_mtime_ns, _sha256(p)) == stamps[c.id]


def test_a_case_that_failed_once_and_then_succeeds_clears_its_record(tmp_path, monkeypatch):
    import granmix.study.cases as study

    real = study.run_case
    case = GOOD[0]

    def flaky(c):
        if c.id == case.id:
            raise RuntimeError("transient trouble")
        return real(c)

    monkeypatch.setattr(study, "run_case", flaky)
    res = run_sweep([case, GOOD[1]], tmp_path, workers=1, progress=False)
    assert [o.status for o in res.outcomes] == ["failed", "done"]
    assert res.failed[0].message == "RuntimeError: transient trouble"
    failed = tmp_path / "runs" / f"{case.id}.failed.json"
    assert failed.exists()
    monkeypatch.setattr(study, "run_case", real)
    res2 = run_sweep([case, GOOD[1]], tmp_path, workers=1, progress=False)
    assert [o.status for o in res2.outcomes] == ["done", "cached"]
    assert res2.ok
    assert not failed.exists()
    assert gm.open_dataset(res2.outcomes[0].path).attrs["case_id"] == case.id


# --------------------------------------------------------------------------------- executors
EQUIV_CASES = [
    Case(Parameters(size_ratio=1.5), "stable", 100),
    Case(Parameters(size_ratio=2.0), "unstable", 100),
    Case(Parameters(size_ratio=3.0), "mixed", 100),
    Case(Parameters(size_ratio=2.0, small_fraction=0.3), "stable", 80, Solver(method="Radau")),
    Case(Parameters(size_ratio=2.5), "unstable", 100, t_end=0.5),
]


def _assert_same_results(ref: list, other: list) -> None:
    assert len(ref) == len(other) == len(EQUIV_CASES)
    for a, b, case in zip(ref, other, EQUIV_CASES, strict=True):
        assert a.attrs["case_id"] == b.attrs["case_id"] == case.id
        for name in ("t", "z", "phi_s", "S"):
            assert a[name].shape == b[name].shape, name
            np.testing.assert_allclose(
                b[name].values,
                a[name].values,
                rtol=0,
                atol=1e-12,
                err_msg=f"{name} of {case.label()}",
            )
        for name in SCALARS:
            np.testing.assert_allclose(
                b[name].item(),
                a[name].item(),
                rtol=0,
                atol=1e-12,
                err_msg=f"{name} of {case.label()}",
            )


@pytest.fixture(scope="module")
def serial_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    res = run_sweep(EQUIV_CASES, out, workers=1, progress=False)
    assert res.ok, res.summary()
    assert {o.status for o in res.outcomes} == {"done"}
    return res.datasets()


def test_process_pool_gives_the_same_results_as_in_process(serial_results, tmp_path):
    res = run_sweep(EQUIV_CASES, tmp_path / "pool", workers=2, progress=False)
    assert res.ok, res.summary()
    assert {o.status for o in res.outcomes} == {"done"}
    _assert_same_results(serial_results, res.datasets())


def test_dask_local_cluster_gives_the_same_results_as_in_process(serial_results, tmp_path):
    pytest.importorskip("distributed")
    res = run_sweep(EQUIV_CASES, tmp_path / "dask", workers=2, scheduler="local", progress=False)
    assert res.ok, res.summary()
    assert {o.status for o in res.outcomes} == {"done"}
    assert [o.case.id for o in res.outcomes] == [c.id for c in EQUIV_CASES]
    _assert_same_results(serial_results, res.datasets())


# --------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("workers", [-1, -4])
def test_negative_workers_is_a_parameter_error(tmp_path, workers):
    with pytest.raises(ParameterError, match="workers"):
        run_sweep([GOOD[0]], tmp_path, workers=workers, progress=False)
    runs = tmp_path / "runs"
    assert not runs.exists() or not _finished(runs)


def test_zero_workers_is_a_parameter_error(tmp_path):
    with pytest.raises(ParameterError, match="workers"):
        run_sweep([GOOD[0]], tmp_path, workers=0, progress=False)


def test_unreachable_scheduler_is_a_parameter_error_quickly(tmp_path):
    pytest.importorskip("distributed")
    t0 = time.monotonic()
    with pytest.raises(ParameterError, match=r"cannot reach the scheduler 'tcp://127\.0\.0\.1:1'"):
        run_sweep([GOOD[0]], tmp_path, workers=2, scheduler="tcp://127.0.0.1:1", progress=False)
    assert time.monotonic() - t0 < 20
    assert not _finished(tmp_path / "runs")


def test_a_run_file_from_an_older_contract_is_computed_again(tmp_path):
    # a file without today's scalars (an older granmix, before tau_seg) is not a finished case
    first = run_sweep([BASE], tmp_path, workers=1, progress=False)
    path = first.outcomes[0].path
    old = gm.open_dataset(path).drop_vars(["tau_seg", "tau_seg_hat", "tau_seg_diff"])
    gm.write_netcdf(old, path)
    again = run_sweep([BASE], tmp_path, workers=1, progress=False)
    assert [o.status for o in again.outcomes] == ["done"]
    assert "tau_seg" in gm.open_dataset(path)
    third = run_sweep([BASE], tmp_path, workers=1, progress=False)
    assert [o.status for o in third.outcomes] == ["cached"]


def test_steady_only_sweep_gives_the_exact_steady_states_without_time_stepping(tmp_path):
    import xarray as xr

    from granmix import Parameters, exact_steady_state, make_closure
    from granmix.cli import main

    cfg = tmp_path / "s.toml"
    cfg.write_text(
        "[sweep]\nic = ['stable', 'unstable']\n[sweep.grid]\nsize_ratio = [1.5, 3.0]\n"
        "p0 = [500.0, 1000.0]\n"
    )
    out = tmp_path / "res"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--config", str(cfg), "--out", str(out), "--steady-only", "--quiet"])
    assert exc.value.code == 0
    assert not (out / "runs").exists()  # nothing was time-stepped
    ds = xr.open_dataset(out / "sweep.nc")
    assert ds.sizes["case"] == 8 and "phi_s_exact" in ds
    for i in range(8):
        p = Parameters(size_ratio=float(ds["size_ratio"][i]), p0=float(ds["p0"][i]))
        exact = exact_steady_state(make_closure(p))
        assert float(ds["S_inf_exact"][i]) == pytest.approx(exact.S_inf, rel=1e-10)
        assert float(ds["delta_m_exact"][i]) == pytest.approx(exact.mixing_layer()[2], rel=1e-8)
    assert (out / "summary.csv").read_text().count("\n") == 9
    assert (out / "sweep.png").exists()


def test_steady_batch_without_profiles():
    from granmix import Parameters, steady_batch

    ds = steady_batch([Parameters(), Parameters(size_ratio=3.0)], profiles=False)
    assert "phi_s" not in ds and ds["S_inf"].shape == (2,)
