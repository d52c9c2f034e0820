"""Output paths checked before any work: a run must not compute for minutes and then fail to write.

:func:`check_output_file` and :func:`check_output_folder` probe the place a result will go by
creating (and removing) a temporary file in the nearest folder that exists, so that read-only
mounts, paths under a regular file and pseudo file systems such as ``/proc`` are refused with one
line before anything is computed or written. (Permission bits alone cannot tell: root may write
to a mode-0555 folder, and ``/proc`` reports itself writable to root.)
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from ..params import ParameterError

__all__ = ["check_output_file", "check_output_folder", "plot_suffixes"]


def _effective(path: Path) -> Path:
    """Where ``path`` will lie once its missing folders are made: its longest existing prefix
    as the OS resolves it (links followed), then the rest applied lexically (a ``..`` after a
    folder still to be made undoes it, as it will once the folder exists)."""
    parts = path.parts
    k = len(parts)
    while k > 0 and not Path(*parts[:k]).exists():
        k -= 1
    base = os.path.realpath(Path(*parts[:k])) if k > 0 else os.getcwd()
    return Path(os.path.normpath(os.path.join(base, *parts[k:])))


def _nearest_existing(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if candidate.exists():
            return candidate
    return Path.cwd()  # pragma: no cover - a relative path always has cwd above it


def _probe(folder: Path, what: str, target: Path) -> None:
    """Create and remove a temporary file in ``folder`` (the nearest existing ancestor)."""
    if not folder.is_dir():
        raise ParameterError(
            f"cannot write {what} {str(target)!r}: {str(folder)!r} is not a folder"
        )
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".granmix-probe-")
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ParameterError(f"cannot write {what} {str(target)!r}: {reason}") from None
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:  # pragma: no cover - a file we just made
        pass


def check_output_file(path: Path, what: str, suffixes: Iterable[str] | None = None) -> Path:
    """Refuse an output file that cannot be written (or, with ``suffixes``, has another suffix).

    Parameters
    ----------
    path
        Where the file will be written (its folders are created later, when it is written).
    what
        What the file is, for the message ("the run file", "the figure").
    suffixes
        Accepted suffixes, lower case with the dot; ``None`` accepts any.
    """
    path = Path(path)
    if suffixes is not None:
        allowed = sorted(set(suffixes))
        if path.suffix.lower() not in allowed:
            has = f"has suffix {path.suffix!r}" if path.suffix else "has no suffix"
            raise ParameterError(
                f"{what} {str(path)!r} {has}; choose one of: " + ", ".join(allowed)
            )
    where = _effective(path)
    if where.exists() and where.is_dir():
        raise ParameterError(f"cannot write {what} {str(path)!r}: it is a folder, not a file")
    if where.exists() and not os.access(where, os.W_OK):
        raise ParameterError(f"cannot write {what} {str(path)!r}: the file is read-only")
    _probe(_nearest_existing(where.parent), what, path)
    return path


def check_output_folder(path: Path, what: str) -> Path:
    """Refuse an output folder that is a file or lies where nothing can be written."""
    path = Path(path)
    where = _effective(path)
    if where.exists() and not where.is_dir():
        raise ParameterError(f"cannot write {what} {str(path)!r}: it is a file, not a folder")
    _probe(_nearest_existing(where), what, path)
    return path


def plot_suffixes() -> tuple[str, ...]:
    """The figure formats matplotlib can write (``.png``, ``.pdf``, ``.svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple("." + ext for ext in FigureCanvasBase.get_supported_filetypes())
