"""The mission's ``sonar:`` block: defaults, every key read, every bad value refused with one
line naming its key and the value, and a rate off the step grid refused."""

import copy
from pathlib import Path

import pytest

from auv_common.sonarspec import SonarSpec
from auv_planner.errors import ScenarioError
from auv_planner.mission import parse_mission

BASE = {
    'name': 'sonar', 'bounds': {'min': [0, 0, 0], 'max': [500, 500, 500]},
    'safety_distance': 5.0,
    'obstacles': [{'center': [250, 250, 250], 'radius': 20, 'known': False}],
    'goal': [490, 490, 490],
    'vehicles': [{'name': 'auv0', 'start': [10, 10, 10]}],
}


def with_sonar(block):
    data = copy.deepcopy(BASE)
    data['sonar'] = block
    return data


def test_no_block_no_sonar_and_an_empty_block_every_default():
    assert parse_mission(BASE).sonar is None
    for empty in ({}, None):
        s = parse_mission(with_sonar(empty)).sonar
        assert s == SonarSpec(120.0, (130.0, 20.0), 2.0, 0.5, 0.5, 0.9, 0.05)


def test_every_key_is_read():
    s = parse_mission(with_sonar({'range': 80, 'fov': [90, 10], 'rate': 5, 'range_noise': 1,
                                  'bearing_noise': 0.2, 'detection_probability': 1,
                                  'false_alarm_rate': 0})).sonar
    assert s == SonarSpec(80.0, (90.0, 10.0), 5.0, 1.0, 0.2, 1.0, 0.0)
    assert isinstance(s.range_m, float) and isinstance(s.fov_deg, tuple)


BAD = [
    ({'range': 0}, 'sonar.range', '0'),
    ({'range': -5.0}, 'sonar.range', '-5.0'),
    ({'range': 'far'}, 'sonar.range', "'far'"),
    ({'range': float('nan')}, 'sonar.range', 'nan'),
    ({'fov': [130]}, 'sonar.fov', '[130]'),
    ({'fov': [0, 20]}, 'sonar.fov', '0'),
    ({'fov': [400, 20]}, 'sonar.fov', '400'),
    ({'fov': [130, 190]}, 'sonar.fov', '190'),
    ({'fov': 'wide'}, 'sonar.fov', "'wide'"),
    ({'rate': 0}, 'sonar.rate', '0'),
    ({'rate': 3.0}, 'sonar.rate', '3.0'),          # 1/3 s is not a whole number of 0.1 s
    ({'rate': 20.0}, 'sonar.rate', '20.0'),        # faster than a ping per step
    ({'range_noise': -0.1}, 'sonar.range_noise', '-0.1'),
    ({'bearing_noise': -1}, 'sonar.bearing_noise', '-1'),
    ({'detection_probability': 1.5}, 'sonar.detection_probability', '1.5'),
    ({'detection_probability': True}, 'sonar.detection_probability', 'True'),
    ({'false_alarm_rate': -0.01}, 'sonar.false_alarm_rate', '-0.01'),
    ({'beams': 256}, 'sonar.beams', None),
    ([120.0], 'sonar', '[120.0]'),
]


@pytest.mark.parametrize(('block', 'key', 'shown'), BAD, ids=[str(b[0]) for b in BAD])
def test_a_bad_value_is_one_line_naming_its_key_and_value(block, key, shown):
    with pytest.raises(ScenarioError) as err:
        parse_mission(with_sonar(block))
    assert err.value.key == key, str(err.value)
    msg = str(err.value)
    assert '\n' not in msg and msg.startswith(f'{key}:'), msg
    if shown is not None:
        assert shown in msg, msg


def test_the_rate_must_fit_the_step_of_the_mission():
    data = with_sonar({'rate': 4.0})
    with pytest.raises(ScenarioError, match=r'sonar\.rate: .*whole number of steps of 0\.1 s'):
        parse_mission(data)
    data['timing'] = {'dt': 0.05}
    assert parse_mission(data).sonar.steps_between(0.05) == 5


def test_auv_mission_refuses_a_bad_sonar_with_one_line_and_exit_2(tmp_path, monkeypatch, capfd):
    from entrypoints import mission_refusal

    bad = with_sonar({'detection_probability': 2.0})
    line = mission_refusal(bad, tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert 'sonar.detection_probability' in line and '2.0' in line, line


def test_the_example_moving_world_passes_the_validators():
    from auv_planner.mission import load_mission

    root = Path(__file__).resolve().parents[2]
    m = load_mission(root / 'auv_bringup' / 'config' / 'example-moving-world.yaml')
    assert m.sonar == SonarSpec()
    kinds = [(o.known, o.moving, o.appear_at is not None) for o in m.world.obstacles]
    assert kinds == [(True, False, False), (True, False, False), (False, False, False),
                     (False, False, True), (False, True, False), (False, True, False)]
    assert len(m.scenario.radii) == 2              # the planner's chart: the static known two
