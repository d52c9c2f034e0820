"""Atomic file writing: the one helper behind every file granmix writes.

A file is written to a temporary file in the same folder (``.NAME.<random>.tmp``) and moved onto
its name with :func:`os.replace`, so a reader never sees half a file and an interrupted write
leaves no file at the name (and keeps an older file there intact). The temporary file is created
with mode 0o666 less the process umask, like a file opened with :func:`open`, and removed on any
failure.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._signals import deferred_termination

__all__ = ["atomic_path", "write_text_atomic", "write_json_atomic", "TEMP_GLOB"]

#: Pattern of the temporary files (a sweep removes the ones an interrupted run left behind).
TEMP_GLOB = ".*.tmp"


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
    """
    path = Path(path)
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
