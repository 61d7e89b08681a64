"""Order statistics of a small sample, and a bootstrap interval of its median.

A cell of a campaign has one value per seed, often 4-10: the median and the inter-quartile
range describe it without assuming a distribution, and the percentile bootstrap (resample the
values with replacement ``resamples`` times, take each resample's median, report the 2.5 % and
97.5 % quantiles of those medians) gives a 95 % interval for the median. With so few values
the interval is coarse (it can only end on sample values) and too narrow for n < 5: read it
as "where the median of this many seeds lands", not as a guarantee.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

RESAMPLES = 2000
LEVEL = 0.95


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


def bootstrap_median_ci(x: np.ndarray, rng: np.random.Generator, *,
                        resamples: int = RESAMPLES, level: float = LEVEL) -> tuple[float, float]:
    """Percentile-bootstrap interval of the median of ``x`` (n,), n >= 1."""
    idx = rng.integers(0, len(x), size=(resamples, len(x)))
    medians = np.median(x[idx], axis=1)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(medians, [tail, 1.0 - tail])
    return float(low), float(high)


def spread(values: Sequence[float | None], rng: np.random.Generator, *,
           resamples: int = RESAMPLES) -> Spread:
    """The :class:`Spread` of the finite values among ``values`` (None and nan are left out)."""
    x = np.array([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return Spread(0)
    q25, median, q75 = np.quantile(x, [0.25, 0.5, 0.75])
    low, high = bootstrap_median_ci(x, rng, resamples=resamples)
    return Spread(len(x), float(median), float(q25), float(q75), low, high)
