"""The navigation spec (auv_common.navspec): its defaults, every bad value refused with its
key, the schedules on the step grid, and the nav_* parameters round trip."""

import math

import pytest

from auv_common.errors import ParameterError
from auv_common.navspec import (
    DepthSpec,
    DvlSpec,
    ImuSpec,
    NavigationSpec,
    NavModel,
    UsblSpec,
    parameter_name,
    parameter_table,
)

DT = 0.1
BOUNDS = ([0.0, 0.0, 0.0], [500.0, 400.0, 300.0])


def test_an_empty_block_is_the_documented_low_cost_ins_and_truth_navigation():
    spec = NavigationSpec.from_mission({}, DT)
    assert spec == NavigationSpec()
    assert spec.model is NavModel.TRUTH and not spec.active
    assert spec.fixes == ('usbl',) and spec.seabed is None
    assert spec.imu == ImuSpec(10.0, 0.5, 1.0, 0.0, 0.002, 0.0005, 300.0, 0.02, 0.005, 300.0)
    assert spec.dvl == DvlSpec(5.0, 0.01, 0.003, 90.0, 0.05)
    assert spec.depth == DepthSpec(5.0, 0.05)
    assert spec.usbl == UsblSpec((0.0, 0.0, 0.0), 10.0, 0.005, 1000.0)
    assert spec.sound_speed == 1500.0 and spec.handover == 20.0
    assert spec.velocity_filter == 3.0 and spec.boundary_layer == 0.3
    assert spec.velocity_disturbance == 5.0
    assert NavigationSpec.from_mission(None, DT) == spec


def test_the_bounds_give_the_seabed_and_the_station_unless_the_block_does():
    spec = NavigationSpec.from_mission({'model': 'ins-dvl'}, DT, bounds=BOUNDS)
    assert spec.active and spec.seabed == 300.0
    assert spec.usbl.position == (250.0, 200.0, 0.0)
    own = NavigationSpec.from_mission({'seabed': 120, 'usbl': {'position': [1, 2, 3]}}, DT,
                                      bounds=BOUNDS)
    assert own.seabed == 120.0 and own.usbl.position == (1.0, 2.0, 3.0)
    assert NavigationSpec.from_mission({'seabed': None}, DT, bounds=BOUNDS).seabed == 300.0


def test_every_key_is_read_as_a_float():
    block = {'model': 'ins-dvl', 'fixes': ['ranging', 'usbl'], 'sound_speed': 1490,
             'seabed': 200, 'handover': 5, 'velocity_filter': 0, 'boundary_layer': 1,
             'velocity_disturbance': 2,
             'usbl': {'position': [10, 20, 0], 'period': 5, 'noise': 0.01, 'max_range': 800},
             'sensors': {'imu': {'rate': 5, 'heading_noise': 1, 'heading_bias': 2,
                                 'heading_drift': -2,
                                 'gyro_noise': 0.01, 'gyro_bias': 0.001, 'gyro_bias_tau': 100,
                                 'accel_noise': 0.1, 'accel_bias': 0.01,
                                 'accel_bias_tau': 50},
                         'dvl': {'rate': 2, 'noise': 0.02, 'scale_error': 0.01,
                                 'bottom_range': 50, 'water_noise': 0.1},
                         'depth': {'rate': 10, 'noise': 0.1}}}
    spec = NavigationSpec.from_mission(block, DT)
    assert spec == NavigationSpec(NavModel.INS_DVL, ('ranging', 'usbl'),
                                  UsblSpec((10.0, 20.0, 0.0), 5.0, 0.01, 800.0), 1490.0, 200.0,
                                  ImuSpec(5.0, 1.0, 2.0, -2.0, 0.01, 0.001, 100.0, 0.1, 0.01,
                                          50.0),
                                  DvlSpec(2.0, 0.02, 0.01, 50.0, 0.1), DepthSpec(10.0, 0.1), 5.0,
                                  0.0, 1.0, 2.0)
    assert isinstance(spec.imu.rate, float) and isinstance(spec.seabed, float)
    assert isinstance(spec.handover, float) and isinstance(spec.velocity_filter, float)
    assert isinstance(spec.boundary_layer, float)
    assert isinstance(spec.velocity_disturbance, float)
    assert NavigationSpec.from_mission({'fixes': []}, DT).fixes == ()


