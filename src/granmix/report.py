"""The claims report: every claim of the paper beside what the model gives, with a verdict.

Verdicts are computed from the study dataset with the criteria written next to each claim; the
model is never tuned towards a claim. Verdicts: ``reproduced``, ``partly``, ``not reproduced``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from . import theory
from ._version import __version__
from .closures import make_closure
from .params import Parameters

__all__ = ["Claim", "evaluate_claims", "power_law_exponent", "render_report"]

REPRODUCED, PARTLY, NOT = "reproduced", "partly", "not reproduced"


@dataclass(frozen=True)
class Claim:
    key: str
    paper: str  #: the claim as the paper states it
    model: str  #: what the model gives here
    verdict: str
    reason: str  #: why, in one or two sentences (always given where not reproduced)


def _params(study: xr.Dataset, size_ratio: float) -> Parameters:
    values = {k: study.attrs[k] for k in Parameters.field_names() if k in study.attrs}
    return Parameters.from_mapping({**values, "size_ratio": size_ratio})


def power_law_exponent(pe: np.ndarray, tau: np.ndarray, pe_min: float) -> float:
    """Least-squares exponent a of tau = c Pe^a over the runs with Pe > pe_min."""
    ok = np.isfinite(pe) & np.isfinite(tau) & (pe > pe_min) & (tau > 0)
    if ok.sum() < 3:
        return float("nan")
    return float(np.polyfit(np.log(pe[ok]), np.log(tau[ok]), 1)[0])


def _row(study: xr.Dataset, name: str, ic: str) -> np.ndarray:
    return study[name].sel(ic=ic).values


def evaluate_claims(study: xr.Dataset) -> list[Claim]:
    """Evaluate each claim of the paper on the study dataset."""
    rd = study["size_ratio"].values
    pe_c = theory.PE_CRITICAL
    claims: list[Claim] = []

    # 1. Pe(R_d = 2) = 15.85
    pe2 = float(study["Pe"].sel(ic="stable", size_ratio=2.0))
    rel = abs(pe2 - 15.85) / 15.85
    pe2_e21 = make_closure(_params(study, 2.0).replace(E=2.1)).Pe
    claims.append(
        Claim(
            "Pe_rd2",
            "Pe(R_d = 2) = 15.85",
            f"{pe2:.4f} ({100 * rel:.2f} % below)",
            REPRODUCED if rel < 5e-3 else NOT,
            f"Table 1 exactly gives {pe2:.4f}; the printed 15.85 is what E rounded to 2.1 gives "
            f"({pe2_e21:.3f}).",
        )
    )

    # 2. R_c
    rc, rneg = study.attrs["R_c"], study.attrs["R_c_negative"]
    ok = round(rc, 2) == 1.27 and round(rneg, 2) == -0.22
    claims.append(
        Claim(
            "R_c",
            "R_c ~= 1.27 (and a negative root ~= -0.22)",
            f"{rc:.4f} and {rneg:.4f}",
            REPRODUCED if ok else NOT,
            "positive and negative roots of eq. (Rc) with Table 1.",
        )
    )

    # 3. Pe range
    pe_all = study["Pe"].values[np.isfinite(study["Pe"].values)]
    pe_local = make_closure(_params(study, float(rd.max()))).pe_max()
    inside = pe_all.min() >= 0.8 and pe_all.max() <= 200
    claims.append(
        Claim(
            "Pe_range",
            "0.8 <= Pe <= 200 over the study",
            f"{pe_all.min():.3f} <= Pe(K) <= {pe_all.max():.1f}",
            REPRODUCED if inside else NOT,
            f"Pe at phi_s = K; the local Pe(phi_s) of the closure reaches {pe_local:.0f} where "
            f"phi_s -> 0 at R_d = {rd.max():g}.",
        )
    )

    # 4. S_inf follows eq. (SPe)
    s_num = study["S_inf"].values
    dev = np.nanmax(np.abs(s_num - study["S_inf_theory"].values))
    dev_exact = np.nanmax(np.abs(s_num - study["S_inf_exact"].values))
    verdict = REPRODUCED if dev < 5e-3 else PARTLY if dev < 5e-2 else NOT
    claims.append(
        Claim(
            "S_inf_SPe",
            "S_inf follows eq. (SPe), S = 1 - (4/Pe) tanh(Pe/4)",
            f"max |S_inf - eq. (SPe)| = {dev:.4f}; max |S_inf - exact| = {dev_exact:.1e}",
            verdict,
            "eq. (SPe) is the constant-Pe result; with the E term Pe grows where small grains are "
            "scarce (Pe(0)/Pe(1) = 1 + E (R_d - 1)), which lowers S_inf. The exact steady state of "
            "the same phi-dependent closure matches the simulations.",
        )
    )

    # 5. S_inf grows with R_d and never reaches 1
    mono = all(np.all(np.diff(v[np.isfinite(v)]) > 0) for v in s_num)
    smax = float(np.nanmax(s_num))
    claims.append(
        Claim(
            "S_inf_monotone",
            "S_inf grows with R_d and never reaches 1",
            f"S_inf rises monotonically from {np.nanmin(s_num):.4f} to {smax:.4f}",
            REPRODUCED if mono and smax < 1 else NOT,
            "both starts.",
        )
    )

    # 6. steady state independent of the start
    both = np.isfinite(study["phi_s_final"].values).all(axis=(0, 2))
    diff = np.abs(
        study["phi_s_final"].sel(ic="stable").values[both]
        - study["phi_s_final"].sel(ic="unstable").values[both]
    ).max()
    claims.append(
        Claim(
            "steady_independent",
            "the steady state does not depend on the start",
            f"max |phi_stable - phi_unstable| = {diff:.1e} over {both.sum()} R_d",
            REPRODUCED if diff < 1e-5 else NOT,
            "stopping tolerance 1e-8 on the rate.",
        )
    )

    # 7. transient minimum of S for the unstable start
    s_t = study["S"].sel(ic="unstable").values
    s_inf_u = _row(study, "S_inf", "unstable")
    has = np.isfinite(s_inf_u)
    depth = s_inf_u[has] - np.nanmin(s_t[has], axis=-1)
    n_min = int(np.sum(depth > 1e-6))
    claims.append(
        Claim(
            "transient_minimum",
            "the unstable start passes through a transient minimum of S",
            f"{n_min}/{has.sum()} runs; S_inf - min S from {depth.min():.2e} to {depth.max():.3f}",
            REPRODUCED if n_min == has.sum() else PARTLY if n_min else NOT,
            "the minimum is shallow at low Pe, where diffusion dominates.",
        )
    )

    # 8. delta_m within 5 % of 2.634/Pe on average
    d_num = study["delta_m"].values
    rel_th = np.abs(d_num / study["delta_m_theory"].values - 1)
    rel_ex = np.abs(d_num / study["delta_m_exact"].values - 1)
    above = (rd[None, :] > study.attrs["R_c"]) & np.isfinite(d_num)
    m_all, m_above = np.nanmean(rel_th), np.mean(rel_th[above])
    claims.append(
        Claim(
            "delta_m_5pct",
            "numeric delta_m within 5 % of 2.634/Pe on average",
            f"mean |delta_m/(2.634/Pe) - 1| = {100 * m_all:.1f} % (all runs), "
            f"{100 * m_above:.1f} % (R_d > R_c); against the exact steady state "
            f"{100 * np.nanmean(rel_ex):.1f} %",
            REPRODUCED if m_all <= 0.05 else PARTLY if m_all <= 0.10 else NOT,
            "2.634/Pe is the constant-Pe logistic; with phi-dependent Pe the profile is steeper on "
            "the large-grain side and the layer thinner. The gap is the closure, not the numerics: "
            "the exact steady state of the same closure agrees with the runs.",
        )
    )

    # 9. delta_m = 1 below R_c
    below = rd < study.attrs["R_c"]
    d_below = d_num[:, below][np.isfinite(d_num[:, below])]
    d_above = d_num[:, ~below][np.isfinite(d_num[:, ~below])]
    ok = np.all(d_below == 1.0) and np.all(d_above < 1.0)
    claims.append(
        Claim(
            "delta_m_saturated",
            "delta_m = 1 below R_c (domain-spanning layer)",
            f"delta_m = 1 for all {d_below.size} runs with R_d < R_c; largest above: "
            f"{d_above.max():.3f}",
            REPRODUCED if ok else NOT,
            "curvature method, wall rule.",
        )
    )

    # 10. lithostatic estimate converges at large R_d
    lith = _row(study, "delta_m_lithostatic_estimate", "stable")
    const = _row(study, "delta_m_theory", "stable")
    ratio = lith / const
    big = rd >= 3
    gap = np.abs(lith - const)
    p = _params(study, 2.0)
    p_lith = p.rho_grain * p.phi_solid * p.g * p.layer_height * (1 - p.small_fraction)
    claims.append(
        Claim(
            "lithostatic_converges",
            "the lithostatic estimate, eq. (delta_m_Pe_eff), converges to the constant-pressure "
            "prediction at large R_d",
            f"absolute gap {gap[np.isclose(rd, 1.5)][0]:.3f} at R_d = 1.5 -> "
            f"{gap[-1]:.4f} at R_d = {rd[-1]:g}; ratio fixed at {np.nanmean(ratio[big]):.3f}",
            PARTLY,
            f"both estimates tend to 0, so their difference does; but their ratio is "
            f"rho Phi g h (1 - K)/p0 = {p_lith:.0f} Pa / {p.p0:g} Pa at every R_d, so they never "
            "converge in relative terms.",
        )
    )

    # 10b. the simulated lithostatic layer against the estimate (beyond the paper's runs)
    if "delta_m_lithostatic" in study and np.isfinite(study["delta_m_lithostatic"].values).any():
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
        verdict = REPRODUCED if med <= 0.1 else PARTLY if med <= 0.3 else NOT
        j2 = int(np.flatnonzero(np.isclose(rd, 2.0))[0])
        claims.append(
            Claim(
                "lithostatic_simulated",
                "with lithostatic pressure the mixing layer is given by eq. (delta_m_Pe_eff); "
                "the correction to constant pressure is present but small",
                f"simulated (nz = {study.attrs.get('lithostatic_nz', '?')}, {int(above.sum())} "
                f"runs with delta_m < 1): delta_m = {sim[j2]:.4f} at R_d = 2 (estimate "
                f"{lith[j2]:.4f}, uniform pressure {uni[j2]:.4f}); the estimate is "
                f"{100 * np.min(est_over):+.0f} % to {100 * np.max(est_over):+.0f} % off the "
                f"simulation (median |.| {100 * med:.0f} %); lithostatic/uniform - 1 = "
                f"{100 * np.min(corr):+.0f} % to {100 * np.max(corr):+.0f} %; simulation vs "
                f"exact steady state within {100 * sim_exact:.1f} %",
                verdict,
                f"the estimate is the constant-Pe result 2.634/Pe times a fixed depth factor: the "
                f"first already over-estimates the uniform-pressure numerics (median factor "
                f"{base_f:.3f}, row 8), and the depth factor evaluated at z = K, phi = 1/2 "
                f"under-states the thinning (median factor {depth_f:.3f}); the exact steady state "
                "under p ~ (1 - z) is separable (G(phi) = z0 + ln(1 - z)/beta), so the simulated "
                "layer is checked against it, not against the estimate.",
            )
        )

    # 11. tau_m ~ Pe^-0.6 for both starts
    fits = {}
    for ic in ("stable", "unstable"):
        pe = _row(study, "Pe", ic)
        fits[ic] = (
            power_law_exponent(pe, _row(study, "tau_m_hat", ic), pe_c),
            power_law_exponent(pe, _row(study, "tau_m_diff", ic), pe_c),
        )
    match = {ic: abs(fits[ic][1] + 0.6) <= 0.05 for ic in fits}
    match_hat = {ic: abs(fits[ic][0] + 0.6) <= 0.05 for ic in fits}
    n_match = sum(match.values())
    claims.append(
        Claim(
            "tau_m_scaling",
            "tau_m ~ Pe^-0.6 for both starts (Pe > Pe_c)",
            "exponent in t_hat units: stable {:+.3f}, unstable {:+.3f}; in h^2/D units: stable "
            "{:+.3f}, unstable {:+.3f}".format(
                fits["stable"][0], fits["unstable"][0], fits["stable"][1], fits["unstable"][1]
            ),
            REPRODUCED if n_match == 2 else PARTLY if n_match or any(match_hat.values()) else NOT,
            "the paper's -0.6 is an exponent in the diffusive time h^2/D of Section 5 (in t_hat = "
            "t f/h units the exponent is larger by exactly 1, since t_hat = Pe t_D)"
            + (
                ""
                if match["unstable"]
                else "; for the unstable start the fitted exponent is "
                f"{fits['unstable'][1]:+.2f}, not -0.6"
            )
            + ".",
        )
    )

    # 12./13. low-Pe behaviour: effective exponent of tau_m(Pe) over Pe < 2 Pe_c
    # criterion: "nearly independent" <=> |a| <= 0.2 (a third of the high-Pe 0.6)
    def low_pe(ic: str) -> tuple[float, float, int]:
        pe = _row(study, "Pe", ic)
        low = np.isfinite(pe) & (pe < 2 * pe_c)
        a_d = power_law_exponent(pe[low], _row(study, "tau_m_diff", ic)[low], 0.0)
        a_h = power_law_exponent(pe[low], _row(study, "tau_m_hat", ic)[low], 0.0)
        return a_d, a_h, int(low.sum())

    a_d, a_h, n_low = low_pe("stable")
    claims.append(
        Claim(
            "tau_m_low_pe_stable",
            "stable start: tau_m nearly independent of Pe at low Pe",
            f"over Pe < {2 * pe_c:.2f} ({n_low} runs) tau_m ~ Pe^a with a = {a_d:+.2f} in h^2/D "
            f"units, {a_h:+.2f} in t_hat units",
            REPRODUCED if abs(a_d) <= 0.2 else NOT,
            "criterion |a| <= 0.2; holds in the diffusive time unit, as eq. (tau_m_scaling) "
            "predicts, not in t_hat units.",
        )
    )
    u_d, u_h, n_low_u = low_pe("unstable")
    claims.append(
        Claim(
            "tau_m_low_pe_unstable",
            "unstable start: tau_m retains a measurable Pe dependence at low Pe",
            f"over Pe < {2 * pe_c:.2f} ({n_low_u} runs) a = {u_d:+.2f} in h^2/D units, "
            f"{u_h:+.2f} in t_hat units",
            REPRODUCED if abs(u_d) > 0.2 else NOT,
            "criterion |a| > 0.2 in h^2/D units (the unit in which the stable start is flat).",
        )
    )
    return claims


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
        "| # | claim (paper) | model here | verdict | reason |",
        "|---|---|---|---|---|",
    ]

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    for i, c in enumerate(claims, 1):
        out.append(
            f"| {i} | {cell(c.paper)} | {cell(c.model)} | **{c.verdict}** | {cell(c.reason)} |"
        )
    tau_err = np.abs(
        study["tau_m_hat"]
        / (study["tau_m_hat_fine"] + (study["tau_m_hat_fine"] - study["tau_m_hat"]) / 3)
        - 1
    )
    d_err = np.abs(study["delta_m"] / study["delta_m_exact"] - 1)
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
