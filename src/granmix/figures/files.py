"""Writing figures: PNG and PDF side by side, each written atomically like every granmix file."""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from dataclasses import dataclass

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from ..io.atomic import atomic_path

__all__ = ["save_png_pdf", "FigureTask"]


def _paths(out: pathlib.Path, name: str) -> list[pathlib.Path]:
    return [out / f"{name}.png", out / f"{name}.pdf"]


def save_png_pdf(fig: Figure, out: pathlib.Path, name: str, dpi: int = 150) -> list[pathlib.Path]:
    """Write ``name``.png (at ``dpi``) and ``name``.pdf into ``out`` and close ``fig``."""
    paths = _paths(out, name)
    for path in paths:
        with atomic_path(path) as tmp:  # a reader never sees half a figure
            fig.savefig(tmp, format=path.suffix[1:], dpi=dpi)
        # the layout (constrained or tight) is fixed by the first draw, in figure coordinates,
        # so the PDF keeps it rather than solving it again (about 20 % of the figures' time)
        fig.set_layout_engine("none")
    plt.close(fig)
    return paths


@dataclass(frozen=True)
class FigureTask:
    """One figure to draw and write as ``name``.png and ``name``.pdf into ``out``.

    Attributes
    ----------
    make : callable
        Builds the figure (no arguments); it is drawn and closed by :meth:`run`.
    out : pathlib.Path
        The folder to write into (it must exist).
    name : str
        The files' stem.
    """

    make: Callable[[], Figure]
    out: pathlib.Path
    name: str

    @property
    def paths(self) -> list[pathlib.Path]:
        """The files :meth:`run` writes, PNG first."""
        return _paths(self.out, self.name)

    def run(self) -> list[pathlib.Path]:
        """Build, write (:func:`save_png_pdf`) and close the figure; returns :attr:`paths`."""
        return save_png_pdf(self.make(), self.out, self.name)
