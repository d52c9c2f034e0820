"""`granmix reproduce`: the study dataset, the summary, the report's claims, the figures."""

import csv

import numpy as np
import pytest

from granmix import Parameters, open_dataset, simulate, theory
from granmix.diagnostics import power_law_fit
from granmix.report import (
    CLAIMS,
    HIGH_PE_WINDOWS,
    LOW_PE_WINDOWS,
    claim_lithostatic_converges,
    claim_pe_range,
    claim_tau_m_low_pe_stable,
    claim_tau_m_scaling,
    claim_tau_seg_scaling,
    evaluate_claims,
)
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
    "tau_seg_scaling",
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
    from granmix.io.store import CaseStore

    done = CaseStore(job.out / "store.zarr").committed()
    assert len(done) == 164 and {c.status for c in done.values()} == {"done"}
    assert {c.nz for c in done.values()} == {250, 500, 1000}
    assert not (job.out / "runs").exists()  # no per-case files any more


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
        "tau_seg",
        "tau_seg_hat",
        "tau_seg_diff",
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
    for name in ("tau_seg", "tau_seg_hat", "tau_seg_diff"):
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
        "tau_seg",
        "tau_seg_hat",
        "tau_seg_diff",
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
    assert len(rows) == len(CLAIM_KEYS) == len(CLAIMS)
    assert "| # | claim (paper) | paper's value | model here | verdict | reason |" in text
    for row, c in zip(rows, claims, strict=True):  # in the order of CLAIMS
        assert row.replace("\\|", "|").split(" | ")[1] == c.paper
        assert f"**{c.verdict}**" in row and c.paper_value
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


def test_pe_range_compares_the_spans(study):
    # the study spans 0.854 ... 160.5: every Pe lies inside 0.8 ... 200, but the upper end is 20 %
    # short of the stated one, so the span is not the paper's
    real = claim_pe_range(study)
    assert real.verdict == "partly" and "upper end 200" in real.reason
    lo, hi = np.nanmin(study["Pe"].values), np.nanmax(study["Pe"].values)
    span = study.copy(deep=True)
    span["Pe"][:] = 0.8 + (study["Pe"] - lo) * (200.0 - 0.8) / (hi - lo)  # exactly 0.8 ... 200
    assert claim_pe_range(span).verdict == "reproduced"
    wide = study.copy(deep=True)
    wide["Pe"][:] = 2.0 * study["Pe"]  # up to 321: beyond the stated range
    assert claim_pe_range(wide).verdict == "not reproduced"


def test_lithostatic_convergence_verdict_is_computed(study):
    assert claim_lithostatic_converges(study).verdict == "partly"  # absolute gap only
    rd = study["size_ratio"].values
    conv = study.copy(deep=True)
    theory_d = conv["delta_m_theory"].sel(ic="stable").values
    lith = conv["delta_m_lithostatic_estimate"]
    lith.loc[{"ic": "stable", "size_ratio": rd[rd >= 3]}] = theory_d[rd >= 3]
    assert claim_lithostatic_converges(conv).verdict == "reproduced"
    apart = study.copy(deep=True)
    apart["delta_m_lithostatic_estimate"].loc[{"ic": "stable"}] = theory_d + 0.1
    assert claim_lithostatic_converges(apart).verdict == "not reproduced"


def _by_count(ok: list[bool]) -> str:
    return "reproduced" if all(ok) else "partly" if any(ok) else "not reproduced"


