"""The sweep store (granmix.io.store) under stress: kills at every stage of a commit, two
sweeps on one folder, a failing case inside a chunk, a full disk and a read-only folder."""

from __future__ import annotations

import csv
import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import granmix as gm
from granmix.cli import main
from granmix.io.store import KILL_HOOK, CaseStore

NZ = 60
CONFIG = (
    "[sweep]\nic = ['stable', 'unstable']\nnz = [60]\n"
    "[sweep.grid]\nsize_ratio = [1.5, 2.0, 2.5]\np0 = [500.0, 1000.0]\n"
)  # 12 cases: 4 chunks of 3
CHUNK = "3"


def _sweep_args(cfg: Path, out: Path) -> list[str]:
    return ["sweep", "--config", str(cfg), "--out", str(out), "--workers", "1", "--quiet"] + [
        "--no-figures",
        "--chunk-size",
        CHUNK,
    ]


def _run_cli(args: list[str]) -> int:
    with pytest.raises(SystemExit) as exc:
        main(args)
    return int(exc.value.code or 0)


def _spawn(args: list[str], hook: str) -> subprocess.Popen:
    env = {**os.environ, KILL_HOOK: hook}
    return subprocess.Popen(
        [sys.executable, "-m", "granmix.cli", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def _summary(out: Path) -> list[dict[str, str]]:
    with open(out / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop("wall_time_s")  # the only column that depends on the machine's load
    return rows


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    cfg = tmp_path_factory.mktemp("cfg") / "s.toml"
    cfg.write_text(CONFIG)
    return cfg


@pytest.fixture(scope="module")
def clean(config, tmp_path_factory) -> Path:
    """An uninterrupted sweep."""
    out = tmp_path_factory.mktemp("clean")
    assert _run_cli(_sweep_args(config, out)) == 0
    return out


def _committed_chunks(out: Path) -> int:
    return len(list((out / "store.zarr" / "commits").glob("0*.json")))


@pytest.mark.parametrize(
    "stage, chunks_left",
    [("mid-rows", 1), ("before-record", 1), ("in-record", 1), ("after-record", 2)],
)
def test_a_kill_at_any_stage_of_a_commit_leaves_a_store_that_opens_and_resumes(
    stage, chunks_left, config, clean, tmp_path
):
    out = tmp_path / "res"
    proc = _spawn(_sweep_args(config, out), f"{stage}:2")  # during the 2nd chunk's commit
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == -signal.SIGKILL, err
    assert f"granmix-test-hook {stage} 2" in err
    # the store opens, with exactly the chunks committed before the kill
    assert _committed_chunks(out) == chunks_left
    tables = gm.open_store(out / "store.zarr")
    assert tables[NZ].sizes["case"] == 3 * chunks_left
    assert np.isfinite(tables[NZ]["S_inf"].values).all()
    assert not (out / "sweep.nc").exists()
    # the rerun computes only the missing cases and gives the uninterrupted run's results
    assert _run_cli(_sweep_args(config, out)) == 0
    assert _committed_chunks(out) == 4
    with xr.open_dataset(out / "sweep.nc") as got, xr.open_dataset(clean / "sweep.nc") as want:
        xr.testing.assert_identical(got.load(), want.load())
    assert _summary(out) == _summary(clean)
    assert not list(out.rglob(".*.tmp")) and not list(out.rglob("*.partial"))


def test_a_second_sweep_on_a_folder_in_use_is_refused_and_corrupts_nothing(
    config, clean, tmp_path, capsys
):
    out = tmp_path / "res"
    first = _spawn(_sweep_args(config, out), "before-record:2:sleep")
    try:
        assert first.stderr is not None
        line = first.stderr.readline()  # the first sweep is now inside its 2nd commit
        assert line.startswith("granmix-test-hook before-record 2"), line
        capsys.readouterr()
        assert _run_cli(_sweep_args(config, out)) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is in use by another granmix" in err[0], err
        assert f"pid {first.pid}" in err[0]
    finally:
        first.kill()
        first.communicate(timeout=30)
    assert _committed_chunks(out) == 1
    assert _run_cli(_sweep_args(config, out)) == 0
    with xr.open_dataset(out / "sweep.nc") as got, xr.open_dataset(clean / "sweep.nc") as want:
        xr.testing.assert_identical(got.load(), want.load())


def test_a_failing_case_in_a_chunk_is_recorded_and_the_others_kept(tmp_path, monkeypatch):
    import granmix.study.chunks as chunks
    from granmix import Parameters
    from granmix.study.cases import Case, run_sweep

    cases = [Case(Parameters(size_ratio=r), "stable", NZ) for r in (1.5, 2.0, 2.5)]
    bad = cases[1]
    real_batch, real_one = chunks.compact_batch, chunks.run_one

    def batch(params, ics, nz, solver=None):
        res = real_batch(params, ics, nz, solver)
        for k, p in enumerate(params):
            if p == bad.params:
                res.fail(k, "the batch engine stopped with status 'non_finite'")
        return res

    def one(case, fields=False):
        if case.id == bad.id:
            raise gm.SolverError("non-finite phi_s at t_D=0.1")
        return real_one(case, fields)

    monkeypatch.setattr(chunks, "compact_batch", batch)
    monkeypatch.setattr(chunks, "run_one", one)
    res = run_sweep(cases, tmp_path, workers=1, progress=False)
    assert [o.status for o in res.outcomes] == ["done", "failed", "done"]
    assert res.failed[0].message == "SolverError: non-finite phi_s at t_D=0.1"
    (record,) = (tmp_path / "store.zarr" / "commits").glob("0*.json")  # one chunk
    committed = CaseStore(tmp_path / "store.zarr").committed()
    assert committed[bad.id].status == "failed" and "non-finite" in committed[bad.id].message
    table = res.tables()[NZ]
    assert list(table["case"].values) == [cases[0].id, cases[2].id]
    assert np.isfinite(table["S_inf"].values).all()
    # the good cases agree with a sweep without the failing one
    alone = run_sweep([cases[0], cases[2]], tmp_path / "alone", workers=1, progress=False)
    np.testing.assert_array_equal(alone.tables()[NZ]["S"].values, table["S"].values)


@pytest.mark.parametrize(
    "code, reason",
    [(errno.ENOSPC, "No space left on device"), (errno.EROFS, "Read-only file system")],
    ids=["disk-full", "read-only"],
)
@pytest.mark.parametrize("where", ["rows", "record"])
def test_a_full_disk_or_read_only_folder_is_one_line_and_nothing_half_written(
    code, reason, where, config, clean, tmp_path, monkeypatch, capsys
):
    import zarr.storage._local as local

    import granmix.io.store as store

    out = tmp_path / "res"
    calls = {"n": 0}

    def fail(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    if where == "rows":  # every Zarr chunk file, after the first chunk's commit
        real_put = local._put

        def put(path, value, exclusive=False):
            if _committed_chunks(out) >= 1 and "/c/" in str(path):
                fail()
            return real_put(path, value, exclusive=exclusive)

        monkeypatch.setattr(local, "_put", put)
    else:  # the commit record of the 2nd chunk
        real_record = store.write_json_atomic

        def record(path, data):
            calls["n"] += 1
            if calls["n"] == 2:
                fail()
            return real_record(path, data)

        monkeypatch.setattr(store, "write_json_atomic", record)
    capsys.readouterr()
    assert _run_cli(_sweep_args(config, out)) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write" in err[0] and reason in err[0], err
    assert "store.zarr" in err[0]
    # nothing half-written: the first chunk committed, no temporary file, no result files
    assert _committed_chunks(out) == 1
    assert not list(out.rglob(".*.tmp")) and not list(out.rglob("*.partial"))
    assert not (out / "sweep.nc").exists() and not (out / "summary.csv").exists()
    assert gm.open_store(out / "store.zarr")[NZ].sizes["case"] == 3
    monkeypatch.undo()
    assert _run_cli(_sweep_args(config, out)) == 0
    with xr.open_dataset(out / "sweep.nc") as got, xr.open_dataset(clean / "sweep.nc") as want:
        xr.testing.assert_identical(got.load(), want.load())


def test_save_fields_keeps_phi_s_and_compact_results_are_small(config, clean, tmp_path):
    out = tmp_path / "fields"
    assert _run_cli([*_sweep_args(config, out), "--save-fields"]) == 0
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds["phi_s"].dims == ("case", "t_hat", "z_hat")
        field = ds["phi_s"].values
        assert np.isfinite(field).all()
        # the field starts at the initial state and ends at the final profile
        np.testing.assert_allclose(field[:, -1], ds["phi_s_final"].values, atol=1e-12)
        # S of the stored field agrees with the stored S(t_hat) (fields are linear in time
        # between the run's samples)
        k = 0.5
        s_field = np.mean((field - k) ** 2, axis=-1) / (k * (1 - k))
        np.testing.assert_allclose(s_field[:, 0], ds["S"].values[:, 0], atol=1e-12)
    with xr.open_dataset(clean / "sweep.nc") as ds:
        assert "phi_s" not in ds
    size = sum(p.stat().st_size for p in (clean / "store.zarr").rglob("*") if p.is_file())
    assert size / 12 < 20_000, f"{size / 12:.0f} bytes per case"


def test_progress_bar_counts_cases_and_quiet_silences_it(config, tmp_path, capsys):
    args = _sweep_args(config, tmp_path / "a")
    args.remove("--quiet")
    t0 = time.monotonic()
    assert _run_cli(args) == 0
    err = capsys.readouterr().err
    assert "12/12" in err and "case/s" in err and time.monotonic() - t0 < 120
    assert _run_cli(_sweep_args(config, tmp_path / "b")) == 0
    assert "case/s" not in capsys.readouterr().err


@pytest.mark.parametrize("size", ["0", "-3"])
def test_a_chunk_size_below_one_is_refused_before_anything_is_written(
    size, config, tmp_path, capsys
):
    out = tmp_path / "never"
    capsys.readouterr()
    assert _run_cli([*_sweep_args(config, out)[:-1], size]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--chunk-size={size} is outside the accepted range" in err[0], err
    assert not out.exists()
    from granmix.study.cases import Case, run_sweep

    with pytest.raises(gm.ParameterError, match="chunk_size"):
        run_sweep([Case(nz=NZ)], out, chunk_size=int(size), progress=False)
    assert not out.exists()


LOST_SCRIPT = """
import sys
from granmix import Parameters
from granmix.study.cases import Case, run_sweep
if __name__ == "__main__":
    cases = [Case(Parameters(size_ratio=r), "stable", 60) for r in (1.5, 2.0, 2.5, 3.0)]
    res = run_sweep(cases, sys.argv[1], workers=2, progress=False, chunk_size=1)
    print(res.summary())
    sys.exit(0 if res.ok else 1)
"""


def test_a_chunk_lost_with_its_worker_is_run_again_and_no_case_twice(tmp_path):
    from granmix.study.chunks import WORKER_DIES_HOOK

    script = tmp_path / "lost.py"
    script.write_text(LOST_SCRIPT)
    marker = tmp_path / "died"
    proc = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "res")],
        env={**os.environ, WORKER_DIES_HOOK: str(marker)},
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert marker.exists(), "no worker died: the test tested nothing"
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "4 cases: 4 run, 0 already finished, 0 failed" in proc.stdout
    # each chunk committed once: the lost one was run again, no case was committed twice
    assert _committed_chunks(tmp_path / "res") == 4
    committed = CaseStore(tmp_path / "res" / "store.zarr").committed()
    assert len(committed) == 4 and {c.status for c in committed.values()} == {"done"}


def test_a_sweep_into_a_folder_of_another_sweep_says_the_store_keeps_its_cases(
    config, tmp_path, capsys
):
    out = tmp_path / "shared"
    assert _run_cli(_sweep_args(config, out)) == 0
    capsys.readouterr()
    other = tmp_path / "other.toml"  # 2 cases, none of the 12 above
    other.write_text(
        "[sweep]\nic = ['stable']\nnz = [60]\n[sweep.grid]\nsize_ratio = [1.75, 2.25]\n"
    )
    assert _run_cli(_sweep_args(other, out)) == 0
    text = capsys.readouterr().out
    assert "2 cases: 2 run, 0 already finished, 0 failed; the store also holds 12 case(s)" in text
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds.sizes["case"] == 2  # the files list this sweep's cases only
    assert _run_cli(_sweep_args(other, out)) == 0  # again: its 2 cached, the 12 still there
    assert "2 already finished, 0 failed; the store also holds 12 case(s)" in (
        capsys.readouterr().out
    )
    assert _run_cli(_sweep_args(config, out)) == 0
    assert "12 already finished, 0 failed; the store also holds 2 case(s)" in (
        capsys.readouterr().out
    )


def test_sweep_nc_holds_the_time_to_steady_state_and_the_steps_as_summary_csv(clean, tmp_path):
    rows = {r["case_id"]: r for r in _summary(clean)}
    with xr.open_dataset(clean / "sweep.nc") as ds:
        assert set(ds["status"].values) == {"steady"}
        cols = (ds["case"].values, ds["t_steady"].values, ds["n_steps"].values)
        for cid, t, n in zip(*cols, strict=True):
            assert t > 0 and t == pytest.approx(float(rows[cid]["t_steady"]), rel=1e-9)
            assert int(n) == int(rows[cid]["n_steps"])
    cfg = tmp_path / "t_end.toml"  # stopped long before steady state: no time to steady state
    cfg.write_text("[sweep]\nic = ['stable']\nnz = [60]\nt_end = 1.0\n")
    assert _run_cli(_sweep_args(cfg, tmp_path / "t")) == 0
    with xr.open_dataset(tmp_path / "t" / "sweep.nc") as ds:
        assert list(ds["status"].values) == ["t_end"]
        assert np.isnan(ds["t_steady"].values).all() and ds["n_steps"].values[0] > 0
