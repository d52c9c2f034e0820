"""``granmix sweep`` over N-species mixtures: the stored results are the single runs', resume
computes only what is missing, a kill at a commit resumes to the identical dataset, bad files
are one line, and N = 2 through diameters/fractions is the bidisperse sweep."""

from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from granmix import Mixture, Parameters, simulate_mixture
from granmix.cli import main
from granmix.io.mixture_store import MIXTURE_COMMITS, open_mixture_store
from granmix.io.store import KILL_HOOK
from granmix.params import ParameterError
from granmix.runs.compact import T_HAT
from granmix.study.jobs import load_sweep_config, sweep
from granmix.study.mixture_cases import MixtureCase

NZ = 50
D = [71.5e-6, 100e-6, 143e-6]
CONFIG = f"""
[parameters]
diameters = {D}
fractions = [0.2, 0.3, 0.5]

[sweep]
ic = ["stable", "unstable"]
nz = [{NZ}]

[sweep.grid]
E = [1.0, 2.0]
"""  # 4 ternary cases: 2 chunks of 2


def _args(cfg: Path, out: Path, *more: str) -> list[str]:
    return ["sweep", "--config", str(cfg), "--out", str(out), "--quiet", "--no-figures"] + [
        "--chunk-size",
        "2",
        *more,
    ]


def _cli(args: list[str]) -> int:
    with pytest.raises(SystemExit) as exc:
        main(args)
    return int(exc.value.code or 0)


