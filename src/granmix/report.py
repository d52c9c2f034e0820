"""The claims report: every claim of the paper beside what the model gives, with a verdict.

The report is a list of claims, :data:`CLAIMS`, in report order: one small function each, of the
study dataset (``study.nc``), returning a :class:`Claim` (the claim as the paper states it, the
paper's value, the model's value, a verdict and the reason) or None where the study has no data for
it. The physics comes from the study dataset and :mod:`granmix.theory`; the report only compares,
with the criterion written next to each claim. The model is never tuned towards a claim.
Verdicts: ``reproduced``, ``partly``, ``not reproduced``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from . import theory
from ._version import __version__
from .diagnostics import power_law_fit
from .params import Parameters

__all__ = [
    "Claim",
    "CLAIMS",
    "HIGH_PE_WINDOWS",
    "LOW_PE_WINDOWS",
    "evaluate_claims",
    "power_law_exponent",
    "window_exponents",
    "render_report",
]

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"

#: fits of tau(Pe) "at high Pe" are made over Pe > w Pe_c for each w (several windows, so a
#: verdict does not hang on one choice of where high Pe begins)
HIGH_PE_WINDOWS = (1.0, 2.0, 5.0, 10.0)
#: fits "at low Pe" over Pe < w Pe_c for each w
LOW_PE_WINDOWS = (1.5, 2.0, 3.0, 4.0)


@dataclass(frozen=True)
class Claim:
    key: str
    paper: str  #: the claim as the paper states it
    paper_value: str  #: the paper's number (or range, or exponent)
    model: str  #: what the model gives here
    verdict: str
    reason: str  #: why, in one or two sentences (always given where not reproduced)


def _params(study: xr.Dataset, size_ratio: float) -> Parameters:
    values = {k: study.attrs[k] for k in Parameters.field_names() if k in study.attrs}
    return Parameters.from_mapping({**values, "size_ratio": size_ratio})


def power_law_exponent(pe: np.ndarray, tau: np.ndarray, pe_min: float) -> float:
    """Least-squares exponent a of tau = c Pe^a over the runs with Pe > pe_min (NaN if < 3)."""
    fit = power_law_fit(pe, tau, pe_min)
    return float("nan") if fit is None else fit[0]


def window_exponents(
    pe: np.ndarray, tau: np.ndarray, windows: Sequence[float], above: bool
) -> list[tuple[float, float, int]]:
    """(w, a, n) for each window: the exponent a of tau ~ Pe^a fitted over the n runs with
    Pe > w Pe_c (``above``) or Pe < w Pe_c; a is NaN with fewer than 3 runs."""
    out = []
    for w in windows:
        lo, hi = (w * theory.PE_CRITICAL, np.inf) if above else (0.0, w * theory.PE_CRITICAL)
        fit = power_law_fit(pe, tau, lo, hi)
        out.append((w, np.nan, 0) if fit is None else (w, fit[0], fit[2]))
    return out


def _windows_text(fits: list[tuple[float, float, int]], above: bool) -> str:
    sign = ">" if above else "<"

    def edge(w: float) -> str:
        return "Pe_c" if w == 1 else f"{w:g} Pe_c"

    return ", ".join(f"{a:+.2f} (Pe {sign} {edge(w)}, {n} runs)" for w, a, n in fits)


def _count_verdict(n_ok: int, n: int) -> str:
    """reproduced if the criterion holds in all n cases, partly in some, not reproduced in none."""
    return REPRODUCED if n and n_ok == n else PARTLY if n_ok else NOT


def _row(study: xr.Dataset, name: str, ic: str) -> np.ndarray:
    return study[name].sel(ic=ic).values


# ---------------------------------------------------------------------- the claims, in order
def claim_pe_rd2(study: xr.Dataset) -> Claim:
    """Pe(R_d = 2) = 15.85 (Fig. 4 caption), within 0.5 %."""
    pe2 = float(study["Pe"].sel(ic="stable", size_ratio=2.0))
    rel = abs(pe2 - 15.85) / 15.85
    pe2_e21 = theory.peclet(_params(study, 2.0).replace(E=2.1))
    side = "below" if pe2 < 15.85 else "above"
    return Claim(
        "Pe_rd2",
        "Pe(R_d = 2) = 15.85",
        "15.85",
        f"{pe2:.4f} ({100 * rel:.2f} % {side})",
        REPRODUCED if rel < 5e-3 else NOT,
        f"Table 1 exactly gives {pe2:.4f}; the printed 15.85 is what E rounded to 2.1 gives "
        f"({pe2_e21:.3f}).",
    )


def claim_rc(study: xr.Dataset) -> Claim:
    """Both roots of eq. (Rc), to the paper's two decimals."""
    rc, rneg = study.attrs["R_c"], study.attrs["R_c_negative"]
    ok = round(rc, 2) == 1.27 and round(rneg, 2) == -0.22
    return Claim(
        "R_c",
        "R_c ~= 1.27 (and a negative root ~= -0.22)",
        "1.27, -0.22",
        f"{rc:.4f} and {rneg:.4f}",
        REPRODUCED if ok else NOT,
        "positive and negative roots of eq. (Rc) with Table 1.",
    )


