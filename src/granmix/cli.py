"""Command line: ``granmix run``, ``theory``, ``reproduce``, ``sweep``, ``verify`` and ``explore``.
Thin: parse, validate, call the API.

Bad input ends with one line on stderr (``granmix: error: ...``) and exit code 2, before anything
is computed or written; a solver failure with one line and exit code 1, and no output file.
"""

from __future__ import annotations

import gc
import sys
import warnings
from pathlib import Path
from typing import Any

import click
import numpy as np

# only what ``--help`` needs is imported here (numpy, click and the parameter tables); the
# physics, scipy, xarray and numba are imported by the commands that use them
from ._signals import Terminated, handle_sigterm, received
from ._version import __version__
from .initial import INITIAL_CONDITIONS
from .io.config import load_config
from .io.paths import check_output_file, check_output_folder, plot_suffixes
from .mixture import MIXTURE_FIELD_DOCS
from .mixture_closures import MIXTURE_CLOSURE_REGISTRY
from .params import FIELD_DOCS, ParameterError, Parameters
from .solvers.base import METHODS

__all__ = ["main", "cli"]


def _parse_params(items: tuple[str, ...]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ParameterError(f"--param expects NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def _values(
    config: Path | None, params: tuple[str, ...], size_ratio: float | None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Defaults < config file < --param < --size-ratio, as (parameter values, run settings)."""
    values: dict[str, Any] = {}
    run: dict[str, Any] = {}
    if config is not None:
        values, run = load_config(config)
    values.update(_parse_params(params))
    if size_ratio is not None:
        values["size_ratio"] = size_ratio
    return values, run


def _resolve(
    config: Path | None, params: tuple[str, ...], size_ratio: float | None
) -> tuple[Parameters, dict[str, Any]]:
    """Defaults < config file < --param < --size-ratio."""
    values, run = _values(config, params, size_ratio)
    return Parameters.from_mapping(values), run


#: --param of the commands with two species only (theory, fit) and of ``run`` (N species too)
_BIDISPERSE_PARAM_HELP = "Set a canonical parameter (repeatable): " + "; ".join(
    f"{k}: {v}" for k, v in FIELD_DOCS.items()
)
_PARAM_HELP = "Set a canonical parameter (repeatable): " + "; ".join(
    f"{k}: {v}"
    + (f"; with N species: {' | '.join(MIXTURE_CLOSURE_REGISTRY)}" if k == "closure" else "")
    for k, v in {**FIELD_DOCS, **MIXTURE_FIELD_DOCS}.items()
)


_WORKERS_HELP = (
    "Worker processes (default: this process, the batch engine's threads on all cores; one "
    "process per core when some cases run one by one)."
)
_CHUNK_HELP = "Cases per chunk, the unit of work (default: about a second of work)."
_SCHEDULER_HELP = (
    "Run on dask.distributed: 'local' starts a LocalCluster with --workers "
    "processes, tcp://HOST:PORT uses an existing scheduler. Default: this machine "
    "(see --workers)."
)


def _param_option(text: str = _PARAM_HELP) -> Any:
    """--param NAME=VALUE (repeatable)."""
    return click.option("--param", "params", multiple=True, metavar="NAME=VALUE", help=text)


def _in_file(name: str, text: str, required: bool = False) -> Any:
    """An existing input file option (``--config``, ``--data``)."""
    return click.option(
        name,
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        default=None,
        required=required,
        help=text,
    )


def _out_file(name: str, text: str, required: bool = False, example: str = "") -> Any:
    """An output file option (``--out``, ``--plot``): the path as given is checked by
    :func:`~granmix.io.atomic.check_file_path` (click would drop a final ``/``, writing a file
    named after the folder, and turn an empty path into ``.``); the rest by
    :func:`check_output_file` where the command writes."""

    def checked(ctx: click.Context, param: click.Parameter, value: str | None) -> Path | None:
        if value is None:
            return None
        from .io.atomic import check_file_path

        return check_file_path(value, name, example or f"out{Path(value).suffix or '.nc'}")

    return click.option(
        name, type=str, default=None, required=required, callback=checked, help=text
    )


def _data_file(name: str, text: str) -> Any:
    """An input data file option, read (and checked) by :func:`~granmix.io.config.read_table`."""
    return click.option(
        name, type=click.Path(dir_okay=False, path_type=Path), default=None, help=text
    )


def _size_ratio_option(text: str = "R_d = d_l/d_s (>= 1). Default 2.") -> Any:
    return click.option("--size-ratio", type=float, default=None, help=text)


def _ic_option(text: str) -> Any:
    return click.option("--ic", type=click.Choice(INITIAL_CONDITIONS), default=None, help=text)


def _study_options(f: Any) -> Any:
    """--workers, --scheduler, --chunk-size and --quiet of the study commands."""
    for option in reversed(
        [
            click.option("--workers", type=int, default=None, help=_WORKERS_HELP),
            click.option(
                "--scheduler", default=None, metavar="local|tcp://HOST:PORT", help=_SCHEDULER_HELP
            ),
            click.option("--chunk-size", type=int, default=None, help=_CHUNK_HELP),
            click.option("--quiet", is_flag=True, help="No progress bar."),
        ]
    ):
        f = option(f)
    return f


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="granmix")
def cli() -> None:
    """granmix: shear-driven mixing and segregation of granular layers (two sizes, or N
    species of size and density)."""


@cli.command()
@_size_ratio_option()
@_ic_option(
    "Start: stable (small grains at the bottom), unstable (on top), mixed; with N species, "
    "stable stacks the species in their steady order."
)
@click.option(
    "--nz",
    type=int,
    default=None,
    help="Number of cells (default 250, the paper's, or more where the cell Peclet number needs).",
)
@click.option(
    "--method",
    type=click.Choice(list(METHODS)),
    default=None,
    help="Integrator: EXTRAP (default, compiled implicit), BDF, Radau, RK45 (the paper's, slow), "
    "CVODE (SUNDIALS; pip install 'granmix[cvode]').",
)
@click.option(
    "--t-end", type=float, default=None, help="Final time in seconds (default: run until steady)."
)
@_param_option()
@_in_file("--config", "TOML file with canonical names (see docs/usage.md).")
@_out_file("--out", "Write the run to this NetCDF file.")
@_out_file("--plot", "Write a figure of the run (PNG/PDF).")
@_data_file(
    "--shear-profile",
    "Text/CSV file for shear=profile: gdot values at equally spaced heights from 0 to h, or "
    "two columns z [m], gdot [s-1]; rescaled so that int gdot dz = u0.",
)
@_data_file(
    "--initial-profile",
    "Text/CSV file of initial phi_s cell averages, bottom to top (nz = its length; K = its "
    "mean); with N species one column per species (the fractions are its depth means). "
    "Replaces --ic.",
)
@click.option(
    "--quiet",
    is_flag=True,
    help="No progress line (N species: shown on stderr for a run that lasts over 2 s).",
)
def run(
    size_ratio,
    ic,
    nz,
    method,
    t_end,
    params,
    config,
    out,
    plot,
    shear_profile,
    initial_profile,
    quiet,
) -> None:
    """Simulate one layer from a segregated (or mixed) start, to steady state or --t-end."""
    from .io.config import read_table
    from .io.netcdf import write_netcdf
    from .runs.mixture import mixture_parameters
    from .runs.single import SolverError, simulate
    from .solvers import Solver
    from .variables import SCALAR_VARIABLES

    values, settings = _values(config, params, size_ratio)
    start = None  # an N-species start file, read once
    if "diameters" in values and (initial_profile is not None or "initial_profile" in settings):
        start = _mixture_start(values, settings, initial_profile)
    p, mixture, mixture_closure = mixture_parameters(values)
    gdot = read_table(shear_profile, "shear_profile") if shear_profile else None
    if gdot is None:
        gdot = settings.get("shear_profile")
    if mixture is not None:
        _run_mixture(
            p,
            mixture,
            mixture_closure,
            settings,
            gdot,
            ic,
            nz,
            method,
            t_end,
            out,
            plot,
            start,
            not quiet,
        )
        return
    phi0 = (
        read_table(
            initial_profile,
            "initial_profile",
            hint=" (an N-species start has one column per species: give diameters too)",
        )
        if initial_profile
        else None
    )
    if phi0 is None:
        phi0 = settings.get("initial_profile")
    if phi0 is not None and ic is not None:
        raise ParameterError("give either --ic or an initial profile, not both")
    if "ic" in settings and "initial_profile" in settings:
        raise ParameterError(
            f"config {str(config)!r} sets both ic and initial_profile; keep one of them"
        )
    ic = ic or settings.get("ic", "stable")
    if ic not in INITIAL_CONDITIONS:
        raise ParameterError(
            f"ic={ic!r} is not known; choose one of: {', '.join(INITIAL_CONDITIONS)}"
        )
    nz = nz if nz is not None else settings.get("nz")
    method = method or settings.get("method", "EXTRAP")
    t_end = t_end if t_end is not None else settings.get("t_end")
    solver = Solver(method=method)
    if out is not None:
        check_output_file(out, "the run file")
    if plot is not None:
        check_output_file(plot, "the figure", plot_suffixes())
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise ParameterError(f"--out and --plot name the same file {str(out)!r}; give two paths")
    try:
        result = simulate(
            p,
            ic=ic if phi0 is None else phi0,
            nz=nz,
            solver=solver,
            t_end=t_end,
            shear_profile=gdot,
        )
    except SolverError as exc:
        click.echo(f"granmix: solver failed: {exc}", err=True)
        sys.exit(1)
    ds = result.to_dataset()
    tr = result.trajectory
    click.echo(
        f"R_d={p.size_ratio:g} closure={p.closure} pressure={p.pressure} shear={p.shear} "
        f"ic={result.ic} K={result.params.small_fraction:g} nz={result.grid.nz} method={method}: "
        f"{tr.status} after {tr.n_steps} steps ({tr.n_rhs} RHS, {tr.wall_time:.3f} s); "
        f"t_hat_end={result.t_hat[-1]:.4g}"
    )
    for name in SCALAR_VARIABLES:
        unit = ds[name].attrs["units"]
        click.echo(f"  {name:15s} {float(ds[name]):.6g}" + (f" {unit}" if unit != "1" else ""))
    click.echo(f"  mass drift      {result.mass_drift:.3g}")
    if result.model.upwind_faces:
        click.echo(
            f"  upwind faces    {result.model.upwind_faces} (blended under the p = 0 top, "
            "see docs/tutorials/profiles-and-closures.md)"
        )
    if result.static_cells:
        z_y = result.model.closure.shear_profile.z_static
        click.echo(f"  static cells    {result.static_cells} (no flow below z_hat = {z_y:.4g})")
    if out is not None:
        write_netcdf(ds, out)  # atomic; creates the folder
        click.echo(f"wrote {out}")
    if plot is not None:
        from .figures.run import plot_run

        plot.parent.mkdir(parents=True, exist_ok=True)
        plot_run(ds, plot)
        click.echo(f"wrote {plot}")


def _mixture_start(values: dict[str, Any], settings: dict[str, Any], path: Path | None) -> Any:
    """An N-species start (nz, N) from --initial-profile (or the config's initial_profile), one
    column per species, checked. Its depth means are the run's fractions (as in the API):
    ``fractions`` is set from them when not given; given fractions that differ (by more than
    1e-6) are replaced, with a note on stderr."""
    from .initial import check_mixture_profile
    from .io.config import read_table
    from .mixture import _as_list

    n = len(_as_list("diameters", values["diameters"]))
    if path is not None:
        start = read_table(path, "initial_profile", None)
        where = f"initial profile file {str(path)!r}"
    else:
        start = np.asarray(settings["initial_profile"], dtype=float)
        where = "initial_profile"
    if start.ndim != 2 or start.shape[1] != n:
        width = 1 if start.ndim == 1 else start.shape[-1]
        raise ParameterError(
            f"{where} has {width} column(s); the mixture has {n} species (diameters): give one "
            "column per species and one row per cell, bottom to top"
        )
    means = check_mixture_profile(start, n, None).mean(axis=1)
    if "fractions" in values:
        given = np.asarray(_as_list("fractions", values["fractions"]), dtype=float)
        if given.size == n and np.max(np.abs(given / given.sum() - means)) > 1e-6:
            click.echo(
                f"note: fractions {','.join(f'{v:g}' for v in given)} replaced by the depth "
                f"means of the {where}: {','.join(f'{v:.6g}' for v in means)}",
                err=True,
            )
    values["fractions"] = [float(v) for v in means]
    return start


def _run_mixture(
    p, mixture, closure, settings, gdot, ic, nz, method, t_end, out, plot, start, progress
) -> None:
    """``granmix run`` with diameters/fractions: :func:`~granmix.runs.mixture.simulate_mixture`
    (``start``: the initial profile read by :func:`_mixture_start`, or None)."""
    from .io.netcdf import write_netcdf
    from .runs.mixture import simulate_mixture
    from .runs.single import SolverError
    from .solvers import Solver
    from .solvers.mixture import MIXTURE_METHODS

    phi0 = start
    if phi0 is not None and ic is not None:
        raise ParameterError("give either --ic or an initial profile, not both")
    ic = ic or settings.get("ic", "stable")
    if ic not in INITIAL_CONDITIONS:
        raise ParameterError(
            f"ic={ic!r} is not known; choose one of: {', '.join(INITIAL_CONDITIONS)}"
        )
    method = method or settings.get("method", "EXTRAP")
    if method not in ("EXTRAP", *MIXTURE_METHODS):
        raise ParameterError(
            f"method={method!r} does not take N species (diameters/fractions); choose one of: "
            f"EXTRAP, {', '.join(MIXTURE_METHODS)}"
        )
    nz = nz if nz is not None else settings.get("nz")
    t_end = t_end if t_end is not None else settings.get("t_end")
    if out is not None:
        check_output_file(out, "the run file")
    if plot is not None:
        check_output_file(plot, "the figure", plot_suffixes())
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise ParameterError(f"--out and --plot name the same file {str(out)!r}; give two paths")
    try:
        result = simulate_mixture(
            p,
            mixture,
            ic=ic if phi0 is None else phi0,
            nz=nz,
            solver=Solver(method=method),
            t_end=t_end,
            shear_profile=gdot,
            closure=closure,
            progress=progress,
        )
    except SolverError as exc:
        click.echo(f"granmix: solver failed: {exc}", err=True)
        sys.exit(1)
    ds = result.to_dataset()
    tr = result.trajectory
    click.echo(
        f"N={mixture.n} closure={result.model.closure.name} pressure={p.pressure} "
        f"shear={p.shear} ic={result.ic} nz={result.grid.nz} method={method} ({tr.engine}): "
        f"{tr.status} after "
        f"{tr.n_steps} steps ({tr.n_rhs} RHS, {tr.wall_time:.3f} s)"
    )
    model = result.model
    marks = ["<" if sep else "=" for sep in model.pair_segregates]
    order = str(int(model.order[0])) + "".join(
        f" {mark} {int(i)}" for mark, i in zip(marks, model.order[1:], strict=True)
    )
    same = "; = : species that do not segregate" if not all(model.pair_segregates) else ""
    click.echo(f"  steady order    {order} (bottom to top{same})")
    for name in ("S_inf", "S_inf_exact", "tau_m", "tau_m_hat", "tau_m_diff"):
        unit = ds[name].attrs["units"]
        click.echo(f"  {name:15s} {float(ds[name]):.6g}" + (f" {unit}" if unit != "1" else ""))
    for m in range(mixture.n - 1):
        lo, hi = int(ds["pair_lower"][m]), int(ds["pair_upper"][m])
        click.echo(f"  delta_m {lo}|{hi}     {float(ds['delta_m_pair'][m]):.6g}")
    drift = float(np.max(np.abs(result.mass - result.mixture.K)))
    click.echo(f"  mass drift      {drift:.3g}")
    if out is not None:
        write_netcdf(ds, out)
        click.echo(f"wrote {out}")
    if plot is not None:
        from .figures.mixture import plot_mixture

        plot.parent.mkdir(parents=True, exist_ok=True)
        plot_mixture(ds, plot)
        click.echo(f"wrote {plot}")


@cli.command(name="theory")
@_size_ratio_option("R_d = d_l/d_s (>= 1).")
@_param_option(_BIDISPERSE_PARAM_HELP)
@_in_file("--config", "TOML file with canonical names.")
def theory_cmd(size_ratio, params, config) -> None:
    """Closed-form predictions for one parameter set (no time stepping)."""
    from . import theory
    from .closures import make_closure
    from .exact.steady import SteadyStates

    p, settings = _resolve(config, params, size_ratio)
    closure = make_closure(p, settings.get("shear_profile"))
    pe = closure.Pe
    rc, rc_neg = theory.critical_size_ratio(p)
    try:
        exact = SteadyStates([closure])
        s_exact, d_exact = float(exact.S_inf[0]), float(exact.mixing_layer()[2][0])
        if np.isnan(s_exact):
            click.echo(f"note: no exact steady state ({exact.reason[0]})")
    except ValueError as exc:
        if closure.shear_profile.has_static_base:  # it keeps the initial state
            z_y = closure.shear_profile.z_static
            click.echo(
                f"note: shear={p.shear} leaves a static base below z_hat = {z_y:.4g} that keeps "
                "its initial state, so the exact steady values depend on the start: see "
                "granmix run"
            )
        else:  # e.g. Pe beyond what the exact solver can invert (Pe = 1e300)
            click.echo(f"note: no exact steady state could be computed ({exc})")
        s_exact = d_exact = float("nan")
    rc_note = "eq. (Rc)" if closure.follows_eq_peclet else "Pe(K; R_c) = Pe_c"
    rows = [
        ("size_ratio", p.size_ratio, "R_d"),
        ("h", p.layer_height, "layer height [m]"),
        ("Pe", pe, f"eq. (Peclet) at phi_s = K, p = p0 ({p.closure})"),
        ("Pe_c", theory.PE_CRITICAL, "2 ln(2+sqrt3)"),
        ("R_c", rc, f"{rc_note}, physical root"),
        ("R_c_negative", rc_neg, f"{rc_note}, unphysical root"),
        (
            "S_inf_theory",
            theory.segregation_steady_logistic(pe, p.small_fraction),
            "eq. (SPe), logistic",
        ),
        ("S_inf_exact", s_exact, f"exact steady state (pressure={p.pressure})"),
        (
            "delta_m_theory",
            float(theory.delta_m_theory(pe)) if pe > 0 else 1.0,
            "eq. (delta_m), capped at 1",
        ),
        ("delta_m_exact", d_exact, "curvature edges of the exact steady state"),
        ("delta_m_lithostatic_estimate", theory.delta_m_lithostatic(p), "eq. (delta_m_Pe_eff)"),
    ]
    for name, value, note in rows:
        click.echo(f"{name:29s} {value:12.6g}   {note}")


def _positive_workers(workers: int | None) -> int | None:
    if workers is not None and workers < 1:
        raise ParameterError(f"--workers={workers} is outside the accepted range [1, inf)")
    return workers


def _positive_chunk_size(chunk_size: int | None) -> int | None:
    if chunk_size is not None and chunk_size < 1:
        raise ParameterError(f"--chunk-size={chunk_size} is outside the accepted range [1, inf)")
    return chunk_size


def _report_job(job, what: str) -> None:
    click.echo(f"{what}: {job.sweep.summary()}")
    for path in job.files:
        click.echo(f"wrote {path}")
    click.echo(f"elapsed {job.elapsed:.1f} s")
    if not job.ok:
        click.echo(
            f"granmix: {len(job.sweep.failed)} case(s) failed (listed above, and in "
            f"{job.out}/store.zarr/commits/); rerun the same command to retry them",
            err=True,
        )
        sys.exit(1)


@cli.command()
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("results"),
    show_default=True,
    help="Output folder (store.zarr, study.nc, summary.csv, figures, report.md).",
)
@click.option("--nz", type=int, default=250, show_default=True, help="Cells (the paper: 250).")
@click.option(
    "--no-figures",
    is_flag=True,
    help="Skip the figures (drawn in two processes on Linux with 2+ CPUs; one with --workers 1).",
)
@_study_options
def reproduce(out, nz, workers, scheduler, no_figures, chunk_size, quiet) -> None:
    """The paper's 62-run study: dataset, figures 2-5, and the claims report.

    Rerunning the same command after an interruption computes only the missing runs.
    """
    from .grid import NZ_MAX, Grid
    from .study.jobs import reproduce as run_reproduce

    Grid(nz)  # validate before any work
    if 4 * nz > NZ_MAX:
        raise ParameterError(
            f"--nz={nz}: the study's lithostatic runs use 4 nz cells, and a grid holds at most "
            f"{NZ_MAX}; use nz <= {NZ_MAX // 4}"
        )
    check_output_folder(out, "the results folder")
    job = run_reproduce(
        out,
        nz=nz,
        workers=_positive_workers(workers),
        scheduler=scheduler,
        figures=not no_figures,
        progress=not quiet,
        chunk_size=_positive_chunk_size(chunk_size),
    )
    _report_job(job, "reproduce")


@cli.command()
@_in_file(
    "--config",
    "Sweep TOML: [parameters], [sweep] with [sweep.grid], [[cases]] (see docs/usage.md).",
    required=True,
)
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Output folder (store.zarr, sweep.nc, summary.csv).",
)
@click.option(
    "--no-figures", is_flag=True, help="Skip sweep.png/.pdf (results against the swept parameters)."
)
@click.option(
    "--steady-only",
    is_flag=True,
    help="No time stepping: the exact steady states of every case (S_inf_exact, delta_m_exact, "
    "phi_s_exact), vectorised; no store.",
)
@click.option(
    "--save-fields",
    is_flag=True,
    help="Keep every case's field phi_s(t_hat, z_hat) too (~0.4 MB a case at nz = 250).",
)
@_study_options
def sweep(
    config, out, workers, scheduler, no_figures, steady_only, save_fields, chunk_size, quiet
) -> None:
    """A user's sweep: grids over any canonical parameters and starts, resumable."""
    from .study.jobs import load_sweep_config
    from .study.jobs import sweep as run_sweep_job

    cases = load_sweep_config(config)  # validate the whole file before any work
    check_output_folder(out, "the sweep folder")
    job = run_sweep_job(
        config,
        out,
        workers=_positive_workers(workers),
        scheduler=scheduler,
        progress=not quiet,
        figures=not no_figures,
        steady_only=steady_only,
        cases=cases,
        chunk_size=_positive_chunk_size(chunk_size),
        save_fields=save_fields,
    )
    _report_job(job, "sweep")


@cli.command()
@click.option("--quick", is_flag=True, help="The cheaper set of checks.")
def verify(quick: bool) -> None:
    """Self-test: the solver against exact solutions (exit code 0 when every check passes)."""
    from .verify import format_table, main_exit_code, run_checks

    checks = run_checks(quick=quick)
    click.echo(format_table(checks))
    sys.exit(main_exit_code(checks))


@cli.command(name="fit")
@_in_file(
    "--data",
    "CSV with a header: t [s; inf = steady], z [m], phi_s; optional sigma, experiment, "
    "dz [m] (slab width).",
    required=True,
)
@click.option(
    "--fit",
    "names",
    required=True,
    metavar="A,B,E",
    help="Comma-separated canonical parameters to fit (any numeric ones: A, B, E, p0, u0, ...).",
)
@_size_ratio_option()
@_ic_option("Start of the transient experiments (default stable).")
@_param_option(_BIDISPERSE_PARAM_HELP)
@click.option(
    "--start",
    "starts",
    multiple=True,
    metavar="NAME=VALUE",
    help="Starting value of a fitted parameter (repeatable; default: Table 1).",
)
@_in_file(
    "--config", "TOML: canonical parameters, ic, nz, and [experiments.NAME] tables of conditions."
)
@_out_file("--out", "Write the fit to this NetCDF file.", required=True)
@_out_file(
    "--plot", "Figure of data, fit and residuals (PNG/PDF); with mcmc also NAME_corner.SUFFIX."
)
@click.option(
    "--method",
    type=click.Choice(["lsq", "mcmc"]),
    default="lsq",
    show_default=True,
    help="lsq: least squares with profile-likelihood intervals; mcmc: emcee posterior "
    "(pip install 'granmix[mcmc]').",
)
@click.option("--nz", type=int, default=None, help="Cells of the transient runs.")
@click.option("--walkers", type=int, default=32, show_default=True, help="mcmc walkers.")
@click.option(
    "--steps",
    type=int,
    default=300,
    show_default=True,
    help="mcmc steps (the first third is burn-in; a chain shorter than 50 autocorrelation times "
    "after it is reported NOT CONVERGED, with the steps it needs at least).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="mcmc seed.")
def fit_cmd(
    data, names, size_ratio, ic, params, starts, config, out, plot, method, nz, walkers, steps,
    seed,
) -> None:  # fmt: skip
    """Fit canonical parameters (A, B, E, ...) to measured phi_s profiles, with intervals."""
    from .inference.data import read_data, read_fit_config
    from .inference.fitting import fit
    from .inference.mcmc import ConvergenceWarning
    from .inference.space import Space
    from .io.netcdf import write_netcdf

    space = Space.of(names.split(","))
    fixed = _parse_params(params)
    values: dict[str, Any] = {}
    settings: dict[str, Any] = {}
    experiments: dict[str, Any] = {}
    if config is not None:
        values, settings, experiments = read_fit_config(config)
    for source, given in (("--param", fixed), (f"config {str(config)!r}", values)):
        both = [n for n in space.names if n in given]
        if both:
            raise ParameterError(
                f"{both[0]} is both fitted (--fit) and fixed by {source}; give its starting "
                f"value with --start {both[0]}=VALUE"
            )
    if size_ratio is not None and "size_ratio" in space.names:
        raise ParameterError(
            "size_ratio is both fitted (--fit) and fixed by --size-ratio; give its starting "
            "value with --start size_ratio=VALUE"
        )
    start = _parse_params(starts)
    not_fitted = sorted(set(start) - set(space.names))
    if not_fitted:
        raise ParameterError(f"--start {not_fitted[0]}: not a fitted parameter (--fit {names})")
    values.update(fixed)
    values.update(start)
    if size_ratio is not None:
        values["size_ratio"] = size_ratio
    p = Parameters.from_mapping(values)
    check_output_file(out, "the fit file")
    if plot is not None:
        check_output_file(plot, "the figure", plot_suffixes())
        if out.resolve() == plot.resolve():
            raise ParameterError(f"--out and --plot name the same file {str(out)!r}; give two")
    if method == "mcmc":
        for module in ("emcee", *(("corner",) if plot is not None else ())):
            try:
                __import__(module)
            except ImportError:
                raise ParameterError(
                    f"--method mcmc needs the optional package {module!r}: "
                    "pip install 'granmix[mcmc]'"
                ) from None
    measured = read_data(data)
    with warnings.catch_warnings():
        # an unconverged chain is said once, in the summary's first note (NOT CONVERGED)
        warnings.simplefilter("ignore", ConvergenceWarning)
        result = fit(
            measured,
            space.names,
            params=p,
            experiments=experiments,
            ic=ic or settings.get("ic", "stable"),
            nz=nz if nz is not None else settings.get("nz"),
            method=method,
            walkers=walkers,
            steps=steps,
            seed=seed,
        )
    click.echo(result.summary())
    write_netcdf(result.to_dataset(), out)
    click.echo(f"wrote {out}")
    if plot is not None:
        from .figures.fit import plot_fit

        for path in plot_fit(result.to_dataset(), plot):
            click.echo(f"wrote {path}")


@cli.command()
@click.option(
    "--port",
    type=click.IntRange(1, 65535),
    default=5006,
    show_default=True,
    help="TCP port on 127.0.0.1.",
)
@click.option("--no-browser", is_flag=True, help="Do not open the page in a browser.")
def explore(port: int, no_browser: bool) -> None:
    """Interactive browser app: change the parameters, see the run, the numbers and the regime
    map update live (Panel + Bokeh, served locally; pip install 'granmix[explore]')."""
    import importlib.util

    missing = [m for m in ("panel", "bokeh") if importlib.util.find_spec(m) is None]
    if missing:
        click.echo(
            f"granmix: error: explore needs {' and '.join(missing)}: "
            "pip install 'granmix[explore]'",
            err=True,
        )
        sys.exit(2)
    from .app.serve import serve

    serve(port=port, open_browser=not no_browser)


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the CLI with one-line errors and no tracebacks for bad input."""
    np.seterr(all="ignore")
    restore = handle_sigterm()
    try:
        rc = cli.main(args=argv, prog_name="granmix", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.exceptions.Abort:
        click.echo("granmix: aborted", err=True)
        sys.exit(130)
    except Terminated:
        click.echo("granmix: terminated", err=True)
        sys.exit(143)  # 128 + SIGTERM, as a shell reports it
    except click.UsageError as exc:
        msg = " ".join(exc.format_message().split())
        click.echo(f"granmix: error: {msg}", err=True)
        sys.exit(2)
    except ParameterError as exc:
        click.echo(f"granmix: error: {exc}", err=True)
        sys.exit(2)
    except NotImplementedError as exc:
        click.echo(f"granmix: error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:  # a full disk, a folder made read-only while the job ran
        click.echo(f"granmix: error: {exc}", err=True)
        sys.exit(1)
    except Exception:
        if not received():
            raise
        click.echo("granmix: terminated", err=True)  # SIGTERM inside compiled code
        sys.exit(143)
    finally:
        restore()
        if argv is None:  # the process's own command line: it exits next
            _before_exit()
    sys.exit(rc if isinstance(rc, int) else 0)


def _before_exit() -> None:
    """Freeze the garbage collector's objects before the interpreter exits: its last full
    collection would walk the whole heap (numpy, xarray, numba and matplotlib: measured 0.25 s
    after ``granmix reproduce`` draws the figures, 0.03 s frozen), and everything the command
    wrote is closed by now. Objects are still deallocated and ``atexit`` handlers still run;
    only cyclic garbage is left to the operating system."""
    gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    main()
