"""Whole parameter studies in one call: many transient runs, or many exact steady states.

:func:`simulate_batch` runs many cases through the compiled engine at once (parallel threads,
chunked so memory stays bounded) and returns one labelled dataset with a ``case`` dimension:
S and M on a common time grid, the final profiles, S_inf, delta_m, tau_m and tau_seg. A case that
fails is reported in ``status``/``message`` and NaN in its results; the others are unaffected.

:func:`steady_batch` gives the exact steady state of many parameter sets without time stepping
(vectorised over cases): S_inf, delta_m and the profile.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from .._version import __version__
from ..diagnostics import (
    hermite_eval,
    mixing_layer_above,
    stalled,
    tau_max_mixing,
    tau_segregation,
)
from ..exact.steady import SteadyStates
from ..grid import Grid
from ..initial import INITIAL_CONDITIONS, initial_profile
from ..model import FastForm, SegregationModel, static_cells
from ..params import ParameterError, Parameters, real_array, real_number
from ..solvers import Solver
from ..solvers.base import t_end_diff
from ..variables import Dims, variable

__all__ = ["simulate_batch", "steady_batch"]

Array = NDArray[np.float64]

_CHUNK = 256  # cases per compiled call (bounds the step-record memory)
_RECORDS = 20_000  # step records per case in batch mode (max_steps)
#: the scalar results of :func:`simulate_batch`, one per case
_BATCH_SCALARS = (
    "Pe",
    "S_inf",
    "delta_m",
    "tau_m",
    "tau_m_hat",
    "tau_m_diff",
    "tau_seg",
    "tau_seg_hat",
    "tau_seg_diff",
    "t_steady_diff",
    "z1",
    "z2",
)


def _as_list(x, n: int, name: str = "ic") -> list:
    if isinstance(x, (str, Parameters)) or x is None:
        return [x] * n
    try:
        x = list(x)
    except TypeError:
        raise ParameterError(f"{name} must be one value or a list of {n}, got {x!r}") from None
    if len(x) != n:
        raise ParameterError(
            f"{name}: expected one value or {n} values (one per case), got {len(x)}"
        )
    return x


def _output_times(t_hat: ArrayLike) -> Array:
    """The S(t) output times of :func:`simulate_batch` (t_hat): finite, >= 0, ascending."""
    t = real_array(t_hat, "t_hat", "an array of times in units of h/f_sl(K)")
    if t.ndim != 1 or t.size == 0:
        raise ParameterError(f"t_hat must be a non-empty 1-D array of times, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) < 0):
        raise ParameterError("t_hat must be finite times >= 0 in ascending order")
    return t


def simulate_batch(
    params: Sequence[Parameters],
    ic: str | Sequence[str] = "stable",
    nz: int = 250,
    solver: Solver | None = None,
    t_hat: ArrayLike | None = None,
    t_profile: ArrayLike | None = None,
    t_end: float | None = None,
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
    t_profile
        Times in seconds (the same for every case) at which to return the profiles
        ``phi_s(case, t_profile, z_hat)``: the integrator cuts its steps to land on each, so these
        are its own states there (no interpolation). A time after a case became steady gets its
        steady (final) profile; a failed case gets NaN.
    t_end
        Stop every case at this time [s] instead of at steady state (status ``"t_end"``): only
        ``phi_s`` at ``t_profile`` <= t_end and ``phi_s_final`` are given then, the steady-state
        results (S, S_inf, delta_m, tau_*) are NaN.
    """
    from ..solvers.extrap import integrate_batch

    if solver is not None and not isinstance(solver, Solver):
        raise ParameterError(f"solver must be a granmix.Solver, got {solver!r}")
    solver = solver or Solver()
    if solver.method != "EXTRAP":
        raise ParameterError(f"simulate_batch runs method='EXTRAP' only, not {solver.method!r}")
    params = _case_list(params)
    n = len(params)
    ics = _as_list(ic, n)
    for k, start in enumerate(ics):
        if not isinstance(start, str) or start not in INITIAL_CONDITIONS:
            raise ParameterError(
                f"ic[{k}]={start if isinstance(start, str) else type(start).__name__!r} is not a "
                "start of simulate_batch; choose one of: "
                f"{', '.join(INITIAL_CONDITIONS)} (a user profile: granmix.simulate)"
            )
    grid = Grid(nz)
    t_out = (
        np.concatenate([[0.0], np.geomspace(1e-3, 100.0, 199)])
        if t_hat is None
        else _output_times(t_hat)
    )
    if t_end is not None:
        t_end = real_number("t_end", t_end)
    out = {name: np.full(n, np.nan) for name in _BATCH_SCALARS}
    S = np.full((n, t_out.size), np.nan)
    final = np.full((n, nz), np.nan)
    t_prof = None if t_profile is None else _profile_times(t_profile)
    if t_end is not None and not (np.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end={t_end!r} s is outside the accepted range (0, inf)")
    prof = None if t_prof is None else np.full((n, t_prof.size, nz), np.nan)
    status = np.empty(n, dtype=object)
    n_steps = np.zeros(n, dtype=np.int64)
    max_steps = min(int(solver.max_steps), _RECORDS)
    for lo in range(0, n, _CHUNK):
        idx = range(lo, min(lo + _CHUNK, n))
        models = [SegregationModel(params[i], grid) for i in idx]
        forms = [f for f in (m.fast_form() for m in models) if f is not None]
        if len(forms) != len(models):
            raise ParameterError("simulate_batch supports the built-in closures only")
        stack = FastForm.stack(forms)
        phi0 = np.array([initial_profile(ics[i], grid, params[i].small_fraction) for i in idx])
        k_mean = np.array([params[i].small_fraction for i in idx])
        per = np.array([m.t_hat_per_t_diff for m in models])
        rate = np.where(per > 0, np.minimum(1.0, 1.0 / np.where(per > 0, per, 1.0)), 1.0)
        seconds = np.array([m.seconds_per_t_diff for m in models])
        res = integrate_batch(
            phi0,
            stack,
            k_mean,
            np.zeros(len(idx))
            if t_end is None
            else np.array([t_end_diff(t_end, sec) for sec in seconds]),
            solver.t_max_diff,
            solver.rtol,
            solver.atol,
            solver.steady_tol,
            rate,
            max_steps,
            None if t_prof is None else t_prof / seconds[:, None],
        )
        exact = SteadyStates([m.closure for m in models], list(phi0)).S_inf
        for j, i in enumerate(idx):
            m, st = models[j], res["status"][j]
            status[i], n_steps[i] = st, res["n_steps"][j]
            out["Pe"][i] = m.closure.Pe
            s_start, s_end = res["S"][j, 0], res["S"][j, res["n_steps"][j]]
            if st == "steady" and stalled(s_start, s_end, exact[j]):
                st = status[i] = "stalled"  # the rate test passed, but nothing moved
            if st == "t_end":
                final[i] = res["y"][j]
                if prof is not None:
                    prof[i] = res["y_save"][j]
            if st != "steady":
                continue
            k = res["n_steps"][j] + 1
            t_rec, s_rec, ds_rec = res["t"][j, :k], res["S"][j, :k], res["dS"][j, :k]
            dds_rec = res["d2S"][j, :k]
            scale = per[j] if per[j] > 0 else 1.0  # t_hat per t_D (t_D itself when R_d = 1)
            S[i] = hermite_eval(t_rec * scale, s_rec, ds_rec / scale, t_out, dds_rec / scale**2)
            final[i] = res["y"][j]
            if prof is not None:
                # times after the steady stop hold the steady state (as S does)
                prof[i] = np.where(np.isnan(res["y_save"][j]), final[i], res["y_save"][j])
            out["S_inf"][i] = s_rec[-1]
            z1, z2, out["delta_m"][i] = mixing_layer_above(final[i], static_cells(m))
            out["z1"][i], out["z2"][i] = z1, z2
            tau = tau_max_mixing(t_rec, s_rec, ds_rec, ics[i], s_rec[-1], d2S_dt2=dds_rec)
            out["tau_m_diff"][i], out["tau_m_hat"][i] = tau, tau * per[j]
            out["tau_m"][i] = tau * m.seconds_per_t_diff
            seg = tau_segregation(t_rec, s_rec, ds_rec, ics[i], s_rec[-1], d2S_dt2=dds_rec)
            out["tau_seg_diff"][i], out["tau_seg_hat"][i] = seg, seg * per[j]
            out["tau_seg"][i] = seg * m.seconds_per_t_diff
            out["t_steady_diff"][i] = t_rec[-1]
    over: Dims = {"over": ("case",), "time": "t_hat", "height": "z_hat"}
    data = {name: variable(name, v, **over) for name, v in out.items()}
    held = "on a common t_hat grid, held at S_inf after steady state"
    data["S"] = variable("S", S, **over, comment=held)
    data["M"] = variable("M", 1.0 - S, **over, comment=held)
    data["phi_s_final"] = variable("phi_s_final", final, **over)
    if prof is not None:
        data["phi_s"] = variable("phi_s", prof, over=("case",), time="t_profile", height="z_hat")
    data["status"] = variable("status", status.astype(str), dtype=None, **over)
    data["n_steps"] = variable("n_steps", n_steps, dtype=None, **over)
    coords: dict[str, xr.Variable | tuple[str, np.ndarray]] = {
        "t_hat": variable("t_hat", t_out, time="t_hat"),
        "z_hat": variable("z_hat", grid.centres, height="z_hat"),
        "ic": variable("ic", np.array(ics, dtype=str), dtype=None, **over),
    }
    if t_prof is not None:
        coords["t_profile"] = variable("t_profile", t_prof, time="t_profile")
    for name in Parameters.field_names():
        coords[name] = ("case", np.array([getattr(p, name) for p in params]))
    return xr.Dataset(
        data,
        coords=coords,
        attrs={"granmix_version": __version__, "nz": nz, "method": "EXTRAP", "rtol": solver.rtol},
    )


def _profile_times(t_profile: ArrayLike) -> Array:
    """The profile times [s] of :func:`simulate_batch`: finite, >= 0, ascending."""
    t = np.atleast_1d(real_array(t_profile, "t_profile", "an array of times in seconds"))
    if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) < 0):
        raise ParameterError(
            "t_profile must be finite times in seconds, >= 0 and in ascending order"
        )
    return t


