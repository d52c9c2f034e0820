"""Drawing figures in two processes at once (the caller and a forked child), for the jobs that
write several.

A figure is drawn by one thread of one process (matplotlib's Agg and PDF renderers), so the
paper's four figures take about 5 s of one core while the other core idles. A
:class:`ForkedDrawers` forks a child process early, before the data of the figures is ready: the
child imports the figure modules (about 0.3 s) while the caller assembles the data. The caller
then sends the child its share of the figures (:meth:`ForkedDrawers.submit`), writes its own
files and draws its own share (:meth:`ForkedDrawers.collect`). ``fork`` shares the caller's
imported modules, so a child pays nothing for what is already imported (a child started afresh
pays about 1 s of CPU for its imports, measured, which made a spawned helper slower on two
cores). Two children with an idle caller were tried and measured slower: three processes then
competed for two cores while the caller wrote its files. Each figure's files are written
atomically (:mod:`granmix.io.atomic`) by the process that draws it.

The split changes the speed only, never the result: the same functions draw the same figures
either way (``tests/integration/test_reproduce.py`` compares the PNGs pixel for pixel).
Where ``fork`` is not offered (Windows), off Linux (forking a process with threads is not safe
for every system library), on one CPU, or with ``processes=1``, there is no child and every
share runs in the caller, one after another. When the child fails in any way (an exception, a
crash, no answer within :data:`CHILD_TIMEOUT`), its share is drawn again in the caller, so an
error is raised there with its own message and traceback. When the caller stops (Ctrl-C,
SIGTERM, an exception) or is done, :meth:`ForkedDrawers.close` stops the child (SIGTERM, which
unwinds it and removes its temporary files, then SIGKILL) and waits for it; a child whose
parent is killed outright finishes its share (its pipe then fails) or, still waiting for work,
sees its pipe close, and exits.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from multiprocessing.reduction import ForkingPickler
from pathlib import Path
from types import TracebackType
from typing import Any

from ..params import ParameterError, whole_number

__all__ = ["ForkedDrawers", "split_processes", "CHILD_TIMEOUT"]

#: how long the caller waits for a child's answer once it has sent the work [s]; then it stops
#: the child and runs its share itself
CHILD_TIMEOUT = 120.0

#: the children forked where that is possible: one, while the caller draws its own share (see
#: the module docstring)
CHILDREN = 1

#: how long the waiting caller sleeps between looks at a child's pipe [s] (its signal handlers
#: run in between)
_POLL = 0.05

#: one share of the work: a function, or its ``"module:name"`` (imported where it runs, so that
#: the caller need not import it before it runs its own share), and its arguments; it returns
#: the paths it wrote
Call = tuple[Callable[..., list[Path]] | str, tuple[Any, ...]]


def _resolve(func: Callable[..., Any] | str) -> Callable[..., Any]:
    """The function itself, or the one a ``"module:name"`` string names (imported here)."""
    if isinstance(func, str):
        module, _, name = func.partition(":")
        return getattr(importlib.import_module(module), name)
    return func


def _call(share: Call) -> list[Path]:
    """Run one share here."""
    func, args = share
    return list(_resolve(func)(*args))


def split_processes(requested: int | None = None) -> int:
    """How many child processes a :class:`ForkedDrawers` would fork: 0 or :data:`CHILDREN`.

    Parameters
    ----------
    requested : int or None
        The caller's limit on processes (e.g. a job's ``workers``), a whole number >= 1; None
        for no limit. Anything else raises :class:`~granmix.params.ParameterError`.

    Returns
    -------
    int
        :data:`CHILDREN` where ``fork`` is offered on Linux, this process may run on at least
        two CPUs and ``requested`` is None or at least 2; otherwise 0 (everything runs in the
        caller).
    """
    if requested is not None:
        requested = whole_number("processes", requested)
        if requested < 1:
            raise ParameterError(f"processes={requested} is outside the accepted range [1, inf)")
        if requested < 2:
            return 0
    if not sys.platform.startswith("linux"):
        return 0
    if "fork" not in multiprocessing.get_all_start_methods():
        return 0
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - Linux always has it
        cpus = os.cpu_count() or 1
    return CHILDREN if cpus >= 2 else 0


def _child_main(
    conn: Connection, warm: Sequence[str], parent_end: Connection | None = None
) -> None:
    """A child's body: import ``warm``, wait for one share of work, run it, send its paths.
    Anything raised (Ctrl-C and SIGTERM included) is reported as a failure and exits 1,
    quietly: the caller runs the share again and reports there.

    ``parent_end``, the caller's end of the pipe (a forked child holds a copy), is closed
    first: otherwise, when the caller dies while it sends the share, the child's read of the
    rest never ends (the pipe has a writer: the child itself), and the orphan keeps the
    caller's open files, the folder's lock among them, forever."""
    if parent_end is not None:
        parent_end.close()
    signal.signal(signal.SIGTERM, _on_sigterm)  # unwind (temporary files removed), then exit
    try:
        for item in warm:  # a module to import, or a "module:function" to call
            if ":" in item:
                _resolve(item)()
            else:
                importlib.import_module(item)
        msg = conn.recv()
        if msg is None:  # closed without work
            return
        paths = _call(msg)
        conn.send(("ok", [str(p) for p in paths]))
    except BaseException as exc:  # noqa: BLE001 - every failure means "caller, run it again"
        try:
            conn.send(("failed", repr(exc)))
        except (OSError, ValueError):
            pass
        sys.exit(1)


@contextlib.contextmanager
def _frozen_heap() -> Iterator[None]:
    """The caller's objects frozen out of the garbage collector while it draws its share: the
    figures allocate many short-lived objects, and each full collection they trigger would
    otherwise walk the caller's whole heap (the job's arrays, xarray, dask, numba; measured:
    the paper's four figures 5.4-6.6 s of CPU without, 5.2-5.4 s with). Objects made while
    drawing are collected as usual; the frozen ones are given back to the collector after."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(1)