#: the Pe span the paper states for its study (Section 2)
PAPER_PE_RANGE = (0.8, 200.0)


def claim_pe_range(study: xr.Dataset) -> Claim:
    """The study's Pe span against the paper's stated span: each end within 10 % -> reproduced;
    the span inside the stated one but an end further off -> partly; beyond it -> not."""
    lo_p, hi_p = PAPER_PE_RANGE
    pe_all = study["Pe"].values[np.isfinite(study["Pe"].values)]
    lo, hi = float(pe_all.min()), float(pe_all.max())
    err_lo, err_hi = abs(lo / lo_p - 1.0), abs(hi / hi_p - 1.0)
    inside = lo >= lo_p and hi <= hi_p
    if err_lo <= 0.1 and err_hi <= 0.1:
        verdict = REPRODUCED
    else:
        verdict = PARTLY if inside else NOT
    rd_max = float(study["size_ratio"].values.max())
    pe_local = theory.peclet_max(_params(study, rd_max))
    ends = []
    for name, err, value, paper in (("lower", err_lo, lo, lo_p), ("upper", err_hi, hi, hi_p)):
        if err > 0.1:
            ends.append(f"the {name} end {paper:g} is {100 * err:.0f} % off ({value:.4g})")
    gap = "; ".join(ends) if ends else "both ends within 10 %"
    return Claim(
        "Pe_range",
        "0.8 <= Pe <= 200 over the study",
        "0.8 ... 200",
        f"{lo:.3f} <= Pe(K) <= {hi:.1f}",
        verdict,
        f"the spans are compared end by end (10 %): {gap}"
        + (", though every Pe lies inside the stated range" if inside and ends else "")
        + f". Pe at phi_s = K; the local Pe(phi_s) of the closure reaches {pe_local:.0f} where "
        f"phi_s -> 0 at R_d = {rd_max:g}.",
    )


def claim_s_inf_spe(study: xr.Dataset) -> Claim:
    """S_inf against eq. (SPe): max deviation < 5e-3 reproduced, < 5e-2 partly."""
    s_num = study["S_inf"].values
    dev = np.nanmax(np.abs(s_num - study["S_inf_theory"].values))
    dev_exact = np.nanmax(np.abs(s_num - study["S_inf_exact"].values))
    return Claim(
        "S_inf_SPe",
        "S_inf follows eq. (SPe), S = 1 - (4/Pe) tanh(Pe/4)",
        "eq. (SPe)",
        f"max |S_inf - eq. (SPe)| = {dev:.4f}; max |S_inf - exact| = {dev_exact:.1e}",
        REPRODUCED if dev < 5e-3 else PARTLY if dev < 5e-2 else NOT,
        "eq. (SPe) is the constant-Pe result; with the E term Pe grows where small grains are "
        "scarce (Pe(0)/Pe(1) = 1 + E (R_d - 1)), which lowers S_inf. The exact steady state of "
        "the same phi-dependent closure matches the simulations.",
    )


