"""Moving, pop-up and uncharted obstacles in mission files: good ones load into the world, the
planner keeps the static chart, and every bad value is refused naming its key."""

import copy
from pathlib import Path

import numpy as np
import pytest
from doctools import with_value
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_planner.errors import ScenarioError
from auv_planner.mission import MAX_OBSTACLE_SPEED, load_mission, parse_mission

# the issue's example, with a horizon that keeps the drifting obstacle inside the bounds
GOOD = {
    'name': 'moving', 'bounds': {'min': [0, 0, 0], 'max': [500, 500, 500]},
    'safety_distance': 5.0,
    'obstacles': [
        {'center': [100, 100, 95], 'radius': 30},
        {'center': [250, 245, 255], 'radius': 20, 'known': False},
        {'center': [300, 300, 300], 'radius': 15, 'appear_at': 200.0},
        {'center': [50, 400, 200], 'radius': 10, 'velocity': [1.0, -1.0, 0.0]},
        {'radius': 12, 'track': [[0.0, [0, 300, 100]], [400.0, [500, 300, 100]]]},
    ],
    'goal': [490, 490, 490],
    'vehicles': [{'name': 'auv0', 'start': [10, 10, 10]},
                 {'name': 'auv1', 'start': [19, 1, 10], 'offset': [9, -9, 0]}],
    'timing': {'max_time': 300.0},
}


def variant(path: str, value):
    """GOOD with the dotted ``path`` set to ``value`` (KeyError: the key removed)."""
    return with_value(GOOD, path, value)


def with_obstacles(*entries):
    data = copy.deepcopy(GOOD)
    data['obstacles'] = list(entries)
    return data


def test_the_issues_obstacles_load_into_the_world_and_the_planner_keeps_the_chart():
    m = parse_mission(GOOD)
    world = m.world
    assert len(world) == 5
    assert [o.known for o in world.obstacles] == [True, False, False, False, False]
    assert [o.moving for o in world.obstacles] == [False, False, False, True, True]
    assert world.obstacles[2].appear_at == 200.0
    np.testing.assert_allclose(world.obstacles[3].center_at(100.0), [[150, 300, 200]])
    np.testing.assert_allclose(world.obstacles[4].center_at(500.0), [[500, 300, 100]])
    # the planner's view is unchanged: only the static charted sphere
    np.testing.assert_allclose(m.scenario.centers, [[100, 100, 95]])
    np.testing.assert_allclose(m.scenario.radii, [30])
    assert m.world.chart().obstacles == (world.obstacles[0],)


def test_known_true_charts_a_moving_obstacle_without_giving_it_to_the_planner():
    m = parse_mission(variant('obstacles.3.known', True))
    assert m.world.chart().obstacles == (m.world.obstacles[0], m.world.obstacles[3])
    assert m.scenario.n_obstacles == 1
    m = parse_mission(variant('obstacles.0.known', False))
    assert m.scenario.n_obstacles == 0 and not m.world.obstacles[0].known


def test_a_mission_without_the_new_keys_parses_as_before():
    plain = with_obstacles({'center': [100, 100, 95], 'radius': 30},
                           {'center': [300, 200, 250], 'radius': 25})
    m = parse_mission(plain)
    np.testing.assert_array_equal(m.scenario.centers, [[100, 100, 95], [300, 200, 250]])
    np.testing.assert_array_equal(m.scenario.radii, [30, 25])
    assert all(o.charted_static for o in m.world.obstacles)


def test_a_shipped_mission_holds_a_static_charted_world():
    path = Path(__file__).parents[2] / 'auv_bringup' / 'missions' / 'paper-rich-same-source.yaml'
    m = load_mission(path)
    centers, radii = m.world.static_pair()
    np.testing.assert_array_equal(centers, m.scenario.centers)
    np.testing.assert_array_equal(radii, m.scenario.radii)
    assert len(m.world) == m.scenario.n_obstacles == 12


