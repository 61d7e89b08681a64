"""Acoustic ranges from heard frames: the travel time the channel carries, less the frame's
airtime, times the sound speed the vehicle assumes, is the true distance at the sending step
to within the sound-speed error; a frame without a navigation packet gives no range."""

import math

import numpy as np

from auv_common.comms import ChannelModel
from auv_formation import packets as pk
from auv_formation.channel import Channel, ChannelConfig, Verdict
from auv_formation.ranging import NAVIGATION, navigation_body, range_of, ranges_of

WATER = 1500.0


def fly(assumed: float, with_navigation: bool = True, steps: int = 80):
    """Two vehicles 300 m apart and drifting; returns the ranges vehicle 1 took from
    vehicle 0's frames and the true distances at their send steps."""
    cfg = ChannelConfig(2, ((0, 1),), model=ChannelModel.ACOUSTIC, dt=0.1, sound_speed=WATER)
    positions = {k: np.array([[0.0, 0.0, 10.0], [300.0 + k, 40.0, 20.0 - 0.1 * k]])
                 for k in range(steps)}
    channel = Channel(cfg, np.random.default_rng(4), positions[0])
    rows, truth = [], {}
    for k in range(steps):
        heard = [(r.sent_step, r.travel_ns, r.payload) for r in channel.deliver(k)[1]
                 if r.verdict is Verdict.PACKET and r.sender == 0]
        rows.append(ranges_of(heard, cfg.bitrate, assumed, pk.decode_frame))
        frames = {}
        for s in channel.schedule.senders(k):
            state = pk.Packet(s, k, 0.0, 1.0, tuple(positions[k][s] + 0.5))
            extra = ([(NAVIGATION, navigation_body(np.diag([4.0, 4.0, 1.0])))]
                     if with_navigation else [])
            frames[s] = pk.fill_frame(state, extra, cfg.budget).data
        channel.transmit(k, frames, dict(enumerate(positions[k])))
        truth[k] = float(np.linalg.norm(positions[k][0] - positions[k][1]))
    return np.concatenate(rows), truth


def test_a_range_is_the_true_distance_at_the_send_step():
    rows, truth = fly(WATER)
    assert len(rows) >= 2
    for sent, rho, bx, by, bz, sx, sy, sz in rows:
        assert math.isclose(rho, truth[int(sent)], abs_tol=1e-6)
        assert (sx, sy, sz) == (2.0, 2.0, 1.0)
        assert np.allclose((bx, by, bz), [0.5, 0.5, 10.5])   # what the sender believed


def test_an_assumed_sound_speed_off_by_a_fraction_scales_the_range_by_it():
    rows, truth = fly(WATER * 1.01)
    for sent, rho, *_ in rows:
        assert math.isclose(rho, 1.01 * truth[int(sent)], rel_tol=1e-9, abs_tol=1e-6)


def test_a_frame_without_a_navigation_packet_gives_no_range():
    rows, _ = fly(WATER, with_navigation=False)
    assert rows.shape == (0, 8)


def test_the_airtime_is_taken_off_the_travel_time():
    assert math.isclose(range_of(round((0.16 + 0.2) * 1e9), 24, 1200.0, 1500.0), 300.0)