class _Sender:
    """Sends one share to a child from a thread: the share is pickled here, at once (so that an
    error surfaces here, and later changes to its data do not count), and written to the pipe
    by the thread, so that the caller goes on while a child that is still warming up has not
    read it yet (a study is about 2 MB; a pipe holds 64 kB)."""

    def __init__(self, conn: Connection, share: Call) -> None:
        self._payload = ForkingPickler.dumps(share)
        self._ok = False
        self._thread = threading.Thread(target=self._run, args=(conn,), daemon=True)
        self._thread.start()

    def _run(self, conn: Connection) -> None:
        try:
            conn.send_bytes(self._payload)
        except (OSError, ValueError):  # the child is gone
            return
        self._ok = True

    def done(self) -> bool:
        """Whether the share reached the pipe (waiting at most :data:`CHILD_TIMEOUT`)."""
        self._thread.join(CHILD_TIMEOUT)
        return self._ok


class ForkedDrawers:
    """Child processes forked early, each to run one share of figure drawing later.

    Parameters
    ----------
    warm : sequence of str
        What the children do at once, while the caller goes on: modules to import (e.g.
        ``"granmix.figures.paper"``) or ``"module:function"`` to call (no arguments; e.g.
        :func:`granmix.figures.paper.warm_up`).
    processes : int or None
        The caller's limit (:func:`split_processes`); with 1, no child is forked.

    Attributes
    ----------
    size : int
        The number of children (0 or :data:`CHILDREN`); with 0, every share runs in the
        caller.
    """

    def __init__(self, warm: Sequence[str] = (), processes: int | None = None) -> None:
        self._children: list[tuple[BaseProcess, Connection]] = []
        self._shares: list[Call] = []
        self._sent: list[_Sender] = []
        n = split_processes(processes)
        if n == 0:
            return
        ctx = multiprocessing.get_context("fork")
        try:
            for k in range(n):
                mine, theirs = ctx.Pipe()
                child = ctx.Process(
                    target=_child_main,
                    args=(theirs, tuple(warm), mine),
                    name=f"granmix-figures-{k}",
                )
                # the caller's objects are frozen out of the garbage collector across the fork,
                # so that the child's collections do not walk (and copy, page by page) the
                # caller's whole heap: gc.freeze's documented use (measured: the child's two
                # figures 4.3 s without it, inside granmix reproduce)
                gc.freeze()
                try:
                    with warnings.catch_warnings():  # Python >= 3.12 warns on fork w/ threads
                        warnings.simplefilter("ignore", DeprecationWarning)
                        child.start()
                finally:
                    gc.unfreeze()
                theirs.close()
                self._children.append((child, mine))
        except BaseException:
            self.close(now=True)
            raise

    @property
    def size(self) -> int:
        """The number of children (0 or :data:`CHILDREN`)."""
        return len(self._children)

    def submit(self, shares: Sequence[Call]) -> None:
        """Send shares 1, 2, ... to the children (share k to child k - 1): they start at once.
        Share 0 is the caller's own: it runs in :meth:`collect`, as every share does when
        there are no children.

        Parameters
        ----------
        shares : sequence of (function, args)
            :attr:`size` + 1 shares (any number when :attr:`size` is 0); each function is
            module level (it is sent to a child by reference) and returns the paths it wrote.
        """
        if self._children and len(shares) != len(self._children) + 1:
            raise ValueError(f"{len(shares)} shares for {len(self._children)} children + 1")
        self._shares = list(shares)
        pairs = zip(self._children, shares[1:], strict=True) if self._children else ()
        self._sent = [_Sender(conn, share) for (_, conn), share in pairs]

    def collect(self) -> list[list[Path]]:
        """Run the caller's share, wait for the children's, and return every share's paths.

        Returns
        -------
        list of list of pathlib.Path
            The paths of each share, in the order of :meth:`submit`. A share whose child failed
            (died, raised, or gave no answer within :data:`CHILD_TIMEOUT`) is run here, and
            raises here if it fails here too.
        """
        shares, self._shares = self._shares, []
        with _frozen_heap():
            if not self._children:
                return [_call(share) for share in shares]
            mine = _call(shares[0])
        sent = zip(self._children, self._sent, strict=True)
        got = [self._answer(conn) if sender.done() else None for (_, conn), sender in sent]
        theirs = [
            paths if paths is not None else _call(share)
            for paths, share in zip(got, shares[1:], strict=True)
        ]
        return [mine, *theirs]

    def run(self, shares: Sequence[Call]) -> list[list[Path]]:
        """:meth:`submit` the shares, then :meth:`collect` them.

        Parameters
        ----------
        shares : sequence of (function, args)
            As for :meth:`submit`.

        Returns
        -------
        list of list of pathlib.Path
            As for :meth:`collect`.
        """
        self.submit(shares)
        return self.collect()

    @staticmethod
    def _answer(conn: Connection) -> list[Path] | None:
        """The child's paths, or None when it failed, died or did not answer in time."""
        deadline = time.monotonic() + CHILD_TIMEOUT
        try:
            while not conn.poll(_POLL):
                if time.monotonic() > deadline:
                    return None
            status, payload = conn.recv()
        except (EOFError, OSError):
            return None
        return [Path(p) for p in payload] if status == "ok" else None

    def close(self, now: bool = False) -> None:
        """Stop the children and wait for them: each is told to exit and given 1 s (none with
        ``now``), then sent SIGTERM, then SIGKILL after 5 s more."""
        for _, conn in self._children:
            try:
                conn.send(None)  # a child still waiting for work exits at once
            except (OSError, ValueError):
                pass
            conn.close()
        for child, _ in self._children:
            child.join(0.0 if now else 1.0)
            if child.is_alive():
                child.terminate()
                child.join(5.0)
            if child.is_alive():  # pragma: no cover - only a child that ignores SIGTERM
                child.kill()
                child.join()
        self._children = []

    def __enter__(self) -> ForkedDrawers:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(now=exc is not None)
