"""granmix fit at the command line: the fit.nc contract, the figure, and bad input."""

import numpy as np
import pytest

from granmix import Parameters, open_dataset
from granmix.cli import main
from granmix.inference.synthetic import synthetic_data

TRUTH = Parameters()
H = TRUTH.layer_height


def _write(path, d, sigma=True, experiment=None):
    cols = (
        ["t", "z", "phi_s"] + (["sigma"] if sigma else []) + (["experiment"] if experiment else [])
    )
    lines = [",".join(cols)]
    for i in range(len(d)):
        row = [f"{float(d.t[i])}", f"{float(d.z[i])!r}", f"{float(d.phi_s[i])!r}"]
        if sigma:
            row.append(f"{float(d.sigma[i])!r}")
        if experiment:
            row.append(experiment)
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_fit_writes_the_file_contract_and_the_figure(tmp_path, capsys):
    z = np.linspace(0.05, 0.95, 12) * H
    d = synthetic_data(TRUTH, [5e3, np.inf], z, sigma=0.02, seed=4)
    csv = _write(tmp_path / "data.csv", d)
    out, png = tmp_path / "fit.nc", tmp_path / "fit.png"
    main_args = ["fit", "--data", str(csv), "--fit", "A,B", "--out", str(out), "--plot", str(png)]
    with pytest.raises(SystemExit) as exc:
        main([*main_args, "--start", "A=0.15"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "fit (lsq) of A, B" in text and "chi2/dof" in text
    ds = open_dataset(out)
    assert list(ds["parameter"].values) == ["A", "B"]
    for name in ("estimate", "std_error", "ci_low", "ci_high", "identifiable", "correlation"):
        assert ds[name].dims[0] == "parameter", name
    for name in ("t_data", "z_data", "phi_s_data", "sigma_data", "phi_s_model", "residual"):
        assert ds[name].dims == ("point",) and ds[name].size == len(d), name
    np.testing.assert_allclose(ds["residual"], ds["phi_s_data"] - ds["phi_s_model"])
    for attr in ("chi2", "dof", "method", "granmix_version"):
        assert attr in ds.attrs, attr
    assert ds.attrs["method"] == "lsq" and ds.attrs["fixed_E"] == TRUTH.E
    assert ds["identifiable"].values.tolist() == [1, 1]
    assert png.stat().st_size > 1000


def test_steady_only_cli_reports_the_combination(tmp_path, capsys):
    z = np.linspace(0.02, 0.98, 30) * H
    csv = _write(tmp_path / "steady.csv", synthetic_data(TRUTH, [np.inf], z, sigma=0.02, seed=9))
    out = tmp_path / "fit.nc"
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", str(csv), "--fit", "A,B,E", "--out", str(out)])
    assert exc.value.code == 0
    ds = open_dataset(out)
    ident = dict(
        zip(ds["parameter"].values.tolist(), ds["identifiable"].values.tolist(), strict=True)
    )
    assert ident == {"A": 0, "B": 0, "E": 1, "B_over_A": 1}
    assert "B_over_A" in capsys.readouterr().out


GOOD = "t,z,phi_s,sigma\ninf,0.01,0.9,0.02\ninf,0.05,0.5,0.02\ninf,0.08,0.1,0.02\n"


@pytest.mark.parametrize(
    ("text", "args", "expect"),
    [
        ("t,z,phi_s\ninf,0.01,nan\n", [], "NaN"),
        ("t,z,phi_s\ninf,0.5,0.5\n", [], "outside the layer"),
        ("t,z,phi_s\ninf,0.01,7.0\n", [], "phi_s=7 is outside"),
        ("t,z,phi_s,sigma\ninf,0.01,0.5,-0.02\n", [], "sigma=-0.02 is outside"),
        ("t,z,phi_s,sigma\n", [], "no rows"),
        (GOOD, ["--fit", "A,Bogus"], "unknown parameter 'Bogus'"),
        (GOOD, ["--fit", "B,E", "--param", "B=0.3"], "both fitted"),
        (GOOD, ["--fit", "size_ratio", "--size-ratio", "2.5"], "both fitted"),
        (GOOD, ["--fit", "B", "--start", "E=1"], "not a fitted parameter"),
        (GOOD, ["--method", "mcmc", "--walkers", "3"], "walkers=3 must be even"),
        (GOOD, ["--fit", "B,E", "--method", "mcmc", "--walkers", "2"], ">= 2 x 2"),
        (GOOD, ["--fit", "B,"], "--fit has an empty name at position 2 in 'B,'"),
        ("t,z,phi_s,z\ninf,0.01,0.9,0.01\n", [], "column 'z' is named twice"),
        ("t,z,phi_s\ninf,0.01,0.9\ninf,0.02,1.9\n", [], "line 3: phi_s=1.9 is outside"),
    ],
)
def test_bad_input_is_one_line_exit_2_no_file(tmp_path, capsys, text, args, expect):
    csv = tmp_path / "data.csv"
    csv.write_text(text)
    out = tmp_path / "fit.nc"
    fit_names = [] if "--fit" in args else ["--fit", "B,E"]
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", str(csv), *fit_names, *args, "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err
    assert err[0].startswith("granmix: error:")
    assert not out.exists() and not list(tmp_path.glob("*.nc"))


def test_two_experiments_with_their_own_conditions(tmp_path, capsys):
    z = np.linspace(0.02, 0.98, 25) * H
    rows = ["t,z,phi_s,sigma,experiment"]
    for name, ratio, seed in (("two", 2.0, 21), ("three", 3.0, 22)):
        d = synthetic_data(TRUTH.replace(size_ratio=ratio), [np.inf], z, sigma=0.02, seed=seed)
        rows += [
            f"inf,{float(zi)!r},{float(p)!r},0.02,{name}"
            for zi, p in zip(d.z, d.phi_s, strict=True)
        ]
    csv = tmp_path / "two.csv"
    csv.write_text("\n".join(rows) + "\n")
    cfg = tmp_path / "fit.toml"
    cfg.write_text("[experiments.two]\nsize_ratio = 2.0\n[experiments.three]\nsize_ratio = 3.0\n")
    out = tmp_path / "fit.nc"
    args = ["fit", "--data", str(csv), "--fit", "B,E", "--out", str(out)]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--config", str(cfg)])
    assert exc.value.code == 0
    ds = open_dataset(out)
    assert set(ds["experiment"].values.tolist()) == {"two", "three"}
    for name in ("B", "E"):
        row = ds.sel(parameter=name)
        assert row["ci_low"] <= getattr(TRUTH, name) <= row["ci_high"], name
    assert ds.attrs["chi2_per_dof"] < 2
    # without the conditions both experiments are taken at R_d = 2: the fit says it is poor
    with pytest.raises(SystemExit):
        main([*args[:-1], str(tmp_path / "wrong.nc")])
    assert "POOR FIT" in capsys.readouterr().out


def test_config_errors_name_the_file_and_the_table(tmp_path, capsys):
    csv = tmp_path / "data.csv"
    csv.write_text(GOOD)
    cfg = tmp_path / "fit1.toml"
    cfg.write_text('[experiments.slow]\nu0 = "fast"\n')
    out = tmp_path / "fit.nc"
    with pytest.raises(SystemExit) as exc:
        main(["fit", "--data", str(csv), "--fit", "B", "--config", str(cfg), "--out", str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"granmix: error: config {str(cfg)!r} [experiments.slow]: u0 must be a real number, "
        "got 'fast'"
    ]
    assert not out.exists()


def test_a_short_mcmc_chain_is_reported_as_not_converged(tmp_path, capsys):
    pytest.importorskip("emcee")
    from granmix.inference.mcmc import ConvergenceWarning

    z = np.linspace(0.02, 0.98, 15) * H
    csv = _write(tmp_path / "steady.csv", synthetic_data(TRUTH, [np.inf], z, sigma=0.02, seed=5))
    out = tmp_path / "fo.nc"
    args = ["fit", "--data", str(csv), "--out", str(out), "--nz", "60", "--fit", "B"]
    with pytest.raises(SystemExit) as exc, pytest.warns(ConvergenceWarning, match="NOT CONVERGED"):
        main([*args, "--method", "mcmc", "--walkers", "2", "--steps", "3"])
    assert exc.value.code == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    row = next(line for line in lines if line.strip().startswith("B "))
    assert row.split()[-1] == "unconverged"
    assert any(line.startswith("  note: NOT CONVERGED") for line in lines)
    assert "autocorrelation time 0 steps" not in captured.out
    ds = open_dataset(out)
    assert ds.attrs["mcmc_converged"] == 0
