"""A stop request from SIGINT or SIGTERM, as a flag that loops read between steps.

Signal handlers only set the flag: an exception raised inside a handler can surface in the
middle of rclpy's C++ code, which mangles it; the loop that owns the work checks the flag and
ends cleanly. :attr:`StopFlag.exit_code` is the shell's status for the signal that came
(128 + its number: 130 for SIGINT, 143 for SIGTERM), the status every tool of the workspace
exits with when a signal stopped it.

A tool without ROS and without a loop of steps (``auv-bag``, ``auv-plan``, ``auv-plot``) takes
the other way: :func:`raise_on_sigterm` makes SIGTERM raise :class:`Terminated` where the work
is, as SIGINT raises KeyboardInterrupt, so ``finally`` blocks clean up; :func:`interruptible`
wraps such a ``main`` so that either ends in one line and :func:`signal_status`.
"""

from __future__ import annotations

import functools
import signal
import sys
from collections.abc import Callable


def signal_status(signum: int) -> int:
    """The exit status of a tool stopped by signal ``signum``: 128 + ``signum`` (130 for
    SIGINT, 143 for SIGTERM)."""
    return 128 + int(signum)


class Terminated(BaseException):
    """SIGTERM arrived (raised by :func:`raise_on_sigterm`'s handler); ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def raise_on_sigterm():
    """Make SIGTERM raise :class:`Terminated` in the main thread (SIGINT raises
    KeyboardInterrupt already); returns the previous handler."""
    return signal.signal(signal.SIGTERM, _raise_terminated)


def interruptible(prog: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """Decorate a console script's ``main`` so that SIGINT or SIGTERM during it prints
    ``PROG: interrupted (SIGNAME)`` on stderr and returns 130 or 143, with no traceback."""
    def wrap(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def run(*args, **kwargs) -> int:
            previous = raise_on_sigterm()
            try:
                return main(*args, **kwargs)
            except (KeyboardInterrupt, Terminated) as exc:
                signum = getattr(exc, 'signum', signal.SIGINT)
                print(f'{prog}: interrupted ({signal.Signals(signum).name})', file=sys.stderr)
                return signal_status(signum)
            finally:
                signal.signal(signal.SIGTERM, previous)
        return run
    return wrap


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


def ignore_stops() -> None:
    """Ignore SIGINT and SIGTERM from here on, in a process whose work is done and whose exit
    status is decided: a stop request that arrives while the interpreter winds down (DDS
    participants take a while to go) would only turn that status into a death by the signal
    (-2 for the parent, and no more "130 once the bag is finished")."""
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
