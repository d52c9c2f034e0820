"""``granmix run`` with N species: the run file's contract, TOML arrays, and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from granmix import open_dataset
from granmix.cli import main
from granmix.variables import VARIABLES

TERNARY = ["--param", "diameters=71.5e-6,100e-6,143e-6", "--param", "fractions=0.2,0.3,0.5"]


def test_run_writes_the_n_species_file_and_figure(tmp_path, capsys):
    out, plot = tmp_path / "run.nc", tmp_path / "run.png"
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "run",
                *TERNARY,
                "--nz",
                "100",
                "--ic",
                "unstable",
                "--out",
                str(out),
                "--plot",
                str(plot),
            ]
        )
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "N=3" in text and "delta_m 0|1" in text
    ds = open_dataset(out)
    assert ds["phi"].dims == ("t", "species", "z")
    assert list(ds["species"].values) == [0, 1, 2]
    np.testing.assert_allclose(ds["diameter"].values, [71.5e-6, 100e-6, 143e-6])
    np.testing.assert_allclose(ds["density"].values, 2500.0)
    # the issue's contract: coordinates on species, so that each species' variables carry them
    for name in ("diameter", "density", "fraction"):
        assert name in ds.coords and ds[name].dims == ("species",)
    np.testing.assert_allclose(ds["phi"].sel(species=2)["diameter"].values, 143e-6)
    for name in ("dbar", "S", "S_species", "M", "S_inf", "S_inf_exact", "tau_m", "delta_m_pair"):
        assert name in ds, name
    assert ds["S"].attrs["long_name"] == VARIABLES["S_mixture"].long_name
    assert ds["dbar"].attrs["units"] == "m"
    np.testing.assert_allclose(ds["phi"].sum("species"), 1.0, atol=1e-12)
    assert plot.stat().st_size > 0


def test_toml_arrays_and_an_n_species_closure(tmp_path, capsys):
    cfg = tmp_path / "m.toml"
    cfg.write_text(
        'diameters = [71.5e-6, 143e-6]\nfractions = [0.4, 0.6]\nclosure = "schlick2016"\n'
        "C_s = 0.01\n"
    )
    with pytest.raises(SystemExit) as exc:
        main(["run", "--config", str(cfg), "--nz", "100"])
    assert exc.value.code == 0
    assert "closure=schlick2016" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["--param", "diameters=1e-4,2e-4", "--param", "fractions=0.2,0.3,0.5"], "same length"),
        ([*TERNARY, "--size-ratio", "2"], "size_ratio (bidisperse) and diameters"),
        ([*TERNARY, "--param", "small_fraction=0.3"], "small_fraction (bidisperse)"),
        (["--param", "diameters=1e-4,2e-4", "--param", "fractions=0.5,0.6"], "sum to"),
        (["--param", "diameters=1e-4,0", "--param", "fractions=0.5,0.5"], "diameters[1]"),
        ([*TERNARY, "--param", "densities=2500,2500"], "same length"),
        ([*TERNARY, "--param", "densities=2500,2500,-1"], "densities[2]"),
        ([*TERNARY, "--method", "RK45"], "does not take N species"),
        (["--param", "diameters=1e-4,x", "--param", "fractions=0.5,0.5"], "comma-separated"),
        (["--param", "closure=schlick2016"], "N-species closure"),
    ],
)
def test_bad_n_species_input_is_one_line_and_exit_2(args, expect, tmp_path, capsys):
    out = tmp_path / "never.nc"
    with pytest.raises(SystemExit) as exc:
        main(["run", *args, "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err
    assert not out.exists()


def test_initial_profile_file_with_one_column_per_species(tmp_path, capsys):
    nz = 100
    z = (np.arange(nz) + 0.5) / nz
    small = np.where(z > 0.5, 0.6, 0.0)  # small grains on top: an unstable start
    table = np.column_stack([small, 0.4 * np.ones(nz), 0.6 - small])
    path = tmp_path / "phi0.csv"
    np.savetxt(path, table, delimiter=",")
    out = tmp_path / "run.nc"
    with pytest.raises(SystemExit) as exc:
        main(["run", *TERNARY, "--initial-profile", str(path), "--out", str(out)])
    assert exc.value.code == 0
    ds = open_dataset(out)
    assert ds.attrs["ic"] == "user" and ds.sizes["z"] == nz
    np.testing.assert_allclose(ds["fraction"].values, table.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(ds["phi"].isel(t=0).values, table.T, atol=1e-15)
    bad = tmp_path / "bad.csv"
    np.savetxt(bad, table * 1.1, delimiter=",")
    with pytest.raises(SystemExit) as exc:
        main(["run", *TERNARY, "--initial-profile", str(bad)])
    assert exc.value.code == 2
    assert "sum to 1" in capsys.readouterr().err


@pytest.mark.parametrize("quiet", [False, True])
def test_run_shows_a_progress_line_on_stderr_unless_quiet(quiet, capsys, monkeypatch):
    # shown once a run has lasted DELAY s (0 here), on stderr only, removed at the end
    import granmix.runs.mixture as rm
    import granmix.solvers.mixture_compiled as mc

    monkeypatch.setattr(rm._RunProgress, "DELAY", 0.0)
    monkeypatch.setattr(mc, "_POLL", 1e-4)  # tick often: the run is short
    with pytest.raises(SystemExit) as exc:
        main(["run", *TERNARY, "--nz", "2000", "--t-end", "3000", *(["--quiet"] if quiet else [])])
    assert exc.value.code == 0
    got = capsys.readouterr()
    assert "N=3" in got.out and "granmix run:" not in got.out
    if quiet:
        assert "granmix run:" not in got.err
    else:
        assert "granmix run:" in got.err and "of 3000 s" in got.err


def test_the_progress_line_reports_the_model_time_and_the_api_checks_its_flag():
    import granmix.runs.mixture as rm
    from granmix import Mixture, Parameters, simulate_mixture
    from granmix.params import ParameterError

    report = rm._RunProgress(10.0, 50.0)
    report(2.0)
    report(1.0)  # never backwards
    assert report.bar.n == pytest.approx(20.0)
    report(9.0)  # clipped to t_end
    assert report.bar.n == pytest.approx(50.0)
    report.close()
    steady = rm._RunProgress(10.0, None)
    steady(3.0)
    assert steady.bar.n == pytest.approx(30.0) and steady.bar.total is None
    steady.close()
    mix = Mixture([71.5e-6, 100e-6, 143e-6], [0.2, 0.3, 0.5])
    with pytest.raises(ParameterError, match="progress must be True or False"):
        simulate_mixture(Parameters(), mix, nz=40, progress="yes")  # type: ignore[arg-type]
