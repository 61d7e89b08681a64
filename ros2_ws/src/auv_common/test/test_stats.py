"""The one set of sample statistics (auv_common.stats) the benchmarks and campaigns share."""

import math

import numpy as np

from auv_common.stats import bootstrap_median_ci, finite, quartiles


def test_quartiles_are_numpys_of_the_finite_values():
    values = [3.0, None, 1.0, math.nan, 4.0, 1.5, math.inf, 9.0, 2.6]
    x = np.array([3.0, 1.0, 4.0, 1.5, 9.0, 2.6])
    np.testing.assert_array_equal(finite(values), x)
    median, q25, q75 = quartiles(values)
    assert (median, q25, q75) == tuple(np.percentile(x, [50, 25, 75]))
    assert q25 <= median <= q75


def test_no_finite_value_gives_nans():
    assert all(math.isnan(v) for v in quartiles([None, math.nan]))
    assert all(math.isnan(v) for v in quartiles([]))


def test_the_bootstrap_interval_holds_the_median_and_ends_on_sample_values():
    x = np.array([0.3, 0.9, 1.1, 1.4, 2.0, 5.0])
    low, high = bootstrap_median_ci(x, np.random.default_rng(3))
    assert low <= np.median(x) <= high
    halves = {(a + b) / 2 for a in x for b in x} | set(x)   # medians of resamples of even n
    assert any(math.isclose(low, h) for h in halves) and any(math.isclose(high, h)
                                                             for h in halves)
    assert bootstrap_median_ci(x, np.random.default_rng(3)) == (low, high)
