"""Verification figures for the models beyond the paper: for every closure x pressure model, the
steady state against its exact (separable) solution on several grids with the measured order, the
mass drift and bounds over the run; and the shear profiles' effect on S_inf and tau_m.

Run by hand:  python benchmarks/convergence_profiles.py
"""

from __future__ import annotations

import numpy as np
from _common import header

import granmix as gm
from granmix.closures import CLOSURE_REGISTRY
from granmix.model import required_nz
from granmix.params import PRESSURES


def order(nzs, errs):
    return float(np.polyfit(np.log(nzs), -np.log(errs), 1)[0])


def main() -> None:
    header("steady state vs exact, every closure x pressure (unstable start)")
    for closure in CLOSURE_REGISTRY:
        # schlick2015 has Pe ~ 945 at R_d = 2 in the paper's layer: use R_d = 1.3 there
        r = 1.3 if closure == "schlick2015" else 2.0
        for pressure in PRESSURES:
            p = gm.Parameters(size_ratio=r, closure=closure, pressure=pressure)
            n0 = required_nz(p, 250)
            nzs = [n0, 2 * n0, 4 * n0]
            errs, drift, lo, hi = [], 0.0, 0.0, 0.0
            for nz in nzs:
                run = gm.simulate(p, ic="unstable", nz=nz)
                errs.append(np.abs(run.phi_final - run.exact.cell_averages(nz)).max())
                drift = max(drift, run.mass_drift)
                lo, hi = min(lo, run.phi.min()), max(hi, run.phi.max() - 1)
            print(
                f"{closure:13s} {pressure:11s} R_d={r:g} Pe={run.Pe:8.3f}: max err "
                f"{', '.join(f'{e:.2e}' for e in errs)} at nz={nzs}, order "
                f"{order(nzs, errs):.3f}; mass drift {drift:.1e}; min phi {lo:.1e}, "
                f"max phi - 1 {hi:.1e}; delta_m {run.delta_m:.5f} (exact "
                f"{run.delta_m_exact:.5f}); upwind faces {run.model.upwind_faces}"
            )
    header("shear profiles: steady state and timescales (R_d = 2, trewhela2021)")
    for pressure in ("uniform", "overburden", "lithostatic"):
        for shear in ("uniform", "band", "mu_i"):
            if (pressure, shear) == ("lithostatic", "mu_i"):
                continue
            for ic in ("stable", "unstable"):
                p = gm.Parameters(pressure=pressure, shear=shear)
                run = gm.simulate(p, ic=ic)
                print(
                    f"pressure={pressure:11s} shear={shear:8s} {ic:8s}: S_inf {run.S_inf:.8f} "
                    f"(exact {run.S_inf_exact:.8f}), tau_m_hat {run.tau_m_hat:10.4f}, "
                    f"static cells {run.static_cells}"
                )


if __name__ == "__main__":
    main()
