"""Order statistics of a small sample, the one place the benchmarks and campaigns take them from.

A benchmark cell or a campaign cell has one value per seed, often 4-20: the median and the
quartiles describe it without assuming a distribution (numpy's linear interpolation between
order statistics), and the percentile bootstrap gives an interval for the median: resample the
values with replacement ``resamples`` times, take each resample's median, report the
``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of those medians. With so few values the
interval is coarse (it can only end on sample values) and too narrow for n < 5.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

RESAMPLES = 2000
LEVEL = 0.95


def finite(values: Iterable[float | None]) -> np.ndarray:
    """The finite values among ``values`` as a float array (None, NaN and inf left out)."""
    x = np.array([v for v in values if v is not None], dtype=float)
    return x[np.isfinite(x)]


def quartiles(values: Iterable[float | None]) -> tuple[float, float, float]:
    """(median, 25 %, 75 %) of the finite values; NaNs when there are none."""
    x = finite(values)
    if not x.size:
        return math.nan, math.nan, math.nan
    q25, q50, q75 = np.quantile(x, [0.25, 0.5, 0.75])
    return float(q50), float(q25), float(q75)


def bootstrap_median_ci(x: np.ndarray, rng: np.random.Generator, *,
                        resamples: int = RESAMPLES, level: float = LEVEL) -> tuple[float, float]:
    """Percentile-bootstrap interval (low, high) of the median of ``x`` (n,), n >= 1."""
    idx = rng.integers(0, len(x), size=(resamples, len(x)))
    medians = np.median(x[idx], axis=1)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(medians, [tail, 1.0 - tail])
    return float(low), float(high)