def test_a_popup_over_a_start_is_allowed_once_the_fleet_has_left():
    m = parse_mission(variant('obstacles.2.center', [12, 12, 12]))
    assert m.world.obstacles[2].appear_at == 200.0


def test_the_static_check_names_the_files_entry_behind_uncharted_ones():
    data = with_obstacles({'center': [400, 100, 100], 'radius': 10, 'known': False},
                          {'center': [10, 10, 30], 'radius': 18})
    with pytest.raises(ScenarioError) as err:
        parse_mission(data)
    assert err.value.key == 'vehicles[0].start' and 'obstacles[1]' in str(err.value)


BAD = [
    ('radius zero', variant('obstacles.1.radius', 0), 'obstacles[1].radius'),
    ('radius negative on a track', variant('obstacles.4.radius', -3), 'obstacles[4].radius'),
    ('center beside track', variant('obstacles.4.center', [0, 300, 100]), 'obstacles[4].track'),
    ('neither center nor track', variant('obstacles.2.center', KeyError),
     'obstacles[2].center'),
    ('velocity beside track', variant('obstacles.4.velocity', [1, 0, 0]),
     'obstacles[4].velocity'),
    ('one track point', variant('obstacles.4.track', [[0.0, [0, 300, 100]]]),
     'obstacles[4].track'),
    ('track not a list', variant('obstacles.4.track', 'east'), 'obstacles[4].track'),
    ('track times equal', variant('obstacles.4.track', [[5.0, [0, 300, 100]],
                                                        [5.0, [100, 300, 100]]]),
     'obstacles[4].track[1][0]'),
    ('track times decreasing', variant('obstacles.4.track', [[50.0, [0, 300, 100]],
                                                             [10.0, [10, 300, 100]]]),
     'obstacles[4].track[1][0]'),
    ('track time negative', variant('obstacles.4.track', [[-1.0, [0, 300, 100]],
                                                          [10.0, [10, 300, 100]]]),
     'obstacles[4].track[0][0]'),
    ('track point malformed', variant('obstacles.4.track', [[0.0, [0, 300]],
                                                            [10.0, [10, 300, 100]]]),
     'obstacles[4].track[0][1]'),
    ('track point not a pair', variant('obstacles.4.track', [[0.0, 0, 300, 100],
                                                             [10.0, [10, 300, 100]]]),
     'obstacles[4].track[0]'),
    ('known not a bool', variant('obstacles.1.known', 'yes'), 'obstacles[1].known'),
    ('known null', variant('obstacles.1.known', None), 'obstacles[1].known'),
    ('appear_at negative', variant('obstacles.2.appear_at', -1.0), 'obstacles[2].appear_at'),
    ('appear_at after the end', variant('obstacles.2.appear_at', 300.0),
     'obstacles[2].appear_at'),
    ('velocity malformed', variant('obstacles.3.velocity', [1, 0]), 'obstacles[3].velocity'),
    ('unknown key', variant('obstacles.2.speed', 1.0), 'obstacles[2].speed'),
    ('velocity too fast', variant('obstacles.3.velocity', [3.0, 1.0, 0.0]),
     'obstacles[3].velocity'),
    ('track too fast', variant('obstacles.4.track', [[0.0, [0, 300, 100]],
                                                     [100.0, [400, 300, 100]]]),
     'obstacles[4].track'),
    ('velocity leaves the bounds', variant('obstacles.3.velocity', [-1.0, 0.0, 0.0]),
     'obstacles[3].velocity'),
    ('velocity leaves by the horizon', variant('timing.max_time', 1500.0),
     'obstacles[3].velocity'),
    ('track leaves the bounds', variant('obstacles.4.track', [[0.0, [0, 300, 100]],
                                                              [250.0, [510, 300, 100]]]),
     'obstacles[4].track'),
    ('uncharted outside the bounds', variant('obstacles.1.center', [250, 245, 600]),
     'obstacles[1].center'),
    ('uncharted over a start', variant('obstacles.1.center', [25, 15, 10]),
     'obstacles[1].center'),
    ('drifter over a start at t = 0', with_obstacles(
        {'center': [10, 22, 10], 'radius': 10, 'velocity': [0.5, 0.5, 0.0]}),
     'obstacles[0].center'),
    ('track over a start at t = 0', variant('obstacles.4.track', [[0.0, [20, 10, 10]],
                                                                  [400.0, [500, 10, 10]]]),
     'obstacles[4].track'),
    ('popup at t = 0 over a start', with_obstacles(
        {'center': [10, 10, 30], 'radius': 18, 'appear_at': 0.0}), 'obstacles[0].center'),
    ('track through a goal slot', variant('obstacles.4.track', [[0.0, [300, 490, 490]],
                                                                [250.0, [499, 481, 490]]]),
     'obstacles[4].track'),
    ('popup on a goal slot', variant('obstacles.2.center', [480, 480, 490]),
     'obstacles[2].center'),
]