def _summary(out: Path) -> list[dict[str, str]]:
    with open(out / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop("wall_time_s")  # the only column that depends on the machine's load
    return rows


def _load(out: Path) -> xr.Dataset:
    with xr.open_dataset(out / "sweep.nc") as ds:
        return ds.load().drop_vars("wall_time")  # the machine's load, not the result


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    cfg = tmp_path_factory.mktemp("cfg") / "mix.toml"
    cfg.write_text(CONFIG)
    return cfg


@pytest.fixture(scope="module")
def clean(config, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clean")
    assert _cli(_args(config, out)) == 0
    return out


def test_stored_results_are_the_single_runs(config, clean):
    ds = _load(clean)
    assert ds.sizes["case"] == 4 and ds.sizes["species"] == 3
    assert ds["phi_final"].dims == ("case", "species", "z_hat")
    assert ds["S_species"].dims == ("case", "t_hat", "species")
    np.testing.assert_allclose(ds["diameter"].values, np.tile(D, (4, 1)))
    np.testing.assert_allclose(ds["K"].values.sum(axis=1), 1.0, rtol=1e-15)
    cases = load_sweep_config(config)
    assert [c.id for c in cases] == list(ds["case"].values)
    for k, c in enumerate(cases):
        assert isinstance(c, MixtureCase)
        one = simulate_mixture(c.params, c.mixture, ic=c.ic, nz=NZ, closure=c.closure)
        got = ds.isel(case=k)
        assert got["status"].item() == one.status == "steady"
        assert got["S_inf"].item() == pytest.approx(one.S_inf, abs=1e-13)
        assert got["S_inf_exact"].item() == pytest.approx(one.S_inf_exact, abs=1e-13)
        assert got["tau_m"].item() == pytest.approx(one.tau_m, rel=1e-11)
        assert np.max(np.abs(got["phi_final"].values - one.phi_final)) < 1e-13
        np.testing.assert_allclose(got["dbar_final"].values, D @ one.phi_final, rtol=1e-13)
        np.testing.assert_allclose(got["delta_m_pair"].values, one.mixing_layers[:, 2], atol=1e-13)
        assert list(got["pair_lower"].values) == list(one.model.order[:-1])
        # S(t_hat): 1 - M, starts at the start's S, held at S_inf after steady state
        assert got["S"].values[0] == pytest.approx(one.S[0], abs=1e-13)
        assert got["S"].values[-1] == pytest.approx(one.S_inf, abs=1e-12)
        np.testing.assert_allclose(got["M"].values, 1.0 - got["S"].values)
        assert got["S_species"].values[-1] == pytest.approx(one.S_species[-1], abs=1e-12)
    assert T_HAT.size == ds.sizes["t_hat"]
    rows = _summary(clean)
    assert [r["case_id"] for r in rows] == list(ds["case"].values)
    assert float(rows[0]["S_inf"]) == pytest.approx(ds["S_inf"].values[0], rel=1e-9)
    assert rows[0]["n_species"] == "3" and rows[0]["d_2"] == "0.000143"


def test_resume_computes_only_the_missing_cases(config, clean, tmp_path):
    out = tmp_path / "res"
    shutil.copytree(clean, out)
    more = tmp_path / "more.toml"
    more.write_text(CONFIG + '\n[[cases]]\nE = 3.0\nnz = 50\nic = "mixed"\n')
    job = sweep(more, out, progress=False, figures=False, chunk_size=2)
    assert sorted(o.status for o in job.sweep.outcomes) == ["cached"] * 4 + ["done"]
    assert len(list((out / "store.zarr" / MIXTURE_COMMITS).glob("0*.json"))) == 3
    ds = _load(out)
    assert ds.sizes["case"] == 5
    xr.testing.assert_identical(ds.isel(case=slice(0, 4)), _load(clean))
    (group,) = open_mixture_store(out / "store.zarr").values()
    assert group.attrs == {"n_species": 3, "nz": NZ} and group.sizes["case"] == 5
    np.testing.assert_array_equal(group["phi_final"].values, ds["phi_final"].values)
    again = sweep(more, out, progress=False, figures=False)  # nothing left to do
    assert {o.status for o in again.sweep.outcomes} == {"cached"}


def test_a_kill_during_a_commit_resumes_to_the_identical_dataset(config, clean, tmp_path):
    out = tmp_path / "res"
    env = {**os.environ, KILL_HOOK: "mid-rows:2"}  # inside the 2nd chunk's rows
    proc = subprocess.run(
        [sys.executable, "-m", "granmix.cli", *_args(config, out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert "granmix-test-hook mid-rows 2" in proc.stderr
    assert len(list((out / "store.zarr" / MIXTURE_COMMITS).glob("0*.json"))) == 1
    assert not (out / "sweep.nc").exists()
    job = sweep(config, out, progress=False, figures=False, chunk_size=2)
    assert sorted(o.status for o in job.sweep.outcomes) == ["cached"] * 2 + ["done"] * 2
    xr.testing.assert_identical(_load(out), _load(clean))
    assert _summary(out) == _summary(clean)
    assert not list(out.rglob(".*.tmp")) and not list(out.rglob("*.partial"))


def test_a_failing_case_is_recorded_and_the_chunk_keeps_the_others(config, tmp_path, monkeypatch):
    import granmix.study.mixture_sweep as ms
    from granmix.study.mixture_outputs import mixture_sweep_dataset

    cases = [c for c in load_sweep_config(config) if isinstance(c, MixtureCase)]
    bad = cases[1]

    def batch(*args, **kwargs):  # the batch call fails: the chunk runs its cases one by one
        raise RuntimeError("no batch")

    def single(params, mixture, ic, **kwargs):
        if ic == bad.ic and params.E == bad.params.E:
            raise RuntimeError("this case fails")
        return simulate_mixture(params, mixture, ic=ic, **kwargs)

    monkeypatch.setattr(ms, "simulate_mixture_batch", batch)
    monkeypatch.setattr(ms, "simulate_mixture", single)
    result = ms.run_mixture_sweep(cases[:2], tmp_path, progress=False)
    assert [o.status for o in result.outcomes] == ["done", "failed"]
    assert "RuntimeError: this case fails" in result.outcomes[1].message
    ds = mixture_sweep_dataset(result)
    assert ds is not None and list(ds["case"].values) == [cases[0].id]
    monkeypatch.undo()  # the rerun retries the failed case only
    again = ms.run_mixture_sweep(cases[:2], tmp_path, progress=False)
    assert [o.status for o in again.outcomes] == ["cached", "done"]


_BASE = f"[parameters]\ndiameters = {D}\nfractions = [0.2, 0.3, 0.5]\n"
_TERNARY = f"diameters = {D}\nfractions = [0.2, 0.3, 0.5]\n"
BAD = {
    "lengths": (_BASE + "[[cases]]\nfractions = [0.5, 0.5]\n", "the same length"),
    "sum": (_BASE + "[[cases]]\nfractions = [0.2, 0.3, 0.4]\n", "they must sum to 1"),
    "diameter": (
        _BASE + "[[cases]]\ndiameters = [71.5e-6, -1e-4, 143e-6]\n",
        "diameters[1]=-0.0001 is outside",
    ),
    "too many": (
        f"[[cases]]\ndiameters = {[1e-4] * 51}\nfractions = {[1 / 51] * 51}\n",
        "N in [2, 50]",
    ),
    "clash": (_BASE + "[[cases]]\nsize_ratio = 2.0\n", "size_ratio (bidisperse) and diameters"),
    "closure": (_BASE + '[[cases]]\nclosure = "nonsense"\n', "closure"),
    "flat grid": (_BASE + "[sweep.grid]\nfractions = [0.2, 0.8]\n", "must be a list of lists"),
    "mixed file": ("[[cases]]\nsize_ratio = 2.0\n[[cases]]\n" + _TERNARY, "one kind of case"),
    # every field of a case, of the wrong type: one line naming the table and the key
    "t_end list": (
        _BASE + "[sweep]\nt_end = [1e300]\n[sweep.grid]\nE = [1.0, 1e6]\n",
        "[sweep] t_end must be a number of seconds in (0, inf), got [1e+300]",
    ),
    "t_end list in a case": (
        f"[[cases]]\n{_TERNARY}t_end = [1000.0]\n",
        "[[cases]] entry 1: t_end must be a number of seconds in (0, inf), got [1000.0]",
    ),
    "t_end table in a case": (
        f"[[cases]]\n{_TERNARY}t_end = {{a = 1}}\n",
        "[[cases]] entry 1: t_end must be a number of seconds in (0, inf), got {'a': 1}",
    ),
    "t_end string": (_BASE + '[sweep]\nt_end = "abc"\n', "[sweep] t_end must be a number"),
    "t_end boolean": (_BASE + "[sweep]\nt_end = true\n", "[sweep] t_end must be a number"),
    "nz list in a case": (f"[[cases]]\n{_TERNARY}nz = [60]\n", "entry 1: nz=[60] must be a whole"),
    "nz boolean": (_BASE + "[sweep]\nnz = true\n", "[sweep] nz=True must be a whole number"),
    "nz too coarse": (_BASE + "[sweep]\nnz = [2]\n", "[sweep] nz=2 is outside the accepted"),
    "method list in a case": (
        f'[[cases]]\n{_TERNARY}method = ["BDF"]\n',
        "[[cases]] entry 1: method=['BDF'] is not known",
    ),
    "method table": (_BASE + "[sweep]\nmethod = {a = 1}\n", "[sweep] method={'a': 1} is not"),
    "ic list in a case": (
        f'[[cases]]\n{_TERNARY}ic = ["stable"]\n',
        "[[cases]] entry 1: ic=['stable'] is not known",
    ),
    "exact string": (_BASE + '[sweep]\nexact = "no"\n', "[sweep] exact='no' must be true or"),
    "exact number": (f"[[cases]]\n{_TERNARY}exact = 1\n", "entry 1: exact=1 must be true or false"),
    "closure list": (
        _BASE + '[[cases]]\nclosure = ["schlick2016"]\n',
        "[[cases]] entry 1: closure must be a name (a string), one of: trewhela2021, constant, "
        "schlick2016",
    ),
    "closure of two species only": (
        _BASE + '[sweep.grid]\nclosure = ["schlick2015"]\n',
        "[sweep.grid] closure='schlick2015' has no N-species form",
    ),
    "parameter list": (
        _BASE + "E = [1.0, 2.0]\n[sweep]\n",
        "[parameters] E must be a real number, got [1.0, 2.0]",
    ),
    "parameter string": (_BASE + 'p0 = "abc"\n[sweep]\n', "[parameters] p0 must be a real number"),
    "parameter out of range": (
        _BASE + "E = -1.0\n[sweep]\n[sweep.grid]\nA = [0.1, 0.2]\n",
        "[parameters] E=-1 is outside",
    ),
    "grid boolean": (_BASE + "[sweep.grid]\nE = [true]\n", "[sweep.grid] E must be a real number"),
    "grid out of range": (
        _BASE + "[sweep.grid]\nE = [1.0, -1.0]\n",
        "[sweep.grid] point E=-1: E=-1 is outside",
    ),
    "grid composition": (
        _BASE + "[sweep.grid]\nfractions = [[0.4, 0.3, 0.4]]\n",
        "[sweep.grid] point fractions=[0.4, 0.3, 0.4]: fractions sum to 1.1",
    ),
    "empty nz": (_BASE + "[sweep]\nnz = []\n", "[sweep] nz must be a non-empty list"),
    "empty ic": (_BASE + "[sweep]\nic = []\n", "[sweep] ic must be a non-empty list"),
    # [sweep] without [sweep.grid] is one case of the [parameters] values (bidisperse here)
    "sweep without grid": (
        "[sweep]\nnz = [60]\nexact = false\n[[cases]]\nsize_ratio = 2.0\n[[cases]]\n" + _TERNARY,
        "[sweep] has no [sweep.grid], so it adds one case of the [parameters] values",
    ),
    "shear profile file": (
        f'[[cases]]\n{_TERNARY}shear = "profile"\nshear_profile = "gdot.csv"\n',
        "[[cases]] entry 1: shear_profile is not available in sweeps",
    ),
    "shear profile": (
        _BASE + 'shear = "profile"\n[sweep.grid]\nA = [0.108]\n',
        '[parameters] shear = "profile" is not available in sweeps',
    ),
    "shear profile in a case": (
        f'[[cases]]\n{_TERNARY}shear = "profile"\n',
        '[[cases]] entry 1: shear = "profile" is not available in sweeps',
    ),
    "initial profile": (
        f'[[cases]]\n{_TERNARY}initial_profile = "phi0.csv"\n',
        "[[cases]] entry 1: initial_profile is not available in sweeps",
    ),
}


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_file_is_one_line_and_exit_2(name, tmp_path, capsys):
    text, expected = BAD[name]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    with pytest.raises(ParameterError) as exc:
        load_sweep_config(cfg)
    assert expected in str(exc.value)
    capsys.readouterr()
    assert _cli(_args(cfg, tmp_path / "out")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "out").exists()


def test_exact_false_skips_s_inf_exact_only_and_workers_are_refused(config, clean, tmp_path):
    fast = tmp_path / "fast.toml"
    fast.write_text(CONFIG.replace("nz = [50]", "nz = [50]\nexact = false"))
    cases = load_sweep_config(fast)
    assert all(isinstance(c, MixtureCase) and not c.exact for c in cases)
    assert {c.id for c in cases}.isdisjoint(c.id for c in load_sweep_config(config))
    assert _cli(_args(fast, tmp_path / "f")) == 0
    got, want = _load(tmp_path / "f"), _load(clean)
    assert np.isnan(got["S_inf_exact"].values).all()
    for name in ("S_inf", "tau_m", "phi_final", "S_species", "delta_m_pair"):
        np.testing.assert_array_equal(got[name].values, want[name].values)
    with pytest.raises(ParameterError, match="--workers and --scheduler"):
        sweep(config, tmp_path / "w", workers=2, progress=False)
    assert not (tmp_path / "w").exists()


def test_steady_only_gives_the_closed_form_or_refuses_in_one_line(config, tmp_path, capsys):
    capsys.readouterr()
    assert _cli(_args(config, tmp_path / "a", "--steady-only")) == 2  # trewhela2021
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no additive rates" in err[0], err
    cfg = tmp_path / "schlick.toml"
    cfg.write_text(
        f'[parameters]\ndiameters = {D}\nfractions = [0.2, 0.3, 0.5]\nclosure = "schlick2016"\n'
        "p0 = 50.0\n[sweep]\nnz = [100]\n[sweep.grid]\nE = [1.0, 2.0]\n"
    )
    assert _cli(_args(cfg, tmp_path / "b", "--steady-only")) == 0
    with xr.open_dataset(tmp_path / "b" / "sweep.nc") as ds:
        assert ds.attrs["steady_only"] == 1
        (c, _) = load_sweep_config(cfg)
        assert isinstance(c, MixtureCase)
        one = simulate_mixture(c.params, c.mixture, nz=100, closure=c.closure, t_end=1e-6)
        assert ds["S_inf_exact"].values[0] == pytest.approx(one.S_inf_exact, rel=1e-12)
        assert np.max(np.abs(ds["phi_exact"].values[0] - one.exact.phi_cells)) < 1e-12


def test_n2_as_diameters_and_fractions_is_the_bidisperse_sweep(tmp_path):
    p = Parameters(size_ratio=2.0, small_fraction=0.4)
    mix = Mixture.from_parameters(p)
    bid = tmp_path / "bid.toml"
    bid.write_text("[parameters]\nsize_ratio = 2.0\nsmall_fraction = 0.4\n" + _GRID)
    nsp = tmp_path / "nsp.toml"
    nsp.write_text(
        f"[parameters]\ndiameters = {list(mix.diameters)}\nfractions = {list(mix.fractions)}\n"
        + _GRID
    )
    assert _cli(_args(bid, tmp_path / "b")) == 0
    assert _cli(_args(nsp, tmp_path / "n")) == 0
    with (
        xr.open_dataset(tmp_path / "b" / "sweep.nc") as b,
        xr.open_dataset(tmp_path / "n" / "sweep.nc") as n,
    ):
        assert b.sizes["case"] == n.sizes["case"] == 4
        np.testing.assert_array_equal(b["E"].values, n["E"].values)
        np.testing.assert_array_equal(b["ic"].values, n["ic"].values)
        # same equations and grid, two engines: the documented N = 2 tolerance
        # (tests/verification/test_mixture_batch.py::test_n2_batch_is_the_bidisperse_run)
        np.testing.assert_allclose(n["S_inf"].values, b["S_inf"].values, atol=1e-7)
        np.testing.assert_allclose(n["S_inf_exact"].values, b["S_inf_exact"].values, atol=1e-7)
        dphi = n["phi_final"].values[:, 0] - b["phi_s_final"].values
        assert np.max(np.abs(dphi)) < 1e-7
        np.testing.assert_allclose(n["tau_m"].values, b["tau_m"].values, rtol=1e-3)


_GRID = f'[sweep]\nic = ["stable", "unstable"]\nnz = [{NZ}]\n[sweep.grid]\nE = [1.0, 2.0]\n'
