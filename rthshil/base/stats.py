"""Percentiles, from samples or from a fixed-bin histogram (one helper for every report).

:class:`Histogram` keeps counts in fixed 1-unit bins (1 us for latencies), so adding a value
on a hot path is one integer increment, memory is bounded however long the run, and the
counts of a window (a trial, a minute) are the difference of two copies.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

QS = (50.0, 99.0, 99.9)


def _key(q: float, unit: str) -> str:
    return f"p{q:g}_{unit}"


def percentiles(values: Sequence[float] | np.ndarray, qs: Iterable[float] = QS, unit: str = "us",
                scale: float = 1.0) -> dict[str, float]:
    """``{"p50_us": ..., "max_us": ...}`` of ``values * scale``; empty for no values."""
    a = np.asarray(values, dtype=float) * scale
    if a.size == 0:
        return {}
    qs = tuple(qs)
    out = {_key(q, unit): float(v) for q, v in zip(qs, np.percentile(a, qs))}
    out[f"max_{unit}"] = float(a.max())
    return out


class Histogram:
    """Counts of non-negative integers (e.g. latencies in us) in bins 0..bins-1; the last bin
    holds everything above."""

    def __init__(self, bins: int = 100_000, unit: str = "us"):
        self.counts = np.zeros(bins, dtype=np.int64)
        self.unit = unit
        self.n = 0

    def add(self, value: int) -> None:
        i = value if value < len(self.counts) else len(self.counts) - 1
        self.counts[i if i > 0 else 0] += 1
        self.n += 1

    def snapshot(self) -> np.ndarray:
        return self.counts.copy()

    def since(self, snapshot: np.ndarray) -> "Histogram":
        """The values added after ``snapshot`` (of :meth:`snapshot`) as a histogram."""
        h = Histogram(len(self.counts), self.unit)
        h.counts = self.counts - snapshot
        h.n = int(h.counts.sum())
        return h

    def percentiles(self, qs: Iterable[float] = QS) -> dict[str, float]:
        """Upper bin edges: ``p99`` is the smallest value at or below which 99 % lie (+1 bin)."""
        if self.n == 0:
            return {}
        cum = np.cumsum(self.counts)
        out = {_key(q, self.unit): float(np.searchsorted(cum, q / 100.0 * self.n) + 1) for q in qs}
        out[f"max_{self.unit}"] = float(np.flatnonzero(self.counts)[-1] + 1)
        return out
