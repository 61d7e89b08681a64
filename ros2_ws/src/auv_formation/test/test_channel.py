"""The channel: loss rates for a seed, bursts, range, the acoustic schedule and propagation, and
the verdict protocol (every scheduled transmission gets exactly one verdict per neighbour, at
the step both sides know)."""

import hashlib
import math

import numpy as np
import pytest

from auv_common.comms import KINDS, PACKET_BYTES, ChannelModel, LossModel, airtime_s
from auv_formation.channel import Channel, ChannelConfig, CommsFault, Reason, Verdict
from auv_formation.errors import ConfigError

N = 4
EDGES = ((0, 1), (1, 2), (2, 3), (0, 2))
EVERY_STEP = 0.1                      # the fixed-delay models' period here: one packet a step


def drive(cfg: ChannelConfig, steps: int, seed: int, positions=None, silent=()):
    """Transmit every scheduled packet for ``steps`` steps; returns the channel and every
    record with the step it was delivered at: [(step, receiver, record)]."""
    pos = np.zeros((cfg.n_vehicles, 3)) if positions is None else np.asarray(positions, float)
    ch = Channel(cfg, np.random.default_rng(seed), pos)
    got = []
    for k in range(steps):
        for r, records in enumerate(ch.deliver(k)):
            got += [(k, r, rec) for rec in records]
        sent = {s: bytes([s, k % 256]) + bytes(PACKET_BYTES - 2)   # a state-packet-sized frame
                for s in ch.schedule.senders(k) if s not in silent}
        ch.transmit(k, sent, {s: pos[s] for s in sent}, silent=silent)
    return ch, got


