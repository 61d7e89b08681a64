"""Bad run-time input, logged once per (input, reason) until that input is valid again.

A node that receives a message it cannot use answers it the one way its package README
documents for that input ("Bad input") and reports it with :meth:`BadInput.bad`; every usable
message on the same input goes to :meth:`BadInput.valid`. Within a run of bad messages on one
input, the first of each reason is logged (one warning: the input, the reason, the response)
and the rest are only counted. The first valid message after them logs one line,
``<input> valid again after N bad messages (<reason>: <count>, ...)``, and re-arms that input,
so a later burst is logged again. A reason that keeps coming back (a rogue publisher
interleaving its messages with the real ones makes a burst of one at every step) backs off:
its first :data:`FULL_BURSTS` bursts are logged in full, then only the 10th, 100th, 1000th, ...,
each line saying which burst it is; the bursts between are counted, silently, and so are the
recoveries from them.

rclpy's ``once=True`` never re-arms and ``throttle_duration_sec`` repeats on wall time; here
what is logged depends only on the sequence of messages, so a burst of any length is one line
and its end another. Pure Python: the two log functions are the node logger's, or a list's
``append`` in a test.
"""

from __future__ import annotations

from collections.abc import Callable

Log = Callable[[str], object]
#: A detail longer than this is cut (a whole message's values do not belong in one line).
DETAIL_LIMIT = 200
#: Bursts of one (input, reason) logged in full before the back-off to powers of ten.
FULL_BURSTS = 3


def _logged_burst(n: int) -> bool:
    # bursts 1 .. FULL_BURSTS, then 10, 100, 1000, ...
    if n <= FULL_BURSTS:
        return True
    while n % 10 == 0:
        n //= 10
    return n == 1


class BadInput:
    """Per input (a name such as ``'odom'`` or ``'/auv1/path'``), the reasons and counts of the
    bad messages since its last valid one. ``total`` counts every bad message per input."""

    def __init__(self, warn: Log, info: Log | None = None):
        self._warn = warn
        self._info = info if info is not None else warn
        self._bursts: dict[str, dict[str, int]] = {}
        self._logged: set[str] = set()                  # inputs whose burst was logged
        self._seen: dict[tuple[str, str], int] = {}     # bursts begun per (input, reason)
        self.total: dict[str, int] = {}

    def bad(self, source: str, reason: str, response: str, detail: str = '') -> bool:
        """Count a bad message on ``source``; True if it was logged (a new reason in this
        burst, and not one the back-off keeps quiet).

        ``reason`` is the key (a short fixed phrase, no values); ``detail`` carries the values
        of this message, is only shown when the line is logged and is cut to
        :data:`DETAIL_LIMIT` characters; ``response`` says what the node does with it.
        """
        self.total[source] = self.total.get(source, 0) + 1
        burst = self._bursts.setdefault(source, {})
        first = reason not in burst
        burst[reason] = burst.get(reason, 0) + 1
        if not first:
            return False
        n = self._seen[source, reason] = self._seen.get((source, reason), 0) + 1
        if not _logged_burst(n):
            return False
        if len(detail) > DETAIL_LIMIT:
            detail = detail[:DETAIL_LIMIT - 3] + '...'
        shown = f' ({detail})' if detail else ''
        again = (f'; burst {n} of it, the next logged is the {10 ** len(str(n))}th'
                 if n > FULL_BURSTS else '')
        self._warn(f'{source}: {reason}{shown}; {response} (logged once until {source} '
                   f'is valid again{again})')
        self._logged.add(source)
        return True

    def valid(self, source: str) -> int:
        """A usable message on ``source``: ends its burst (one line) if it had one.

        Returns the number of bad messages the burst held (0: there was none). Cheap when
        nothing is bad, as it is called for every message.
        """
        if not self._bursts:
            return 0
        burst = self._bursts.pop(source, None)
        if not burst:
            return 0
        n = sum(burst.values())
        if source not in self._logged:
            return n                                    # a burst the back-off kept quiet
        self._logged.discard(source)
        counts = ', '.join(f'{reason}: {count}' for reason, count in burst.items())
        self._info(f'{source} valid again after {n} bad message{"" if n == 1 else "s"} '
                   f'({counts})')
        return n

    def pending(self, source: str) -> int:
        """Bad messages on ``source`` since its last valid one."""
        return sum(self._bursts.get(source, {}).values())
