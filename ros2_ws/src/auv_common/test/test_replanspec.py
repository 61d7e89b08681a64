"""The mission's ``replan:`` and ``reactive:`` blocks: defaults that follow the sonar, every key
read, every bad value refused with one line naming its key and the value, the budget on the
step grid, and the flat ROS parameters both ways."""

import pytest

from auv_common.errors import ParameterError
from auv_common.replanspec import KEYS, ReplanSpec

EVERY = {'replan': {'enabled': False, 'budget': 3.0, 'horizon': 45},
         'reactive': {'enabled': True, 'manoeuvre_time': 5, 'margin': 2.0, 'max_speed': 1.8,
                      'horizon': 20.0, 'headings': 24, 'speeds': 3}}


def test_both_blocks_default_on_with_a_sonar_and_off_without():
    on = ReplanSpec.from_mission(None, None, 0.1, has_sonar=True)
    off = ReplanSpec.from_mission(None, None, 0.1, has_sonar=False)
    assert on.replan_enabled and on.reactive_enabled
    assert not (off.replan_enabled or off.reactive_enabled)
    assert on == ReplanSpec(True, 2.0, 60.0, True, 8.0, 1.0, 2.0, 30.0, 36, 4)
    # an explicit value wins over the sonar's default, either way
    assert not ReplanSpec.from_mission({'enabled': False}, {}, 0.1, True).replan_enabled
    assert ReplanSpec.from_mission(None, {'enabled': True}, 0.1, False).reactive_enabled


def test_every_key_is_read_and_numbers_become_floats():
    s = ReplanSpec.from_mission(EVERY['replan'], EVERY['reactive'], 0.1, has_sonar=True)
    assert s == ReplanSpec(False, 3.0, 45.0, True, 5.0, 2.0, 1.8, 20.0, 24, 3)
    assert isinstance(s.horizon_s, float) and isinstance(s.manoeuvre_s, float)
    assert isinstance(s.headings, int)


BAD = [
    ({'enabled': 1}, None, 'replan.enabled', '1'),
    ({'budget': 0}, None, 'replan.budget', '0'),
    ({'budget': -2.0}, None, 'replan.budget', '-2.0'),
    ({'budget': 'soon'}, None, 'replan.budget', "'soon'"),
    ({'budget': 2.05}, None, 'replan.budget', '2.05'),       # not a whole number of 0.1 s
    ({'budget': 0.05}, None, 'replan.budget', '0.05'),       # less than a step
    ({'horizon': float('inf')}, None, 'replan.horizon', 'inf'),
    ({'period': 1.0}, None, 'replan.period', None),
    ([2.0], None, 'replan', '[2.0]'),
    (None, {'enabled': 'yes'}, 'reactive.enabled', "'yes'"),
    (None, {'manoeuvre_time': -1}, 'reactive.manoeuvre_time', '-1'),
    (None, {'margin': float('nan')}, 'reactive.margin', 'nan'),
    (None, {'max_speed': 0.0}, 'reactive.max_speed', '0.0'),
    (None, {'horizon': 0}, 'reactive.horizon', '0'),
    (None, {'headings': 3}, 'reactive.headings', '3'),
    (None, {'headings': 36.0}, 'reactive.headings', '36.0'),
    (None, {'speeds': 0}, 'reactive.speeds', '0'),
    (None, {'speeds': True}, 'reactive.speeds', 'True'),
    (None, {'gain': 1.0}, 'reactive.gain', None),
    (None, 'on', 'reactive', "'on'"),
]


@pytest.mark.parametrize(('replan', 'reactive', 'key', 'shown'), BAD,
                         ids=[b[2] + ':' + repr(b[0] or b[1]) for b in BAD])
def test_a_bad_value_is_one_line_naming_its_key_and_value(replan, reactive, key, shown):
    with pytest.raises(ParameterError) as err:
        ReplanSpec.from_mission(replan, reactive, 0.1, has_sonar=True)
    msg = str(err.value)
    assert err.value.key == key, msg
    assert '\n' not in msg and msg.startswith(f'{key}:'), msg
    if shown is not None:
        assert shown in msg, msg


def test_an_unknown_key_lists_the_known_ones():
    with pytest.raises(ParameterError) as err:
        ReplanSpec.from_mission({'budgt': 2.0}, None, 0.1, True)
    assert 'enabled, budget, horizon' in str(err.value)


def test_the_budget_is_counted_in_steps_of_the_mission():
    s = ReplanSpec.from_mission({'budget': 2.0}, None, 0.1, True)
    assert s.budget_steps(0.1) == 20 and s.budget_steps(0.5) == 4
    assert ReplanSpec.from_mission({'budget': 2.5}, None, 0.5, True).budget_steps(0.5) == 5
    with pytest.raises(ParameterError) as err:
        ReplanSpec.from_mission({'budget': 2.5}, None, 2.0, True)
    assert err.value.key == 'replan.budget' and '2 s' in str(err.value)


def test_reaction_time_adds_budget_latency_and_manoeuvre():
    s = ReplanSpec(budget_s=2.0, manoeuvre_s=8.0)
    assert s.reaction_time(0.2) == pytest.approx(10.2)
    assert s.reaction_time(0.0) == pytest.approx(10.0)


def test_parameters_round_trip_and_are_named_after_the_mission_keys():
    s = ReplanSpec.from_mission(EVERY['replan'], EVERY['reactive'], 0.1, has_sonar=True)
    params = s.to_parameters()
    assert set(params) == {k.replace('.', '_') for k in KEYS.values()}
    assert params['replan_budget'] == 3.0 and params['reactive_manoeuvre_time'] == 5.0
    assert params['reactive_headings'] == 24 and params['replan_enabled'] is False
    assert ReplanSpec.from_parameters(params) == s


def test_a_node_given_no_parameters_neither_replans_nor_reacts():
    s = ReplanSpec.from_parameters({'other_node_parameter': 1})
    assert s == ReplanSpec() and not (s.replan_enabled or s.reactive_enabled)


def test_a_bad_parameter_names_the_parameter():
    with pytest.raises(ParameterError) as err:
        ReplanSpec.from_parameters({'reactive_max_speed': -1.0})
    assert err.value.key == 'reactive_max_speed' and '-1.0' in str(err.value)
