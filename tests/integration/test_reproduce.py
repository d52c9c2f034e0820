"""`granmix reproduce`: the study dataset, the summary, the report's claims, the figures."""

import csv

import numpy as np
import pytest

from granmix import Parameters, open_dataset, simulate
from granmix.report import evaluate_claims
from granmix.study.jobs import reproduce
from granmix.study.paper import PAPER_SIZE_RATIOS

CLAIM_KEYS = {
    "Pe_rd2",
    "R_c",
    "Pe_range",
    "S_inf_SPe",
    "S_inf_monotone",
    "steady_independent",
    "transient_minimum",
    "delta_m_5pct",
    "delta_m_saturated",
    "lithostatic_converges",
    "lithostatic_simulated",
    "tau_m_scaling",
    "tau_m_low_pe_stable",
    "tau_m_low_pe_unstable",
}


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    result = reproduce(out, workers=2, progress=False)
    assert result.ok, result.sweep.summary()
    return result


@pytest.fixture(scope="module")
def study(job):
    return open_dataset(job.out / "study.nc")


def test_outputs_exist(job):
    names = {p.name for p in job.files}
    for n in ("study.nc", "summary.csv", "report.md"):
        assert n in names
    for k in (2, 3, 4, 5):
        for ext in ("png", "pdf"):
            path = job.out / f"fig{k}.{ext}"
            assert path.exists() and path.stat().st_size > 5_000, path
    # 62 runs on nz and on 2 nz, and 40 stable starts under lithostatic pressure on 4 nz
    assert len(list((job.out / "runs").glob("*.nc"))) == 164


def test_study_structure_and_units(study):
    assert list(study["ic"].values) == ["stable", "unstable"]
    np.testing.assert_allclose(study["size_ratio"], np.arange(11, 51) / 10)
    for name in (
        "Pe",
        "S_inf",
        "S_inf_theory",
        "S_inf_exact",
        "delta_m",
        "delta_m_theory",
        "delta_m_exact",
        "delta_m_lithostatic_estimate",
        "tau_m",
        "tau_m_hat",
        "tau_m_diff",
        "t_steady",
    ):
        assert study[name].dims == ("ic", "size_ratio"), name
    assert study["S"].dims == ("ic", "size_ratio", "t_hat")
    assert study["M"].dims == ("ic", "size_ratio", "t_hat")
    assert study["phi_s_final"].dims == ("ic", "size_ratio", "z_hat")
    assert study["phi_s_rd2"].dims == ("ic", "t_hat_rd2", "z_hat")
    for name in list(study.variables):
        assert "long_name" in study[name].attrs, name
        if study[name].dtype.kind == "f":
            assert "units" in study[name].attrs, name
    assert study["tau_m"].attrs["units"] == "s" and study["t_steady"].attrs["units"] == "s"
    assert "granmix_version" in study.attrs and study.attrs["E"] == 2.096
    # NaN exactly where the paper has no run
    has = np.isfinite(study["S_inf"].values)
    assert has[0].all()
    expect = np.isin(np.round(study["size_ratio"].values, 1), PAPER_SIZE_RATIOS["unstable"])
    assert (has[1] == expect).all() and has.sum() == 62


@pytest.mark.parametrize(
    "ic, r", [("stable", 2.0), ("unstable", 2.0), ("stable", 4.5), ("unstable", 1.3)]
)
def test_study_values_match_independent_runs(study, ic, r):
    run = simulate(Parameters(size_ratio=r), ic=ic, nz=250)
    x = study.sel(ic=ic, size_ratio=r)
    for name in ("Pe", "S_inf", "delta_m", "tau_m", "tau_m_hat", "tau_m_diff", "S_inf_exact"):
        assert float(x[name]) == pytest.approx(getattr(run, name), rel=1e-10), name
    np.testing.assert_allclose(x["phi_s_final"].values, run.phi_final, atol=1e-13)
    # the common-grid S(t_hat) is the run's S at the same t_hat
    k = np.searchsorted(study["t_hat"].values, 1.0)
    th = float(study["t_hat"][k])
    assert float(x["S"][k]) == pytest.approx(np.interp(th, run.t_hat, run.S), abs=2e-3)


@pytest.mark.parametrize("r", [1.5, 2.0, 4.0])
def test_lithostatic_values_match_independent_runs(study, r):
    run = simulate(Parameters(size_ratio=r, pressure="lithostatic"), ic="stable", nz=1000)
    x = study.sel(size_ratio=r)
    assert float(x["delta_m_lithostatic"]) == pytest.approx(run.delta_m, rel=1e-10)
    assert float(x["S_inf_lithostatic"]) == pytest.approx(run.S_inf, rel=1e-10)
    # independently: the exact separable steady state, and the simulation converged to it
    assert float(x["delta_m_lithostatic_exact"]) == pytest.approx(run.delta_m_exact, rel=1e-10)
    assert float(x["delta_m_lithostatic"]) == pytest.approx(run.delta_m_exact, rel=0.03)
    assert float(x["S_inf_lithostatic"]) == pytest.approx(run.S_inf_exact, abs=1e-4)


def test_lithostatic_claim_follows_the_data(study):
    claims = {c.key: c for c in evaluate_claims(study)}
    assert claims["lithostatic_simulated"].verdict == "not reproduced"  # estimate ~46 % off
    fake = study.copy(deep=True)
    # were the simulation equal to the estimate, the verdict would move to reproduced
    fake["delta_m_lithostatic"][:] = fake["delta_m_lithostatic_estimate"].sel(ic="stable").values
    assert {c.key: c for c in evaluate_claims(fake)}["lithostatic_simulated"].verdict == (
        "reproduced"
    )


def test_summary_csv(job):
    with open(job.out / "summary.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 62
    assert {r["ic"] for r in rows} == {"stable", "unstable"}
    for col in (
        "size_ratio",
        "Pe",
        "S_inf",
        "delta_m",
        "tau_m",
        "tau_m_hat",
        "tau_m_diff",
        "t_steady",
        "case_id",
    ):
        assert col in rows[0]
    assert all(r["status"] == "steady" for r in rows)


def test_report_has_every_claim_with_a_verdict(job, study):
    claims = evaluate_claims(study)
    assert {c.key for c in claims} == CLAIM_KEYS
    text = (job.out / "report.md").read_text()
    rows = [line for line in text.splitlines() if line.startswith("| ") and "**" in line]
    assert len(rows) == len(CLAIM_KEYS)
    for c in claims:
        assert c.verdict in ("reproduced", "partly", "not reproduced")
        assert c.reason
        assert c.paper in text.replace("\\|", "|")
    assert "## Appendix: grid convergence" in text


def test_claim_values_are_the_models(study):
    claims = {c.key: c for c in evaluate_claims(study)}
    assert "15.8295" in claims["Pe_rd2"].model
    assert "1.2664" in claims["R_c"].model and "-0.2206" in claims["R_c"].model
    # a claim's verdict follows the data: perturb the data, the verdict moves
    broken = study.copy(deep=True)
    broken["S_inf"].loc[{"ic": "stable", "size_ratio": 3.0}] = 0.1
    assert {c.key: c for c in evaluate_claims(broken)}["S_inf_monotone"].verdict == (
        "not reproduced"
    )


def test_rerun_computes_nothing(job):
    again = reproduce(job.out, workers=2, progress=False, figures=False)
    assert {o.status for o in again.sweep.outcomes} == {"cached"}
