"""The command line and the NetCDF file contract."""

import subprocess
import sys

import numpy as np
import pytest

from granmix import Parameters, open_dataset, simulate
from granmix.cli import main

COORDS = ["t", "t_hat", "t_diff", "z", "z_hat"]
SERIES = ["phi_s", "S", "M", "production", "dissipation"]
SCALARS = [
    "Pe",
    "S_inf",
    "S_inf_theory",
    "S_inf_exact",
    "delta_m",
    "delta_m_theory",
    "delta_m_exact",
    "tau_m",
    "tau_m_hat",
    "tau_m_diff",
]


def granmix(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "granmix.cli", *args], capture_output=True, text=True, cwd=cwd
    )


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    out, plot = d / "sub" / "r.nc", d / "r.png"
    proc = granmix(
        "run", "--size-ratio", "2", "--ic", "unstable", "--out", str(out), "--plot", str(plot)
    )
    assert proc.returncode == 0, proc.stderr
    return out, plot, proc.stdout


def test_file_contract(run_file):
    out, plot, stdout = run_file
    ds = open_dataset(out)
    for name in COORDS:
        assert name in ds.coords
    assert ds["phi_s"].dims == ("t", "z")
    for name in SERIES[1:]:
        assert ds[name].dims == ("t",)
    for name in SCALARS:
        assert ds[name].dims == ()
    for name in list(ds.variables):
        assert "units" in ds[name].attrs and "long_name" in ds[name].attrs, name
    assert ds["t"].attrs["units"] == "s" and ds["z"].attrs["units"] == "m"
    assert ds["tau_m"].attrs["units"] == "s"
    for name in Parameters.field_names():
        assert name in ds.attrs, name
    for name in ("ic", "nz", "method", "solver_status", "n_steps", "n_rhs", "granmix_version"):
        assert name in ds.attrs, name
    assert ds.attrs["ic"] == "unstable" and ds.attrs["solver_status"] == "steady"
    assert plot.stat().st_size > 10_000
    assert "S_inf" in stdout


def test_file_agrees_with_api(run_file):
    ds = open_dataset(run_file[0])
    run = simulate(Parameters(size_ratio=2.0), ic="unstable")
    np.testing.assert_allclose(ds["phi_s"].values, run.phi, rtol=0, atol=1e-14)
    for name in SCALARS:
        assert float(ds[name]) == pytest.approx(getattr(run, name), rel=1e-12, nan_ok=True)
    assert float(ds["t_hat"][-1]) == pytest.approx(float(ds["t_diff"][-1]) * float(ds["Pe"]))


