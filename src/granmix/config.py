"""TOML configuration files: canonical parameter names plus run settings.

A file may hold the canonical parameter names (see :class:`~granmix.params.Parameters`) at top
level or in a ``[parameters]`` table, and the run settings ``ic``, ``nz``, ``method``, ``t_end``
[s] at top level or in a ``[run]`` table::

    size_ratio = 2.5
    ic = "unstable"

    [parameters]
    p0 = 800.0
"""

from __future__ import annotations

import os
import sys
from typing import Any

from .params import ParameterError, Parameters

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["RUN_KEYS", "load_config", "read_toml"]

#: Run settings a config file may hold, with their types.
RUN_KEYS: dict[str, type] = {"ic": str, "nz": int, "method": str, "t_end": float}


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """Parse a TOML file; unreadable or invalid files raise a one-line ParameterError."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ParameterError(f"config {os.fspath(path)!r}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"config {os.fspath(path)!r}: invalid TOML ({exc})") from None


def load_config(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read ``path``; return (parameter values, run settings), both keyed by canonical names.

    Raises :class:`~granmix.params.ParameterError` with the file name for unreadable TOML, an
    unknown key or a value of the wrong type.
    """
    raw = read_toml(path)
    params: dict[str, Any] = {}
    run: dict[str, Any] = {}
    names = set(Parameters.field_names())

    def take(key: str, value: Any, where: str) -> None:
        if key in names:
            if not isinstance(value, (int, float, str)) or isinstance(value, bool):
                raise ParameterError(
                    f"config {os.fspath(path)!r}: {key} must be a number, got {value!r}"
                )
            params[key] = value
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
            accepted = ", ".join(sorted(names | set(RUN_KEYS)))
            raise ParameterError(
                f"config {os.fspath(path)!r}: unknown key {where}{key!r}; accepted: {accepted}"
            )

    for key, value in raw.items():
        if key in ("parameters", "run") and isinstance(value, dict):
            for k2, v2 in value.items():
                take(k2, v2, f"[{key}] ")
        else:
            take(key, value, "")
    return params, run