def claim_s_inf_monotone(study: xr.Dataset) -> Claim:
    """S_inf strictly increasing in R_d for both starts, and below 1."""
    s_num = study["S_inf"].values
    mono = all(np.all(np.diff(v[np.isfinite(v)]) > 0) for v in s_num)
    smax = float(np.nanmax(s_num))
    return Claim(
        "S_inf_monotone",
        "S_inf grows with R_d and never reaches 1",
        "increasing, < 1",
        f"S_inf rises {'monotonically' if mono else 'NOT monotonically'} from "
        f"{np.nanmin(s_num):.4f} to {smax:.4f}",
        REPRODUCED if mono and smax < 1 else NOT,
        "both starts.",
    )


def claim_steady_independent(study: xr.Dataset) -> Claim:
    """Final profiles of both starts equal to 1e-5."""
    both = np.isfinite(study["phi_s_final"].values).all(axis=(0, 2))
    diff = np.abs(
        study["phi_s_final"].sel(ic="stable").values[both]
        - study["phi_s_final"].sel(ic="unstable").values[both]
    ).max()
    return Claim(
        "steady_independent",
        "the steady state does not depend on the start",
        "independent",
        f"max |phi_stable - phi_unstable| = {diff:.1e} over {both.sum()} R_d",
        REPRODUCED if diff < 1e-5 else NOT,
        "stopping tolerance 1e-8 on the rate.",
    )


def claim_transient_minimum(study: xr.Dataset) -> Claim:
    """Every unstable run has min S below S_inf (by more than 1e-6)."""
    s_t = study["S"].sel(ic="unstable").values
    s_inf_u = _row(study, "S_inf", "unstable")
    has = np.isfinite(s_inf_u)
    depth = s_inf_u[has] - np.nanmin(s_t[has], axis=-1)
    n_min = int(np.sum(depth > 1e-6))
    return Claim(
        "transient_minimum",
        "the unstable start passes through a transient minimum of S",
        "a minimum in every run",
        f"{n_min}/{has.sum()} runs; S_inf - min S from {depth.min():.2e} to {depth.max():.3f}",
        _count_verdict(n_min, int(has.sum())),
        "the minimum is shallow at low Pe, where diffusion dominates.",
    )


def claim_delta_m_5pct(study: xr.Dataset) -> Claim:
    """Mean relative gap to 2.634/Pe: <= 5 % reproduced, <= 10 % partly."""
    rd = study["size_ratio"].values
    d_num = study["delta_m"].values
    rel_th = np.abs(d_num / study["delta_m_theory"].values - 1)
    rel_ex = np.abs(d_num / study["delta_m_exact"].values - 1)
    above = (rd[None, :] > study.attrs["R_c"]) & np.isfinite(d_num)
    m_all, m_above = np.nanmean(rel_th), np.mean(rel_th[above])
    return Claim(
        "delta_m_5pct",
        "numeric delta_m within 5 % of 2.634/Pe on average",
        "5 %",
        f"mean |delta_m/(2.634/Pe) - 1| = {100 * m_all:.1f} % (all runs), "
        f"{100 * m_above:.1f} % (R_d > R_c); against the exact steady state "
        f"{100 * np.nanmean(rel_ex):.1f} %",
        REPRODUCED if m_all <= 0.05 else PARTLY if m_all <= 0.10 else NOT,
        "2.634/Pe is the constant-Pe logistic; with phi-dependent Pe the profile is steeper on "
        "the large-grain side and the layer thinner. The gap is the closure, not the numerics: "
        "the exact steady state of the same closure agrees with the runs.",
    )


