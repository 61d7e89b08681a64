"""The mission's ``navigation:`` block: absent is None, empty is every default with the seabed
and the station from the bounds, every bad value is one line naming its path, and ranging
needs the acoustic channel."""

import copy

import pytest

from auv_common.navspec import NavigationSpec, NavModel
from auv_planner.errors import ScenarioError
from auv_planner.mission import parse_mission

BASE = {
    'name': 'navigation', 'bounds': {'min': [0, 0, 0], 'max': [500, 400, 300]},
    'safety_distance': 5.0,
    'goal': [490, 390, 290],
    'vehicles': [{'name': 'auv0', 'start': [10, 10, 10]}],
}


def with_navigation(block, **extra):
    data = copy.deepcopy(BASE)
    data['navigation'] = block
    data.update(extra)
    return data


def test_no_block_no_navigation_and_an_empty_block_every_default_on_the_bounds():
    assert parse_mission(BASE).navigation is None
    for empty in ({}, None):
        nav = parse_mission(with_navigation(empty)).navigation
        assert nav == NavigationSpec.from_mission({}, 0.1, bounds=([0, 0, 0], [500, 400, 300]))
        assert nav.model is NavModel.TRUTH and nav.seabed == 300.0
        assert nav.usbl.position == (250.0, 200.0, 0.0)


def test_the_block_is_read_with_the_mission_s_step():
    nav = parse_mission(with_navigation(
        {'model': 'ins-dvl', 'seabed': 250, 'sensors': {'imu': {'rate': 20.0}}},
        timing={'dt': 0.05})).navigation
    assert nav.active and nav.seabed == 250.0 and nav.steps_between(0.05, 'imu') == 1


BAD = [
    ({'model': 'gps'}, 'navigation.model', "'gps'"),
    ({'fixes': ['usbl', 'lbl']}, 'navigation.fixes', "'lbl'"),
    ({'usbl': {'period': 0.15}}, 'navigation.usbl.period', '0.15'),
    ({'usbl': {'position': [0, 0]}}, 'navigation.usbl.position', '[0, 0]'),
    ({'seabed': -1}, 'navigation.seabed', '-1'),
    ({'sensors': {'dvl': {'rate': 3.0}}}, 'navigation.sensors.dvl.rate', '3.0'),
    ({'sensors': {'imu': {'gyro_bias_tau': 0}}}, 'navigation.sensors.imu.gyro_bias_tau', '0'),
    ({'sensors': {'depth': {'noise': 'small'}}}, 'navigation.sensors.depth.noise', "'small'"),
    ({'sensors': {'sonar': {}}}, 'navigation.sensors.sonar', None),
    ({'filter': 'ekf'}, 'navigation.filter', None),
    ('ins-dvl', 'navigation', "'ins-dvl'"),
]


@pytest.mark.parametrize(('block', 'key', 'shown'), BAD, ids=[str(b[0]) for b in BAD])
def test_a_bad_value_is_one_line_naming_its_key_and_value(block, key, shown):
    with pytest.raises(ScenarioError) as err:
        parse_mission(with_navigation(block))
    assert err.value.key == key, str(err.value)
    msg = str(err.value)
    assert '\n' not in msg and msg.startswith(f'{key}:'), msg
    if shown is not None:
        assert shown in msg, msg


def test_ranging_needs_the_acoustic_channel():
    block = {'model': 'ins-dvl', 'fixes': ['usbl', 'ranging']}
    with pytest.raises(ScenarioError, match=r"^navigation\.fixes: ranging needs comms\.model: "
                                            r"acoustic \(the model is bernoulli\)"):
        parse_mission(with_navigation(block))
    acoustic = parse_mission(with_navigation(block, comms={'model': 'acoustic'}))
    assert acoustic.navigation.fixes == ('usbl', 'ranging')
    assert parse_mission(with_navigation({'fixes': ['usbl']})).navigation.fixes == ('usbl',)


def test_auv_mission_refuses_a_bad_navigation_with_one_line_and_exit_2(tmp_path, monkeypatch,
                                                                       capfd):
    from entrypoints import mission_refusal

    bad = with_navigation({'sensors': {'imu': {'rate': 7.0}}})
    line = mission_refusal(bad, tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert 'navigation.sensors.imu.rate' in line and '7.0' in line, line


def two_vehicles(fixes, navigation=None, model='acoustic'):
    data = copy.deepcopy(BASE)
    data['vehicles'] = [{'name': 'auv0', 'start': [10, 10, 10]},
                        {'name': 'auv1', 'start': [30, 10, 10], 'offset': [-20, 0, 0],
                         'fixes': fixes}]
    data['comms'] = {'model': model}
    if navigation is not None:
        data['navigation'] = navigation
    return data


def test_a_vehicle_may_have_fixes_of_its_own():
    m = parse_mission(two_vehicles(['ranging'], {'model': 'ins-dvl', 'fixes': ['usbl']}))
    assert m.navigation_of(0).fixes == ('usbl',)
    assert m.navigation_of(1).fixes == ('ranging',)
    assert m.navigation_of(1).usbl == m.navigation.usbl


@pytest.mark.parametrize(('fixes', 'navigation', 'model', 'problem'), [
    (['ranging'], None, 'acoustic', 'needs a navigation: block'),
    (['ranging'], {'model': 'truth'}, 'acoustic', 'needs a navigation: block'),
    (['ranging'], {'model': 'ins-dvl', 'fixes': []}, 'bernoulli', 'ranging needs comms.model'),
    (['gps'], {'model': 'ins-dvl'}, 'acoustic', 'distinct fixes'),
    (['usbl', 'usbl'], {'model': 'ins-dvl'}, 'acoustic', 'distinct fixes'),
    ('usbl', {'model': 'ins-dvl'}, 'acoustic', 'distinct fixes'),
])
def test_bad_vehicle_fixes_are_refused_naming_the_vehicle(fixes, navigation, model, problem):
    with pytest.raises(ScenarioError) as err:
        parse_mission(two_vehicles(fixes, navigation, model))
    assert err.value.key == 'vehicles[1].fixes' and problem in str(err.value), str(err.value)


def test_re_planning_is_on_by_default_with_a_sonar_and_needs_one():
    assert not parse_mission(BASE).replan.replan_enabled
    with_sonar = parse_mission({**copy.deepcopy(BASE), 'sonar': {}}).replan
    assert with_sonar.replan_enabled and with_sonar.reactive_enabled
    blind = parse_mission({**copy.deepcopy(BASE), 'sonar': {},
                           'replan': {'enabled': False}, 'reactive': {'enabled': False}}).replan
    assert not blind.replan_enabled and not blind.reactive_enabled
    for block in ('replan', 'reactive'):
        with pytest.raises(ScenarioError) as err:
            parse_mission({**copy.deepcopy(BASE), block: {'enabled': True}})
        assert err.value.key == f'{block}.enabled' and 'needs a sonar' in str(err.value)
    with pytest.raises(ScenarioError) as err:
        parse_mission({**copy.deepcopy(BASE), 'sonar': {}, 'replan': {'budget': 0.05}})
    assert err.value.key == 'replan.budget', str(err.value)
