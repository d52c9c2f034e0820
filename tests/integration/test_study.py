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
from granmix.io.store import CaseStore, Committed
from granmix.study.cases import Case, grid_cases, run_sweep

ID_RE = re.compile(r"^[0-9a-f]{16}$")
SCALARS = ("Pe", "S_inf", "delta_m", "tau_m", "tau_m_hat")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _finished(out: Path) -> dict[str, Committed]:
    """id -> commit of every finished case in ``out/store.zarr`` (none without a store)."""
    store = out / "store.zarr"
    if not store.is_dir():
        return {}
    return {k: c for k, c in CaseStore(store).committed().items() if c.status == "done"}


def _records(out: Path) -> dict[str, str]:
    """name -> sha256 of every commit record."""
    return {p.name: _sha256(p) for p in (out / "store.zarr" / "commits").glob("*.json")}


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
    assert list(CaseStore(tmp_path / "store.zarr").committed()) == [c.id]


# --------------------------------------------------------------------------- resume after kill
KILL_SIZE_RATIOS = [round(1.2 + 0.2 * i, 3) for i in range(16)]
KILL_NZ = 1000

SWEEP_SCRIPT = """
import json, sys
from granmix.study.cases import grid_cases, run_sweep
cases = grid_cases(grid={"size_ratio": json.loads(sys.argv[2])}, nz=[int(sys.argv[3])])
run_sweep(cases, sys.argv[1], workers=2, progress=False, chunk_size=1)
"""


