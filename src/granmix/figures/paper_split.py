"""Which process draws which of the paper's figures, and starting them from a job.

This module does not import matplotlib, so a job (``granmix reproduce``) can hand the figures to
the child of a :class:`~granmix.figures.split.ForkedDrawers` without importing it first: the
child imports :mod:`granmix.figures.paper` while the job assembles its data, and the job imports
it only when it draws its own share.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

from .split import ForkedDrawers, _call

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["FIGURES", "SHARES", "WARM", "start_figures"]

#: the paper's figures, in the order of :func:`granmix.figures.paper.make_figures`' paths
FIGURES = ("fig2", "fig3", "fig4", "fig5")

#: the two processes' shares: the caller draws Figs 2 and 4 (about 2.5 s of one core,
#: ``benchmarks/profile_figures.py``) after its other work (in ``granmix reproduce``, writing
#: study.nc and importing matplotlib: about 0.5 s), the child Figs 3 and 5 (about 2.8 s)
SHARES = (("fig2", "fig4"), ("fig3", "fig5"))

#: what the child does while the caller assembles the data: import the figures and warm them
WARM = ("granmix.figures.paper", "granmix.figures.paper:warm_up")

#: the function that draws some of the figures, named for :class:`ForkedDrawers`
DRAW = "granmix.figures.paper:draw_figures"


def start_figures(
    study: xr.Dataset, out_dir: str | os.PathLike, drawers: ForkedDrawers
) -> Callable[[], list[pathlib.Path]]:
    """Hand the paper's figures to children forked earlier; returns the function that waits.

    A job forks the children before its data is ready, so that their imports overlap its
    work, sends them the figures here, writes its other files meanwhile, then calls the
    returned function (which draws the caller's own share). The caller closes ``drawers``.

    Parameters
    ----------
    study : xr.Dataset
        As for :func:`granmix.figures.paper.make_figures`.
    out_dir : str or os.PathLike
        Folder to write into (created if needed).
    drawers : ForkedDrawers
        The child (:data:`SHARES`: the first here, the second there); with none (``size`` 0)
        the returned function draws every figure here.

    Returns
    -------
    callable
        Draws this process's share, waits for the child's, and returns the paths of
        :func:`~granmix.figures.paper.make_figures`, in its order.
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if drawers.size == 0:
        return partial(_call, (DRAW, (study, out, FIGURES)))
    drawers.submit([(DRAW, (study, out, names)) for names in SHARES])
    return partial(_in_order, drawers)


def _in_order(drawers: ForkedDrawers) -> list[pathlib.Path]:
    """The shares' paths, ordered as :data:`FIGURES` (PNG, PDF each)."""
    by_stem: dict[str, list[pathlib.Path]] = {}
    for path in (p for paths in drawers.collect() for p in paths):
        by_stem.setdefault(path.stem, []).append(path)
    return [path for name in FIGURES for path in by_stem[name]]