def test_run_with_cvode(tmp_path):
    pytest.importorskip("sksundae")
    out = tmp_path / "cv.nc"
    proc = granmix(
        "run", "--size-ratio", "2", "--ic", "unstable", "--method", "CVODE", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    ds = open_dataset(out)
    assert ds.attrs["method"] == "CVODE" and ds.attrs["solver_status"] == "steady"
    assert ds.attrs["n_steps"] > 0 and ds.attrs["n_rhs"] > ds.attrs["n_steps"]
    assert ds.attrs["n_jac"] > 0
    run = simulate(Parameters(size_ratio=2.0), ic="unstable")  # EXTRAP
    assert float(ds["S_inf"]) == pytest.approx(run.S_inf, abs=2e-8)
    assert float(ds["tau_m"]) == pytest.approx(run.tau_m, rel=3e-5)
    assert float(ds["t"][0]) == 0.0 and ds["t"].size >= 100


def test_config_and_param_precedence(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('size_ratio = 3.0\nic = "mixed"\nnz = 200\n[parameters]\np0 = 800.0\n')
    out = tmp_path / "c.nc"
    proc = granmix("run", "--config", str(cfg), "--param", "p0=900", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    ds = open_dataset(out)
    assert ds.attrs["size_ratio"] == 3.0 and ds.attrs["p0"] == 900.0
    assert ds.attrs["ic"] == "mixed" and ds.attrs["nz"] == 200


def test_theory_command():
    proc = granmix("theory", "--size-ratio", "2")
    assert proc.returncode == 0
    rows = {line.split()[0]: float(line.split()[1]) for line in proc.stdout.splitlines()}
    assert rows["Pe"] == pytest.approx(15.8295, abs=1e-4)
    assert rows["R_c"] == pytest.approx(1.2664, abs=1e-4)
    assert rows["R_c_negative"] == pytest.approx(-0.2206, abs=1e-4)
    assert rows["Pe_c"] == pytest.approx(2.6339, abs=1e-4)
    for key in ("S_inf_theory", "S_inf_exact", "delta_m_theory", "delta_m_exact"):
        assert key in rows


def test_theory_command_without_an_exact_steady_state(tmp_path):
    # a shear profile with a still band: no single steady state, so NaN and the reason (it used
    # to print 0 and 1)
    h = Parameters().layer_height
    cfg = tmp_path / "band.toml"
    rows = [[0.0, 1.0], [0.4 * h, 1.0], [0.45 * h, 0.0], [0.55 * h, 0.0], [0.6 * h, 1.0], [h, 1.0]]
    cfg.write_text(f'shear_profile = {rows}\n[parameters]\nshear = "profile"\n')
    proc = granmix("theory", "--config", str(cfg))
    assert proc.returncode == 0, proc.stderr
    assert "note: no exact steady state (none: the shear rate vanishes inside" in proc.stdout
    rows_out = {ln.split()[0]: ln.split()[1] for ln in proc.stdout.splitlines() if ln[:1] != "n"}
    assert rows_out["S_inf_exact"] == "nan" and rows_out["delta_m_exact"] == "nan"
    assert float(rows_out["Pe"]) == pytest.approx(15.8295, abs=1e-4)


def test_theory_command_at_size_ratio_one():
    # nothing segregates: the exact steady state is uniform, S_inf = 0 and delta_m = 1 (true)
    proc = granmix("theory", "--size-ratio", "1")
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: float(line.split()[1]) for line in proc.stdout.splitlines()}
    assert rows["S_inf_exact"] == 0.0 and rows["delta_m_exact"] == 1.0


BAD_CLI = [
    (["run", "--size-ratio", "0.5"], "size_ratio=0.5 is outside the accepted range [1, inf)"),
    (["run", "--size-ratio", "nan"], "size_ratio must be finite"),
    (["run", "--size-ratio", "abc"], "Invalid value for '--size-ratio'"),
    (["run", "--ic", "sideways"], "Invalid value for '--ic'"),
    (["run", "--method", "Euler"], "Invalid value for '--method'"),
    (["run", "--nz", "4"], "nz=4 is outside the accepted range [8, 1000000]"),
    (["run", "--nz", "100", "--size-ratio", "5"], "use nz >= 146"),
    (["run", "--t-end", "-5"], "t_end=-5.0 s is outside"),
    (["run", "--param", "p0=-1"], "p0=-1 is outside the accepted range (0, inf)"),
    (["run", "--param", "phi_solid=1.5"], "phi_solid=1.5 is outside the accepted range (0, 1]"),
    (["run", "--param", "small_fraction=1"], "small_fraction=1 is outside"),
    (["run", "--param", "mu_w=0.2"], "mu_w=0.2 must exceed mu1=0.342"),
    (["run", "--param", "E=-1"], "E=-1 is outside the accepted range [0, inf)"),
    (["run", "--param", "bogus=1"], "unknown parameter 'bogus'"),
    (["run", "--param", "p0"], "--param expects NAME=VALUE"),
    (["run", "--param", "A=zero"], "A must be a real number"),
    (["run", "--param", "closure=magic"], "closure='magic' is not known"),
    (["run", "--config", "/nonexistent/x.toml"], "does not exist"),
    (["run", "--bogus-flag"], "No such option"),
    (["theory", "--size-ratio", "-2"], "size_ratio=-2 is outside"),
    (["frobnicate"], "No such command"),
]


@pytest.mark.parametrize("args, message", BAD_CLI)
def test_bad_cli_input(args, message, tmp_path, capsys):
    out = tmp_path / "never.nc"
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(out)] if args[0] == "run" else args)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert message in lines[0]
    assert "Traceback" not in err
    assert not out.exists()


BAD_TOML = [
    ("size_ratio = 0.2\n", "size_ratio=0.2 is outside"),
    ("size_ratio = \n", "invalid TOML"),
    ("colour = 'red'\n", "unknown key 'colour'"),
    ("[parameters]\nsize = 2\n", "unknown key [parameters] 'size'"),
    ("nz = 'many'\n", "nz must be of type int"),
    ("p0 = [1, 2]\n", "p0 must be a number"),
    ("ic = 'sideways'\n", "ic='sideways' is not known"),
    ("g = true\n", "g must be a number"),
]


