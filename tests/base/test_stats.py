"""rthshil.stats: one percentile helper for samples and for fixed-bin histograms."""

import numpy as np
import pytest

from rthshil.base.stats import Histogram, percentiles


def test_percentiles_of_samples_and_of_a_histogram_agree_to_a_bin():
    rng = np.random.default_rng(0)
    x = rng.exponential(200.0, 20000)
    h = Histogram(100_000)
    for v in x:
        h.add(int(v))
    b = h.percentiles()
    # the histogram's p is the upper edge of the bin holding the q-quantile order statistic
    for q in (50, 99, 99.9):
        assert b[f"p{q:g}_us"] == np.percentile(x.astype(int), q, method="inverted_cdf") + 1, q
    a = percentiles(x)
    assert abs(a["p50_us"] - b["p50_us"]) <= 1.5
    assert b["max_us"] == int(x.max()) + 1 and percentiles([]) == {} and Histogram().percentiles() == {}


def test_a_window_is_the_difference_of_two_snapshots_and_overflow_lands_in_the_last_bin():
    h = Histogram(1000)
    for v in (10, 10, 10):
        h.add(v)
    snap = h.snapshot()
    for v in (500, 5000):
        h.add(v)
    w = h.since(snap)
    assert w.n == 2 and w.percentiles((50,))["p50_us"] == 501 and w.percentiles()["max_us"] == 1000
    assert percentiles([1e-3, 2e-3], (50,), scale=1e6) == {"p50_us": pytest.approx(1500.0), "max_us": 2000.0}


def test_percentiles_read_through_the_block_totals_match_the_order_statistics_across_blocks():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.exponential(8000.0, 30000).astype(int), [-5, 0, 1023, 1024, 2047, 250_000]])
    one, many = Histogram(100_000), Histogram(100_000)
    for v in x:
        one.add(int(v))
    many.add_values(x)
    clipped = np.clip(x, 0, 99_999)
    qs = (0.01, 1, 50, 90, 99, 99.9, 99.99, 100)
    for h in (one, many):
        p = h.percentiles(qs)
        for q in qs:
            assert p[f"p{q:g}_us"] == np.percentile(clipped, q, method="inverted_cdf") + 1, q
        assert p["max_us"] == 100_000 and h.n == len(x)
        assert h.blocks == [int(c.sum()) for c in np.array_split(h.counts, range(1024, 100_000, 1024))]
    snap = one.snapshot()
    for v in (3000, 70_000):
        one.add(v)
    w = one.since(snap)
    assert w.percentiles((50, 100)) == {"p50_us": 3001.0, "p100_us": 70_001.0, "max_us": 70_001.0}


def test_a_window_reads_only_the_blocks_added_to_and_equals_the_difference_of_all_the_bins():
    rng = np.random.default_rng(7)
    h = Histogram(100_000)
    h.add_values(rng.integers(300, 1500, 5000))  # blocks 0 and 1 hold values at the snapshot
    before = h.counts.copy()
    snap = h.snapshot()
    assert sorted(snap.bins) == [0, 1] and snap.n == 5000
    later = np.concatenate([rng.integers(200, 1500, 3000), rng.integers(40_000, 41_000, 10), [250_000]])
    h.add_values(later)  # block 1 again, and blocks empty at the snapshot (39, the overflow bin's)
    w = h.since(snap)
    assert np.array_equal(w.counts, h.counts - before) and w.n == len(later)
    assert w.blocks == [int(c.sum()) for c in np.array_split(w.counts, range(1024, 100_000, 1024))]
    clipped = np.clip(later, 0, 99_999)
    for q in (1, 50, 99, 99.9):
        assert w.percentiles((q,))[f"p{q:g}_us"] == np.percentile(clipped, q, method="inverted_cdf") + 1
    with pytest.raises(ValueError, match="1000 bins"):
        h.since(Histogram(1000).snapshot())
