"""Exit statuses for a stop by signal: 130 for SIGINT, 143 for SIGTERM (128 + the signal).

The nodes run on ``auv_common.node.run``, which returns 0 when a signal stopped it.
:class:`SignalWatch`, installed from inside a node factory (after ``run`` routed the signals to
its own stop flag), notes the signal and passes it on to ``run``'s handler, so the tool can
return 128 + signum; ``run`` puts its previous handlers back at the end, which drops the watch.
Once ``run`` returns 128 + signum itself, :meth:`SignalWatch.status` changes nothing.

:func:`raise_on_sigterm` is for the tools without ROS (``auv-bag``): SIGTERM then raises
:class:`Terminated` where the work is, as SIGINT raises KeyboardInterrupt, so ``finally``
blocks clean up and ``main`` returns the status.
"""

from __future__ import annotations

import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def signal_status(signum: int) -> int:
    """The exit status of a tool stopped by signal ``signum``: 128 + ``signum``.

    Parameters
    ----------
    signum : int
        The signal (``signal.SIGINT``: 130, ``signal.SIGTERM``: 143).

    Returns
    -------
    int
        128 + ``signum``.
    """
    return 128 + int(signum)


class SignalWatch:
    """Remembers the last SIGINT/SIGTERM, passing each on to the handler installed before."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def install(self) -> None:
        """Chain a noting handler in front of the current SIGINT and SIGTERM handlers."""
        for s in STOP_SIGNALS:
            previous = signal.getsignal(s)

            def handler(signum, frame, previous=previous):
                self.signum = signum
                if callable(previous):
                    previous(signum, frame)

            signal.signal(s, handler)

    def status(self, code: int) -> int:
        """The tool's exit status: ``code`` if it says anything, else 128 + the signal seen.

        Parameters
        ----------
        code : int
            What the run returned (0: done, or stopped by a signal).

        Returns
        -------
        int
            ``code`` when non-zero or no signal came, else 130 (SIGINT) or 143 (SIGTERM).
        """
        if code or self.signum is None:
            return code
        return signal_status(self.signum)


class Terminated(BaseException):
    """SIGTERM arrived (raised by :func:`raise_on_sigterm`'s handler); ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def raise_on_sigterm() -> None:
    """Make SIGTERM raise :class:`Terminated` in the main thread (SIGINT raises
    KeyboardInterrupt already)."""
    signal.signal(signal.SIGTERM, _raise_terminated)