# ---------------------------------------------------------------------- exact steady states
def _case_list(params: object) -> list[Parameters]:
    """``params`` as a list of :class:`~granmix.params.Parameters`, or one ParameterError."""
    from collections.abc import Iterable, Mapping

    want = "params must be a sequence of granmix.Parameters (one per case)"
    if isinstance(params, (Parameters, str, bytes, Mapping)) or not isinstance(params, Iterable):
        hint = "; for one case pass [params]" if isinstance(params, Parameters) else ""
        raise ParameterError(f"{want}, got a {type(params).__name__}{hint}")
    cases = list(params)
    for i, p in enumerate(cases):
        if not isinstance(p, Parameters):
            raise ParameterError(
                f"{want}: case {i} is a {type(p).__name__} ({p!r:.80}); build it with "
                "granmix.Parameters(...) or Parameters.from_mapping(...)"
            )
    return cases


def _pe_inputs(p: Parameters) -> str:
    """The inputs of Pe(phi_s) of a case, for an error message."""
    names = ("closure", "size_ratio", "A", "B", "E", "C_s", "d_large", "p0", "mu_w", "mu1")
    return ", ".join(f"{n}={getattr(p, n)!r}" for n in names)


def steady_batch(params: Sequence[Parameters], nz: int = 250, profiles: bool = True) -> xr.Dataset:
    """Exact steady states of many parameter sets, without time stepping.

    Returns ``Pe``, ``S_inf`` (exact), ``delta_m`` (exact curvature edges, wall rule) and the
    profile ``phi_s(case, z_hat)`` at the cell centres of an nz grid. R_d = 1 gives the uniform
    profile, S_inf = 0, delta_m = 1, and Pe -> 0 tends to it (S_inf ~ Pe^2/48, eq. (SPe)).
    All cases are solved together by :class:`~granmix.exact.steady.SteadyStates`: the
    a + b (1 - phi) closures at uniform pressure in closed form, the others (depth-dependent
    pressure, ``schlick2015``) by quadrature, in groups. A static base (``shear=mu_i``) is
    refused: its steady state depends on the initial state (use :func:`simulate_batch`). So is a
    case whose steady state cannot be computed (see
    :attr:`~granmix.exact.steady.SteadyStates.reason`): Pe(phi_s) not finite (inputs that over-
    or underflow, e.g. B = 1e308 or A = 1e-308), above 1e150, varying over phi_s by more than a
    factor 1e6, or, for the quadrature, above 1e5. ``profiles=False`` leaves out ``phi_s`` (the
    profiles of 10^5 cases are 200 MB at nz = 250 and most of the cost).

    Parameters
    ----------
    params : sequence of Parameters
        One per case.
    nz : int
        The grid whose cell centres the profiles are given at.
    profiles : bool
        Whether to include ``phi_s(case, z_hat)``.

    Returns
    -------
    xarray.Dataset
        A ``case`` dimension with ``Pe``, ``S_inf``, ``delta_m`` (and ``phi_s``).
    """
    from ..closures import make_closure

    params = _case_list(params)
    zc = Grid(nz).centres
    closures = [make_closure(p) for p in params]
    for i, c in enumerate(closures):
        if c.shear_profile.has_static_base:
            raise ParameterError(
                f"case {i}: shear={c.params.shear} leaves a static base, so its steady state "
                "depends on the initial state; use simulate_batch"
            )
    states = SteadyStates(closures)
    for i, why in enumerate(states.reason):
        if why.startswith("none"):
            raise ParameterError(
                f"case {i}: no exact steady state: {why.removeprefix('none: ')} "
                f"({_pe_inputs(params[i])})"
            )
    pe = np.array([c.Pe for c in closures])
    profile = states.profile(zc) if profiles else None
    return _steady_dataset(params, pe, states.S_inf, states.mixing_layer()[2], profile, zc)


def _steady_dataset(
    params: list[Parameters],
    pe: Array,
    s_inf: Array,
    delta: Array,
    profile: Array | None,
    zc: Array,
) -> xr.Dataset:
    # the steady states are exact: described by the table's *_exact entries
    over: Dims = {"over": ("case",), "height": "z_hat"}
    data = {
        "Pe": variable("Pe", pe, **over),
        "S_inf": variable("S_inf", s_inf, spec="S_inf_exact", **over),
        "delta_m": variable("delta_m", delta, spec="delta_m_exact", **over),
    }
    if profile is not None:
        data["phi_s"] = variable("phi_s", profile, spec="phi_s_exact", **over)
    return xr.Dataset(
        data,
        coords={
            "z_hat": variable("z_hat", zc, height="z_hat"),
            **{
                name: ("case", np.array([getattr(p, name) for p in params]))
                for name in Parameters.field_names()
            },
        },
        attrs={"granmix_version": __version__},
    )
