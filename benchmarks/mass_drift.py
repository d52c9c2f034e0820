"""Mass drift of the default engine (EXTRAP): the paper's 62 runs and a narrow shear band.

Run by hand:  cd benchmarks && python mass_drift.py   (about a minute)

The drift of a run is the largest |mean(phi_s) - K| over every accepted step (an observer on the
steps) and over the output samples (the dense output a file holds), nz = 250, default solver
settings. The narrow shear band (``shear=band``, ``shear_band_width=0.001``: lambda = h/91)
puts all of the shear, hence all of the mixing and all of the stiffness (spectral radius of the
Jacobian ~1e7 against ~1e5 for uniform shear), in the top ~1 % of the layer. From the stable or
unstable start nothing moves at the interface (gdot ~ e^-45 there): steady after one step. From a
mixed start the band sorts itself and a front creeps down into ever slower shear, so no steady
state comes by t_max_diff = 1000 (honestly reported as a failure); the drift is measured over
those 1000 diffusive times, and for R_d = 2 also with BDF and CVODE to t_D = 100.
"""

from __future__ import annotations

import numpy as np
from _common import header, paper_study

import granmix as gm
from granmix.initial import initial_profile

BAND = {"shear": "band", "shear_band_width": 0.001}


def drifts(
    params: gm.Parameters, ic: str, method: str = "EXTRAP", t_end: float | None = None
) -> tuple[float, float, int, str]:
    """(max drift over the steps, over the samples, steps, status) of one run."""
    model = gm.SegregationModel(params)
    phi0 = initial_profile(ic, model.grid, params.small_fraction)
    k = float(np.mean(phi0))
    tr = gm.integrate(model, phi0, gm.Solver(method), t_end, lambda t, y, f: (np.mean(y) - k,))
    steps = float(np.abs(tr.observed[:, 0]).max())
    samples = float(np.abs(np.mean(tr.phi, axis=1) - k).max())
    return steps, samples, tr.n_steps, tr.status


def main() -> None:
    header("mass drift, nz = 250")
    params, ics = paper_study()
    rows = [drifts(p, ic) for p, ic in zip(params, ics, strict=True)]
    print(
        f"EXTRAP, the paper's {len(rows)} runs to steady state: max |mass drift| "
        f"{max(r[0] for r in rows):.2e} over every step, {max(r[1] for r in rows):.2e} over "
        f"the samples (statuses {sorted({r[3] for r in rows})})"
    )
    for ic in ("stable", "unstable", "mixed"):
        for r_d in (1.5, 2.0, 3.2, 5.0):
            s, m, n, status = drifts(gm.Parameters(size_ratio=r_d, **BAND), ic)
            print(
                f"EXTRAP, shear=band, shear_band_width=0.001, R_d = {r_d:g}, {ic}: max |mass "
                f"drift| {s:.2e} over {n} steps, {m:.2e} over the samples (status {status})"
            )
    for method in ("EXTRAP", "BDF", "CVODE"):
        s, m, n, status = drifts(gm.Parameters(size_ratio=2.0, **BAND), "mixed", method, 100.0)
        print(
            f"{method:6s} shear_band_width=0.001, R_d = 2, mixed, to t_D = 100: max |mass drift| "
            f"{s:.2e} over {n} steps"
        )


if __name__ == "__main__":
    main()
