"""Initial profiles: the named starts for any K, user-supplied cell averages (API, CLI, config)."""

import numpy as np
import pytest

from granmix import Grid, Parameters, open_dataset, simulate
from granmix.cli import main
from granmix.initial import INITIAL_CONDITIONS, check_initial_profile, initial_profile
from granmix.params import ParameterError


@pytest.mark.parametrize("ic", INITIAL_CONDITIONS)
@pytest.mark.parametrize("nz", [8, 37, 250])
def test_named_start_has_mean_k(ic, nz, rng):
    ks = np.concatenate([[1e-6, 0.5 / nz, 0.5, 1 - 0.5 / nz, 1 - 1e-6], rng.uniform(0, 1, 20)])
    grid = Grid(nz)
    for k in ks:
        phi = initial_profile(ic, grid, float(k))
        assert phi.shape == (nz,)
        assert phi.min() >= 0.0 and phi.max() <= 1.0
        assert np.sum(phi) / nz == pytest.approx(k, abs=1e-14)
        if ic == "stable":  # small grains fill z_hat < K: monotone non-increasing
            assert np.all(np.diff(phi) <= 0)
            assert np.all(phi[grid.faces[1:] <= k] == 1.0)
            assert np.all(phi[grid.faces[:-1] >= k] == 0.0)
        elif ic == "unstable":
            # the mirror image of the stable start with the same K
            np.testing.assert_allclose(phi, initial_profile("stable", grid, k)[::-1], atol=1e-14)
            assert np.all(np.diff(phi) >= 0)
        else:
            np.testing.assert_array_equal(phi, k)


def test_unknown_start_is_rejected():
    with pytest.raises(ParameterError, match="ic='sideways' is not known; choose one of: stable"):
        simulate(ic="sideways", nz=40)


@pytest.mark.parametrize("ic", ["stable", "unstable"])
@pytest.mark.parametrize("k", [0.03, 0.37, 0.5, 0.81, 0.97])
def test_any_k_runs_and_conserves_mass(ic, k):
    run = simulate(Parameters(small_fraction=k), ic=ic, nz=60)
    assert run.steady and run.ic == ic
    assert run.mass_drift <= 1e-12
    assert np.mean(run.phi0) == pytest.approx(k, abs=1e-14)
    np.testing.assert_allclose(run.phi_final, run.exact.cell_averages(60), atol=5e-3)


def test_user_profile_sets_k_and_reaches_the_same_steady_state(rng):
    nz = 80
    phi0 = rng.uniform(0, 1, nz) ** 2
    keep = phi0.copy()
    k = float(np.mean(phi0))
    p = Parameters(small_fraction=0.5)  # overridden by the profile's mean
    run = simulate(p, ic=phi0)
    np.testing.assert_array_equal(phi0, keep)  # the caller's array is not modified
    assert run.ic == "user" and run.grid.nz == nz
    assert run.params.small_fraction == k
    assert run.steady and run.mass_drift <= 1e-12
    np.testing.assert_array_equal(run.phi[0], phi0)
    named = simulate(p.replace(small_fraction=k), ic="unstable", nz=nz)
    np.testing.assert_allclose(run.phi_final, named.phi_final, atol=1e-7)
    assert run.S_inf == pytest.approx(named.S_inf, abs=1e-8)
    assert run.S_inf_exact == pytest.approx(named.S_inf_exact, abs=1e-14)
    np.testing.assert_allclose(run.phi_final, run.exact.cell_averages(nz), atol=2e-3)
    ds = run.to_dataset()
    assert ds.attrs["ic"] == "user" and ds.attrs["small_fraction"] == k


def test_user_profile_with_explicit_nz_and_profiles(rng):
    phi0 = np.clip(rng.normal(0.4, 0.2, 64), 0, 1)
    run = simulate(Parameters(pressure="overburden", shear="band"), ic=list(phi0), nz=64)
    assert run.ic == "user" and run.mass_drift <= 1e-12
    ref = simulate(
        Parameters(pressure="overburden", shear="band", small_fraction=float(np.mean(phi0))),
        ic="stable",
        nz=64,
    )
    np.testing.assert_allclose(run.phi_final, ref.phi_final, atol=1e-6)


BAD_PROFILES = [
    (np.r_[np.full(9, 0.5), np.nan], None, "1 non-finite value(s) (NaN or inf), first at cell 9"),
    (np.r_[0.5, np.inf, [0.5] * 8], None, "1 non-finite value(s) (NaN or inf), first at cell 1"),
    (np.r_[-0.1, np.full(9, 0.5)], None, "must lie within [0, 1]; got min -0.1"),
    (np.r_[1.2, np.full(9, 0.5)], None, "must lie within [0, 1]; got min 0.5, max 1.2"),
    (np.full((4, 4), 0.5), None, "must be one-dimensional, got shape (4, 4)"),
    (np.full(20, 0.5), 30, "initial profile has 20 values but the grid has nz=30"),
    (np.full(5, 0.5), None, "initial profile has 5 values; give at least 8 cells"),
    (np.zeros(10), None, "initial profile has mean K = 0"),
    (np.ones(10), None, "initial profile has mean K = 1"),
    (["a"] * 10, None, "initial profile must be an array of numbers"),
    (np.full(10, 0.5), None, "use nz >= 12"),  # R_d = 2 needs 12 cells (cell Peclet number)
]


@pytest.mark.parametrize("phi0, nz, message", BAD_PROFILES)
def test_bad_user_profile(phi0, nz, message):
    with pytest.raises(ParameterError) as exc:
        simulate(Parameters(), ic=phi0, nz=nz)
    assert message in str(exc.value)