def claim_delta_m_saturated(study: xr.Dataset) -> Claim:
    """delta_m = 1 exactly for every run below R_c, < 1 for every run above."""
    rd = study["size_ratio"].values
    d_num = study["delta_m"].values
    below = rd < study.attrs["R_c"]
    d_below = d_num[:, below][np.isfinite(d_num[:, below])]
    d_above = d_num[:, ~below][np.isfinite(d_num[:, ~below])]
    ok = np.all(d_below == 1.0) and np.all(d_above < 1.0)
    return Claim(
        "delta_m_saturated",
        "delta_m = 1 below R_c (domain-spanning layer)",
        "1 below R_c",
        f"delta_m = 1 for {int(np.sum(d_below == 1.0))} of {d_below.size} runs with R_d < R_c; "
        f"largest above: {d_above.max():.3f}",
        REPRODUCED if ok else NOT,
        "curvature method, wall rule.",
    )


def claim_lithostatic_converges(study: xr.Dataset) -> Claim:
    """eq. (delta_m_Pe_eff) against 2.634/Pe over R_d > R_c: reproduced if they converge in
    relative terms (within 5 % at the largest R_d), partly if only the absolute gap vanishes (at
    the largest R_d below 10 % of its largest value), else not."""
    rd = study["size_ratio"].values
    lith = _row(study, "delta_m_lithostatic_estimate", "stable")
    const = _row(study, "delta_m_theory", "stable")
    sel = (rd > study.attrs["R_c"]) & np.isfinite(lith) & np.isfinite(const)
    rd_s, gap = rd[sel], np.abs(lith[sel] - const[sel])
    rel = np.abs(lith[sel] / const[sel] - 1.0)
    rel_conv = bool(rel[-1] <= 0.05)
    abs_conv = bool(gap[-1] <= 0.1 * gap.max())
    verdict = REPRODUCED if rel_conv else PARTLY if abs_conv else NOT
    p = _params(study, 2.0)
    p_k = float(theory.lithostatic_pressure(p, p.small_fraction))
    j15 = np.flatnonzero(np.isclose(rd_s, 1.5))
    first = int(j15[0]) if j15.size else 0
    ratio = lith[sel] / const[sel]
    return Claim(
        "lithostatic_converges",
        "the lithostatic estimate, eq. (delta_m_Pe_eff), converges to the constant-pressure "
        "prediction at large R_d",
        "converges",
        f"absolute gap {gap[first]:.3f} at R_d = {rd_s[first]:g} -> {gap[-1]:.4f} at R_d = "
        f"{rd_s[-1]:g}; ratio {ratio[first]:.3f} -> {ratio[-1]:.3f}",
        verdict,
        f"relative gap at R_d = {rd_s[-1]:g}: {100 * rel[-1]:.0f} % (criterion 5 %); absolute gap "
        f"{100 * gap[-1] / gap.max():.0f} % of its largest (criterion 10 %). Both estimates tend "
        f"to 0, so their difference does; their ratio is p(z = K)/p0 = rho Phi g h (1 - K)/p0 = "
        f"{p_k:.0f} Pa / {p.p0:g} Pa at every R_d, so in relative terms they "
        + ("converge." if rel_conv else "never converge."),
    )


