"""One writer per output folder: an advisory lock held for a whole study or sweep.

Two ``granmix reproduce`` (or ``sweep``) on one folder would otherwise compute the same cases
twice, and the second's clean-up of stale temporary files would delete the first one's
in-flight files. :func:`folder_lock` takes ``fcntl.flock`` on ``FOLDER/.granmix.lock``
(released by the kernel when the process ends, however it ends: no stale lock after a kill)
and refuses, naming the holder, when another process has it. It is re-entrant within a process,
so a job may call :func:`~granmix.study.cases.run_sweep`, which locks too.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from ..params import ParameterError

__all__ = ["LOCK_NAME", "folder_lock"]

LOCK_NAME = ".granmix.lock"
_held: dict[str, int] = {}  # resolved folder -> depth, for this process


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold the folder's lock inside the block; refuse if another process holds it.

    The folder is created if needed; if the block then wrote nothing there (bad input refused
    before any work), the folder and its lock file are removed again.
    """
    folder = Path(folder)
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    key = str(folder.resolve())
    if key in _held:
        _held[key] += 1
        try:
            yield folder
        finally:
            _held[key] -= 1
        return
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock, as before
        yield folder
        return
    path = folder / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "another process"
            raise ParameterError(
                f"{str(folder)!r} is in use by another granmix (pid {holder}); wait for it to "
                "finish or choose another folder"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        _held[key] = 1
        try:
            yield folder
        finally:
            del _held[key]
            os.ftruncate(fd, 0)
            if created and [p.name for p in folder.iterdir()] == [LOCK_NAME]:
                path.unlink()
                folder.rmdir()
    finally:
        os.close(fd)  # releases the lock
