"""TOML configuration files: canonical parameter names plus run settings.

A file may hold the canonical parameter names (see :class:`~granmix.params.Parameters`) at top
level or in a ``[parameters]`` table, and the run settings ``ic``, ``nz``, ``method``, ``t_end``
[s], ``shear_profile`` and ``initial_profile`` at top level or in a ``[run]`` table::

    size_ratio = 2.5
    ic = "unstable"
    # or, for N species (instead of size_ratio/d_large/small_fraction):
    # diameters = [71.5e-6, 100e-6, 143e-6]
    # fractions = [0.2, 0.3, 0.5]

    [parameters]
    p0 = 800.0
    shear = "profile"

    [run]
    shear_profile = "gdot.csv"        # or a list of numbers, or [[z, gdot], ...]
    initial_profile = [0.0, 0.2, ...]  # or a file; one value per cell, bottom to top

A size distribution instead of ``diameters``/``fractions`` (:mod:`granmix.size_distribution`),
in a ``[mixture]`` table with exactly one of ``lognormal`` or ``sieve``, and optionally one
``density`` [kg m-3] for every bin::

    [mixture]
    lognormal = {d50 = 1e-3, sigma_g = 1.3, bins = 10}   # n_sigma = 3 by default
    # sieve = {sizes = [63e-6, 125e-6, 250e-6, 500e-6], passing = [0.0, 0.3, 0.8, 1.0]}
    density = 2500.0

Data files (:func:`read_table`) are plain text or CSV: one column (values) or two columns
(z [m], gdot [s-1]) for a shear profile; ``#`` starts a comment. A relative path is taken from the
config file's folder.
"""

from __future__ import annotations

import os
import tomllib
from typing import Any

import numpy as np

from ..mixture import MIXTURE_FIELDS
from ..params import ParameterError, Parameters
from ..size_distribution import lognormal_bins, sieve_bins

__all__ = ["RUN_KEYS", "DATA_KEYS", "config_values", "load_config", "read_toml", "read_table"]

#: Run settings a config file may hold, with their types.
RUN_KEYS: dict[str, type] = {"ic": str, "nz": int, "method": str, "t_end": float}
#: Run settings that hold data: a file name or an inline list.
DATA_KEYS = ("shear_profile", "initial_profile")
#: The keys of each size distribution a ``[mixture]`` table may hold (required, optional).
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "lognormal": (("d50", "sigma_g", "bins"), ("n_sigma",)),
    "sieve": (("sizes", "passing"), ()),
}


def _mixture_table(value: Any, path: str | os.PathLike) -> dict[str, Any]:
    """``diameters``, ``fractions`` (and ``densities``) from a ``[mixture]`` table."""
    where = f"config {os.fspath(path)!r}: [mixture]"
    if not isinstance(value, dict):
        raise ParameterError(f"{where} must be a table, got {value!r}")
    unknown = sorted(set(value) - {*DISTRIBUTIONS, "density"})
    kinds = [k for k in DISTRIBUTIONS if k in value]
    if unknown or len(kinds) != 1:
        raise ParameterError(
            f"{where} takes exactly one of lognormal or sieve (and optionally density); got "
            f"{', '.join(map(repr, value)) or 'nothing'}"
        )
    kind = kinds[0]
    spec = value[kind]
    required, optional = DISTRIBUTIONS[kind]
    if (
        not isinstance(spec, dict)
        or set(required) - set(spec)
        or set(spec) - {*required, *optional}
    ):
        raise ParameterError(
            f"{where} {kind} must be a table with keys {', '.join(required)}"
            + (f" (optional: {', '.join(optional)})" if optional else "")
            + f", got {spec!r}"
        )
    if kind == "lognormal":
        d, k = lognormal_bins(
            spec["d50"], spec["sigma_g"], spec["bins"], n_sigma=spec.get("n_sigma", 3.0)
        )
    else:
        d, k = sieve_bins(spec["sizes"], spec["passing"])
    out: dict[str, Any] = {"diameters": [float(x) for x in d], "fractions": [float(x) for x in k]}
    if "density" in value:
        rho = value["density"]
        if not isinstance(rho, (int, float)) or isinstance(rho, bool):
            raise ParameterError(f"{where} density must be a number [kg m-3], got {rho!r}")
        out["densities"] = [float(rho)] * len(d)
    return out


def _counts(columns: tuple[int, ...]) -> str:
    """``(1, 2)`` -> "1 or 2"; a run of three or more -> "1 to 50"."""
    if len(columns) > 2 and columns == tuple(range(columns[0], columns[-1] + 1)):
        return f"{columns[0]} to {columns[-1]}"
    return " or ".join(str(c) for c in columns)


