"""The replay schedule, without ROS: messages at their log times scaled by ``1/rate``, with
``/clock`` on the recording's timeline.

The clock is published before the first message of each new log time, and every
``clock_period`` of wall time while waiting for the next message, so ``use_sim_time`` nodes
follow the replay through gaps. The first message is due ``(log_time - t0) / rate`` wall
seconds after the start, ``t0`` being the start of the played range (``--start-offset``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from auv_bag.reader import BagMessage


@dataclass(frozen=True)
class Window:
    """The log-time range played: ``start_ns <= t < end_ns`` (``end_ns`` None: to the end)."""

    start_ns: int
    end_ns: int | None = None

    @classmethod
    def of(cls, bag_start_ns: int, offset_s: float = 0.0,
           duration_s: float | None = None) -> Window:
        """The window from ``offset_s`` [s] after ``bag_start_ns`` [ns], ``duration_s`` [s] long.

        ``duration_s`` None plays to the end; times are rounded to the nanosecond.
        """
        start = bag_start_ns + int(round(offset_s * 1e9))
        return cls(start, None if duration_s is None else start + int(round(duration_s * 1e9)))


class Playback:
    """Publishes ``messages`` once per ``play()``, paced on a monotonic wall clock.

    ``publish(topic, data)`` and ``publish_clock(t_ns)`` do the sending; ``stop`` (an Event)
    ends a play early; ``now`` is the wall clock [s] (injectable for tests, with a ``stop``
    whose ``wait`` advances it).
    """

    def __init__(self, messages: Callable[[], Iterable[BagMessage]], *, t0_ns: int,
                 rate: float, clock_period: float, publish: Callable[[str, bytes], None],
                 publish_clock: Callable[[int], None] | None, stop: threading.Event,
                 now: Callable[[], float] = time.monotonic):
        self.messages, self.t0_ns, self.rate = messages, t0_ns, rate
        self.clock_period = clock_period
        self.publish, self.publish_clock = publish, publish_clock
        self.stop, self.now = stop, now
        self.sent = 0

    def sim_time(self, w0: float) -> int:
        """The recording's time [ns] now, for a play that began at wall time ``w0``."""
        return self.t0_ns + int((self.now() - w0) * self.rate * 1e9)

    def _wait_until(self, target: float, w0: float) -> bool:
        """Sleep to wall time ``target``, ticking /clock; False if stopped."""
        while (left := target - self.now()) > 0:
            if self.stop.wait(min(self.clock_period, left)):
                return False
            if self.publish_clock is not None and target - self.now() > 1e-3:
                self.publish_clock(self.sim_time(w0))
        return not self.stop.is_set()

    def play(self) -> int:
        """Publish the messages once; returns how many were sent."""
        w0 = self.now()
        last_t = None
        sent = 0
        for m in self.messages():
            if not self._wait_until(w0 + (m.log_time - self.t0_ns) * 1e-9 / self.rate, w0):
                break
            if m.log_time != last_t and self.publish_clock is not None:
                self.publish_clock(m.log_time)
            last_t = m.log_time
            self.publish(m.topic, m.data)
            sent += 1
        self.sent += sent
        return sent
