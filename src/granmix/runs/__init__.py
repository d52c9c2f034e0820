"""Runs: one case (:mod:`.single`, :func:`simulate` -> :class:`Run`) and many cases at once
(:mod:`.batch`, :func:`simulate_batch` and :func:`steady_batch`)."""