def test_tau_m_exponents_are_judged_over_several_windows(study):
    pe = study["Pe"].sel(ic="stable").values
    tau = study["tau_m_diff"].sel(ic="stable").values
    low = claim_tau_m_low_pe_stable(study)
    # independently: the low-Pe exponent of the stable start in every window
    fits = [power_law_fit(pe, tau, 0.0, w * theory.PE_CRITICAL) for w in LOW_PE_WINDOWS]
    flat = [abs(f[0]) <= 0.2 for f in fits]
    assert low.verdict == _by_count(flat)
    assert low.verdict == "partly"  # |a| <= 0.2 up to Pe < 3 Pe_c, not up to 4 Pe_c
    for f in fits:
        assert f"{f[0]:+.2f}" in low.model
    # a stable tau_m exactly flat at low Pe passes in every window
    fake = study.copy(deep=True)
    fake["tau_m_diff"].loc[{"ic": "stable"}] = np.where(pe < 5 * theory.PE_CRITICAL, 0.3, tau)
    assert claim_tau_m_low_pe_stable(fake).verdict == "reproduced"
    # the high-Pe exponent: an exact Pe^-0.6 for both starts passes every window
    assert claim_tau_m_scaling(study).verdict == "partly"  # the unstable start is ~ -0.8
    fake["tau_m_diff"][:] = 0.5 * study["Pe"] ** -0.6
    assert claim_tau_m_scaling(fake).verdict == "reproduced"


def test_tau_seg_row_reports_the_fitted_exponent(study):
    c = claim_tau_seg_scaling(study)
    pe = study["Pe"].sel(ic="unstable").values
    tau = study["tau_seg_diff"].sel(ic="unstable").values
    for w in HIGH_PE_WINDOWS:
        a = power_law_fit(pe, tau, w * theory.PE_CRITICAL)[0]
        assert f"{a:+.2f}" in c.model
    fits = [power_law_fit(pe, tau, w * theory.PE_CRITICAL)[0] for w in HIGH_PE_WINDOWS]
    assert c.verdict == _by_count([abs(a + 1) <= 0.1 for a in fits])
    fake = study.copy(deep=True)
    fake["tau_seg_diff"][:] = 0.7 / study["Pe"]  # Section 5's scaling exactly
    assert claim_tau_seg_scaling(fake).verdict == "reproduced"
    # and it lies between tau_m and t_steady in every unstable run
    x = study.sel(ic="unstable")
    has = np.isfinite(x["tau_seg"].values)
    assert has.sum() == 22
    end = x["tau_m"].values[has] + x["tau_seg"].values[has]
    assert np.all(x["tau_m"].values[has] < end) and np.all(end < x["t_steady"].values[has])


def test_fig5_has_the_tau_seg_panel(study):
    import matplotlib.pyplot as plt

    from granmix.figures.paper import _fig5

    fig = _fig5(study)
    panels = [ax for ax in fig.axes if "segregation time" in ax.get_ylabel()]
    assert len(panels) == 1
    (ax,) = panels
    x = study.sel(ic="unstable")
    plotted = {line.get_label(): line for line in ax.get_lines()}
    hat = next(v for k, v in plotted.items() if "units of $h/f_{sl}$" in k)
    np.testing.assert_array_equal(hat.get_ydata(), x["tau_seg_hat"].values)
    assert any("Pe^{-1}" in k for k in plotted)  # Section 5's slope
    plt.close(fig)


def test_figures_drawn_in_two_processes_equal_those_drawn_in_one(job, study, tmp_path):
    """The job (workers=2) drew its figures in this process and a forked child
    (figures/split.py, where fork and two CPUs exist); drawn here alone, pixel for pixel the
    same."""
    import matplotlib.image as mpimg

    from granmix.figures.paper import FIGURES, make_figures

    paths = make_figures(study, tmp_path, processes=1)
    assert [p.name for p in paths] == [f"{n}.{e}" for n in FIGURES for e in ("png", "pdf")]
    assert [p.name for p in job.files if p.parent == job.out and p.suffix in (".png", ".pdf")] \
        == [p.name for p in paths]  # fmt: skip
    for name in FIGURES:
        split_png = mpimg.imread(job.out / f"{name}.png")
        alone_png = mpimg.imread(tmp_path / f"{name}.png")
        assert split_png.shape == alone_png.shape and np.array_equal(split_png, alone_png), name
