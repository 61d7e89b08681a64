"""Consensus (eq. 40) through the core channel: agents exactly as the formation node runs them."""

import numpy as np
import pytest

from auv_common.loss import LossModel
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.channel import Channel, ChannelConfig
from auv_formation.consensus import ConsensusParams, Report, step
from auv_formation.graph import neighbours_of
from auv_formation.potential import PotentialParams
from auv_formation.smoothing import SmoothPath

DT = 0.1
BLEND = 8.0
LINE = ((0, 1), (1, 2), (2, 3))          # connected, not complete


def run(theta0, *, p=0.0, model=LossModel.BERNOULLI, edges=LINE, T=60.0, seed=1,
        cut=None, params=None):
    """Perfect-tracking vehicles on parallel 50 m-apart lines; returns theta (steps, n) and
    theta_dot (steps, n)."""
    n = len(theta0)
    params = params or ConsensusParams(potential=PotentialParams(comm_range=1e4))
    agents = []
    for k in range(n):
        start = np.array([0.0, 50.0 * k, 10.0])
        path = SmoothPath([start, start + [2000.0, 0, 0]], [0.0, 1500.0], [BLEND, BLEND])
        a = FormationAgent(AgentConfig(k, neighbours_of(edges, k), params, -BLEND), path)
        a.theta = -BLEND + theta0[k]
        agents.append(a)
    ch = Channel(ChannelConfig(n, edges, comm_range=1e4, dropout=p, model=model, dt=DT),
                 np.random.default_rng(seed))
    pos = [a.path.evaluate(a.theta).position for a in agents]
    th, rates = [], []
    for k in range(int(T / DT)):
        rx = ch.deliver(k)
        outs = []
        for i, a in enumerate(agents):
            a.receive([] if i == cut else rx[i])
            outs.append(a.step(k * 100_000_000, DT, pos[i]))
        sent = [None if i == cut else o.packet for i, o in enumerate(outs)]
        ch.transmit(k, sent, np.array([o.packet[4:7] for o in outs]))
        pos = [tuple(np.add(o.reference.pose[:3], np.multiply(o.reference.velocity[:3], DT)))
               for o in outs]
        th.append([o.theta for o in outs])
        rates.append([o.consensus.theta_dot for o in outs])
    return np.array(th), np.array(rates)


THETA0 = (0.0, -3.0, 4.0, 1.5)


def test_converges_on_a_connected_graph_without_loss():
    th, rate = run(THETA0, T=80.0)
    spread = th.max(axis=1) - th.min(axis=1)
    assert spread[0] == 7.0
    assert spread[int(40 / DT)] < 0.01 and spread[-1] < 1e-4
    assert np.allclose(rate[-1], 1.0, atol=1e-4)           # at the virtual leader's pace
    assert np.all(np.diff(spread[::50]) <= 1e-9)           # never spreads again


@pytest.mark.parametrize('model', list(LossModel))
@pytest.mark.parametrize('p', [0.3, 0.6])
def test_still_converges_with_loss(p, model):
    th, _ = run(THETA0, p=p, model=model, T=80.0)
    spread = th.max(axis=1) - th.min(axis=1)
    assert spread[int(60 / DT):].max() < 0.05


def test_deterministic_for_a_seed():
    a, _ = run(THETA0, p=0.3, T=10.0, seed=5)
    b, _ = run(THETA0, p=0.3, T=10.0, seed=5)
    c, _ = run(THETA0, p=0.3, T=10.0, seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_a_cut_off_vehicle_keeps_bounded_progress():
    params = ConsensusParams(potential=PotentialParams(comm_range=1e4), max_lead=5.0)
    th, rate = run((0.0, 0.0, 0.0, 3.0), cut=3, T=60.0, params=params)
    t = np.arange(len(th)) * DT
    # it keeps going (no deadlock) ...
    assert th[-1, 3] > th[0, 3] + 50.0
    # ... no faster than theta_dot_max, never backwards ...
    assert np.all((rate >= 0) & (rate <= params.theta_dot_max + 1e-12))
    # ... and never more than max_lead ahead of the nominal extrapolation of what it last
    # heard (its prior: everybody at theta_start at t = 0)
    assert np.all(th[:, 3] <= -BLEND + t + params.max_lead + 1e-9)
    # the others, who hear nothing from it either, stay synchronised among themselves
    assert np.ptp(th[-1, :3]) < 1e-6


def test_stale_reports_stop_steering_but_still_bound():
    p = ConsensusParams(age_limit=2.0, max_lead=1.0, tau=0.0)
    fresh = Report(theta=0.0, sent_time=9.5)
    stale = Report(theta=0.0, sent_time=5.0)
    kw = dict(theta=3.0, theta_dot_prev=1.0, t=10.0, dt=0.1, ref_position=(0, 0, 0),
              tangent=(1, 0, 0), lag=0.0)
    a = step(p, reports=[fresh], **kw)
    b = step(p, reports=[stale], **kw)
    assert a.gradient > 0 and b.gradient == 0.0
    assert a.theta_dot < 1.0
    # stale estimate: 0 + (10.1 - 5) = 5.1; theta may not pass 5.1 + max_lead
    c = step(p, reports=[stale], **{**kw, 'theta': 6.05})
    assert c.capped and c.theta_next == pytest.approx(6.1)


def test_a_lagging_vehicle_stops_its_theta():
    p = ConsensusParams(lag_tolerance=3.0, lag_stop=10.0, tau=0.0)
    kw = dict(theta=0.0, theta_dot_prev=1.0, t=0.0, dt=0.1, ref_position=(0, 0, 0),
              tangent=(1, 0, 0), reports=[])
    assert step(p, lag=2.0, **kw).theta_dot == 1.0
    assert step(p, lag=6.5, **kw).theta_dot == pytest.approx(0.5)
    assert step(p, lag=12.0, **kw).theta_dot == 0.0


def test_unknown_senders_are_ignored():
    path = SmoothPath([[0, 0, 0], [100, 0, 0]], [0, 100], [BLEND, BLEND])
    a = FormationAgent(AgentConfig(0, (1,), ConsensusParams(), -BLEND), path)
    good = [1.0, 0.0, -BLEND, 1.0, 0, 50, 0, 0, 50, 0, 0, 0, 0]
    assert a.receive([good, [7.0, *good[1:]], [0.0, *good[1:]], [1.5, *good[1:]],
                      good[:5]]) == 4
    assert set(a.reports) == {1}
