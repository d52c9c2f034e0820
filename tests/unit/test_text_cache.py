"""shared_mathtext: one parse per string across parsers while active, matplotlib's own cache
restored after, and figures byte for byte those drawn without it."""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import mathtext  # noqa: E402

from granmix.figures import text_cache  # noqa: E402
from granmix.figures.text_cache import shared_mathtext  # noqa: E402

TEXT = r"$\hat\tau_m = 10^{-3}\,\mathcal{S}_\phi$"


def test_two_parsers_share_one_parse_inside_the_block_only():
    own = mathtext.MathTextParser.__dict__["_parse_cached"]
    text_cache._memo.clear()
    with shared_mathtext():
        first = mathtext.MathTextParser("path").parse(TEXT, 72)
        assert len(text_cache._memo) == 1
        second = mathtext.MathTextParser("path").parse(TEXT, 72)  # a new parser: no own cache
        assert second is first
        raster = mathtext.MathTextParser("agg").parse(TEXT, 150)  # another output type
        assert len(text_cache._memo) == 2
        assert type(raster) is not type(first)
    assert mathtext.MathTextParser.__dict__["_parse_cached"] is own
    outside = mathtext.MathTextParser("path").parse(TEXT, 72)
    assert outside is not first  # parsed again by matplotlib's own cache
    assert outside.width == first.width and outside.height == first.height


def test_the_cache_is_bounded(monkeypatch):
    monkeypatch.setattr(text_cache, "MAX_ENTRIES", 3)
    text_cache._memo.clear()
    with shared_mathtext():
        for k in range(7):
            mathtext.MathTextParser("path").parse(f"$10^{{{k}}}$", 72)
            assert len(text_cache._memo) <= 3


def _png() -> bytes:
    fig, axes = plt.subplots(1, 2, figsize=(4, 2), constrained_layout=True)
    for ax in axes:  # the same strings in two axes and two figures
        ax.plot([1.0, 1e3], [0.0, 1.0], label=TEXT)
        ax.set(xscale="log", xlabel=r"$\hat t = t\,f_{sl}/h$")
        ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def test_figures_are_the_same_with_and_without_it():
    plain = _png()
    text_cache._memo.clear()
    with shared_mathtext():
        first = _png()
        kept = len(text_cache._memo)
        second = _png()  # every string from the cache
        assert len(text_cache._memo) == kept > 0
    assert first == plain
    assert second == plain
