"""The node's parameters make the filter and the schedule; bad ones are refused by name."""

import math

import pytest

from auv_common.errors import ParameterError
from auv_common.paramspec import defaults
from auv_nav.config import PARAMETERS, from_parameters
from auv_nav.ekf import DEFAULT_CONFIGS


def test_the_defaults_make_the_contracts_filter():
    setup = from_parameters({'nav_model': 'ins-dvl'})
    s, c = setup.schedule, setup.config
    assert (s.imu, s.dvl, s.depth, s.period, s.usbl) == (1, 2, 2, 100, True)
    assert s.latency == 7                               # 1000 m at 1500 m/s in 0.1 s steps
    assert c.buffer_steps == 2 * 7 + 10 and c.buffer_steps > s.latency
    assert c.fix_timeout == pytest.approx((2 * 100 + 7) * 0.1)
    assert c.gyro_bias_sigma == setup.spec.imu.gyro_bias
    assert c.dvl_config == DEFAULT_CONFIGS['dvl']
    assert set(defaults(PARAMETERS)) >= set(setup.spec.to_parameters())


def test_given_values_reach_the_filter():
    setup = from_parameters({'dt': 0.2, 'initial_pose': [1, 2, 3, 0.5], 'buffer_steps': 40,
                             'fix_timeout': 5.0, 'nav_imu_rate': 5.0, 'nav_handover': 0.0})
    c = setup.config
    assert c.dt == 0.2 and c.initial_pose == (1.0, 2.0, 3.0, 0.5)
    assert c.buffer_steps == 40 and c.fix_timeout == 5.0
    assert setup.spec.handover == 0.0
    assert from_parameters({'nav_handover': 20.0}).spec.handover == 20.0


@pytest.mark.parametrize('key, value', [
    ('buffer_steps', 3), ('buffer_steps', -1), ('fix_timeout', math.inf),
    ('imu_config', [1] * 15), ('initial_sigma', [1.0, 1.0, -0.1, 0.02]),
    ('nav_depth_rate', 4.0), ('nav_usbl_noise', -1.0), ('dt', 'fast'), ('nav_handover', -2.0),
])
def test_a_bad_value_is_refused_naming_its_parameter(key, value):
    with pytest.raises(ParameterError) as err:
        from_parameters({key: value})
    assert err.value.key == key, str(err.value)


def test_a_station_range_is_fused_at_its_sending_step_as_a_surveyed_beacon():
    import numpy as np

    from auv_common.navreadings import ImuReading, Readings, StationRange
    from auv_nav.ekf import Navigator

    setup = from_parameters({'nav_model': 'ins-dvl', 'nav_fixes': ['ranging'],
                             'nav_usbl_position': [100.0, 0.0, 0.0],
                             'initial_sigma': [5.0, 5.0, 0.1, 0.01]})
    nav = Navigator(setup.config)
    imu = ImuReading(0, 0.0, 1e-4, 0.0, 1e-6, np.zeros(3), np.full(3, 1e-4))
    for k in range(4):
        nav.step(k, Readings(imu=imu))
    setup.fuse_station(nav, None)                        # nothing delivered
    setup.fuse_station(nav, StationRange(200_000_000, None))     # nothing heard
    assert nav.estimate().pose_cov[0, 0] == pytest.approx(25.0, rel=0.01)
    # the station 100 m ahead; the vehicle believes it is at the origin, the range says 97 m
    setup.fuse_station(nav, StationRange(200_000_000, 97.0))
    est = nav.estimate()
    assert est.position[0] > 2.0 and est.pose_cov[0, 0] < 25.0 / 4   # pulled along the line
    assert est.pose_cov[1, 1] == pytest.approx(25.0, rel=0.05)        # across it: unknown
    assert nav.ranges_gated == nav.ranges_dropped == 0