def claim_lithostatic_simulated(study: xr.Dataset) -> Claim | None:
    """The simulated lithostatic layer (beyond the paper's runs) against eq. (delta_m_Pe_eff):
    median relative gap <= 10 % reproduced, <= 30 % partly. None without lithostatic runs."""
    if (
        "delta_m_lithostatic" not in study
        or not np.isfinite(study["delta_m_lithostatic"].values).any()
    ):
        return None
    rd = study["size_ratio"].values
    lith = _row(study, "delta_m_lithostatic_estimate", "stable")
    const = _row(study, "delta_m_theory", "stable")
    sim = study["delta_m_lithostatic"].values
    exact_l = study["delta_m_lithostatic_exact"].values
    uni = _row(study, "delta_m", "stable")
    above = (rd > rd[np.argmax(sim < 1)] - 1e-9) & np.isfinite(sim) & (sim < 1)
    est_over = lith[above] / sim[above] - 1.0
    corr = sim[above] / uni[above] - 1.0
    sim_exact = np.nanmax(np.abs(sim[above] / exact_l[above] - 1.0))
    med = float(np.median(np.abs(est_over)))
    # est/sim = (2.634/Pe over the uniform-pressure numerics) x (the estimate's depth factor
    # over the simulated lithostatic/uniform ratio)
    base_f = float(np.median(const[above] / uni[above]))
    depth_f = float(np.median((lith[above] / const[above]) / (sim[above] / uni[above])))
    j2 = int(np.flatnonzero(np.isclose(rd, 2.0))[0])
    return Claim(
        "lithostatic_simulated",
        "with lithostatic pressure the mixing layer is given by eq. (delta_m_Pe_eff); "
        "the correction to constant pressure is present but small",
        "eq. (delta_m_Pe_eff)",
        f"simulated (nz = {study.attrs.get('lithostatic_nz', '?')}, {int(above.sum())} "
        f"runs with delta_m < 1): delta_m = {sim[j2]:.4f} at R_d = 2 (estimate "
        f"{lith[j2]:.4f}, uniform pressure {uni[j2]:.4f}); the estimate is "
        f"{100 * np.min(est_over):+.0f} % to {100 * np.max(est_over):+.0f} % off the "
        f"simulation (median |.| {100 * med:.0f} %); lithostatic/uniform - 1 = "
        f"{100 * np.min(corr):+.0f} % to {100 * np.max(corr):+.0f} %; simulation vs "
        f"exact steady state within {100 * sim_exact:.1f} %",
        REPRODUCED if med <= 0.1 else PARTLY if med <= 0.3 else NOT,
        f"the estimate is the constant-Pe result 2.634/Pe times a fixed depth factor: the "
        f"first already over-estimates the uniform-pressure numerics (median factor "
        f"{base_f:.3f}, row 8), and the depth factor evaluated at z = K, phi = 1/2 "
        f"under-states the thinning (median factor {depth_f:.3f}); the exact steady state "
        "under p ~ (1 - z) is separable (G(phi) = z0 + ln(1 - z)/beta), so the simulated "
        "layer is checked against it, not against the estimate.",
    )


def claim_tau_m_scaling(study: xr.Dataset) -> Claim:
    """tau_m ~ Pe^-0.6: |a + 0.6| <= 0.05 in h^2/D units, in every window of
    :data:`HIGH_PE_WINDOWS` for both starts -> reproduced; in some -> partly; in none -> not."""
    fits = {
        ic: window_exponents(
            _row(study, "Pe", ic), _row(study, "tau_m_diff", ic), HIGH_PE_WINDOWS, True
        )
        for ic in ("stable", "unstable")
    }
    ok = {ic: sum(abs(a + 0.6) <= 0.05 for _, a, _ in f) for ic, f in fits.items()}
    n = sum(len(f) for f in fits.values())
    summary = " and ".join(
        f"the {ic} start in {ok[ic]} of {len(fits[ic])} windows" for ic in ("stable", "unstable")
    )
    return Claim(
        "tau_m_scaling",
        "tau_m ~ Pe^-0.6 for both starts (Pe > Pe_c)",
        "-0.6",
        f"exponent in h^2/D units, stable: {_windows_text(fits['stable'], True)}; unstable: "
        f"{_windows_text(fits['unstable'], True)} (in t_hat units each is larger by 1)",
        _count_verdict(sum(ok.values()), n),
        "criterion |a + 0.6| <= 0.05 in the diffusive time h^2/D of Section 5 (t_hat = Pe t_D, "
        f"so in t_hat units the exponent is larger by exactly 1); it holds for {summary}.",
    )


