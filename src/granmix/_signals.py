"""SIGTERM as a clean stop: raised like KeyboardInterrupt, but never inside a file operation.

A Python signal handler runs between two bytecodes of the main thread, anywhere. Raised inside
netCDF4/HDF5 I/O, an exception can leave xarray's file lock held, and the ``finally`` that closes
the file then waits on that lock forever. So file operations run inside
:func:`deferred_termination`: a SIGTERM that arrives there is remembered and raised when the
operation is complete (the file written and moved into place, or read and closed).

:class:`Terminated` derives from BaseException so that no ``except Exception`` (a sweep's guard
around each case) mistakes it for a failed case; ``finally`` blocks and the atomic writer's
clean-up run as it propagates.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator

__all__ = ["Terminated", "deferred_termination", "handle_sigterm", "received"]

_depth = 0
_pending = False
_received = False


class Terminated(BaseException):
    """The process received SIGTERM."""


def received() -> bool:
    """Whether SIGTERM has arrived. Compiled code (numba) turns an exception raised by the
    handler during its call into a SystemError; a guard that catches Exception asks this to tell
    a termination from a failure."""
    return _received


def _on_sigterm(signum: int, frame: object) -> None:
    global _pending, _received
    _received = True
    if _depth:
        _pending = True
    else:
        raise Terminated


@contextlib.contextmanager
def deferred_termination() -> Iterator[None]:
    """Hold a SIGTERM that arrives inside the block until the block has finished."""
    global _depth, _pending
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0 and _pending:
            _pending = False
            raise Terminated


def handle_sigterm() -> Callable[[], None]:
    """Turn SIGTERM into :class:`Terminated`; returns a function that restores the old handler.

    Outside the main thread (an application embedding granmix) signals cannot be handled, and
    SIGTERM is left as it is.
    """
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:
        return lambda: None

    def restore() -> None:
        signal.signal(signal.SIGTERM, previous)

    return restore