def test_check_initial_profile_accepts_edges():
    arr = check_initial_profile([0, 1, 0, 1, 0, 1, 0, 1])
    assert arr.dtype == float and arr.mean() == 0.5


def cli(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_cli_initial_profile(tmp_path, capsys, rng):
    phi0 = rng.uniform(0, 1, 40)
    f = tmp_path / "phi0.txt"
    f.write_text("# initial phi_s\n" + "\n".join(repr(float(v)) for v in phi0) + "\n")
    out = tmp_path / "r.nc"
    code, stdout, err = cli(["run", "--initial-profile", str(f), "--out", str(out)], capsys)
    assert code == 0, err
    ds = open_dataset(out)
    assert ds.attrs["ic"] == "user" and ds.attrs["nz"] == 40
    assert ds.attrs["small_fraction"] == pytest.approx(np.mean(phi0), rel=1e-15)
    np.testing.assert_array_equal(ds["phi_s"].values[0], phi0)
    assert "ic=user" in stdout


@pytest.mark.parametrize(
    "extra, text, message",
    [
        (["--ic", "stable"], "0.2\n" * 20, "give either --ic or an initial profile, not both"),
        ([], "0.2\n" * 5, "give at least 8 cells"),
        ([], "0.2\n" * 19 + "1.5\n", "must lie within [0, 1]"),
        ([], "0\n" * 20, "mean K = 0"),
        ([], "0.2 0.3\n" * 20, "must be one-dimensional"),
        (["--nz", "30"], "0.2\n" * 20, "has 20 values but the grid has nz=30"),
        ([], "0.2\nx\n", "line 2: not a number"),
    ],
)
def test_cli_bad_initial_profile(extra, text, message, tmp_path, capsys):
    f = tmp_path / "phi0.txt"
    f.write_text(text)
    out = tmp_path / "never.nc"
    code, _, err = cli(["run", "--initial-profile", str(f), *extra, "--out", str(out)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("granmix: error: "), err
    assert message in lines[0], lines[0]
    assert "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("where", ["inline", "file", "run-table"])
def test_config_initial_profile(where, tmp_path, capsys):
    phi0 = [0.9] * 10 + [0.1] * 20
    sub = tmp_path / "cfg"
    sub.mkdir()
    if where == "inline":
        body = f"initial_profile = {phi0!r}\n"
    elif where == "file":
        (sub / "phi0.csv").write_text("\n".join(map(str, phi0)))
        body = 'initial_profile = "phi0.csv"\n'  # relative to the config's folder
    else:
        body = f"[run]\ninitial_profile = {phi0!r}\n"
    cfg = sub / "c.toml"
    cfg.write_text(body)
    out = tmp_path / "c.nc"
    code, _, err = cli(["run", "--config", str(cfg), "--out", str(out)], capsys)
    assert code == 0, err
    ds = open_dataset(out)
    assert ds.attrs["ic"] == "user" and ds.attrs["nz"] == 30
    assert ds.attrs["small_fraction"] == pytest.approx(np.mean(phi0), rel=1e-14)
    np.testing.assert_array_equal(ds["phi_s"].values[0], phi0)


def test_config_bad_initial_profile(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('initial_profile = ["a", "b"]\n')
    code, _, err = cli(["run", "--config", str(cfg)], capsys)
    assert code == 2 and "initial_profile must be a list of numbers or a file name" in err
    cfg.write_text('initial_profile = "missing.csv"\n')
    code, _, err = cli(["run", "--config", str(cfg)], capsys)
    assert code == 2 and "cannot read" in err and len(err.strip().splitlines()) == 1


def test_config_ic_and_initial_profile_together_rejected(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'ic = "unstable"\ninitial_profile = {[0.9] * 10 + [0.1] * 20!r}\n')
    out = tmp_path / "never.nc"
    code, _, err = cli(["run", "--config", str(cfg), "--out", str(out)], capsys)
    assert code == 2 and "both ic and initial_profile" in err


@pytest.mark.parametrize(
    "text, match",
    [
        ("0.1\nabc\n", "line 2: not a number"),
        ("0.1, 0.2\n0.3\n", "same number of columns; line 1 has 2, line 2 has 1"),
        ("1 2 3\n", "has 3 columns; initial_profile takes 1 or 2$"),
        ("# only a comment\n\n", "holds no numbers"),
    ],
)
def test_data_file_reader_rejects_bad_files(tmp_path, text, match):
    from granmix.io.config import read_table
    from granmix.params import ParameterError

    path = tmp_path / "data.txt"
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        read_table(path, "initial_profile")


def test_data_file_reader_reads_csv_and_comments(tmp_path):
    from granmix.io.config import read_table
    from granmix.params import ParameterError

    path = tmp_path / "g.csv"
    path.write_text("# z [m], gdot [1/s]\n0.0, 1.0\n0.05, 2.0  # mid\n0.1; 3.0\n")
    np.testing.assert_array_equal(read_table(path, "shear_profile"), [[0, 1], [0.05, 2], [0.1, 3]])
    with pytest.raises(ParameterError, match="cannot read"):
        read_table(tmp_path / "missing.txt", "shear_profile")


def test_complex_initial_profile_refused():
    # numpy would cast it to real with only a warning, silently dropping the imaginary part
    phi0 = np.r_[np.zeros(100), np.ones(150)] * (1 + 0j)
    with pytest.raises(ParameterError, match="complex"):
        check_initial_profile(phi0)