def _claim_tau_m_low_pe(study: xr.Dataset, ic: str) -> Claim:
    fits = window_exponents(
        _row(study, "Pe", ic), _row(study, "tau_m_diff", ic), LOW_PE_WINDOWS, False
    )
    flat = ic == "stable"  # stable: nearly independent; unstable: a measurable dependence
    ok = [np.isfinite(a) and (abs(a) <= 0.2 if flat else abs(a) > 0.2) for _, a, _ in fits]
    crit = "|a| <= 0.2 (a third of the high-Pe 0.6)" if flat else "|a| > 0.2"
    return Claim(
        f"tau_m_low_pe_{ic}",
        "stable start: tau_m nearly independent of Pe at low Pe"
        if flat
        else "unstable start: tau_m retains a measurable Pe dependence at low Pe",
        "a ~ 0" if flat else "a != 0",
        f"tau_m ~ Pe^a with a (h^2/D units) = {_windows_text(fits, False)}; in t_hat units each "
        "is larger by 1",
        _count_verdict(sum(ok), len(fits)),
        f"criterion {crit} in h^2/D units (the unit of eq. (tau_m_scaling)), judged in every "
        f"window: it holds in {sum(ok)} of {len(fits)}"
        + ("" if all(ok) or not any(ok) else ", so the verdict depends on where low Pe ends")
        + ".",
    )


def claim_tau_m_low_pe_stable(study: xr.Dataset) -> Claim:
    """Stable start: |a| <= 0.2 over Pe < w Pe_c in every window of :data:`LOW_PE_WINDOWS`."""
    return _claim_tau_m_low_pe(study, "stable")


def claim_tau_m_low_pe_unstable(study: xr.Dataset) -> Claim:
    """Unstable start: |a| > 0.2 over Pe < w Pe_c in every window of :data:`LOW_PE_WINDOWS`."""
    return _claim_tau_m_low_pe(study, "unstable")


def claim_tau_seg_scaling(study: xr.Dataset) -> Claim | None:
    """tau_seg ~ Pe^-1 (Section 5): the unstable start's restratification time,
    |a + 1| <= 0.1 in h^2/D units in every window of :data:`HIGH_PE_WINDOWS` -> reproduced, in
    some -> partly, in none -> not. None if the study has no tau_seg."""
    if "tau_seg_diff" not in study:
        return None
    pe, tau = _row(study, "Pe", "unstable"), _row(study, "tau_seg_diff", "unstable")
    fits = window_exponents(pe, tau, HIGH_PE_WINDOWS, True)
    ok = sum(abs(a + 1.0) <= 0.1 for _, a, _ in fits)
    hat = _row(study, "tau_seg_hat", "unstable")
    fin = np.isfinite(hat)
    return Claim(
        "tau_seg_scaling",
        "the segregation (restratification) timescale scales as tau_seg ~ Pe^-1 over a unit "
        "height (Section 5)",
        "-1",
        f"unstable start, tau_seg = time from maximum mixing until S has recovered 99 % of "
        f"S_inf - S_min: tau_seg ~ Pe^a with a (h^2/D units) = {_windows_text(fits, True)}; "
        f"tau_seg_hat from {np.min(hat[fin]):.3g} to {np.max(hat[fin]):.3g} (t_hat units, "
        "where Pe^-1 would be a constant)",
        _count_verdict(ok, len(fits)),
        f"criterion |a + 1| <= 0.1 in h^2/D units; it holds in {ok} of {len(fits)} windows. "
        "The paper gives the scaling as an argument, not a measurement; the model's "
        "restratification is slower than Pe^-1 (in t_hat units it lengthens with Pe). For the "
        "stable start tau_seg is, by definition, the paper's own tau_m (the tau_m ~ Pe^-0.6 row).",
    )


#: The claims, in report order.
CLAIMS: tuple[Callable[[xr.Dataset], Claim | None], ...] = (
    claim_pe_rd2,
    claim_rc,
    claim_pe_range,
    claim_s_inf_spe,
    claim_s_inf_monotone,
    claim_steady_independent,
    claim_transient_minimum,
    claim_delta_m_5pct,
    claim_delta_m_saturated,
    claim_lithostatic_converges,
    claim_lithostatic_simulated,
    claim_tau_m_scaling,
    claim_tau_m_low_pe_stable,
    claim_tau_m_low_pe_unstable,
    claim_tau_seg_scaling,
)