@pytest.mark.parametrize("text, message", BAD_TOML)
def test_bad_toml(text, message, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "never.nc"
    with pytest.raises(SystemExit) as exc:
        main(["run", "--config", str(cfg), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_solver_failure_is_exit_1_without_file(tmp_path, capsys, monkeypatch):
    import granmix.solvers as solve

    out = tmp_path / "f.nc"
    # t_end far beyond what max_steps allows is a failure: force it through a tiny step cap
    orig = solve.Solver.__post_init__

    def tiny(self):
        object.__setattr__(self, "max_steps", 3)
        orig(self)

    monkeypatch.setattr(solve.Solver, "__post_init__", tiny)
    with pytest.raises(SystemExit) as exc:
        main(["run", "--out", str(out)])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "solver failed" in err[0] and "maximum number of steps" in err[0]
    assert not out.exists()


def test_sweep_command(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(
        "[parameters]\nE = 2.0\n[sweep]\nic = ['stable', 'unstable']\nnz = [100]\n"
        "[sweep.grid]\nsize_ratio = [1.5, 2.0]\n[[cases]]\nsize_ratio = 3.0\nnz = 160\n"
    )
    out = tmp_path / "out"
    proc = granmix("sweep", "--config", str(cfg), "--out", str(out), "--workers", "2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    ds = open_dataset(out / "sweep.nc")
    assert ds.sizes["case"] == 5
    assert set(ds["ic"].values) == {"stable", "unstable"}
    assert np.all(ds["E"].values == 2.0)
    assert sorted(ds["size_ratio"].values) == [1.5, 1.5, 2.0, 2.0, 3.0]
    assert (out / "summary.csv").read_text().count("\n") == 6
    assert "phi_s_final" not in ds  # mixed nz: no common profile axis
    again = granmix("sweep", "--config", str(cfg), "--out", str(out), "--quiet")
    assert "5 already finished" in again.stdout


BAD_SWEEP = [
    ("[sweep]\nic = ['stable']\ncolour = 1\n", "unknown key [sweep] 'colour'"),
    ("[sweep.grid]\nsize_ratio = []\n", "size_ratio must be a non-empty list"),
    ("[sweep.grid]\nsize_ratio = [0.5]\n", "size_ratio=0.5 is outside"),
    ("[parameters]\nE = -1\n[sweep]\n", "E=-1 is outside"),
    ("[extras]\nx = 1\n", "unknown table 'extras'"),
    ("", "no cases"),
    ("[[cases]]\nsize_ratio = 2\nic = 'sideways'\n", "ic='sideways' is not known"),
    # wrong types and values: refused before any work, as one line
    ("[sweep]\ngrid = 3\n", "grid must be a table"),
    ("parameters = 3\n", "parameters must be a table"),
    ("cases = 3\n", "cases must be an array of tables"),
    ("sweep = 3\n", "sweep must be a table"),
    ("[sweep]\nnz = ['abc']\n", "nz='abc' must be a whole number"),
    ("[sweep]\nnz = [250.7]\n", "nz=250.7 must be a whole number"),
    ("[[cases]]\nnz = 250.7\n", "nz=250.7 must be a whole number"),
    ("[sweep]\nt_end = 'abc'\n", "t_end must be a number"),
    ("[sweep]\nt_end = -5.0\n", "t_end=-5.0 is outside"),
    ("[sweep]\nt_end = nan\n", "t_end=nan is outside"),
    ("[[cases]]\nt_end = inf\n", "t_end=inf is outside"),
    ("[sweep]\nic = [3]\n", "ic=3 is not known"),
    # each error names its table and key; a wrong type is not called a range error
    ("[sweep]\nt_end = [1000.0]\n", "[sweep] t_end must be a number of seconds in (0, inf)"),
    ("[sweep]\nt_end = 'abc'\n", "[sweep] t_end must be a number of seconds in (0, inf)"),
    ("[[cases]]\nt_end = {a = 1}\n", "[[cases]] entry 1: t_end must be a number of seconds"),
    ("[sweep]\nnz = []\n[sweep.grid]\nsize_ratio = [2.0]\n", "[sweep] nz must be a non-empty"),
    ("[sweep]\nic = []\nnz = [60]\n", "[sweep] ic must be a non-empty list (one of: stable"),
    ("[sweep]\nmethod = []\n", "[sweep] method must be a non-empty list"),
    ("[sweep]\nmethod = [['BDF']]\n", "[sweep] method=['BDF'] is not known"),
    ("[[cases]]\nmethod = ['BDF']\n", "[[cases]] entry 1: method=['BDF'] is not known"),
    ("[[cases]]\nnz = true\n", "[[cases]] entry 1: nz=True must be a whole number"),
    ("[sweep]\nnz = [4]\n", "[sweep] nz=4 is outside the accepted range [8, 1000000]"),
    ("[[cases]]\nnz = 2000000\n", "[[cases]] entry 1: nz=2000000 is outside the accepted"),
    ("[parameters]\nE = [1.0, 2.0]\n[sweep]\n", "[parameters] E must be a real number"),
    ("[parameters]\np0 = 'abc'\n[sweep]\n", "[parameters] p0 must be a real number"),
    ("[parameters]\nE = -1\n[sweep]\n", "[parameters] E=-1 is outside"),
    ("[sweep.grid]\nsize_ratio = [2.0, 0.5]\n", "[sweep.grid] point size_ratio=0.5: size_ratio="),
    ("[sweep.grid]\npressure = [1.0]\n", "[sweep.grid] pressure must be a name (a string)"),
    ("[[cases]]\nclosure = true\n", "[[cases]] entry 1: closure must be a name (a string)"),
    ("[sweep.grid]\nic = ['stable']\n", "[sweep.grid] ic is a run setting, not a parameter"),
    ("[sweep]\nexact = false\n", "'exact'; accepted: ic, nz, method, t_end, grid (exact is for N"),
    ("[[cases]]\ncolour = 1\n", "[[cases]] entry 1: unknown key 'colour'; accepted: size_ratio"),
    # shear = "profile" needs a measured profile, which a sweep cannot give
    ("[parameters]\nshear = 'profile'\n[sweep]\n", '[parameters] shear = "profile" is not av'),
    ("[sweep.grid]\nshear = ['band', 'profile']\n", "[sweep.grid] point shear='profile': shear"),
    ("[[cases]]\nshear_profile = 'gdot.csv'\n", "shear_profile is not available in sweeps"),
    ("[sweep]\nshear_profile = 'gdot.csv'\n", "[sweep] shear_profile is not available in sw"),
    ("[[cases]]\ninitial_profile = [0.5]\n", "initial_profile is not available in sweeps"),
]


@pytest.mark.parametrize("text, message", BAD_SWEEP)
def test_bad_sweep_config(text, message, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--config", str(cfg), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--nz", "4"], "nz=4 is outside"),
        (["--workers", "0"], "--workers=0 is outside the accepted range [1, inf)"),
        (["--nz", "100"], "use nz >= 146"),
    ],
)
def test_bad_reproduce_input(args, message, tmp_path, capsys):
    out = tmp_path / "never"
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--out", str(out), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_verify_command_prints_the_table_and_exits_zero():
    proc = granmix("verify", "--quick")
    assert proc.returncode == 0, proc.stderr
    assert "PASS" in proc.stdout and "FAIL" not in proc.stdout
    assert "checks passed (all passed)" in proc.stdout
    for letter in "abcdef":
        assert f"\n{letter}. " in proc.stdout


def test_run_file_has_the_profiles(tmp_path):
    out = tmp_path / "r.nc"
    proc = granmix(
        "run", "--param", "pressure=lithostatic", "--param", "shear=band", "--out", str(out)
    )
    assert proc.returncode == 0, proc.stderr
    assert "pressure=lithostatic shear=band" in proc.stdout
    assert "upwind faces" in proc.stdout and "static cells" not in proc.stdout
    ds = open_dataset(out)
    assert ds.attrs["pressure"] == "lithostatic" and ds.attrs["shear"] == "band"
    assert ds["pressure"].attrs["units"] == "Pa" and ds["shear_rate"].attrs["units"] == "s-1"
    assert ds.attrs["upwind_faces"] > 0 and ds.attrs["static_cells"] == 0
    # the file's profiles are the model's: p = rho Phi g (h - z), and int gdot dz = u0
    p = Parameters()
    np.testing.assert_allclose(
        ds["pressure"].values, p.rho_grain * p.phi_solid * p.g * (p.layer_height - ds["z"].values)
    )
    assert np.sum(ds["shear_rate"].values) * p.layer_height / ds.sizes["z"] == pytest.approx(
        p.u0, rel=1e-4
    )
    assert np.all(np.isfinite(ds["phi_s"].values))


def test_run_reports_a_static_base():
    proc = granmix(
        "run", "--param", "pressure=overburden", "--param", "shear=mu_i", "--ic", "mixed"
    )
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if "static cells" in x)
    cells = int(line.split()[2])
    run = simulate(Parameters(pressure="overburden", shear="mu_i"), ic="mixed")
    assert cells == run.static_cells > 0
