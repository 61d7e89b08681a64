"""The channel drops at rate p (both models) for a seed, and never delivers off-graph or out of
range; deliveries come exactly D whole steps later."""

import math

import numpy as np
import pytest

from auv_common.loss import LossModel
from auv_formation.channel import Channel, ChannelConfig
from auv_formation.errors import ConfigError

N = 4
EDGES = ((0, 1), (1, 2), (2, 3), (0, 2))


def drive(cfg, steps, seed, positions=None):
    ch = Channel(cfg, np.random.default_rng(seed))
    pos = np.zeros((N, 3)) if positions is None else positions
    got = []
    for k in range(steps):
        ch.transmit(k, [(i, k) for i in range(N)], pos)
        for r, batch in enumerate(ch.deliver(k + 1)):
            got += [(k + 1, s, sent, r) for s, sent in batch]
    return ch, got


@pytest.mark.parametrize('model', list(LossModel))
@pytest.mark.parametrize('p', [0.1, 0.3, 0.6])
def test_drop_rate_matches_p(model, p):
    cfg = ChannelConfig(N, EDGES, dropout=p, model=model, burst_length=5.0)
    steps = 5000
    ch, _ = drive(cfg, steps, seed=11)
    n = steps * len(cfg.links)
    dropped = sum(s.dropped for s in ch.stats.values())
    # 4 sigma; bursts correlate the Gilbert-Elliott draws: variance grows by (1 + rho)/(1 - rho)
    # with rho = 1 - 1/L - p/(1-p)/L, the chain's lag-1 correlation
    if model is LossModel.BERNOULLI:
        inflate = 1.0
    else:
        rho = 1 - 1 / 5 - p / (1 - p) / 5
        inflate = (1 + rho) / (1 - rho)
    sigma = math.sqrt(p * (1 - p) * inflate / n)
    assert abs(dropped / n - p) < 4 * sigma + 1e-3


def test_gilbert_elliott_losses_come_in_bursts():
    cfg = ChannelConfig(2, ((0, 1),), dropout=0.3, model=LossModel.GILBERT_ELLIOTT,
                        burst_length=5.0)
    ch = Channel(cfg, np.random.default_rng(3))
    lost = []
    for k in range(20000):
        before = ch.stats[(0, 1)].dropped
        ch.transmit(k, ['x', 'y'], np.zeros((2, 3)))
        lost.append(ch.stats[(0, 1)].dropped > before)
    lost = np.array(lost)
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0])))[::2]
    assert runs.mean() == pytest.approx(5.0, rel=0.15)


def test_never_off_graph_never_out_of_range_and_delayed_by_whole_steps():
    pos = np.array([[0, 0, 0], [50, 0, 0], [100, 0, 0], [400, 0, 0.0]])   # 3 is out of range
    cfg = ChannelConfig(N, EDGES, comm_range=120.0, dropout=0.3, delay=0.25, dt=0.1)
    assert cfg.delay_steps == 3
    ch, got = drive(cfg, 400, seed=2, positions=pos)
    allowed = {link for link in cfg.links if np.linalg.norm(pos[link[0]] - pos[link[1]]) <= 120}
    assert got and all((s, r) in allowed for _, s, _, r in got)
    assert all(k - sent == 3 for k, _, sent, _ in got)
    assert ch.stats[(2, 3)].out_of_range == 400 and ch.stats[(2, 3)].delivered == 0
    assert all(ch.stats[link].delivered == 0 for link in cfg.links if link not in allowed)


def test_delay_rounds_up_to_at_least_one_step():
    assert ChannelConfig(2, ((0, 1),), delay=0.0, dt=0.1).delay_steps == 1
    assert ChannelConfig(2, ((0, 1),), delay=0.2, dt=0.1).delay_steps == 2
    assert ChannelConfig(2, ((0, 1),), delay=0.21, dt=0.1).delay_steps == 3


def test_deterministic_for_a_seed():
    cfg = ChannelConfig(N, EDGES, dropout=0.4, model=LossModel.GILBERT_ELLIOTT)
    assert drive(cfg, 300, 9)[1] == drive(cfg, 300, 9)[1] != drive(cfg, 300, 10)[1]


def test_bad_configs_name_the_parameter():
    with pytest.raises(ConfigError, match='dropout'):
        ChannelConfig(2, ((0, 1),), dropout=1.0)
    with pytest.raises(ConfigError, match='burst_length'):
        ChannelConfig(2, ((0, 1),), dropout=0.9, model=LossModel.GILBERT_ELLIOTT,
                      burst_length=2.0)
    with pytest.raises(ConfigError, match='edges'):
        ChannelConfig(2, ((0, 0),))
