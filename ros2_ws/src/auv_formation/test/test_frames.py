"""Frames of packet kinds on the channel: layout, budget, overflow, per-kind counts, the exact
travel time from the true positions, and comms faults on a stretch of time and one vehicle."""

import math

import numpy as np
import pytest

from auv_common import comms
from auv_common.comms import KINDS, PACKET_BYTES, ChannelModel, airtime_s, frame_budget
from auv_common.errors import InputError
from auv_formation import packets as pk
from auv_formation.channel import Channel, ChannelConfig, CommsFault, Reason, Verdict
from auv_formation.errors import ConfigError

TRACK = comms.kind_named('track')
STATE = pk.Packet(1, 10, 12.5, 1.0, (1.0, 2.0, 3.0))
A_TRACK = (7, 100.0, 200.0, 50.0, 0.5, -0.5, 0.0, 12.0, 200)


def frame(n_tracks: int = 0, sender: int = 1, step: int = 10) -> bytes:
    state = pk.Packet(sender, step, 12.5, 1.0, (1.0, 2.0, 3.0))
    return pk.encode_frame(state, [(TRACK.code, A_TRACK)] * n_tracks)


def test_a_state_packet_alone_is_the_bare_24_byte_packet():
    assert pk.encode_frame(STATE) == pk.encode(STATE)
    assert len(pk.encode(STATE)) == PACKET_BYTES == 24


def test_a_frame_round_trips_with_its_kinds():
    data = frame(2)
    assert len(data) == PACKET_BYTES + 2 * TRACK.size
    got = pk.decode_frame(data)
    assert got.state == STATE and got.problem == ''
    assert [c for c, _ in got.packets] == [TRACK.code, TRACK.code]
    assert got.packets[0][1][0] == 7 and got.packets[0][1][7] == pytest.approx(12.0)


def test_an_unknown_kind_drops_the_rest_of_the_frame_and_keeps_what_came_before():
    data = frame(1) + bytes([200]) + bytes(10) + frame(1)[PACKET_BYTES:]
    got = pk.decode_frame(data)
    assert got.state == STATE and len(got.packets) == 1
    assert 'unknown packet kind 200' in got.problem
    reserved = frame(0) + bytes([comms.kind_named('position_fix').code]) + bytes(8)
    assert 'unknown packet kind 3' in pk.decode_frame(reserved).problem
    cut = frame(1)[:-3]
    assert 'track packet cut short' in pk.decode_frame(cut).problem
    with pytest.raises(InputError):
        pk.decode_frame(frame(0)[:20])
    with pytest.raises(ValueError, match='reserved'):
        pk.encode_frame(STATE, [(comms.kind_named('position_fix').code, ())])


def test_every_kind_is_registered_once_with_a_distinct_rank():
    assert len({k.code for k in KINDS.values()}) == len(KINDS)
    assert len({k.rank for k in KINDS.values()}) == len(KINDS)
    assert comms.KIND_NAMES[0] == 'state'
    assert all(0 < k.code < 256 for k in KINDS.values())


def test_the_acoustic_budget_is_the_slot_less_its_guard():
    assert frame_budget(ChannelModel.ACOUSTIC) == math.floor((1.0 - 1000 / 1500) * 1200 / 8)
    assert frame_budget(ChannelModel.ACOUSTIC, slot=2.0) == math.floor(
        (2.0 - 1000 / 1500) * 1200 / 8)
    assert frame_budget(ChannelModel.BERNOULLI, frame_bytes=64) == 64
    with pytest.raises(ConfigError, match='frame_bytes'):
        ChannelConfig(2, ((0, 1),), frame_bytes=20)


def acoustic(**kw) -> ChannelConfig:
    return ChannelConfig(2, ((0, 1),), model=ChannelModel.ACOUSTIC, dt=0.1, **kw)


def run(cfg: ChannelConfig, frames_of, steps: int, positions, seed: int = 3):
    """Drive a channel: ``frames_of(sender, step)`` gives each scheduled sender's frame;
    positions: (n, 3) true positions every step. Returns (channel, [(step, receiver, rec)])."""
    ch = Channel(cfg, np.random.default_rng(seed), positions)
    got = []
    for k in range(steps):
        for r, records in enumerate(ch.deliver(k)):
            got += [(k, r, rec) for rec in records]
        sent = {s: frames_of(s, k) for s in ch.schedule.senders(k)}
        ch.transmit(k, sent, {i: positions[i] for i in range(cfg.n_vehicles)})
    return ch, got


