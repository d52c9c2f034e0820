"""One cache of parsed mathtext for every figure a process draws.

matplotlib parses each mathtext string (``$\\hat t$``, the log axes' ``$10^{-2}$`` tick
labels) with pyparsing, about 4-9 ms a string, and keeps the result in a cache of 50 entries
per parser; the Agg renderer makes a new parser for every figure it saves. The paper's four
figures parse 213 strings in one process, 110 of them distinct (string, size, dpi), so about
half the parsing (0.8 s of the figures' 5.5 s there) repeats work. :func:`shared_mathtext`
keeps one unbounded cache for the process while it is active, keyed by the parser's output
type and every argument of matplotlib's own cache, so a figure's text is parsed exactly as
before, once.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

from matplotlib import mathtext

__all__ = ["shared_mathtext"]

#: parses kept (the paper's figures need about 130, counting both output types)
MAX_ENTRIES = 4096

_memo: dict[tuple[Any, ...], Any] = {}


def _shared(raw: Callable[..., Any]) -> Callable[..., Any]:
    def parse_cached(self: mathtext.MathTextParser, *args: Any) -> Any:
        key = (getattr(self, "_output_type", None), *args)
        try:
            return _memo[key]
        except KeyError:
            pass
        if len(_memo) >= MAX_ENTRIES:
            _memo.clear()
        out = _memo[key] = raw(self, *args)
        return out

    return parse_cached


@contextlib.contextmanager
def shared_mathtext() -> Iterator[None]:
    """Within the block, every :class:`matplotlib.mathtext.MathTextParser` of this process
    shares one cache of parsed strings (module docstring); outside it, matplotlib's own. With
    a matplotlib whose parser has no ``_parse_cached`` wrapped by :func:`functools.lru_cache`,
    nothing changes."""
    cls = mathtext.MathTextParser
    saved = cls.__dict__.get("_parse_cached")
    raw = getattr(saved, "__wrapped__", None)
    if raw is None:
        yield
        return
    setattr(cls, "_parse_cached", _shared(raw))  # noqa: B010 (private, not typed)
    try:
        yield
    finally:
        setattr(cls, "_parse_cached", saved)  # noqa: B010
