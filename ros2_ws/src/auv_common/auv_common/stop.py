"""A stop request from SIGINT or SIGTERM, as a flag that loops read between steps.

Signal handlers only set the flag: an exception raised inside a handler can surface in the
middle of rclpy's C++ code, which mangles it; the loop that owns the work checks the flag and
ends cleanly.
"""

from __future__ import annotations

import signal


class StopFlag:
    """Set by SIGINT/SIGTERM once :meth:`install` ran."""

    def __init__(self) -> None:
        self.requested = False
        self.signal: int | None = None

    def _handler(self, signum, frame) -> None:
        self.requested = True
        self.signal = signum

    def install(self) -> dict:
        """Route SIGINT and SIGTERM here; returns the previous handlers (for restore)."""
        return {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}

    @staticmethod
    def restore(previous: dict) -> None:
        """Put back the signal handlers :meth:`install` returned."""
        for s, h in previous.items():
            signal.signal(s, h)