def test_a_longer_frame_arrives_later_its_verdict_step_does_not_move():
    pos = np.array([[0.0, 0, 0], [400.0, 0, 0]])
    cfg = acoustic(slot=2.0)
    assert cfg.budget >= PACKET_BYTES + TRACK.size
    latency = cfg.schedule.latency_steps
    assert latency == math.ceil(airtime_s(cfg.bitrate) / cfg.dt - 1e-9)
    for n_tracks in (0, 1):
        ch, got = run(cfg, lambda s, k, n=n_tracks: frame(n, s, k), 120, pos)
        first = [(k, rec) for k, r, rec in got if rec.sender == 0 and rec.sent_step == 0]
        verdict = first[0]
        assert verdict[0] == latency                           # the verdict's step, fixed
        (k, packet), = [(k, rec) for k, rec in first if rec.verdict is Verdict.PACKET]
        air = airtime_s(cfg.bitrate, PACKET_BYTES + n_tracks * TRACK.size)
        assert k == packet.due_step == math.ceil((air + 400 / 1500) / cfg.dt - 1e-9)
        assert packet.travel_ns == round((air + 400 / 1500) * 1e9)
        assert ch.kinds['state'].delivered == ch.kinds['state'].sent > 0
        assert ch.kinds['track'].sent == (ch.kinds['state'].sent if n_tracks else 0)


def test_the_travel_time_is_exact_for_the_true_positions_to_the_nanosecond():
    rng = np.random.default_rng(11)
    cfg = acoustic(slot=1.5, critical_range=1000.0, max_range=1000.0)
    ch = Channel(cfg, np.random.default_rng(1), np.zeros((2, 3)))
    checked, truth = 0, {}
    for k in range(0, 600):
        for records in ch.deliver(k):
            for rec in records:
                if rec.verdict is Verdict.PACKET:
                    a, b = truth[rec.sent_step]
                    d = float(np.linalg.norm(a - b))
                    exact = airtime_s(cfg.bitrate, len(rec.payload)) + d / cfg.sound_speed
                    assert rec.travel_ns == round(exact * 1e9)
                    assert abs(rec.travel_ns - exact * 1e9) <= 0.5
                    checked += 1
        truth[k] = rng.uniform(-300, 300, (2, 3))
        # what a frame says of its sender's position plays no part in the physics
        lie = pk.encode(pk.Packet(0, k, 0.0, 1.0, (9e3, 9e3, 9e3)))
        sent = {s: lie for s in ch.schedule.senders(k)}
        ch.transmit(k, sent, {0: truth[k][0], 1: truth[k][1]})
    assert checked > 30


def test_a_frame_over_the_budget_is_cut_at_a_whole_packet_and_counted_as_overflow():
    cfg = acoustic()                                   # 50 bytes: the state packet and no track
    assert PACKET_BYTES <= cfg.budget < PACKET_BYTES + TRACK.size
    ch, got = run(cfg, lambda s, k: frame(2, s, k), 60, np.zeros((2, 3)))
    delivered = [rec for _, _, rec in got if rec.verdict is Verdict.PACKET]
    assert delivered and all(len(rec.payload) == PACKET_BYTES for rec in delivered)
    sends = ch.kinds['state'].sent
    assert ch.kinds['track'].overflow == 2 * sends and ch.kinds['track'].sent == 0


def test_a_comms_fault_cuts_one_vehicles_links_for_its_stretch_and_no_other():
    n, edges = 3, ((0, 1), (1, 2), (0, 2))
    fault = CommsFault(start_step=100, end_step=300, dropout=1.0, vehicle=2)
    base = dict(n_vehicles=n, edges=edges, dt=0.1, period=0.1, delay=0.1)
    cfg = ChannelConfig(**base, faults=(fault,))
    ch, got = run(cfg, lambda s, k: frame(0, s, k), 400, np.zeros((n, 3)))
    for _, r, rec in got:
        on_link = 2 in (rec.sender, r)
        if rec.verdict is Verdict.LOST:
            assert rec.reason is Reason.FAULT and on_link and 100 <= rec.sent_step < 300
        elif on_link and 100 <= rec.sent_step < 300:
            pytest.fail(f'delivered during the fault: {rec}')
    assert ch.stats[(0, 1)].fault == 0 and ch.stats[(2, 0)].fault == 200
    # the channel's own stream is the same with the fault as without it
    plain = Channel(ChannelConfig(**base, dropout=0.3), np.random.default_rng(5))
    faulted = Channel(ChannelConfig(**base, dropout=0.3, faults=(fault,)),
                      np.random.default_rng(5))
    for k in range(400):
        for c in (plain, faulted):
            c.deliver(k)
            c.transmit(k, {s: frame(0, s, k) for s in range(n)})
    assert plain.stats[(0, 1)] == faulted.stats[(0, 1)]
    assert faulted.stats[(1, 2)].fault > 0 and plain.stats[(1, 2)].fault == 0


def test_a_fault_without_a_duration_lasts_to_the_end_and_partial_dropout_loses_some():
    fault = CommsFault(start_step=50, end_step=-1, dropout=0.5)
    cfg = ChannelConfig(2, ((0, 1),), period=0.1, delay=0.1, faults=(fault,))
    ch, _ = run(cfg, lambda s, k: frame(0, s, k), 2050, np.zeros((2, 3)))
    st = ch.stats[(0, 1)]
    assert 0.4 < st.fault / 2000 < 0.6
    assert fault.covers(10 ** 6, (0, 1)) and not fault.covers(49, (0, 1))
