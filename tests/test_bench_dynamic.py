"""``auv-bench dynamic``'s scenarios, without flying: each kind's obstacle is where the leader
will be when it is there, drawn within the documented ranges, and the mission it makes is
valid; bad options are refused with one line."""

import numpy as np
import pytest

from auv_bench import dynamic
from auv_planner.mission import parse_mission


def _track():
    """A leader flying the base mission's leg straight at 1.5 m/s: (T,) t [s], (T, 3) [m]."""
    t = np.arange(0.0, 160.0, 0.1)
    x = np.minimum(10.0 + dynamic.SPEED * t, 250.0)
    return t, np.stack([x, np.full_like(t, 150.0), np.full_like(t, 20.0)], axis=1)


@pytest.mark.parametrize('kind', dynamic.KINDS)
@pytest.mark.parametrize('seed', range(12))
def test_the_obstacle_meets_the_leader_and_the_mission_is_valid(kind, seed):
    t, leader = _track()
    sc = dynamic.scenario(kind, seed, t, leader)
    mission = parse_mission({**dynamic.base_mission(), 'obstacles': [sc.obstacle]})
    o = mission.world.obstacles[0]
    assert not o.known

    def at(when: float) -> np.ndarray:
        return o.center_at(np.array([when]))[0]

    i = int(np.argmin(abs(t - sc.t_meet)))
    # at 45-60 % of the flight, on the leader's track, there when the leader is
    assert 0.45 * t[-1] - 0.1 <= sc.t_meet <= 0.60 * t[-1] + 0.1
    np.testing.assert_allclose(at(sc.t_meet), leader[i], atol=0.01)
    if kind in ('uncharted', 'pop-up'):
        assert not o.moving and 5.0 <= o.radius <= 8.0
        if kind == 'pop-up':
            ahead = np.linalg.norm(leader[t <= o.appear_at][-1] - leader[i])
            assert 60.0 - 0.2 <= ahead <= 120.0 + 0.2
        else:
            assert o.appear_at is None
    else:
        assert o.moving and 3.0 <= o.radius <= 5.0
        v = (at(sc.t_meet + 1.0) - at(sc.t_meet - 1.0)) / 2.0
        assert 0.5 - 1e-6 <= np.linalg.norm(v) <= 1.5 + 1e-6
        along = v @ np.array([1.0, 0.0, 0.0]) / np.linalg.norm(v)
        if kind == 'crossing':
            assert abs(along) < 1e-6                       # at right angles to the track
        else:
            assert along == pytest.approx(-np.cos(dynamic.HEAD_ON_ANGLE), abs=1e-3)


def test_the_oracle_charts_a_static_obstacle_and_drops_a_submersible():
    t, leader = _track()
    static = dynamic.scenario('pop-up', 3, t, leader)
    chart = dynamic.oracle_obstacle(static)
    assert chart is not None and chart['known'] and 'appear_at' not in chart
    mission = parse_mission({**dynamic.base_mission(), 'obstacles': [chart]})
    assert len(mission.scenario.radii) == 1              # the start-up plan goes round it
    assert dynamic.oracle_obstacle(dynamic.scenario('crossing', 3, t, leader)) is None


@pytest.mark.parametrize('argv, key', [(['--kinds', 'sideways'], '--kinds'),
                                       (['--seeds', '0'], '--seeds'),
                                       (['--first-seed', '-1'], '--first-seed'),
                                       (['--graph', '-1'], '--graph')])
def test_bad_options_are_one_line_and_exit_2(argv, key, capsys):
    assert dynamic.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0]


def test_a_graph_flight_is_set_beside_the_twins_and_judged():
    twin = dynamic.Outcome('crossing', 'full', 0, True, 176.5, 10.361, 19.8, True, 2, 2,
                           end_step=1765, decided=[('auv0', 40.2), ('auv0', 61.0)])
    replans = [{'vehicle': 'auv0', 'at_s': 40.2, 'cpu_s': 0.012, 'wall_s': 0.020},
               {'vehicle': 'auv0', 'at_s': 61.0, 'cpu_s': 0.150, 'wall_s': 0.160}]
    same = dynamic.graph_row(twin, {'steps': 1766, 'outcome': 'completed', 'replans': replans,
                                    'min_clearance_m': 10.3610004})
    assert same['same'] and same['graph_end_step'] == 1765
    assert same['graph_cpu_s'] == [0.012, 0.150]
    late = dynamic.graph_row(twin, {'steps': 1767, 'replans': replans,
                                    'min_clearance_m': 10.361})
    other = dynamic.graph_row(twin, {'steps': 1766, 'replans': replans[:1],
                                     'min_clearance_m': 10.361})
    closer = dynamic.graph_row(twin, {'steps': 1766, 'replans': replans,
                                      'min_clearance_m': 10.2})
    assert not (late['same'] or other['same'] or closer['same'])
    judged = {t['target']: t for t in dynamic.targets({}, [same, late])}
    cpu = judged['graph: planner CPU per re-plan <= 0.1 s at p95']
    assert not cpu['ok'] and cpu['value'] > 0.1                   # one re-plan of two at 0.15
    agree = judged['graph: flies what the twin flies (end step, decisions, clearance)']
    assert (agree['value'], agree['of'], agree['ok']) == (1, 2, False)
    assert '| crossing | 0 | 1765 / 1765 | 2 | 10.361 / 10.361 | 150 | 160 | yes |' in \
        dynamic.graph_table([same])