def wait_until_free(out: Path, timeout: float = 20.0) -> None:
    """Wait until the killed sweep's processes (pool workers hold the folder's lock, inherited
    when they were forked) are gone."""
    import fcntl

    def free() -> bool:
        fd = os.open(out / ".granmix.lock", os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        finally:
            os.close(fd)
        return True

    _wait_for(free, timeout, "the killed sweep's workers to exit")


def _kill_cases() -> list[Case]:
    return grid_cases(grid={"size_ratio": KILL_SIZE_RATIOS}, nz=[KILL_NZ])


def test_resume_after_sigkill_recomputes_only_the_missing_cases(tmp_path):
    cases = _kill_cases()
    all_ids = {c.id for c in cases}
    assert len(all_ids) == len(KILL_SIZE_RATIOS)
    out = tmp_path / "out"
    script = tmp_path / "sweep.py"
    script.write_text(SWEEP_SCRIPT)
    log = (tmp_path / "sweep.log").open("w")
    proc = subprocess.Popen(
        [sys.executable, str(script), str(out), json.dumps(KILL_SIZE_RATIOS), str(KILL_NZ)],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    commits = out / "store.zarr" / "commits"
    try:
        _wait_for(
            lambda: commits.is_dir() and len(list(commits.glob("0*.json"))) >= 2,
            90,
            "two committed chunks",
            proc,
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

    # the store opens with the committed cases only; ids computed in another process agree
    finished = _finished(out)
    assert set(finished) <= all_ids
    assert 2 <= len(finished) < len(all_ids), "kill came too late to test resuming"
    print(f"killed with {len(finished)} finished")
    tables = gm.open_store(out / "store.zarr")
    before = tables[KILL_NZ].load()
    assert set(before["case"].values) == set(finished)
    assert np.isfinite(before["S_inf"].values).all()
    records = _records(out)

    wait_until_free(out)
    res = run_sweep(cases, out, workers=2, progress=False, chunk_size=1)
    assert res.ok, res.summary()
    status = {o.case.id: o.status for o in res.outcomes}
    assert set(status) == all_ids
    assert set(_finished(out)) == all_ids
    assert {cid for cid, s in status.items() if s == "cached"} == set(finished)
    assert {cid for cid, s in status.items() if s == "done"} == all_ids - set(finished)
    # what was committed before is neither rewritten nor changed
    after = _records(out)
    assert {k: after[k] for k in records} == records
    again = gm.open_store(out / "store.zarr")[KILL_NZ]
    again = again.set_index(case="case").sel(case=before["case"].values)
    for name in ("S_inf", "S", "phi_s_final"):
        np.testing.assert_array_equal(again[name].values, before[name].values)
    for o in res.outcomes:
        assert o.path == out / "store.zarr"
    # the interrupted sweep's temporary files are gone after the rerun
    assert not list(out.rglob(".*.tmp")) and not list(out.rglob("*.partial"))
    # a third run has nothing to do
    res3 = run_sweep(cases, out, workers=2, progress=False)
    assert {o.status for o in res3.outcomes} == {"cached"}


# ------------------------------------------------------------------------------------ failures
GOOD = [Case(Parameters(size_ratio=r), nz=100) for r in (1.5, 2.5)]
BAD = Case(Parameters(size_ratio=2.0), nz=100, solver=Solver(max_steps=3))


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_case_does_not_stop_the_others(tmp_path, workers):
    cases = [GOOD[0], BAD, GOOD[1]]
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
    committed = CaseStore(tmp_path / "store.zarr").committed()
    assert committed[BAD.id].status == "failed"
    assert "maximum number of steps" in committed[BAD.id].message
    assert set(_finished(tmp_path)) == {c.id for c in GOOD}

    # rerun: the failure is retried (a new record), the finished cases are not rerun
    records = _records(tmp_path)
    res2 = run_sweep(cases, tmp_path, workers=workers, progress=False)
    assert [o.status for o in res2.outcomes] == ["cached", "failed", "cached"]
    after = _records(tmp_path)
    assert {k: after[k] for k in records} == records and len(after) == len(records) + 1
    new = CaseStore(tmp_path / "store.zarr").committed()[BAD.id]
    assert new.seq > committed[BAD.id].seq and "maximum number of steps" in new.message
    for c in GOOD:
        assert new_row(tmp_path, c) == committed[c.id]


def new_row(out: Path, case: Case) -> Committed:
    return CaseStore(out / "store.zarr").committed()[case.id]


def test_a_case_that_failed_once_and_then_succeeds_clears_its_record(tmp_path, monkeypatch):
    import granmix.study.chunks as chunks

    real = chunks.run_one
    case = GOOD[0]

    def flaky(c, fields=False):
        if c.id == case.id:
            raise RuntimeError("transient trouble")
        return real(c, fields)

    def no_batch(*args, **kwargs):
        raise RuntimeError("no batch today")

    monkeypatch.setattr(chunks, "run_one", flaky)
    monkeypatch.setattr(chunks, "compact_batch", no_batch)
    res = run_sweep([case, GOOD[1]], tmp_path, workers=1, progress=False)
    assert [o.status for o in res.outcomes] == ["failed", "done"]
    assert res.failed[0].message == "RuntimeError: transient trouble"
    assert new_row(tmp_path, case).status == "failed"
    monkeypatch.undo()
    res2 = run_sweep([case, GOOD[1]], tmp_path, workers=1, progress=False)
    assert [o.status for o in res2.outcomes] == ["done", "cached"]
    assert res2.ok
    assert new_row(tmp_path, case).status == "done"
    assert res2.datasets()[0].attrs["case_id"] == case.id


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
        for name in ("t_hat", "z_hat", "phi_s_final", "phi_s_exact", "S"):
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


def test_process_pool_gives_the_same_results_as_in_process(serial_results, tmp_path, monkeypatch):
    import granmix.study.cases as cases

    monkeypatch.setattr(cases, "POLL_SECONDS", 0.01)  # waits that time out, and go on waiting
    res = run_sweep(EQUIV_CASES, tmp_path / "pool", workers=2, progress=False)
    assert res.ok, res.summary()
    assert {o.status for o in res.outcomes} == {"done"}
    _assert_same_results(serial_results, res.datasets())


def test_dask_local_cluster_gives_the_same_results_as_in_process(
    serial_results, tmp_path, monkeypatch
):
    pytest.importorskip("distributed")
    import granmix.study.cases as cases

    monkeypatch.setattr(cases, "POLL_SECONDS", 0.01)  # waits that time out, and go on waiting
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
    assert not _finished(tmp_path)


def test_zero_workers_is_a_parameter_error(tmp_path):
    with pytest.raises(ParameterError, match="workers"):
        run_sweep([GOOD[0]], tmp_path, workers=0, progress=False)


def test_unreachable_scheduler_is_a_parameter_error_quickly(tmp_path):
    pytest.importorskip("distributed")
    t0 = time.monotonic()
    with pytest.raises(ParameterError, match=r"cannot reach the scheduler 'tcp://127\.0\.0\.1:1'"):
        run_sweep([GOOD[0]], tmp_path, workers=2, scheduler="tcp://127.0.0.1:1", progress=False)
    assert time.monotonic() - t0 < 20
    assert not _finished(tmp_path)


def test_a_case_committed_without_its_field_is_computed_again_when_it_is_asked_for(tmp_path):
    # a result without what the sweep now needs (here: the phi_s field) is not a finished case
    first = run_sweep([BASE], tmp_path, workers=1, progress=False)
    assert "phi_s" not in first.tables()[BASE.nz]
    again = run_sweep([BASE], tmp_path, workers=1, progress=False, save_fields=True)
    assert [o.status for o in again.outcomes] == ["done"]
    field = again.tables()[BASE.nz]["phi_s"]
    assert field.dims == ("case", "t_hat", "z_hat") and np.isfinite(field.values).all()
    np.testing.assert_allclose(field.values[0, -1], again.tables()[BASE.nz]["phi_s_final"][0])
    third = run_sweep([BASE], tmp_path, workers=1, progress=False, save_fields=True)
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
    assert not (out / "store.zarr").exists()  # nothing was time-stepped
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
