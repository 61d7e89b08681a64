"""Exit statuses for a stop by signal: 130 for SIGINT, 143 for SIGTERM (128 + the signal).

The node tools (``auv-record``, ``auv-replay``, ``auv-foxglove``) get these statuses from
``auv_common.node.run``. :func:`raise_on_sigterm` is for the tool without ROS (``auv-bag``):
SIGTERM then raises :class:`Terminated` where the work is, as SIGINT raises KeyboardInterrupt,
so ``finally`` blocks clean up and ``main`` returns the status.
"""

from __future__ import annotations

import signal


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
