"""Consensus (eq. 40) through the core channel: agents exactly as the formation node runs them.

Vehicles track perfectly except where a test makes one slow (a lag) or holds one; what each
knows of the others is only what the channel delivered.
"""

import math

import numpy as np
import pytest

from auv_common.comms import ChannelModel, LossModel
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.channel import Channel, ChannelConfig, Verdict
from auv_formation.consensus import ConsensusParams, Estimate, Report, extrapolate, step
from auv_formation.graph import neighbours_of
from auv_formation.packets import Packet, decode, encode
from auv_formation.potential import PotentialParams
from auv_formation.smoothing import SmoothPath

DT = 0.1
BLEND = 8.0
LINE = ((0, 1), (1, 2), (2, 3))          # connected, not complete
PARAMS = ConsensusParams(potential=PotentialParams(comm_range=1e4))


def lines(n: int) -> dict[int, SmoothPath]:
    """Parallel straight paths 50 m apart, 1.5 m/s nominal."""
    out = {}
    for k in range(n):
        start = np.array([0.0, 50.0 * k, 10.0])
        out[k] = SmoothPath([start, start + [3000.0, 0, 0]], [0.0, 2000.0], [BLEND, BLEND])
    return out


def run(theta0, *, p=0.0, model=ChannelModel.BERNOULLI, edges=LINE, T=60.0, seed=1,
        cut=None, params=PARAMS, slow=None, hold=None, noise=None):
    """Returns theta (steps, n) and theta_dot (steps, n). ``cut``: a vehicle that neither
    sends nor hears; ``slow``: (vehicle, speed ratio) that vehicle's position lags its
    reference as a vehicle that can fly only that fraction of the nominal speed;
    ``hold``: (vehicle, first step, last step) of a hold; ``noise``: (sigma [m], told) every
    vehicle believes its position with that white noise, and is told its covariance or not."""
    n = len(theta0)
    paths = lines(n)
    agents = []
    for k in range(n):
        nb = neighbours_of(edges, k)
        a = FormationAgent(AgentConfig(k, nb, params, -BLEND),
                           {i: paths[i] for i in (k, *nb)}, DT)
        a.theta = -BLEND + theta0[k]
        agents.append(a)
    ch = Channel(ChannelConfig(n, edges, comm_range=1e4, dropout=p, model=model, dt=DT,
                               period=DT),
                 np.random.default_rng(seed))
    pos = [np.array(a.path.evaluate(a.theta).position) for a in agents]
    belief = np.random.default_rng(seed + 1)
    th, rates = [], []
    for k in range(int(T / DT)):
        rx = ch.deliver(k)
        outs = []
        for i, a in enumerate(agents):
            for rec in ([] if i == cut else rx[i]):
                if rec.verdict is Verdict.PACKET:
                    a.receive(decode(rec.payload))
            holding = hold is not None and i == hold[0] and hold[1] <= k <= hold[2]
            seen, cov = pos[i], None
            if noise is not None:
                seen = pos[i] + belief.normal(0.0, noise[0], 3)
                cov = np.eye(3) * noise[0] ** 2 if noise[1] else None
            outs.append(a.step(k, seen, holding=holding, covariance=cov))
        sent = {i: encode(o.packet) for i, o in enumerate(outs) if i != cut}
        ch.transmit(k, sent, {i: o.packet.position for i, o in enumerate(outs) if i != cut})
        for i, o in enumerate(outs):
            v = np.array(o.reference.velocity[:3])
            if slow is not None and i == slow[0]:
                v = v * min(1.0, slow[1] / max(np.linalg.norm(v) / 1.5, 1e-9))
            pos[i] = pos[i] + v * DT if slow is not None and i == slow[0] else \
                np.array(o.reference.pose[:3]) + v * DT
        th.append([o.theta for o in outs])
        rates.append([o.consensus.theta_dot for o in outs])
    return np.array(th), np.array(rates)


