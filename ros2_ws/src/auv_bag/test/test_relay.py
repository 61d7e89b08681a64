"""auv_bag.relay without ROS or a server: thinning in wall time, the backlog of latched topics,
counts."""

from __future__ import annotations

import pytest

from auv_bag.relay import Outlet, TokenBucket


class View:
    """A stand-in for a channel: what was logged, and whether anyone watches."""

    def __init__(self, watched: bool = True):
        self.logged: list[tuple[int, bytes]] = []
        self.is_watched = watched

    def log(self, data: bytes, t: int) -> None:
        self.logged.append((t, data))

    def watched(self) -> bool:
        return self.is_watched


def offer_at(outlet: Outlet, rate_hz: float, seconds: float) -> int:
    """Offer messages at ``rate_hz`` for ``seconds`` of (fake) wall time; how many passed."""
    n = round(rate_hz * seconds)
    return sum(outlet.offer(k, b'x', k / rate_hz) for k in range(n))


@pytest.mark.parametrize('offered, limit', [(130.0, 30.0), (400.0, 30.0), (60.0, 20.0)])
def test_a_fast_topic_is_thinned_to_the_rate_limit(offered, limit):
    view, burst, seconds = View(), 10.0, 20.0
    out = Outlet(view.log, view.watched, max_rate=limit, burst=burst)
    passed = offer_at(out, offered, seconds)
    assert passed == pytest.approx(limit * seconds + burst, abs=2)
    assert out.counts.relayed == passed == len(view.logged)
    assert out.counts.thinned == out.counts.received - passed
    gaps = [b[0] - a[0] for a, b in zip(view.logged[20:], view.logged[21:], strict=False)]
    assert max(gaps) - min(gaps) <= 1            # evenly: every k-th message (k +- 1)


@pytest.mark.parametrize('offered', [10.0, 29.0])
def test_a_topic_slower_than_the_limit_passes_whole(offered):
    view = View()
    out = Outlet(view.log, view.watched, max_rate=30.0, burst=10.0)
    assert offer_at(out, offered, 30.0) == round(offered * 30.0)
    assert out.counts.thinned == 0


def test_a_burst_passes_then_the_limit_applies():
    bucket = TokenBucket(rate=10.0, burst=5.0)
    assert [bucket.admit(1.0) for _ in range(7)] == [True] * 5 + [False] * 2
    assert bucket.admit(1.1) and not bucket.admit(1.1)       # 0.1 s refills one token


def test_no_limit_relays_everything():
    view = View()
    out = Outlet(view.log, view.watched)
    assert offer_at(out, 5000.0, 1.0) == 5000


def test_nobody_watching_relays_nothing_but_keeps_the_latched_backlog():
    view = View(watched=False)
    pinned = [(0, b'static')]
    out = Outlet(view.log, view.watched, max_rate=30.0, keep=3, pinned=pinned)
    for k in range(5):
        out.offer(k, bytes([k]), k * 1.0)
    assert view.logged == [] and out.counts.unwatched == 5
    # a client that subscribes now gets the pinned message, then the newest `keep`, in order
    assert out.backlog() == [(0, b'static'), (2, b'\x02'), (3, b'\x03'), (4, b'\x04')]


def test_the_backlog_holds_thinned_messages_too():
    view = View()
    out = Outlet(view.log, view.watched, max_rate=1.0, burst=1.0, keep=2)
    for k in range(4):
        out.offer(k, bytes([k]), 0.0)               # all at once: only the first passes
    assert view.logged == [(0, b'\x00')]
    assert out.backlog() == [(2, b'\x02'), (3, b'\x03')]


def test_send_bypasses_the_limit():
    view = View()
    out = Outlet(view.log, view.watched, max_rate=1.0, burst=1.0)
    for k in range(3):
        out.send(k, b'tf')
    assert len(view.logged) == 3 and out.counts.relayed == 3


def test_a_bad_bucket_is_refused():
    with pytest.raises(ValueError):
        TokenBucket(rate=-1.0)
    with pytest.raises(ValueError):
        TokenBucket(rate=1.0, burst=0.5)