@pytest.mark.parametrize(('case', 'data', 'key'), BAD, ids=[b[0] for b in BAD])
def test_bad_obstacle_names_the_key(case, data, key):
    with pytest.raises(ScenarioError) as err:
        parse_mission(data)
    assert err.value.key == key, (case, str(err.value))
    assert '\n' not in str(err.value)


def test_the_messages_say_what_and_when():
    with pytest.raises(ScenarioError, match=r"vehicles\[1\]'s goal slot .* at t = 2\d\d\.\d s"):
        parse_mission(variant('obstacles.4.track', [[0.0, [300, 490, 490]],
                                                    [250.0, [499, 481, 490]]]))
    with pytest.raises(ScenarioError, match=rf'faster than {MAX_OBSTACLE_SPEED:g} m/s .*3\.16'):
        parse_mission(variant('obstacles.3.velocity', [3.0, 1.0, 0.0]))
    with pytest.raises(ScenarioError, match=r'vehicles\[1\]\.start at t = 0 s'):
        parse_mission(variant('obstacles.1.center', [25, 3, 10]))
    with pytest.raises(ScenarioError, match=r'leaves the bounds .* at t = 50\.0 s'):
        parse_mission(variant('obstacles.3.velocity', [-1.0, 0.0, 0.0]))
    with pytest.raises(ScenarioError, match=r'leaves the bounds .* at t = 245\.1 s'):
        parse_mission(variant('obstacles.4.track', [[0.0, [0, 300, 100]],
                                                    [250.0, [510, 300, 100]]]))


def test_scenario_files_keep_static_obstacles_only():
    from auv_planner.scenario import parse_scenario
    data = {'bounds': GOOD['bounds'], 'safety_distance': 5.0, 'start': [10, 10, 10],
            'goal': [490, 490, 490],
            'obstacles': [{'center': [250, 245, 255], 'radius': 20, 'known': False}]}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    assert err.value.key == 'obstacles[0].known'


def test_auv_mission_refuses_a_bad_obstacle_with_one_line(tmp_path, monkeypatch, capfd):
    from entrypoints import mission_refusal

    bad = variant('obstacles.3.velocity', [4.0, 0.0, 0.0])
    line = mission_refusal(bad, tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert 'obstacles[3].velocity' in line and '4.0' in line, line


@settings(max_examples=40, deadline=None)
@given(vx=st.floats(-3.0, 3.0), vy=st.floats(-3.0, 3.0))
def test_a_drifter_is_accepted_exactly_when_slow_enough_and_inside(vx, vy):
    # its path stays at 200 m depth, far from every start and goal slot: only speed and
    # bounds can refuse it
    data = variant('obstacles.3.velocity', [vx, vy, 0.0])
    end = np.array([50 + 300 * vx, 400 + 300 * vy])
    fine = (np.linalg.norm([vx, vy, 0.0]) <= MAX_OBSTACLE_SPEED
            and np.all((end >= 0) & (end <= 500)))
    try:
        m = parse_mission(data)
    except ScenarioError as exc:
        assert not fine and exc.key == 'obstacles[3].velocity', exc.problem
    else:
        assert fine
        assert m.world.obstacles[3].moving == (vx != 0 or vy != 0)