THETA0 = (0.0, -3.0, 4.0, 1.5)


def test_converges_on_a_connected_graph_without_loss():
    # a 7 s spread is far more than a fault leaves: the accel limit (0.033 s/s^2 of theta
    # rate) makes closing it take a couple of minutes
    th, rate = run(THETA0, T=180.0)
    spread = th.max(axis=1) - th.min(axis=1)
    assert spread[0] == 7.0
    assert spread[int(160 / DT)] < 0.05 and spread[-1] < 1e-3
    assert np.allclose(rate[-1], 1.0, atol=1e-3)           # at the virtual leader's pace


@pytest.mark.parametrize('model', [ChannelModel.BERNOULLI, ChannelModel.GILBERT_ELLIOTT])
@pytest.mark.parametrize('p', [0.3, 0.6])
def test_still_converges_with_loss(p, model):
    th, _ = run(THETA0, p=p, model=model, T=180.0)
    spread = th.max(axis=1) - th.min(axis=1)
    assert spread[int(170 / DT):].max() < 0.1


def test_deterministic_for_a_seed():
    a, _ = run(THETA0, p=0.3, T=10.0, seed=5)
    b, _ = run(THETA0, p=0.3, T=10.0, seed=5)
    c, _ = run(THETA0, p=0.3, T=10.0, seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_a_slow_vehicle_slows_the_others_through_its_reports():
    # vehicle 2 can fly 60 % of the nominal speed from the start: the others' theta follows
    th, rate = run((0.0,) * 4, slow=(2, 0.6), T=120.0)
    late = slice(int(80 / DT), None)
    assert np.all(rate[late] < 0.8)                        # everybody slowed, not just 2
    assert np.ptp(th[-1]) < 3.0                            # and they stay together


def test_without_the_channel_a_slow_vehicle_is_left_behind():
    # the ablation: dropout 1, nothing arrives; the others fly the plan, 2 falls behind
    th, rate = run((0.0,) * 4, slow=(2, 0.6), p=1.0, T=120.0)
    assert np.allclose(rate[-1, [0, 1, 3]], 1.0, atol=1e-6)
    assert th[-1, 0] - th[-1, 2] > 30.0


def test_a_noisy_belief_slows_the_fleet_only_when_its_spread_is_not_known():
    # the control: a belief noisy by 1.5 m and counted at face value reads as a lag (a lag
    # is clipped at 0), every report is biased behind, and the rate gain carries the bias
    # to the whole fleet; told its covariance, a vehicle takes its spread off the lag
    late = slice(int(40 / DT), None)
    _, blind = run((0.0,) * 4, noise=(1.5, False), T=100.0)
    th, told = run((0.0,) * 4, noise=(1.5, True), T=100.0)
    assert blind[late].mean() < 0.9
    assert told[late].mean() == pytest.approx(1.0, abs=0.01)
    assert np.ptp(th[-1]) < 1.0                           # and still together


COMPLETE = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))


def test_a_hold_stops_the_holder_and_the_others_wait():
    # the hold starts at t = 30 s, past the start blend, where the path speed is 1.5 m/s
    th, rate = run((0.0,) * 4, hold=(0, 300, 1300), T=120.0, edges=COMPLETE)
    assert rate[int(80 / DT):, 0] == pytest.approx(0.0, abs=1e-9)      # it stopped ...
    braking = PARAMS.accel_max / 1.5 * DT                               # ... no harder than
    assert np.all(np.diff(rate[300:700, 0]) >= -braking - 1e-12)        # the hull can
    assert rate[int(80 / DT):, 1:] == pytest.approx(0.0, abs=1e-9)      # the others too,
    lead = th[-1, 1:] - th[-1, 0]
    assert np.all((lead > 0) & (lead <= PARAMS.max_lead + 1.5))         # just ahead of it