def fly(seed: int) -> tuple[bytes, set]:
    """A random fleet, graph, model, loss, faults, moving truth, silent and missing senders and
    frames of every kind (oversized, unknown kinds, cut short) for 200 steps; returns
    every record, due flag and counter as bytes, and the (verdict, reason) pairs seen."""
    g = np.random.default_rng(1000 + seed)
    n = 2 + int(g.integers(0, 4))
    pairs = [(a, b) if g.random() < 0.7 else (b, a) for a in range(n) for b in range(a + 1, n)
             if g.random() < 0.7] or [(0, 1)]
    model = list(ChannelModel)[seed % 3]
    faults = tuple(CommsFault(int(g.integers(0, 50)), int(g.integers(60, 200)) if g.random() < 0.5
                              else -1, float(g.random()), int(g.integers(-1, n)))
                   for _ in range(int(g.integers(0, 3))))
    cfg = ChannelConfig(n, tuple(pairs), model=model, loss=list(LossModel)[(seed // 3) % 2],
                        dropout=(0.0, 0.1, 0.3, 0.6, 1.0)[int(g.integers(0, 5))], delay=0.25,
                        period=(0.1, 0.5)[seed % 2],
                        comm_range=(250.0, 1e4)[int(g.integers(0, 2))],
                        critical_range=(300.0, 500.0)[int(g.integers(0, 2))], max_range=1000.0,
                        frame_bytes=(24, 60, 128)[int(g.integers(0, 3))], faults=faults)
    pos = g.random((n, 3)) * 400 - 200
    ch = Channel(cfg, np.random.default_rng(seed), pos)
    silent = [s for s in range(n) if g.random() < 0.15]
    missing = [s for s in range(n) if g.random() < 0.1]
    out, seen = [], set()
    for k in range(200):
        for r, records in enumerate(ch.deliver(k)):
            for x in records:
                seen.add((x.verdict.name, x.reason.name))
                out.append(repr((k, r, x.verdict.name, x.sender, x.sent_step, x.due_step,
                                 x.reason.name, x.payload, x.travel_ns)))
        if seed % 5:                                  # some fleets move, some hold still
            pos = pos + (g.random((n, 3)) - 0.5) * 4.0 * (g.random((n, 1)) < 0.7)
        frames = {}
        for s in ch.schedule.senders(k) + [0]:       # and a sender out of its slot
            data = bytes([s, k % 256]) + bytes(PACKET_BYTES - 2)
            for _ in range(int(g.integers(0, 5)) if g.random() < 0.5 else 0):
                code = (1, 2, 4, 3, 9)[int(g.integers(0, 5))]
                kind = KINDS.get(code)
                size = kind.size if kind is not None and kind.body else int(g.integers(1, 8))
                data += bytes([code]) + g.bytes(size - 1)
            frames[s] = data[:-3] if g.random() < 0.05 else data
        told = {s: pos[s] for s in range(n) if g.random() < 0.9 and s not in missing}
        quiet = silent + [s for s in range(n) if k % 7 == 0 and g.random() < 0.3]
        ch.transmit(k, {s: f for s, f in frames.items() if s not in missing}, told, quiet)
        out.append(repr(([ch.due(k + 1, r) for r in range(n)], ch.pending)))
    out.append(repr(sorted((link, vars(st)) for link, st in ch.stats.items())))
    out.append(repr([(name, vars(st)) for name, st in ch.kinds.items()] + [ch.unknown_kinds]))
    out.append(repr(ch.rng.bit_generator.state))
    return '\n'.join(out).encode(), seen


# sha256 of fly(0..11): every record, due flag and counter, and where the generator's stream
# ends. The flights' bytes follow from these: a channel that changes them changes the digests.
FLIGHTS = '1151d2d8bfa9f68b55837a36e423792c344d7281dbed9c995a51861e1f9c9dcd'


def test_the_channel_decides_every_seed_as_it_always_has():
    digest, seen = hashlib.sha256(), set()
    for seed in range(12):
        flown, kinds = fly(seed)
        digest.update(flown)
        seen |= kinds
    assert seen == {('PACKET', 'NONE'), ('PENDING', 'NONE')} | {
        ('LOST', r.name) for r in Reason if r is not Reason.NONE}      # every path was taken
    assert digest.hexdigest() == FLIGHTS


def packets(got):
    return [(k, r, rec) for k, r, rec in got if rec.verdict is Verdict.PACKET]


@pytest.mark.parametrize('model', list(LossModel))
@pytest.mark.parametrize('p', [0.1, 0.3, 0.6])
def test_drop_rate_matches_p(model, p):
    cfg = ChannelConfig(N, EDGES, dropout=p, model=ChannelModel(model.value), burst_length=5.0,
                        period=EVERY_STEP)
    steps = 1000
    ch, _ = drive(cfg, steps, seed=11)
    n = steps * len(cfg.links)
    dropped = sum(s.dropped for s in ch.stats.values())
    assert sum(s.sent for s in ch.stats.values()) == n
    # 4 sigma; bursts correlate the Gilbert-Elliott draws: variance grows by (1 + rho)/(1 - rho)
    # with rho = 1 - 1/L - p/(1-p)/L, the chain's lag-1 correlation
    rho = 0.0 if model is LossModel.BERNOULLI else 1 - 1 / 5 - p / (1 - p) / 5
    sigma = math.sqrt(p * (1 - p) * (1 + rho) / (1 - rho) / n)
    assert abs(dropped / n - p) < 4 * sigma + 1e-3


@pytest.mark.parametrize('model', list(ChannelModel))
@pytest.mark.parametrize('loss', list(LossModel))
def test_dropout_one_delivers_nothing_under_every_model(model, loss):
    cfg = ChannelConfig(N, EDGES, dropout=1.0, model=model, loss=loss)
    ch, got = drive(cfg, 200, seed=1)
    assert got and not packets(got)                         # verdicts, all of them LOST
    assert all(s.delivered == 0 and s.sent == s.dropped for s in ch.stats.values())


def test_gilbert_elliott_losses_come_in_bursts():
    cfg = ChannelConfig(2, ((0, 1),), dropout=0.3, model=ChannelModel.GILBERT_ELLIOTT,
                        burst_length=5.0, period=EVERY_STEP)
    ch, got = drive(cfg, 8000, seed=3)
    lost = np.array([rec.verdict is Verdict.LOST for _, r, rec in got if r == 1])
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert runs.mean() == pytest.approx(5.0, rel=0.15)
    assert ch.stats[(0, 1)].burst == lost.sum() and ch.stats[(0, 1)].loss == 0


def test_fixed_delay_model_never_off_graph_never_out_of_range_delayed_by_whole_steps():
    pos = np.array([[0, 0, 0], [50, 0, 0], [100, 0, 0], [400, 0, 0.0]])   # 3 is out of range
    cfg = ChannelConfig(N, EDGES, comm_range=120.0, dropout=0.3, delay=0.25, dt=0.1,
                        period=EVERY_STEP)
    assert cfg.schedule.latency_steps == 3
    ch, got = drive(cfg, 400, seed=2, positions=pos)
    allowed = {link for link in cfg.links if np.linalg.norm(pos[link[0]] - pos[link[1]]) <= 120}
    assert packets(got) and all((rec.sender, r) in allowed for _, r, rec in packets(got))
    assert all(k - rec.sent_step == 3 for k, _, rec in got)
    assert ch.stats[(2, 3)].range == 400 and ch.stats[(2, 3)].delivered == 0
    assert all(ch.stats[link].delivered == 0 for link in cfg.links if link not in allowed)


def test_fixed_delay_models_send_once_a_period_all_together():
    cfg = ChannelConfig(N, EDGES, period=0.5, dt=0.1)
    sched = cfg.schedule
    assert sched.cycle_steps == 5
    assert [j for j in range(20) if sched.senders(j)] == [0, 5, 10, 15]
    assert sched.senders(10) == list(range(N)) and not sched.sends(2, 11)
    _, got = drive(cfg, 100, seed=1)
    assert {rec.sent_step % 5 for _, _, rec in got} == {0}


def test_delay_rounds_up_to_at_least_one_step():
    assert ChannelConfig(2, ((0, 1),), delay=0.0, dt=0.1).schedule.latency_steps == 1
    assert ChannelConfig(2, ((0, 1),), delay=0.2, dt=0.1).schedule.latency_steps == 2
    assert ChannelConfig(2, ((0, 1),), delay=0.21, dt=0.1).schedule.latency_steps == 3


def acoustic(**kw) -> ChannelConfig:
    return ChannelConfig(3, ((0, 1), (1, 2), (0, 2)), model=ChannelModel.ACOUSTIC, **kw)


def test_acoustic_vehicles_take_turns_once_per_cycle():
    cfg = acoustic(slot=1.0, dt=0.1)
    sched = cfg.schedule
    assert sched.slot_steps == 10 and sched.cycle_steps == 30
    senders = [sched.senders(j) for j in range(90)]
    assert [j for j, s in enumerate(senders) if s] == [0, 10, 20, 30, 40, 50, 60, 70, 80]
    assert [s[0] for s in senders if s] == [0, 1, 2] * 3          # vehicle k in slot k
    assert all(sched.sends(k, j) == (k in senders[j]) for k in range(3) for j in range(90))


def test_acoustic_arrivals_land_at_distance_over_sound_speed_plus_airtime_to_the_step():
    pos = np.array([[0, 0, 0], [300, 0, 0], [0, 0, 900.0]])
    cfg = acoustic(bitrate=1200.0, slot=1.5, critical_range=1000.0, max_range=1000.0)
    air = airtime_s(cfg.bitrate)
    assert air == pytest.approx(8 * PACKET_BYTES / 1200)
    ch, got = drive(cfg, 200, seed=5, positions=pos)
    arrivals = packets(got)
    assert arrivals
    for k, r, rec in arrivals:
        d = np.linalg.norm(pos[rec.sender] - pos[r])
        t = rec.sent_step * cfg.dt + air + d / cfg.sound_speed
        assert k == math.ceil(t / cfg.dt - 1e-9) == rec.due_step
    # a packet that lands after the verdict step was announced there (PENDING, its step)
    announced = {(rec.sender, rec.sent_step, r): rec.due_step for _, r, rec in got
                 if rec.verdict is Verdict.PENDING and rec.due_step < 200}
    late = {(rec.sender, rec.sent_step, r): k for k, r, rec in arrivals
            if k > rec.sent_step + cfg.schedule.latency_steps}
    assert late and announced == late


def test_every_scheduled_transmission_gets_one_verdict_per_neighbour_at_the_latency():
    pos = np.array([[0, 0, 0], [600, 0, 0], [0, 950, 0.0]])
    cfg = acoustic(dropout=0.3, loss=LossModel.GILBERT_ELLIOTT)
    _, got = drive(cfg, 400, seed=7, positions=pos, silent=(2,))
    L = cfg.schedule.latency_steps
    verdicts = [(k, r, rec) for k, r, rec in got if rec.verdict is not Verdict.PACKET
                or k == rec.sent_step + L]
    keys = [(rec.sender, rec.sent_step, r) for _, r, rec in verdicts]
    assert len(keys) == len(set(keys))                      # one each
    expected = {(s, j, r) for j in range(400 - L) for s in cfg.schedule.senders(j)
                for a, b in cfg.links if a == s for r in [b]}
    assert set(keys) >= expected and all(k == rec.sent_step + L for k, _, rec in verdicts)
    silent = [rec for _, _, rec in verdicts if rec.sender == 2]
    assert silent and all(rec.reason is Reason.SILENT for rec in silent)


def test_acoustic_range_loss_is_nil_within_critical_range_and_total_beyond_max_range():
    cfg = acoustic(critical_range=400.0, max_range=800.0)
    assert cfg.range_loss(400.0) == 0.0 and cfg.range_loss(800.0) == 1.0
    assert cfg.range_loss(600.0) == pytest.approx(0.25)        # ((600 - 400) / 400)^2
    loss = [cfg.range_loss(d) for d in np.linspace(400, 800, 41)]
    assert all(b >= a for a, b in zip(loss, loss[1:], strict=False))
    pos = np.array([[0, 0, 0], [600, 0, 0], [0, 900, 0.0]])
    ch, _ = drive(cfg, 30 * 400, seed=4, positions=pos)
    st = ch.stats[(0, 1)]
    assert st.range / st.sent == pytest.approx(0.25, abs=0.05)
    assert ch.stats[(0, 2)].delivered == 0 and ch.stats[(0, 2)].range == ch.stats[(0, 2)].sent


def test_deterministic_for_a_seed():
    cfg = ChannelConfig(N, EDGES, dropout=0.4, model=ChannelModel.GILBERT_ELLIOTT)
    assert drive(cfg, 300, 9)[1] == drive(cfg, 300, 9)[1] != drive(cfg, 300, 10)[1]


def test_bad_configs_name_the_parameter():
    with pytest.raises(ConfigError, match='dropout'):
        ChannelConfig(2, ((0, 1),), dropout=1.2)
    with pytest.raises(ConfigError, match='burst_length'):
        ChannelConfig(2, ((0, 1),), dropout=0.9, model=ChannelModel.GILBERT_ELLIOTT,
                      burst_length=2.0)
    with pytest.raises(ConfigError, match='slot'):
        acoustic(bitrate=80.0, slot=1.0)
    with pytest.raises(ConfigError, match='edges'):
        ChannelConfig(2, ((0, 0),))