def read_table(
    path: str | os.PathLike,
    what: str,
    columns: tuple[int, ...] | None = (1, 2),
    hint: str = "",
) -> np.ndarray:
    """Read a text/CSV file of numbers (``#`` comments) with one of ``columns`` columns (one or
    two by default; ``None``: any number, the same on every row) for ``what``.

    Unreadable files, non-numbers and ragged rows raise a one-line ParameterError naming the file
    and the lines; a column count not in ``columns`` says which are accepted, then ``hint``.
    """
    name = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise ParameterError(f"{what} file {name!r}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ParameterError(f"{what} file {name!r}: not a text file") from None
    rows, numbers = [], []
    for number, line in enumerate(lines, 1):
        text = line.split("#", 1)[0].replace(",", " ").replace(";", " ").strip()
        if not text:
            continue
        try:
            rows.append([float(x) for x in text.split()])
        except ValueError:
            raise ParameterError(
                f"{what} file {name!r}, line {number}: not a number in {line.strip()!r}"
            ) from None
        numbers.append(number)
    if not rows:
        raise ParameterError(f"{what} file {name!r} holds no numbers")
    for row, number in zip(rows[1:], numbers[1:], strict=True):
        if len(row) != len(rows[0]):
            raise ParameterError(
                f"{what} file {name!r}: every row must have the same number of columns; line "
                f"{numbers[0]} has {len(rows[0])}, line {number} has {len(row)}"
            )
    if columns is not None and len(rows[0]) not in columns:
        raise ParameterError(
            f"{what} file {name!r} has {len(rows[0])} columns; {what} takes "
            f"{_counts(columns)}{hint}"
        )
    arr = np.array(rows, dtype=float)
    return arr[:, 0] if arr.shape[1] == 1 else arr


def _data_value(value: Any, key: str, base: str) -> np.ndarray:
    if isinstance(value, str):
        path = value if os.path.isabs(value) else os.path.join(base, value)
        return read_table(path, key)
    if isinstance(value, list):
        try:
            return np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"{key} must be a list of numbers or a file name") from None
    raise ParameterError(f"{key} must be a file name or a list of numbers, got {value!r}")


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a TOML file; unreadable or invalid files raise a one-line ParameterError."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ParameterError(f"config {os.fspath(path)!r}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"config {os.fspath(path)!r}: invalid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ParameterError(f"config {os.fspath(path)!r}: not a text (UTF-8 TOML) file") from None


def load_config(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read ``path``; return (parameter values, run settings), both keyed by canonical names.

    Raises :class:`~granmix.params.ParameterError` with the file name for unreadable TOML, an
    unknown key or a value of the wrong type.
    """
    return config_values(read_toml(path), path)


def config_values(
    raw: dict[str, Any], path: str | os.PathLike
) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`load_config` of an already parsed TOML mapping ``raw`` (read from ``path``, which
    names the file in messages and anchors relative data paths); a caller that takes tables of
    its own out of ``raw`` first (``granmix fit``'s ``[experiments]``) validates the rest here."""
    params: dict[str, Any] = {}
    run: dict[str, Any] = {}
    names = set(Parameters.field_names())
    lists = set(MIXTURE_FIELDS)  # N-species arrays: diameters = [71.5e-6, 100e-6, 143e-6]

    def take(key: str, value: Any, where: str) -> None:
        if key in names:
            if not isinstance(value, (int, float, str)) or isinstance(value, bool):
                raise ParameterError(
                    f"config {os.fspath(path)!r}: {key} must be a number, got {value!r}"
                )
            params[key] = value
        elif key in lists:
            ok = isinstance(value, list) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
            )
            if not ok:
                raise ParameterError(
                    f"config {os.fspath(path)!r}: {key} must be an array of numbers, got {value!r}"
                )
            params[key] = value
        elif key in DATA_KEYS:
            run[key] = _data_value(value, key, os.path.dirname(os.path.abspath(path)))
        elif key in RUN_KEYS:
            kind = RUN_KEYS[key]
            ok = isinstance(value, kind) or (kind is float and isinstance(value, int))
            if not ok or isinstance(value, bool):
                raise ParameterError(
                    f"config {os.fspath(path)!r}: {key} must be of type {kind.__name__}, "
                    f"got {value!r}"
                )
            run[key] = value
        else:
            accepted = ", ".join(sorted(names | lists | set(RUN_KEYS) | set(DATA_KEYS)))
            raise ParameterError(
                f"config {os.fspath(path)!r}: unknown key {where}{key!r}; accepted: {accepted}"
            )

    for key, value in raw.items():
        if key in ("parameters", "run") and isinstance(value, dict):
            for k2, v2 in value.items():
                take(k2, v2, f"[{key}] ")
        elif key != "mixture":
            take(key, value, "")
    if "mixture" in raw:
        binned = _mixture_table(raw["mixture"], path)
        given = [n for n in MIXTURE_FIELDS if n in params]
        if given:
            raise ParameterError(
                f"config {os.fspath(path)!r}: [mixture] and {given[0]} were both given; describe "
                "the species either by a size distribution or by diameters/fractions, not both"
            )
        params.update(binned)
    return params, run
