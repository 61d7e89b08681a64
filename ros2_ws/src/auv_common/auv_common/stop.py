"""A stop request from SIGINT or SIGTERM, as a flag that loops read between steps.

Signal handlers only set the flag: an exception raised inside a handler can surface in the
middle of rclpy's C++ code, which mangles it; the loop that owns the work checks the flag and
ends cleanly. :attr:`StopFlag.exit_code` is the shell's status for the signal that came
(128 + its number: 130 for SIGINT, 143 for SIGTERM), the status every tool of the workspace
exits with when a signal stopped it.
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

    @property
    def exit_code(self) -> int | None:
        """128 + the number of the signal that asked to stop (130 SIGINT, 143 SIGTERM);
        None while none came."""
        return None if self.signal is None else 128 + int(self.signal)

    def install(self) -> dict:
        """Route SIGINT and SIGTERM here; returns the previous handlers (for restore)."""
        return {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}

    @staticmethod
    def restore(previous: dict) -> None:
        """Put back the signal handlers :meth:`install` returned."""
        for s, h in previous.items():
            signal.signal(s, h)
