"""A lockstep message read from its bytes, or, when they do not parse, counted as bad input.

A node that reads a per-step message with one of :mod:`auv_common.cdr`'s readers ignores one
whose bytes are not that message (the step waits for the real one) and reports it through its
:class:`~auv_common.badinput.BadInput` as ``unreadable <what>``. Pure Python.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from auv_common.badinput import BadInput
from auv_common.cdr import CdrError

T = TypeVar('T')


def read(bad: BadInput, source: str, parse: Callable[[bytes], T], data: bytes, what: str,
         waits_for: str) -> T | None:
    """``parse(data)``, or None once the unreadable message is reported on ``source``.

    Parameters
    ----------
    bad : BadInput
        The node's bad-input log.
    source : str
        The input's name in the log (``'odom'``, ``'thrust'``).
    parse : callable
        A CDR reader (``bytes -> T``) that raises :class:`~auv_common.cdr.CdrError` on bytes
        that are not its message; it must not return None.
    data : bytes
        The serialized message.
    what : str
        The message's kind in the log line's reason (``'unreadable <what>'``).
    waits_for : str
        What the step waits for instead, in the log line's response.

    Returns
    -------
    T or None
        What ``parse`` returned; None when the bytes did not parse (the message is ignored).
    """
    try:
        return parse(data)
    except CdrError as exc:
        bad.bad(source, f'unreadable {what}', f'ignored (the step waits for its {waits_for})',
                str(exc))
        return None