def test_a_cut_off_vehicle_keeps_bounded_progress_and_the_others_drop_it():
    th, rate = run((0.0, 0.0, 0.0, 3.0), cut=3, T=60.0)
    assert th[-1, 3] > th[0, 3] + 50.0                     # it keeps going (no deadlock)
    assert np.all((rate >= 0) & (rate <= PARAMS.theta_dot_max + 1e-12))
    assert np.ptp(th[-1, :3]) < 1e-5                       # the others stay together
    # once its last report (the shared start) is older than age_limit, it no longer counts
    assert np.allclose(rate[int((PARAMS.age_limit + 20) / DT):, :3], 1.0, atol=1e-6)


def test_extrapolation_follows_the_reported_rate_and_relaxes_to_the_plan():
    r = Report(theta=10.0, theta_dot=0.5, sent_time=20.0)
    assert extrapolate(r, 20.0, 5.0) == 10.0
    assert extrapolate(r, 20.1, 5.0) == pytest.approx(10.0 + 0.05, abs=1e-3)
    # long after: nominal pace, with the lost progress of the slow start kept
    assert extrapolate(r, 70.0, 5.0) == pytest.approx(10.0 + 50.0 - 0.5 * 5.0, abs=1e-3)
    held = Report(theta=10.0, theta_dot=0.0, sent_time=20.0, holding=True)
    assert extrapolate(held, 100.0, 5.0) == 10.0          # holding: it stays put


def test_stale_reports_neither_steer_nor_bound():
    p = ConsensusParams(age_limit=2.0, max_lead=1.0, tau=0.0)
    kw = dict(theta=3.0, theta_dot_prev=1.0, dt=0.1, ref_position=(0, 0, 0),
              tangent=(1, 0, 0), lag=0.0)
    a = step(p, estimates=[Estimate(0.5, 0.6, None)], **kw)
    assert a.gradient > 0 and a.theta_dot < 1.0 and a.capped
    b = step(p, estimates=[], **kw)                        # what a stale report becomes
    assert b.gradient == 0.0 and b.theta_dot == 1.0 and not b.capped


def test_a_lagging_vehicle_slows_its_theta():
    p = ConsensusParams(lag_tolerance=3.0, lag_stop=10.0, tau=0.0, accel_max=1e6)
    kw = dict(theta=0.0, theta_dot_prev=1.0, dt=0.1, ref_position=(0, 0, 0),
              tangent=(1, 0, 0), estimates=[])
    assert step(p, lag=2.0, **kw).theta_dot == 1.0
    assert step(p, lag=6.5, **kw).theta_dot == pytest.approx(0.5)
    assert step(p, lag=12.0, **kw).theta_dot == 0.0


def test_unknown_senders_are_ignored():
    paths = lines(2)
    a = FormationAgent(AgentConfig(0, (1,), PARAMS, -BLEND), paths, DT)
    good = Packet(1, 5, -BLEND, 1.0, (0.0, 50.0, 10.0))
    assert a.receive(good) and not a.receive(Packet(7, 5, -BLEND, 1.0, (0.0, 0.0, 0.0)))
    assert not a.receive(Packet(0, 5, -BLEND, 1.0, (0.0, 0.0, 0.0)))   # itself
    assert set(a.reports) == {1} and a.ignored == 2


def test_a_packet_survives_its_encoding_to_float32_precision():
    p = Packet(2, 123456, 654.321, 0.8765, (123.456, 234.567, 345.678), flags=1)
    q = decode(encode(p))
    assert (q.sender, q.sent_step, q.flags) == (2, 123456, 1)
    assert q.theta == pytest.approx(p.theta, abs=1e-4)
    assert q.theta_dot == pytest.approx(p.theta_dot, abs=1e-4)
    assert max(abs(a - b) for a, b in zip(q.position, p.position, strict=True)) < 1e-4
    assert not math.isnan(q.theta)


def test_loss_law_names_round_trip():
    assert [m.value for m in LossModel] == LossModel.names()
