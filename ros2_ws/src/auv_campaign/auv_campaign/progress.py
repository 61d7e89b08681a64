"""The campaign's progress on stderr: one updating line on a terminal, a line per run otherwise.

``[ 7/20] 6 ok, 1 failed, 1 retrying | 3.1 runs/min | ETA 4:10 | <id>: ok (8.2 s)``: runs
settled of all runs, the runs ok and failed for good, attempts waiting for their retry, the
rate of this invocation of auv-campaign and the time left at that rate.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def clock(seconds: float) -> str:
    """``seconds`` rounded to the second, as ``M:SS`` or, from an hour, ``H:MM:SS``."""
    s = int(round(seconds))
    h, rest = divmod(s, 3600)
    return f'{h}:{rest // 60:02d}:{rest % 60:02d}' if h else f'{rest // 60}:{rest % 60:02d}'


class Progress:
    """The campaign's progress on ``stream`` (default stderr); nothing if not ``enabled``.

    ``settled``, ``ok`` and ``failed`` count the runs settled before this invocation; the rate
    and ETA count only the runs settled in it.
    """
    def __init__(self, total: int, *, settled: int = 0, ok: int = 0, failed: int = 0,
                 stream: TextIO | None = None, enabled: bool = True):
        self.total, self.settled, self.ok, self.failed = total, settled, ok, failed
        self.retrying = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and self.stream.isatty()
        self.t0 = time.monotonic()
        self.settled_here = 0

    def line(self, last: str = '') -> str:
        """The progress text: counts, this invocation's rate [runs/min], the ETA, then ``last``."""
        width = len(str(self.total))
        parts = [f'[{self.settled:{width}d}/{self.total}] {self.ok} ok, {self.failed} failed'
                 + (f', {self.retrying} retrying' if self.retrying else '')]
        elapsed = time.monotonic() - self.t0
        if self.settled_here:
            per_run = elapsed / self.settled_here
            parts.append(f'{60.0 / per_run:.1f} runs/min')
            parts.append(f'ETA {clock(per_run * (self.total - self.settled))}')
        else:
            parts.append('ETA -')
        if last:
            parts.append(last)
        return ' | '.join(parts)

    def update(self, run_id: str, ok: bool, *, settled: bool, wall_s: float,
               retrying: int = 0) -> None:
        """One attempt finished: ``settled`` when it is the run's result (ok, or its last
        attempt); ``retrying``: attempts now waiting for or flying their retry."""
        self.retrying = retrying
        if settled:
            self.settled += 1
            self.settled_here += 1
            self.ok += ok
            self.failed += not ok
        self._show(f'{run_id}: {"ok" if ok else "FAILED"} ({wall_s:.1f} s)'
                   + ('' if settled else ', will retry'))

    def _show(self, last: str) -> None:
        if not self.enabled:
            return
        text = self.line(last)
        if self.tty:
            self.stream.write('\r\x1b[2K' + text[:160])
        else:
            self.stream.write(text + '\n')
        self.stream.flush()

    def close(self) -> None:
        """End the updating line with a newline (on a terminal only)."""
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()