BAD = [
    ({'model': 'ekf'}, 'navigation.model', "'ekf'"),
    ({'fixes': ['gps']}, 'navigation.fixes', "'gps'"),
    ({'fixes': ['usbl', 'usbl']}, 'navigation.fixes', "'usbl'"),
    ({'fixes': 'usbl'}, 'navigation.fixes', "'usbl'"),
    ({'sound_speed': 0}, 'navigation.sound_speed', '0'),
    ({'handover': -1}, 'navigation.handover', '-1'),
    ({'velocity_filter': -3}, 'navigation.velocity_filter', '-3'),
    ({'velocity_filter': 'slow'}, 'navigation.velocity_filter', "'slow'"),
    ({'velocity_disturbance': -5}, 'navigation.velocity_disturbance', '-5'),
    ({'velocity_disturbance': float('nan')}, 'navigation.velocity_disturbance', 'nan'),
    ({'boundary_layer': 0}, 'navigation.boundary_layer', '0'),
    ({'boundary_layer': float('inf')}, 'navigation.boundary_layer', 'inf'),
    ({'sound_speed': 'fast'}, 'navigation.sound_speed', "'fast'"),
    ({'seabed': -5.0}, 'navigation.seabed', '-5.0'),
    ({'seabed': float('inf')}, 'navigation.seabed', 'inf'),
    ({'usbl': {'position': [1, 2]}}, 'navigation.usbl.position', '[1, 2]'),
    ({'usbl': {'position': 'top'}}, 'navigation.usbl.position', "'top'"),
    ({'usbl': {'period': 0}}, 'navigation.usbl.period', '0'),
    ({'usbl': {'period': 0.25}}, 'navigation.usbl.period', '0.25'),    # off the 0.1 s grid
    ({'usbl': {'noise': -0.1}}, 'navigation.usbl.noise', '-0.1'),
    ({'usbl': {'max_range': 0}}, 'navigation.usbl.max_range', '0'),
    ({'usbl': {'depth': 3}}, 'navigation.usbl.depth', None),
    ({'usbl': [1, 2]}, 'navigation.usbl', '[1, 2]'),
    ({'sensors': {'gps': {}}}, 'navigation.sensors.gps', None),
    ({'sensors': 3}, 'navigation.sensors', '3'),
    ({'sensors': {'imu': {'rate': 3.0}}}, 'navigation.sensors.imu.rate', '3.0'),
    ({'sensors': {'imu': {'rate': 20.0}}}, 'navigation.sensors.imu.rate', '20.0'),
    ({'sensors': {'imu': {'rate': 0}}}, 'navigation.sensors.imu.rate', '0'),
    ({'sensors': {'imu': {'heading_noise': -1}}}, 'navigation.sensors.imu.heading_noise',
     '-1'),
    ({'sensors': {'imu': {'heading_drift': float('nan')}}},
     'navigation.sensors.imu.heading_drift', 'nan'),
    ({'sensors': {'imu': {'gyro_noise': True}}}, 'navigation.sensors.imu.gyro_noise', 'True'),
    ({'sensors': {'imu': {'gyro_bias': -0.1}}}, 'navigation.sensors.imu.gyro_bias', '-0.1'),
    ({'sensors': {'imu': {'gyro_bias_tau': 0}}}, 'navigation.sensors.imu.gyro_bias_tau',
     '0'),
    ({'sensors': {'imu': {'accel_noise': -1}}}, 'navigation.sensors.imu.accel_noise', '-1'),
    ({'sensors': {'imu': {'accel_bias': 'x'}}}, 'navigation.sensors.imu.accel_bias', "'x'"),
    ({'sensors': {'imu': {'accel_bias_tau': -3}}}, 'navigation.sensors.imu.accel_bias_tau',
     '-3'),
    ({'sensors': {'imu': {'roll_noise': 1}}}, 'navigation.sensors.imu.roll_noise', None),
    ({'sensors': {'dvl': {'rate': 4.0}}}, 'navigation.sensors.dvl.rate', '4.0'),
    ({'sensors': {'dvl': {'noise': -0.01}}}, 'navigation.sensors.dvl.noise', '-0.01'),
    ({'sensors': {'dvl': {'scale_error': 1.0}}}, 'navigation.sensors.dvl.scale_error', '1.0'),
    ({'sensors': {'dvl': {'bottom_range': -1}}}, 'navigation.sensors.dvl.bottom_range', '-1'),
    ({'sensors': {'dvl': {'water_noise': None}}}, 'navigation.sensors.dvl.water_noise',
     None),
    ({'sensors': {'depth': {'rate': 0.3}}}, 'navigation.sensors.depth.rate', '0.3'),
    ({'sensors': {'depth': {'noise': -1}}}, 'navigation.sensors.depth.noise', '-1'),
    ({'speed_of_light': 3e8}, 'navigation.speed_of_light', None),
    ([1], 'navigation', '[1]'),
]


