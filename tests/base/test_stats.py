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