def evaluate_claims(study: xr.Dataset) -> list[Claim]:
    """Evaluate each claim of :data:`CLAIMS` on the study dataset (skipping those without data)."""
    return [c for c in (f(study) for f in CLAIMS) if c is not None]


def _convergence_table(study: xr.Dataset) -> list[str]:
    nz = study.attrs["nz"]
    lines = [
        f"| start | R_d | Pe | delta_m (nz={nz}) | exact | rel. err | S_inf err | "
        f"tau_m_hat (nz={nz}) | (nz={2 * nz}) | Richardson | rel. err |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for ic in ("stable", "unstable"):
        for r in (1.1, 1.3, 1.5, 2.0, 2.5, 3.0, 3.2, 4.0, 4.5, 5.0):
            x = study.sel(ic=ic, size_ratio=r)
            if not np.isfinite(float(x["Pe"])):
                continue
            d, de = float(x["delta_m"]), float(x["delta_m_exact"])
            t, tf = float(x["tau_m_hat"]), float(x["tau_m_hat_fine"])
            tr = tf + (tf - t) / 3.0  # second-order Richardson
            lines.append(
                f"| {ic} | {r:g} | {float(x['Pe']):.2f} | {d:.5f} | {de:.5f} | "
                f"{abs(d / de - 1):.1e} | {abs(float(x['S_inf']) - float(x['S_inf_exact'])):.1e} | "
                f"{t:.5f} | {tf:.5f} | {tr:.5f} | {abs(t / tr - 1):.1e} |"
            )
    return lines


def render_report(study: xr.Dataset, elapsed: float | None = None) -> str:
    """The markdown report: claims table, then the grid-convergence appendix."""
    claims = evaluate_claims(study)
    nz = study.attrs["nz"]
    n_runs = int(np.isfinite(study["S_inf"].values).sum())
    out = [
        "# The paper's claims against granmix",
        "",
        f"granmix {__version__}; {n_runs} runs, Table 1 parameters, nz = {nz}, "
        f"{study.attrs.get('method', '?')} to steady state."
        + (f" Whole command: {elapsed:.1f} s." if elapsed is not None else ""),
        "",
        "Time units: t_hat = t f_sl(K)/h (Figs 2-3) and t_D = t D_sl(K)/h^2 = t_hat/Pe "
        "(Section 5). Verdicts are computed from `study.nc` by the criteria in "
        "`granmix/report.py`; nothing is tuned towards a claim.",
        "",
        "| # | claim (paper) | paper's value | model here | verdict | reason |",
        "|---|---|---|---|---|---|",
    ]

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    for i, c in enumerate(claims, 1):
        out.append(
            f"| {i} | {cell(c.paper)} | {cell(c.paper_value)} | {cell(c.model)} | "
            f"**{c.verdict}** | {cell(c.reason)} |"
        )
    tau_err = np.abs(
        study["tau_m_hat"]
        / (study["tau_m_hat_fine"] + (study["tau_m_hat_fine"] - study["tau_m_hat"]) / 3)
        - 1
    )
    d_err = abs(study["delta_m"] / study["delta_m_exact"] - 1)  # a DataArray: .sel below
    worst_d = float(d_err.max())
    r_worst = float(d_err.sel(ic="stable").idxmax())
    out += [
        "",
        "## Appendix: grid convergence at the paper's resolution",
        "",
        f"delta_m and S_inf at nz = {nz} against the exact steady state; tau_m_hat at nz = {nz} "
        f"against the Richardson extrapolation of nz = {nz} and {2 * nz}. Largest errors: "
        f"delta_m {100 * worst_d:.1f} % (R_d = {r_worst:g}), S_inf "
        f"{float(np.abs(study['S_inf'] - study['S_inf_exact']).max()):.1e}, tau_m "
        f"{100 * float(tau_err.max()):.2f} %. The mixing layer is resolved by "
        f"delta_m nz cells: at large R_d only a few cells carry it, so nz = {nz} is "
        "under-resolved there.",
        "",
        *_convergence_table(study),
        "",
    ]
    return "\n".join(out)
