"""Chunks, the unit of work of a sweep: cases of one grid and one solver, computed in one call.

:func:`make_chunks` groups a sweep's cases by grid size, solver (method and tolerances) and end
time, and cuts each group into chunks of :func:`default_chunk_size` cases (about a second of
work; memory bounded by the batch engine's own blocks). :func:`run_chunk` computes a chunk's
compact results (:mod:`granmix.runs.compact`): the cases the batch engine can do in one
:func:`~granmix.runs.batch.simulate_batch` call, the others (another method, a ``t_end``, a
saved field, a closure without a compiled form, a case the engine did not bring to steady
state) one by one with :func:`~granmix.runs.single.simulate`. A case that fails records its
failure (status and message) and leaves the other cases of its chunk alone.
"""

from __future__ import annotations

import json
import os
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from .._signals import Terminated, received
from ..io.store import chunk_id
from ..runs.compact import CompactResult, compact_batch, compact_run
from .cases import Case

__all__ = ["Chunk", "make_chunks", "default_chunk_size", "run_chunk", "run_one"]

#: cases per chunk on 250 cells (scaled by 250/nz; the batch engine takes ~3-6 ms a case there)
CHUNK_CASES_250 = 256
#: cases per chunk of one-by-one runs (another method, t_end, saved fields)
CHUNK_CASES_SINGLE = 4
#: test hook: a file path; the first worker to run a chunk creates it and dies (os._exit), as
#: a worker killed by the system would
WORKER_DIES_HOOK = "GRANMIX_TEST_WORKER_DIES"


def _die_once() -> None:
    marker = os.environ.get(WORKER_DIES_HOOK)
    if not marker:
        return
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return
    os._exit(1)


@dataclass(frozen=True)
class CaseGroup:
    """Cases of one grid computed together (the common part of :class:`Chunk` and the
    N-species :class:`~granmix.study.mixture_sweep.MixtureChunk`); its id is the store's
    :func:`~granmix.io.store.chunk_id` of the case ids."""

    cases: tuple[Any, ...]

    @property
    def nz(self) -> int:
        return int(self.cases[0].nz)

    @cached_property
    def ids(self) -> list[str]:
        return [c.id for c in self.cases]

    @property
    def id(self) -> str:
        return chunk_id(self.ids)

    def __len__(self) -> int:
        return len(self.cases)


@dataclass(frozen=True)
class Chunk(CaseGroup):
    """Cases computed together; ``fields`` are the ids of those whose phi_s is kept."""

    cases: tuple[Case, ...]
    fields: frozenset[str] = frozenset()


def batchable(case: Case, fields: Collection[str] = ()) -> bool:
    """Whether the batch engine computes this case (EXTRAP, to steady state, no field kept)."""
    return case.solver.method == "EXTRAP" and case.t_end is None and case.id not in fields


def default_chunk_size(nz: int, batch: bool = True) -> int:
    """About a second of work: 256 cases on 250 cells, fewer on finer grids (at least 4)."""
    if not batch:
        return CHUNK_CASES_SINGLE
    return max(4, min(CHUNK_CASES_250, round(CHUNK_CASES_250 * 250 / max(nz, 1))))


def make_chunks(
    cases: Sequence[Case], chunk_size: int | None = None, fields: Collection[str] = ()
) -> list[Chunk]:
    """Group ``cases`` (one grid, solver and end time per chunk, batchable or not) and cut the
    groups into chunks of ``chunk_size`` cases (default :func:`default_chunk_size`), in case
    order within each group; costliest groups first."""
    groups: dict[str, list[Case]] = {}
    for c in cases:
        s = c.canonical()
        key = json.dumps([c.nz, s["solver"], s["t_end"], batchable(c, fields)], sort_keys=True)
        groups.setdefault(key, []).append(c)
    wanted = frozenset(fields)
    out: list[Chunk] = []
    for members in groups.values():
        batch = batchable(members[0], fields)
        size = chunk_size or default_chunk_size(members[0].nz, batch)
        for lo in range(0, len(members), size):
            part = members[lo : lo + size]
            out.append(Chunk(tuple(part), wanted & {c.id for c in part}))
    out.sort(key=lambda ch: (batchable(ch.cases[0], ch.fields), -ch.nz))
    return out


def run_one(case: Case, fields: bool = False) -> CompactResult:
    """Simulate one case (raises on failure) and return its compact result."""
    from ..runs.single import simulate

    run = simulate(case.params, ic=case.ic, nz=case.nz, solver=case.solver, t_end=case.t_end)
    return compact_run(run, fields=fields)


def run_chunk(chunk: Chunk) -> CompactResult:
    """The compact results of a chunk (rows in case order); runs in worker processes.

    A case that fails is ``"failed"`` with its message; it never stops the others.
    """
    _die_once()
    cases = chunk.cases
    n = len(cases)
    res = CompactResult.empty(n, chunk.nz, fields=bool(chunk.fields))
    batch = [i for i, c in enumerate(cases) if batchable(c, chunk.fields)]
    if batch:
        try:
            part = compact_batch(
                [cases[i].params for i in batch],
                [cases[i].ic for i in batch],
                chunk.nz,
                cases[batch[0]].solver,
            )
            for j, i in enumerate(batch):
                res.set_row(i, part, j)
        except Exception:  # e.g. a closure without a compiled form: one by one below
            if received():
                raise Terminated from None
    for i, c in enumerate(cases):
        if res.status[i] == "done":
            continue
        try:
            res.set_row(i, run_one(c, fields=c.id in chunk.fields))
        except Exception as exc:  # a failed case must not stop the chunk
            if received():  # SIGTERM, disguised by compiled code as an error: stop, not fail
                raise Terminated from None
            res.fail(i, f"{type(exc).__name__}: {exc}")
    return res
