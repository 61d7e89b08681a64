"""The sensor schedule a navigation step waits for (the navigation contract's topics table)."""

import pytest

from auv_common.errors import ParameterError
from auv_common.navspec import NavigationSpec
from auv_nav.schedule import Schedule


def spec(**params):
    return NavigationSpec.from_parameters({'nav_model': 'ins-dvl', **params})


def test_samples_fall_on_their_steps_and_fixes_arrive_after_their_latency():
    s = Schedule.from_spec(spec(nav_usbl_period=1.0, nav_usbl_max_range=300.0), 0.1, 1500.0)
    assert (s.imu, s.dvl, s.depth, s.period, s.latency) == (1, 2, 2, 10, 2)
    assert s.due(0) == ('imu', 'dvl', 'depth')
    assert s.due(1) == ('imu',)
    assert [k for k in range(40) if 'fix' in s.due(k)] == [12, 22, 32]   # measured 10, 20, 30
    assert s.is_sample('fix', 10) and not s.is_sample('fix', 0) and not s.is_sample('fix', 12)


def test_without_usbl_no_step_waits_for_a_fix():
    s = Schedule.from_spec(spec(nav_fixes=[]), 0.1, 1500.0)
    assert not any('fix' in s.due(k) or 'station' in s.due(k) for k in range(500))


def test_with_ranging_the_station_range_is_due_with_each_fix_and_ranges_every_step():
    s = Schedule.from_spec(spec(nav_fixes=['ranging'], nav_usbl_period=1.0,
                                nav_usbl_max_range=300.0), 0.1, 1500.0)
    assert [k for k in range(40) if 'station' in s.due(k)] == [12, 22, 32]
    assert not any('fix' in s.due(k) for k in range(40))
    assert s.due(12) == ('imu', 'dvl', 'depth', 'station', 'ranges')
    assert s.is_sample('station', 10) and not s.is_sample('station', 12)


def test_the_latency_follows_the_waters_sound_speed():
    nav = spec(nav_usbl_max_range=1500.0)
    assert Schedule.from_spec(nav, 0.1, 1500.0).latency == 10
    assert Schedule.from_spec(nav, 0.1, 1400.0).latency == 11


@pytest.mark.parametrize('key, value', [('nav_imu_rate', 3.0), ('nav_dvl_rate', 20.0),
                                        ('nav_usbl_period', 0.25)])
def test_a_rate_off_the_step_grid_is_refused_naming_its_parameter(key, value):
    with pytest.raises(ParameterError) as err:
        Schedule.from_spec(spec(**{key: value}), 0.1, 1500.0)
    assert err.value.key == key
