"""Atomic file writing: the one helper behind every file granmix writes.

A file is written to a temporary file in the same folder (``.NAME.<random>.tmp``) and moved onto
its name with :func:`os.replace`, so a reader never sees half a file and an interrupted write
leaves no file at the name (and keeps an older file there intact). The temporary file is created
with mode 0o666 less the process umask, like a file opened with :func:`open`, and removed on any
failure.

:func:`check_file_path` refuses, with one :class:`~granmix.params.ParameterError` naming the
argument, a path that cannot name a file (empty, a NUL byte, a final separator, ``.`` or ``..``,
an existing folder); :func:`atomic_path` checks every path so, and refuses a path under a regular
file with :class:`NotADirectoryError` ("... is not a folder") before it creates anything.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._signals import deferred_termination
from ..params import ParameterError

__all__ = ["atomic_path", "check_file_path", "write_text_atomic", "write_json_atomic", "TEMP_GLOB"]

#: Pattern of the temporary files (a sweep removes the ones an interrupted run left behind).
TEMP_GLOB = ".*.tmp"


def check_file_path(path: Any, what: str = "path", example: str = "file.txt") -> Path:
    """``path`` as a :class:`~pathlib.Path`, refused unless it can name a file to write.

    Parameters
    ----------
    path : str, bytes or os.PathLike
        The file to be written.
    what : str
        The argument's name, for the message (``"path"``).
    example : str
        A file name to suggest when ``path`` names a folder (``"run.nc"``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    granmix.ParameterError
        ``path`` is not a path, is empty, holds a NUL byte, ends in a separator (or in ``.`` or
        ``..``), or names an existing folder.
    """
    if not isinstance(path, str | bytes | os.PathLike):
        raise ParameterError(
            f"{what} must be a file path (str or os.PathLike), got {type(path).__name__}"
        )
    raw = os.fsdecode(os.fspath(path))
    if not raw:
        raise ParameterError(f"{what} is empty; give the file to write, such as {example!r}")
    if "\0" in raw:
        raise ParameterError(f"{what}={raw!r} contains a NUL byte; give a file name without one")
    seps = tuple(s for s in (os.sep, os.altsep) if s)
    if raw.endswith(seps) or os.path.basename(raw) in (".", ".."):
        raise ParameterError(
            f"{what}={raw!r} names a folder, not a file; give the file to write in it, such as "
            f"{os.path.join(raw, example)!r}"
        )
    target = Path(raw)
    if target.is_dir():
        raise ParameterError(
            f"{what}={raw!r} is an existing folder, not a file; give the file to write in it, "
            f"such as {os.path.join(raw, example)!r}"
        )
    return target


def _check_folders(path: Path) -> None:
    """Refuse ``path`` when the nearest of its folders that exists is not a folder (a regular
    file, a broken link): :class:`NotADirectoryError` naming it."""
    for parent in path.parents:
        if os.path.lexists(parent):
            if not parent.is_dir():
                raise NotADirectoryError(
                    errno.ENOTDIR, f"{str(parent)!r} is not a folder", os.fspath(path)
                )
            return


def _create_temp(path: Path) -> Path:
    """Create an empty, new temporary file next to ``path`` (mode 0o666 & ~umask)."""
    for _ in range(100):
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"no free temporary name next to {path}")  # pragma: no cover


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path to write; on success move it onto ``path``, else remove it.

    The folder of ``path`` is created if needed. Write the whole file (and close it) inside the
    ``with`` block::

        with atomic_path("out/summary.csv") as tmp, open(tmp, "w") as fh:
            fh.write(text)

    A path that cannot name a file is refused first (:func:`check_file_path`:
    :class:`~granmix.params.ParameterError`), one under a regular file with
    :class:`NotADirectoryError` ("'afile' is not a folder").
    """
    path = check_file_path(path)
    _check_folders(path)
    with deferred_termination():  # a SIGTERM waits until the file is written or removed
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = _create_temp(path)
        try:
            yield tmp
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically (see :func:`atomic_path`)."""
    return write_text_atomic(path, json.dumps(data, indent=1))
