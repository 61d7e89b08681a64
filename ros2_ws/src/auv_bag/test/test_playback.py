"""The replay schedule on a simulated wall clock: messages leave at their log times over the
rate, /clock leads every new log time and ticks through gaps, a window plays only its range,
and a stop ends a play at once."""

from __future__ import annotations

import pytest

from auv_bag.playback import Playback, Window
from auv_bag.reader import BagMessage

MS = 1_000_000


class FakeWall:
    """A wall clock that moves only when the player waits on ``stop``."""

    def __init__(self, stop_at: float = float('inf')):
        self.t = 100.0
        self.stop_at = stop_at

    def now(self) -> float:
        return self.t

    def wait(self, timeout: float) -> bool:
        self.t += timeout
        return self.is_set()

    def is_set(self) -> bool:
        return self.t >= self.stop_at


def play(times_ms, *, rate=1.0, t0_ms=None, clock_period=0.05, stop_at=float('inf')):
    wall = FakeWall(stop_at)
    sent, clock = [], []
    msgs = [BagMessage('/a', 'std_msgs/msg/UInt32', t * MS, bytes([i]))
            for i, t in enumerate(times_ms)]
    p = Playback(lambda: msgs, t0_ns=(times_ms[0] if t0_ms is None else t0_ms) * MS, rate=rate,
                 clock_period=clock_period,
                 publish=lambda topic, data: sent.append((wall.t - 100.0, data[0])),
                 publish_clock=lambda t: clock.append((wall.t - 100.0, t)), stop=wall,
                 now=wall.now)
    return p.play(), sent, clock


def test_messages_leave_at_log_time_over_rate():
    n, sent, _ = play([1000, 1000, 1200, 2000], rate=4.0)
    assert n == 4
    assert [s[1] for s in sent] == [0, 1, 2, 3]
    assert [s[0] for s in sent] == pytest.approx([0.0, 0.0, 0.05, 0.25])


def test_clock_leads_each_new_log_time_and_ticks_through_gaps():
    _, sent, clock = play([0, 500, 500], clock_period=0.1)
    ticks = [t for _, t in clock]
    assert ticks == sorted(ticks)
    assert ticks[0] == 0 and ticks[-1] == 500 * MS
    assert ticks.count(500 * MS) == 1  # once for the two messages at 0.5 s
    gap = [t for t in ticks if 0 < t < 500 * MS]
    assert gap == pytest.approx([k * 100 * MS for k in range(1, 5)], abs=MS)
    first_at_500 = next(w for w, t in clock if t == 500 * MS)
    assert first_at_500 <= sent[1][0]


def test_a_later_start_shifts_the_timeline():
    _, sent, clock = play([3000, 3500], t0_ms=2000)
    assert [s[0] for s in sent] == pytest.approx([1.0, 1.5])
    assert clock[0][1] >= 2000 * MS


def test_stop_ends_the_play_before_the_next_message():
    n, sent, _ = play([0, 1000, 2000], stop_at=100.5)
    assert (n, [s[1] for s in sent]) == (1, [0])


def test_window_from_offset_and_duration():
    assert Window.of(10 * 10**9, 2.5, 1.0) == Window(12_500_000_000, 13_500_000_000)
    assert Window.of(10 * 10**9) == Window(10 * 10**9, None)
