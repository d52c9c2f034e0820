"""Whole parameter studies in one call: many transient runs, or many exact steady states.

:func:`simulate_batch` runs many cases through the compiled engine at once (parallel threads,
chunked so memory stays bounded) and returns one labelled dataset with a ``case`` dimension:
S and M on a common time grid, the final profiles, S_inf, delta_m and tau_m. A case that fails
is reported in ``status``/``message`` and NaN in its results; the others are unaffected.

:func:`steady_batch` gives the exact steady state of many parameter sets without time stepping
(vectorised over cases): S_inf, delta_m and the profile.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from .._version import __version__
from ..diagnostics import hermite_eval, mixing_layer_above, tau_max_mixing
from ..grid import Grid
from ..initial import initial_profile
from ..model import FastForm, SegregationModel, static_cells
from ..params import ParameterError, Parameters
from ..solvers import Solver

__all__ = ["simulate_batch", "steady_batch"]

Array = NDArray[np.float64]

_CHUNK = 256  # cases per compiled call (bounds the step-record memory)
_RECORDS = 20_000  # step records per case in batch mode (max_steps)


def _as_list(x, n: int) -> list:
    if isinstance(x, (str, Parameters)) or x is None:
        return [x] * n
    x = list(x)
    if len(x) != n:
        raise ParameterError(f"expected {n} values, got {len(x)}")
    return x


def simulate_batch(
    params: Sequence[Parameters],
    ic: str | Sequence[str] = "stable",
    nz: int = 250,
    solver: Solver | None = None,
    t_hat: ArrayLike | None = None,
) -> xr.Dataset:
    """Run every parameter set (to steady state) with the compiled engine; one dataset back.

    Parameters
    ----------
    params
        The parameter sets (one case each).
    ic
        One start for all, or one per case.
    nz
        Cells (one grid for the batch).
    solver
        Tolerances and stopping (``method`` must be ``"EXTRAP"``).
    t_hat
        Output times for S(t) and M(t) in units of h/f_sl(K); default 200 times, geometric
        from 1e-3 to 100 (plus 0). After steady state S is held at S_inf.
    """
    from ..solvers.extrap import integrate_batch

    solver = solver or Solver()
    if solver.method != "EXTRAP":
        raise ParameterError(f"simulate_batch runs method='EXTRAP' only, not {solver.method!r}")
    params = list(params)
    n = len(params)
    ics = _as_list(ic, n)
    grid = Grid(nz)
    t_out = (
        np.concatenate([[0.0], np.geomspace(1e-3, 100.0, 199)])
        if t_hat is None
        else np.asarray(t_hat, dtype=float)
    )
    out = {
        name: np.full(n, np.nan)
        for name in ("Pe", "S_inf", "delta_m", "tau_m_hat", "tau_m_diff", "t_steady_diff")
    }
    S = np.full((n, t_out.size), np.nan)
    final = np.full((n, nz), np.nan)
    status = np.empty(n, dtype=object)
    n_steps = np.zeros(n, dtype=np.int64)
    max_steps = min(int(solver.max_steps), _RECORDS)
    for lo in range(0, n, _CHUNK):
        idx = range(lo, min(lo + _CHUNK, n))
        models = [SegregationModel(params[i], grid) for i in idx]
        forms = [m.fast_form() for m in models]
        if any(f is None for f in forms):
            raise ParameterError("simulate_batch supports the built-in closures only")
        stack = FastForm.stack(forms)
        phi0 = np.array([initial_profile(ics[i], grid, params[i].small_fraction) for i in idx])
        k_mean = np.array([params[i].small_fraction for i in idx])
        per = np.array([m.t_hat_per_t_diff for m in models])
        rate = np.where(per > 0, np.minimum(1.0, 1.0 / np.where(per > 0, per, 1.0)), 1.0)
        res = integrate_batch(
            phi0,
            stack,
            k_mean,
            np.zeros(len(idx)),
            solver.t_max_diff,
            solver.rtol,
            solver.atol,
            solver.steady_tol,
            rate,
            max_steps,
        )
        for j, i in enumerate(idx):
            m, st = models[j], res["status"][j]
            status[i], n_steps[i] = st, res["n_steps"][j]
            out["Pe"][i] = m.closure.Pe
            if st != "steady":
                continue
            k = res["n_steps"][j] + 1
            t_rec, s_rec, ds_rec = res["t"][j, :k], res["S"][j, :k], res["dS"][j, :k]
            dds_rec = res["d2S"][j, :k]
            scale = per[j] if per[j] > 0 else 1.0  # t_hat per t_D (t_D itself when R_d = 1)
            S[i] = hermite_eval(t_rec * scale, s_rec, ds_rec / scale, t_out, dds_rec / scale**2)
            final[i] = res["y"][j]
            out["S_inf"][i] = s_rec[-1]
            out["delta_m"][i] = mixing_layer_above(final[i], static_cells(m))[2]
            tau = tau_max_mixing(t_rec, s_rec, ds_rec, ics[i], s_rec[-1], d2S_dt2=dds_rec)
            out["tau_m_diff"][i], out["tau_m_hat"][i] = tau, tau * per[j]
            out["t_steady_diff"][i] = t_rec[-1]
    units = {
        "Pe": "1",
        "S_inf": "1",
        "delta_m": "1",
        "tau_m_hat": "1",
        "tau_m_diff": "1",
        "t_steady_diff": "1",
    }
    long = {
        "Pe": "Peclet number at phi_s = K",
        "S_inf": "steady degree of segregation",
        "delta_m": "mixing-layer thickness / h (curvature method)",
        "tau_m_hat": "time to maximum mixing in units of h/f_sl(K)",
        "tau_m_diff": "time to maximum mixing in units of h^2/D_sl(K)",
        "t_steady_diff": "time to steady state in units of h^2/D_sl(K)",
    }
    data = {k: ("case", v, {"units": units[k], "long_name": long[k]}) for k, v in out.items()}
    data["S"] = (("case", "t_hat"), S, {"units": "1", "long_name": "degree of segregation"})
    data["M"] = (("case", "t_hat"), 1.0 - S, {"units": "1", "long_name": "degree of mixing"})
    data["phi_s_final"] = (("case", "z_hat"), final, {"units": "1", "long_name": "final phi_s"})
    data["status"] = ("case", status.astype(str), {"long_name": "solver status"})
    data["n_steps"] = ("case", n_steps, {"units": "1", "long_name": "solver steps"})
    coords = {
        "t_hat": ("t_hat", t_out, {"units": "1", "long_name": "segregation time t f_sl(K)/h"}),
        "z_hat": ("z_hat", grid.centres, {"units": "1", "long_name": "z/h"}),
        "ic": ("case", np.array(ics, dtype=str), {"long_name": "initial condition"}),
    }
    for name in Parameters.field_names():
        coords[name] = ("case", np.array([getattr(p, name) for p in params]))
    return xr.Dataset(
        data,
        coords=coords,
        attrs={"granmix_version": __version__, "nz": nz, "method": "EXTRAP", "rtol": solver.rtol},
    )


# ---------------------------------------------------------------------- exact steady states
def _logit_batch(a: Array, b: Array, z0: Array, z: Array, guess: Array | None = None) -> Array:
    """Vectorised inverse of G (see :mod:`granmix.exact.steady`): u with G(u) = z0 - z."""
    c = a + b
    w = z0[:, None] - z[None, :] if z.ndim == 1 else z0[:, None] - z
    a2, b2, c2 = a[:, None], b[:, None], c[:, None]
    u = np.where(w > 0, a2 * w, c2 * w) if guess is None else guess
    inv_a, inv_c, bac = 1.0 / a2, 1.0 / c2, b2 / (a2 * c2)
    for _ in range(100):
        # log phi = -log(1 + e^-u) and log(1 - phi) = log phi - u, from one exp and one log1p
        e = np.exp(-np.abs(u))
        log_phi = np.minimum(u, 0.0) - np.log1p(e)
        phi = np.where(u >= 0, 1.0, e) / (1.0 + e)
        c_bphi = c2 - b2 * phi
        g = log_phi * inv_c - (log_phi - u) * inv_a + bac * np.log(c_bphi)
        du = (g - w) * c_bphi
        u = u - du
        # round-off in G is ~1e-16 (1 + c/a) |u|: 1e-12 is reachable and ample for phi
        if np.all(np.abs(du) <= 1e-12 * (1.0 + np.abs(u))):
            break
    return u


def _g_logit_batch(a: Array, b: Array, u: Array) -> Array:
    """G(u) of :mod:`granmix.exact.steady`, vectorised over cases (first axis)."""
    c = a + b
    phi = 1.0 / (1.0 + np.exp(-u))
    return (
        -np.logaddexp(0.0, -u) / c + np.logaddexp(0.0, u) / a + (b / (a * c)) * np.log(c - b * phi)
    )


def _mixing_layer_batch(a: Array, b: Array, z0: Array, phi0: Array, phi1: Array) -> Array:
    """Exact curvature-method thickness for many cases (same rule as ExactSteadyState)."""
    n = a.size
    c = a + b
    g = np.zeros((n, 4))  # g(phi) = c phi - (c + b) phi^2 + b phi^3, increasing powers
    g[:, 1], g[:, 2], g[:, 3] = c, -(c + b), b
    g2 = np.zeros((n, 7))
    for i in range(4):
        for j in range(4):
            g2[:, i + j] += g[:, i] * g[:, j]
    quartic = np.stack([g2[:, m] * m * (m - 1) for m in range(2, 7)], axis=1)  # degree 4
    lead = quartic[:, 4]
    small = np.abs(lead) < 1e-300
    comp = np.zeros((n, 4, 4))
    comp[:, 1:, :3] = np.eye(3)
    comp[:, :, 3] = -quartic[:, :4] / np.where(small, 1.0, lead)[:, None]
    roots = np.linalg.eigvals(comp)
    real = np.where(np.abs(roots.imag) < 1e-9, roots.real, np.nan)
    real[small] = np.nan
    # b = 0 (logistic): (g^2)'' is quadratic, roots 1/2 -+ sqrt(3)/6
    logi = small & (np.abs(quartic[:, 2]) > 0)
    real[logi, 0], real[logi, 1] = 0.5 - np.sqrt(3) / 6, 0.5 + np.sqrt(3) / 6
    # steepest point: root of g' = c - 2 (c + b) phi + 3 b phi^2 in (0, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(4 * (c + b) ** 2 - 12 * b * c)
        r_q = (2 * (c + b) - disc) / (6 * np.where(b > 0, b, 1.0))
    phi_c = np.where(b > 1e-14 * c, r_q, 0.5)

    def curv(phi):
        gv = c[:, None] * phi - (c + b)[:, None] * phi**2 + b[:, None] * phi**3
        gp = c[:, None] - 2 * (c + b)[:, None] * phi + 3 * b[:, None] * phi**2
        return np.abs(gv * gp)

    def z_of(phi):
        u = np.log(phi) - np.log1p(-phi)
        return z0[:, None] - _g_logit_batch(a[:, None], b[:, None], u)

    cr = np.where(np.isfinite(real), curv(np.nan_to_num(real, nan=0.5)), -np.inf)
    edges = []
    for lo, hi, wall, default in ((phi_c, phi0, phi0, 0.0), (phi1, phi_c, phi1, 1.0)):
        ok = np.isfinite(real) & (real > lo[:, None]) & (real < hi[:, None])
        score = np.where(ok, cr, -np.inf)
        best = np.argmax(score, axis=1)
        r = real[np.arange(n), best]
        inside = np.isfinite(score[np.arange(n), best]) & (
            score[np.arange(n), best] > curv(wall[:, None])[:, 0]
        )
        z = z_of(np.where(inside, r, 0.5)[:, None])[:, 0]
        edges.append(np.where(inside, z, default))
    return edges[1] - edges[0]


def _closed_form_case(c) -> bool:
    return (
        c.name in ("trewhela2021", "constant")
        and (c.params.pressure == "uniform")
        and float(getattr(c.shear_profile, "z_yield", 0.0)) == 0.0
    )


def steady_batch(params: Sequence[Parameters], nz: int = 250) -> xr.Dataset:
    """Exact steady states of many parameter sets, without time stepping.

    Returns ``Pe``, ``S_inf`` (exact), ``delta_m`` (exact curvature edges, wall rule) and the
    profile ``phi_s(case, z_hat)`` at the cell centres of an nz grid. R_d = 1 gives the uniform
    profile, S_inf = 0, delta_m = 1. Cases of the a + b (1 - phi) closures at uniform pressure
    are solved together, vectorised; the others (depth-dependent pressure, ``schlick2015``) one
    by one with :class:`~.SeparableSteadyState`. ``shear=mu_i`` with a static base
    is refused: its steady state depends on the initial state (use :func:`simulate_batch`).
    """
    from ..closures import make_closure
    from ..exact.steady import exact_steady_state

    params = list(params)
    closures = [make_closure(p) for p in params]
    fast = [i for i, c in enumerate(closures) if _closed_form_case(c)]
    if len(fast) == len(params):
        return _steady_batch_closed(params, closures, nz)
    zc = Grid(nz).centres
    pe = np.array([c.Pe for c in closures])
    s_inf, delta = np.full(len(params), np.nan), np.full(len(params), np.nan)
    profile = np.full((len(params), nz), np.nan)
    if fast:
        part = _steady_batch_closed([params[i] for i in fast], [closures[i] for i in fast], nz)
        s_inf[fast], delta[fast] = part["S_inf"].values, part["delta_m"].values
        profile[fast] = part["phi_s"].values
    for i, c in enumerate(closures):
        if i in fast:
            continue
        if float(getattr(c.shear_profile, "z_yield", 0.0)) > 0.0:
            raise ParameterError(
                f"case {i}: shear=mu_i leaves a static base, so its steady state depends on the "
                "initial state; use simulate_batch"
            )
        ex = exact_steady_state(c)
        if ex is None:
            s_inf[i], delta[i], profile[i] = 0.0, 1.0, c.params.small_fraction
        else:
            s_inf[i], delta[i], profile[i] = ex.S_inf, ex.mixing_layer()[2], ex.profile(zc)
    return _steady_dataset(params, pe, s_inf, delta, profile, zc)


def _steady_batch_closed(params: list[Parameters], closures: list, nz: int) -> xr.Dataset:
    ab = np.array([c.peclet_coefficients() for c in closures])
    a, b = ab[:, 0], ab[:, 1]
    k = np.array([p.small_fraction for p in params])
    seg = a > 0
    aa, bb, kk = np.where(seg, a, 1.0), np.where(seg, b, 0.0), k
    # mass condition int phi = K by safeguarded Newton on z0: d mass/d z0 = phi(0) - phi(1)
    lo = np.full(len(params), -200.0) / aa - 5.0
    hi = np.full(len(params), 200.0) / aa + 5.0
    z0 = 0.5 + 0.0 * aa

    walls = np.array([0.0, 1.0])
    warm: list[Array | None] = [None]

    def mass(z0):
        # Newton on u warm-started from the previous z0 iterate: G' >= 1/c, so u moves by at
        # most c |dz0|
        u = _logit_batch(aa, bb, z0, walls, guess=warm[0])
        warm[0] = u
        cc = aa + bb
        h = np.log(cc[:, None] - bb[:, None] / (1.0 + np.exp(-u))) + np.logaddexp(0.0, u)
        h /= aa[:, None]
        return h[:, 0] - h[:, 1], 1.0 / (1.0 + np.exp(-u))

    for _ in range(200):
        m, phi = mass(z0)
        err = m - kk
        lo, hi = np.where(err < 0, z0, lo), np.where(err > 0, z0, hi)
        slope = np.maximum(phi[:, 0] - phi[:, 1], 1e-300)
        new = z0 - err / slope
        new = np.where((new <= lo) | (new >= hi), 0.5 * (lo + hi), new)
        if np.all(np.abs(new - z0) <= 1e-15 * (1 + np.abs(z0))):
            z0 = new
            break
        z0 = new
    zc = Grid(nz).centres
    # predictor: du/dz = -Pe(phi) = -(c - b phi) integrated by RK2 along z from u(z_c[0]),
    # then a few Newton iterations of the whole (case, z) array on G(u) = z0 - z
    u = np.empty((len(params), nz))
    u[:, 0] = _logit_batch(aa, bb, z0, zc[:1])[:, 0]
    cc = aa + bb
    dz = zc[1] - zc[0]
    for i in range(1, nz):
        k1 = -(cc - bb / (1.0 + np.exp(-u[:, i - 1])))
        k2 = -(cc - bb / (1.0 + np.exp(-(u[:, i - 1] + dz * k1))))
        u[:, i] = u[:, i - 1] + 0.5 * dz * (k1 + k2)
    u = _logit_batch(aa, bb, z0, zc, guess=u)
    profile = 1.0 / (1.0 + np.exp(-u))
    profile[~seg] = k[~seg, None]
    m, phi = mass(z0)
    phi0, phi1 = phi[:, 0], phi[:, 1]
    cc = aa + bb
    x = bb * (phi0 - phi1) / (cc - bb * phi0)
    ratio = np.where(np.abs(x) < 1e-12, 1.0, np.log1p(x) / np.where(x == 0, 1.0, x))
    mixed = (phi0 - phi1) / (cc - bb * phi0) * ratio
    s_inf = np.where(seg, 1.0 - mixed / (k * (1.0 - k)), 0.0)
    delta = np.where(seg, _mixing_layer_batch(aa, bb, z0, phi0, phi1), 1.0)
    pe = np.array([c.Pe for c in closures])
    return _steady_dataset(params, pe, s_inf, delta, profile, zc)


def _steady_dataset(params, pe, s_inf, delta, profile, zc) -> xr.Dataset:
    return xr.Dataset(
        {
            "Pe": ("case", pe, {"units": "1", "long_name": "Peclet number at phi_s = K"}),
            "S_inf": ("case", s_inf, {"units": "1", "long_name": "exact steady S"}),
            "delta_m": ("case", delta, {"units": "1", "long_name": "exact mixing-layer thickness"}),
            "phi_s": (
                ("case", "z_hat"),
                profile,
                {"units": "1", "long_name": "exact steady phi_s"},
            ),
        },
        coords={
            "z_hat": ("z_hat", zc, {"units": "1"}),
            **{
                name: ("case", np.array([getattr(p, name) for p in params]))
                for name in Parameters.field_names()
            },
        },
        attrs={"granmix_version": __version__},
    )
