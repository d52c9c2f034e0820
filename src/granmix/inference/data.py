"""Measured profiles for :func:`granmix.fit`: the CSV file, the experiments' conditions, checks.

A data file is CSV with a header row. Columns (any order; names are the contract):

=============  ========  =================================================================
``t``          s         time since shearing started; ``inf`` marks a steady profile
``z``          m         height above the base, in [0, h]
``phi_s``      1         small-grain volume fraction (noisy values a little outside [0, 1]
                         are data; beyond [-0.25, 1.25] a value is refused as not a fraction)
``sigma``      1         optional: standard error of ``phi_s`` (> 0); absent: one common noise
                         level is estimated from the residuals
``experiment`` text      optional: which experiment (its conditions: ``[experiments.NAME]``)
``dz``         m         optional: thickness of the slab the value averages (0: a point value)
=============  ========  =================================================================

Every check ends in one :class:`~granmix.params.ParameterError` naming the file, the line and
the column. A line is the file's line number as an editor shows it: the first line of the file
is line 1 (the header, unless comment lines ``# ...`` come first), and comment and blank lines
count. Data given as arrays (:meth:`FitData.from_arrays`) have no lines: their messages name the
row instead (1 = the first value).
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..initial import INITIAL_CONDITIONS
from ..io.config import config_values, read_toml
from ..params import ParameterError, Parameters
from .space import FITTABLE

__all__ = ["COLUMNS", "FitData", "Experiment", "read_data", "read_fit_config", "PHI_SLACK"]

Array = NDArray[np.float64]

#: column name -> required
COLUMNS = {"t": True, "z": True, "phi_s": True, "sigma": False, "experiment": False, "dz": False}
#: phi_s may exceed [0, 1] by this much (noise) before it is refused as not a fraction
PHI_SLACK = 0.25


@dataclass(frozen=True)
class FitData:
    """Measured phi_s at (t, z), one row per value.

    Attributes
    ----------
    t
        Times [s]; ``inf`` for a steady profile.
    z
        Heights [m].
    phi_s
        The measured small-grain fractions.
    sigma
        Their standard errors, or None (estimate one common level).
    experiment
        The experiment of each row (``""`` when the file has one).
    dz
        Slab thickness [m] each value averages over (0: a point value).
    source
        Where the data came from (a file name, or ``"arrays"``).
    lines
        The file's line number of each row (line 1: the file's first line), for messages; None
        for data given as arrays (messages then name the row, counting from 1).
    """

    t: Array
    z: Array
    phi_s: Array
    sigma: Array | None
    experiment: NDArray[np.str_]
    dz: Array
    source: str = "arrays"
    lines: NDArray[np.int_] | None = None

    @classmethod
    def from_arrays(
        cls,
        t: Any,
        z: Any,
        phi_s: Any,
        sigma: Any = None,
        experiment: Any = None,
        dz: Any = None,
        source: str = "arrays",
        lines: Any = None,
    ) -> FitData:
        """Build and check (:meth:`check`) from arrays of equal length (``lines``: the file's
        line number of each row, where the rows come from a file)."""
        cols: dict[str, Any] = {"t": t, "z": z, "phi_s": phi_s}
        arrays = {}
        for name, values in {**cols, "sigma": sigma, "dz": dz}.items():
            if values is None:
                continue
            try:
                arrays[name] = np.atleast_1d(np.asarray(values, dtype=float))
            except (TypeError, ValueError):
                raise ParameterError(f"data {source}: column {name} must be numbers") from None
        n = arrays["t"].size
        for name, a in arrays.items():
            if a.ndim != 1 or a.size != n:
                raise ParameterError(
                    f"data {source}: column {name} has {a.size} values, expected {n} (one per row)"
                )
        exp = np.full(n, "", dtype=object) if experiment is None else np.asarray(experiment)
        if exp.shape != (n,):
            raise ParameterError(f"data {source}: column experiment must have {n} values")
        if lines is not None:
            lines = np.asarray(lines, dtype=np.int_)
            if lines.shape != (n,):
                raise ParameterError(f"data {source}: lines must have {n} values (one per row)")
        out = cls(
            arrays["t"],
            arrays["z"],
            arrays["phi_s"],
            arrays.get("sigma"),
            np.array([str(e).strip() for e in exp], dtype=str),
            arrays.get("dz", np.zeros(n)),
            source,
            lines,
        )
        out.check()
        return out

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def experiments(self) -> list[str]:
        """The experiment names, in order of first appearance."""
        return list(dict.fromkeys(self.experiment.tolist()))

    @property
    def steady(self) -> NDArray[np.bool_]:
        """Rows of steady profiles (t = inf)."""
        return np.isinf(self.t)

    def where(self, i: int) -> str:
        """``data SOURCE, line N`` of row ``i`` (0-based): the file's line number, or ``row
        i + 1`` for data given as arrays."""
        if self.lines is not None:
            return f"data {self.source}, line {int(self.lines[i])}"
        return f"data {self.source}, row {i + 1}"

    def check(self) -> None:
        """Refuse empty data, NaN, negative times, fractions far outside [0, 1], sigma <= 0 and
        negative slab widths (heights against the layer: :meth:`check_heights`)."""
        where = f"data {self.source}"
        if len(self) == 0:
            raise ParameterError(f"{where} holds no rows")
        cols = {"t": self.t, "z": self.z, "phi_s": self.phi_s, "dz": self.dz}
        if self.sigma is not None:
            cols["sigma"] = self.sigma
        for name, a in cols.items():
            bad = np.flatnonzero(np.isnan(a) | (np.isinf(a) if name != "t" else a == -np.inf))
            if bad.size:
                raise ParameterError(
                    f"{self.where(bad[0])}: {name}={a[bad[0]]!r} is not a finite number"
                    + (" (t may be inf for a steady profile)" if name == "t" else "")
                )
        checks = [
            ("t", self.t < 0, "[0, inf] s (inf: steady)"),
            ("phi_s", np.abs(self.phi_s - 0.5) > 0.5 + PHI_SLACK, "a fraction, about [0, 1]"),
            ("dz", self.dz < 0, "[0, h] m"),
        ]
        if self.sigma is not None:
            checks.append(("sigma", self.sigma <= 0, "(0, inf)"))
        for name, bad_mask, accepted in checks:
            bad = np.flatnonzero(bad_mask)
            if bad.size:
                value = cols[name][bad[0]]
                raise ParameterError(
                    f"{self.where(bad[0])}: {name}={value:g} is outside the accepted range "
                    f"{accepted}"
                )

    def check_heights(self, layers: dict[str, Parameters]) -> None:
        """Refuse heights (and slabs) outside the layer [0, h] of their experiment."""
        for name in self.experiments:
            h = layers[name].layer_height
            rows = np.flatnonzero(self.experiment == name)
            lo = self.z[rows] - 0.5 * self.dz[rows]
            hi = self.z[rows] + 0.5 * self.dz[rows]
            tol = 1e-9 * h
            bad = rows[(lo < -tol) | (hi > h + tol)]
            if bad.size:
                i = bad[0]
                slab = f" with its slab dz={self.dz[i]:g} m" if self.dz[i] > 0 else ""
                raise ParameterError(
                    f"{self.where(i)}: z={self.z[i]:g} m{slab} is outside the "
                    f"layer [0, h={h:.6g} m] (h from mu_w, mu1, p0, rho_grain, g, phi_solid)"
                )


def _cell(value: str, column: str, line: int, source: str) -> float:
    text = value.strip()
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(
            f"data {source}, line {line}: {column}={text!r} is not a number"
        ) from None
    if math.isnan(v):
        raise ParameterError(f"data {source}, line {line}: {column} is NaN")
    return v


def read_data(path: str | os.PathLike) -> FitData:
    """Read a data CSV file (columns: module docstring) and check it (:meth:`FitData.check`).

    Parameters
    ----------
    path : str or os.PathLike
        A CSV file with a header row: ``t`` [s; ``inf`` marks a steady profile], ``z`` [m from
        the bottom], ``phi_s``, and optionally ``sigma``, ``experiment``, ``dz`` [m].

    Returns
    -------
    FitData
        The rows, checked.

    Raises
    ------
    ParameterError
        One message naming the file, the line and the column of the first problem. Lines are
        the file's line numbers as an editor shows them (the first line of the file is line 1;
        comment lines ``# ...`` and blank lines count).
    """
    source = repr(os.fspath(path))
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = _numbered_rows(fh, source)
    except OSError as exc:
        raise ParameterError(f"data {source}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ParameterError(f"data {source}: not a text (CSV) file") from None
    rows = [(line, r) for line, r in rows if any(c.strip() for c in r)]
    if not rows:
        raise ParameterError(f"data {source} is empty: expected a header row t,z,phi_s[,...]")
    header_line, first = rows[0]
    header = [h.strip() for h in first]
    at = f"data {source}, line {header_line} (the header)"
    unknown = [h for h in header if h not in COLUMNS]
    if unknown:
        sep = next((c for c in ";\t|" if c in unknown[0]), None)
        hint = f" (the columns look separated by {sep!r}: separate them by commas)" if sep else ""
        raise ParameterError(
            f"{at}: unknown column {unknown[0]!r}; accepted: {', '.join(COLUMNS)}{hint}"
        )
    twice = [h for i, h in enumerate(header) if h in header[:i]]
    if twice:
        where = [i + 1 for i, h in enumerate(header) if h == twice[0]]
        raise ParameterError(
            f"{at}: column {twice[0]!r} is named twice (columns {where[0]} and {where[1]}); "
            "name each column once"
        )
    missing = [c for c, required in COLUMNS.items() if required and c not in header]
    if missing:
        raise ParameterError(f"{at}: no column {missing[0]!r} (needed: t, z, phi_s)")
    values: dict[str, list[Any]] = {h: [] for h in header}
    lines: list[int] = []
    for line, row in rows[1:]:
        lines.append(line)
        if len(row) != len(header):
            raise ParameterError(
                f"data {source}, line {line}: {len(row)} values for {len(header)} columns"
            )
        for name, cell in zip(header, row, strict=True):
            if name == "experiment":
                values[name].append(cell.strip())
            else:
                values[name].append(_cell(cell, name, line, source))
    return FitData.from_arrays(
        values["t"],
        values["z"],
        values["phi_s"],
        values.get("sigma"),
        values.get("experiment"),
        values.get("dz"),
        source=source,
        lines=lines,
    )


def _numbered_rows(fh: Any, source: str) -> list[tuple[int, list[str]]]:
    """The CSV rows of an open file with the file's line number of each (where the row starts),
    skipping comment lines (``# ...``); the numbers count every line of the file from 1."""
    numbers: list[int] = []  # the file's line number of each line given to the CSV reader

    def lines() -> Any:
        for number, line in enumerate(fh, 1):
            if line.lstrip().startswith("#"):
                continue
            numbers.append(number)
            yield line

    reader = csv.reader(lines())
    out: list[tuple[int, list[str]]] = []
    while True:
        before = len(numbers)
        try:
            row = next(reader)
        except StopIteration:
            return out
        except csv.Error as exc:
            line = numbers[-1] if numbers else 1
            raise ParameterError(f"data {source}, line {line}: not valid CSV ({exc})") from None
        out.append((numbers[before], row))


@dataclass(frozen=True)
class Experiment:
    """The conditions of one experiment: its canonical parameter values and initial state.

    ``where`` says where they were given, for messages (``config 'fit.toml'
    [experiments.slow]``, or ``experiments['slow']`` from Python); empty: not known.
    """

    values: dict[str, Any]
    ic: str | None = None
    where: str = ""


def _table_name(name: str) -> str:
    """``[experiments.NAME]`` as TOML writes it (quoted where NAME is not a bare key)."""
    bare = name and all(c.isascii() and (c.isalnum() or c in "-_") for c in name)
    return f"[experiments.{name}]" if bare else f"[experiments.{json.dumps(name)}]"


def _table_value(key: str, value: Any, where: str) -> None:
    """Refuse a value of an experiment table that cannot be a value of ``key`` at all (ranges
    and combinations are checked where the experiment's parameters are built, with ``where``)."""
    if key not in FITTABLE:  # closure, pressure, shear: names of model choices
        if not isinstance(value, str):
            raise ParameterError(f"{where}: {key} must be text (a name), got {value!r}")
        return
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ParameterError(f"{where}: {key} must be a real number, got {value!r}")
    try:
        number = float(value)
    except ValueError:
        raise ParameterError(f"{where}: {key} must be a real number, got {value!r}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{where}: {key} must be finite, got {value!r}")


def read_fit_config(
    path: str | os.PathLike,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Experiment]]:
    """A ``granmix fit`` TOML file: what :func:`~granmix.io.config.load_config` accepts, plus
    ``[experiments.NAME]`` tables of canonical parameters (and ``ic``) for each experiment.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.

    Returns
    -------
    tuple of (dict, dict, dict of str to Experiment)
        The parameter values, the run settings and the experiments by name (each knowing its
        file and table, for later messages).

    Raises
    ------
    ParameterError
        One line naming the file and, for a problem inside an experiment's table, the table
        (``config 'fit.toml' [experiments.slow]: u0 must be a real number, got 'fast'``).
    """
    raw = dict(read_toml(path))
    tables = raw.pop("experiments", {})
    where = f"config {os.fspath(path)!r}"
    if not isinstance(tables, dict):
        raise ParameterError(f"{where}: [experiments] must hold tables [experiments.NAME]")
    for name, table in tables.items():
        if not isinstance(table, dict):
            raise ParameterError(
                f"{where}: experiments.{name} = {table!r} is not a table: give the conditions "
                f"of experiment {name!r} as a table {_table_name(str(name))}"
            )
    params, run = config_values(raw, path)
    names = set(Parameters.field_names())
    for key, value in params.items():
        if key not in names:  # the N-species arrays (diameters = [...]) load_config accepts
            raise ParameterError(
                f"{where}: {key} describes an N-species mixture; granmix fit fits the bidisperse "
                "model only (use size_ratio, d_large, small_fraction)"
            )
        _table_value(key, value, where)
    experiments: dict[str, Experiment] = {}
    for name, table in tables.items():
        table = dict(table)
        here = f"{where} {_table_name(str(name))}"
        ic = table.pop("ic", None)
        if ic is not None and ic not in INITIAL_CONDITIONS:
            raise ParameterError(
                f"{here}: ic={ic!r} is not known; choose one of: {', '.join(INITIAL_CONDITIONS)}"
            )
        unknown = sorted(set(table) - names)
        if unknown:
            raise ParameterError(
                f"{here}: unknown key {unknown[0]!r}; accepted: ic and the canonical parameter "
                "names"
            )
        for key, value in table.items():
            _table_value(key, value, here)
        experiments[str(name)] = Experiment(table, ic, where=here)
    return params, run, experiments
