"""Per-step rows of floats, kept as numpy chunks: what the launcher's monitor stores.

A mission's monitor keeps, per vehicle and step, the pose and the reference (4 floats each).
Stored as Python tuples in dicts keyed by stamp, that cost ~0.6 kB per vehicle and step, and
more in allocator slack (``auv-bench soak`` measured 1.8 kB per step for three vehicles);
in chunks of preallocated float64 rows it is exactly 8 x width bytes per row, allocated a
chunk at a time, so memory grows linearly with the mission and never in doubling jumps.
"""

from __future__ import annotations

import numpy as np

#: Rows per chunk: 4096 steps (410 s at dt = 0.1 s) of 4 floats is 128 kB.
CHUNK = 4096


class StepTable:
    """Rows of ``width`` floats indexed by step (>= 0); NaN where no row arrived."""

    def __init__(self, width: int, chunk: int = CHUNK):
        self.width = width
        self.chunk = chunk
        self._chunks: list[np.ndarray] = []
        self.count = 0                          # 1 + the largest step stored (0: none)

    def put(self, step: int, row) -> None:
        """Store ``row`` (``width`` floats) as the row of ``step``, adding chunks as needed.

        Raises IndexError for a negative step.
        """
        if step < 0:
            raise IndexError(f'step {step} < 0')
        c, i = divmod(step, self.chunk)
        while len(self._chunks) <= c:
            self._chunks.append(np.full((self.chunk, self.width), np.nan))
        self._chunks[c][i] = row
        self.count = max(self.count, step + 1)

    def rows(self, first: int, last: int) -> np.ndarray:
        """(last - first + 1, width) rows of steps first..last, NaN where missing."""
        n = max(0, last - first + 1)
        out = np.full((n, self.width), np.nan)
        k = max(first, 0)
        while k <= last and k < self.count:
            c, i = divmod(k, self.chunk)
            take = min(self.chunk - i, last - k + 1, self.count - k)
            out[k - first:k - first + take] = self._chunks[c][i:i + take]
            k += take
        return out

    def row(self, step: int) -> np.ndarray | None:
        """The row of ``step``, or None if none arrived."""
        if not 0 <= step < self.count:
            return None
        r = self._chunks[step // self.chunk][step % self.chunk]
        return None if np.isnan(r[0]) else r.copy()

    @property
    def nbytes(self) -> int:
        """Bytes held by the allocated chunks (whole chunks, filled or not)."""
        return sum(c.nbytes for c in self._chunks)
