"""A campaign cell's spread: median, quartiles and a 95 % bootstrap interval of the median.

The statistics are :mod:`auv_common.stats`'s (the benchmarks use the same); a cell has one
value per seed, often 4-10, so read the interval as "where the median of this many seeds
lands", not as a guarantee.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auv_common.stats import RESAMPLES, bootstrap_median_ci, finite, quartiles


@dataclass(frozen=True)
class Spread:
    """Median, quartiles and the bootstrap interval of the median of ``n`` finite values;
    every figure None when n = 0."""

    n: int
    median: float | None = None
    q25: float | None = None
    q75: float | None = None
    ci_low: float | None = None
    ci_high: float | None = None

    @property
    def iqr(self) -> float | None:
        """Inter-quartile range q75 - q25, or None without values."""
        return None if self.q25 is None or self.q75 is None else self.q75 - self.q25

    def as_dict(self) -> dict:
        """The spread for summary.json, the bootstrap interval as ``ci95: [low, high]``."""
        return {'n': self.n, 'median': self.median, 'q25': self.q25, 'q75': self.q75,
                'iqr': self.iqr, 'ci95': [self.ci_low, self.ci_high]}


def spread(values: Sequence[float | None], rng: np.random.Generator, *,
           resamples: int = RESAMPLES) -> Spread:
    """The :class:`Spread` of the finite values among ``values`` (None and nan are left out)."""
    x = finite(values)
    if len(x) == 0:
        return Spread(0)
    median, q25, q75 = quartiles(x)
    low, high = bootstrap_median_ci(x, rng, resamples=resamples)
    return Spread(len(x), median, q25, q75, low, high)