@pytest.mark.parametrize(('block', 'key', 'shown'), BAD, ids=[str(b[0]) for b in BAD])
def test_a_bad_value_is_one_line_naming_its_key_and_value(block, key, shown):
    with pytest.raises(ParameterError) as err:
        NavigationSpec.from_mission(block, DT)
    msg = str(err.value)
    assert err.value.key == key, msg
    assert '\n' not in msg and msg.startswith(f'{key}:'), msg
    if shown is not None:
        assert shown in msg, msg


def test_the_schedules_are_whole_steps_of_dt():
    spec = NavigationSpec.from_mission({'usbl': {'period': 2.0, 'max_range': 1500.0}}, DT)
    assert [spec.steps_between(DT, w) for w in ('imu', 'dvl', 'depth')] == [1, 2, 2]
    assert [spec.steps_between(0.05, w) for w in ('imu', 'dvl', 'depth')] == [2, 4, 4]
    assert spec.usbl_period_steps(DT) == 20
    # 1500 m at 1500 m/s is exactly 1 s = 10 steps; at 1480 m/s it needs an eleventh
    assert spec.usbl_latency_steps(DT, 1500.0) == 10
    assert spec.usbl_latency_steps(DT, 1480.0) == 11
    short = NavigationSpec(usbl=UsblSpec(max_range=10.0))
    assert short.usbl_latency_steps(DT, 1500.0) == 1        # at least one step
    with pytest.raises(ParameterError, match=r'^nav_imu_rate: .*whole number of steps'):
        NavigationSpec().steps_between(0.3, 'imu', 'nav_imu_rate')
    with pytest.raises(ParameterError, match=r'^navigation\.usbl\.period: '):
        NavigationSpec().usbl_period_steps(3.0)
    with pytest.raises(ParameterError, match='water_sound_speed'):
        NavigationSpec().usbl_latency_steps(DT, 0.0)


def test_the_parameters_round_trip_and_the_table_declares_each_one():
    spec = NavigationSpec.from_mission(
        {'model': 'ins-dvl', 'fixes': [], 'sensors': {'imu': {'heading_drift': 3.0}},
         'usbl': {'period': 4.0}}, DT, bounds=BOUNDS)
    params = spec.to_parameters()
    assert all(k.startswith('nav_') for k in params)
    assert params['nav_model'] == 'ins-dvl' and params['nav_fixes'] == []
    assert params['nav_usbl_position'] == [250.0, 200.0, 0.0]
    assert params['nav_imu_heading_drift'] == 3.0 and params['nav_seabed'] == 300.0
    assert NavigationSpec.from_parameters(params) == spec
    assert NavigationSpec.from_parameters({**params, 'nav_fixes': None}).fixes == ()
    no_seabed = NavigationSpec()
    assert no_seabed.to_parameters()['nav_seabed'] == -1.0
    assert NavigationSpec.from_parameters(no_seabed.to_parameters()) == no_seabed
    assert NavigationSpec.from_parameters({}) == NavigationSpec()
    table = parameter_table()
    assert set(table) == set(params)
    assert table['nav_model'].default == 'truth'
    assert all(p.description for p in table.values())


@pytest.mark.parametrize(('name', 'value'), [
    ('nav_model', 'kalman'), ('nav_imu_rate', -1.0), ('nav_usbl_position', [1.0]),
    ('nav_dvl_scale_error', 2.0), ('nav_fixes', ['lbl']), ('nav_sound_speed', math.nan)])
def test_a_bad_parameter_is_named_as_the_parameter(name, value):
    params = NavigationSpec(model=NavModel.INS_DVL).to_parameters()
    with pytest.raises(ParameterError) as err:
        NavigationSpec.from_parameters({**params, name: value})
    assert err.value.key == name, str(err.value)


def test_mission_keys_map_to_parameter_names():
    assert parameter_name('navigation.sensors.imu.gyro_bias_tau') == 'nav_imu_gyro_bias_tau'
    assert parameter_name('navigation.usbl.max_range') == 'nav_usbl_max_range'
    assert parameter_name('navigation.model') == 'nav_model'
