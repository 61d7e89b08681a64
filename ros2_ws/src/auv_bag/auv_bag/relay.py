"""What a live view does with the messages it hears, without ROS or a server: per-topic thinning
in wall time, the newest messages of transient-local topics for a client that subscribes later,
and counts.

An :class:`Outlet` is one topic's way to the view. ``offer(log_time, data, now)`` relays the
bytes (the ``log`` function it was given) unless nobody watches the topic (``watched()`` is
false) or the topic's token bucket is empty: ``max_rate`` messages per wall second on average,
bursts of up to ``burst`` pass, so a topic slower than ``max_rate`` is never thinned and a
faster one is thinned to ``max_rate``, evenly. Thinning is for the view only: the tools that
record subscribe on their own and see every message.

A latched topic (every publisher transient-local, as tf2's static broadcaster and this graph's
paths and lockstep topics) keeps its newest ``keep`` messages, thinned or not, and a client that
subscribes later gets them first (``backlog()``), as a transient-local subscriber would; so do
``pinned`` messages (the static transforms the view adds itself).
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

Log = Callable[[bytes, int], None]  # (data, log time [ns])


class TokenBucket:
    """``rate`` admissions per second on average, ``burst`` at once; rate 0: no limit."""

    def __init__(self, rate: float, burst: float = 1.0):
        if rate < 0 or burst < 1:
            raise ValueError(f'need rate >= 0 and burst >= 1, got {rate}, {burst}')
        self.rate, self.burst = rate, burst
        self.tokens = burst
        self.last: float | None = None

    def admit(self, now: float) -> bool:
        """Take a token at wall time ``now`` [s] if there is one."""
        if self.rate == 0:
            return True
        if self.last is not None:
            self.tokens = min(self.burst, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if self.tokens >= 1.0 - 1e-9:  # not lose a token to rounding (1/3 + 1/3 + 1/3 < 1)
            self.tokens -= 1.0
            return True
        return False


@dataclass
class Counts:
    """Messages of a topic: heard, relayed to the view, thinned by the rate limit, heard while
    no client watched; and backlog messages sent again to a client that subscribed late."""

    received: int = 0
    relayed: int = 0
    thinned: int = 0
    unwatched: int = 0
    replayed: int = 0

    def add(self, other: Counts) -> Counts:
        """The two counts summed, field by field."""
        return Counts(self.received + other.received, self.relayed + other.relayed,
                      self.thinned + other.thinned, self.unwatched + other.unwatched,
                      self.replayed + other.replayed)


class Outlet:
    """One topic's way to the view (module docstring)."""

    def __init__(self, log: Log, watched: Callable[[], bool], *, max_rate: float = 0.0,
                 burst: float = 1.0, keep: int = 0,
                 pinned: Iterable[tuple[int, bytes]] = ()):
        self.log, self.watched = log, watched
        self.bucket = TokenBucket(max_rate, burst)
        self.kept: deque[tuple[int, bytes]] = deque(maxlen=keep)
        self.pinned = list(pinned)
        self.counts = Counts()
        self._lock = threading.Lock()  # backlog() runs on the server's thread

    def offer(self, log_time: int, data: bytes, now: float) -> bool:
        """Relay ``data`` logged at ``log_time`` [ns], heard at wall time ``now`` [s], unless
        it is thinned or unwatched; True if relayed."""
        c = self.counts
        c.received += 1
        if self.kept.maxlen:
            with self._lock:
                self.kept.append((log_time, data))
        if not self.watched():
            c.unwatched += 1
            return False
        if not self.bucket.admit(now):
            c.thinned += 1
            return False
        self.log(data, log_time)
        c.relayed += 1
        return True

    def send(self, log_time: int, data: bytes) -> None:
        """Relay without the rate limit (a message derived from one already relayed)."""
        self.counts.received += 1
        if self.watched():
            self.log(data, log_time)
            self.counts.relayed += 1
        else:
            self.counts.unwatched += 1

    def backlog(self) -> list[tuple[int, bytes]]:
        """(log time, data) a client that subscribes now gets first, oldest first (counted as
        replayed)."""
        with self._lock:
            out = [*self.pinned, *self.kept]
        self.counts.replayed += len(out)
        return out
