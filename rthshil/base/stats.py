"""Percentiles, from samples or from a fixed-bin histogram (one helper for every report).

:class:`Histogram` keeps counts in fixed 1-unit bins (1 us for latencies), so adding a value
on a hot path is two integer increments, memory is bounded however long the run, and the
counts of a window (a trial, a minute) are the difference of two snapshots. Beside the bins it
keeps each block's total (:data:`BLOCK` bins), so a percentile reads the blocks and one block's
bins, not all of them: the server's status asks for them once a second on the event loop the
robot's datagrams wait on (100 000 bins summed took 0.9 ms there; the blocks, tens of us). A
window's snapshot (:class:`Snapshot`) keeps the block totals and the bins of the blocks that hold
anything, so a window is made from the blocks that changed: the loopback marks one per trial on
that same loop (the difference of two copies of all the bins took 2.3 to 2.8 ms there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

QS = (50.0, 99.0, 99.9)
BLOCK = 1024  # bins per block of a Histogram


@dataclass(frozen=True)
class Snapshot:
    """A :class:`Histogram`'s counts at one moment (:meth:`Histogram.snapshot`): its number of
    bins, values, block totals, and the bins of each block that held anything."""

    bins_total: int
    n: int
    blocks: tuple[int, ...]
    bins: dict[int, np.ndarray]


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
    holds everything above. ``counts`` is read-only outside: values go in by :meth:`add`,
    :meth:`add_values` or :meth:`add_counts` (the block totals follow them)."""

    def __init__(self, bins: int = 100_000, unit: str = "us"):
        if bins < 1:
            raise ValueError(f"a histogram needs at least one bin, got {bins}")
        self.counts = np.zeros(bins, dtype=np.int64)
        self.blocks = [0] * (-(-bins // BLOCK))  # each block's total (a list: the cheapest increment)
        self.unit = unit
        self.n = 0
        self._top = bins - 1

    def add(self, value: int) -> None:
        i = value if value < self._top else self._top
        if i < 0:
            i = 0
        self.counts[i] += 1
        self.blocks[i // BLOCK] += 1
        self.n += 1

    def add_values(self, values: np.ndarray) -> None:
        """Add many values at once (integers; as :meth:`add`, clipped into the bins)."""
        idx = np.clip(np.asarray(values, dtype=np.int64), 0, self._top)
        self.add_counts(np.bincount(idx, minlength=len(self.counts)))

    def add_counts(self, counts: np.ndarray) -> None:
        """Add another histogram's counts, bin by bin (as many bins as this one)."""
        self.counts = self.counts + counts
        self.n += int(np.sum(counts))
        self.blocks = np.add.reduceat(self.counts, np.arange(0, len(self.counts), BLOCK)).tolist()

    def snapshot(self) -> "Snapshot":
        """The counts now, to take a window from (:meth:`since`): the block totals, and the bins
        of the blocks that hold anything (a block empty now has nothing to take away later)."""
        bins = {b: self.counts[b * BLOCK:(b + 1) * BLOCK].copy() for b, c in enumerate(self.blocks) if c}
        return Snapshot(len(self.counts), self.n, tuple(self.blocks), bins)

    def since(self, snapshot: "Snapshot") -> "Histogram":
        """The values added after ``snapshot`` (of :meth:`snapshot` of this histogram) as a
        histogram; only the blocks added to since are read."""
        if snapshot.bins_total != len(self.counts):
            raise ValueError(f"a snapshot of {snapshot.bins_total} bins, not of this histogram's {len(self.counts)}")
        h = Histogram(len(self.counts), self.unit)
        blocks = [now - then for now, then in zip(self.blocks, snapshot.blocks)]
        for b, c in enumerate(blocks):
            if c:
                sl = slice(b * BLOCK, (b + 1) * BLOCK)
                then = snapshot.bins.get(b)
                h.counts[sl] = self.counts[sl] if then is None else self.counts[sl] - then
        h.blocks = blocks
        h.n = self.n - snapshot.n
        return h

    def percentiles(self, qs: Iterable[float] = QS) -> dict[str, float]:
        """Upper bin edges: ``p99`` is the smallest value at or below which 99 % lie (+1 bin)."""
        if self.n == 0:
            return {}
        block_cum = np.cumsum(self.blocks)
        out = {}
        for q in qs:
            target = q / 100.0 * self.n
            b = min(int(np.searchsorted(block_cum, target)), len(self.blocks) - 1)
            before = int(block_cum[b - 1]) if b else 0
            cum = np.cumsum(self.counts[b * BLOCK:(b + 1) * BLOCK]) + before  # the running count in block b
            out[_key(q, self.unit)] = float(b * BLOCK + np.searchsorted(cum, target) + 1)
        last = max(b for b, c in enumerate(self.blocks) if c)
        out[f"max_{self.unit}"] = float(last * BLOCK + np.flatnonzero(self.counts[last * BLOCK:(last + 1) * BLOCK])[-1] + 1)
        return out
