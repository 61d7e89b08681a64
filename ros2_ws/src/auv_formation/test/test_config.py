"""The formation and channel nodes' parameters (auv_formation.config): the defaults build
settings, and each bad value is refused naming its parameter and the value."""

import pytest

from auv_common.paramspec import defaults
from auv_formation.config import (
    CHANNEL_PARAMETERS,
    FORMATION_PARAMETERS,
    SCHEDULE_PARAMETERS,
    channel_settings,
    comms_faults,
    formation_settings,
    hold_windows,
    schedule_settings,
)
from auv_formation.errors import ConfigError

FLEET = ['auv0', 'auv1', 'auv2']


def formation(**changes):
    return formation_settings({**defaults(FORMATION_PARAMETERS), 'vehicles': FLEET, **changes},
                              'auv1')


def channel(**changes):
    return channel_settings({**defaults(CHANNEL_PARAMETERS), 'vehicles': FLEET, **changes})


def test_the_defaults_build_settings_on_the_step_grid():
    s = formation()
    assert s.index == 1 and s.neighbours == (0, 2) and s.dt == 0.1
    assert s.consensus.potential.collision_distance == 2.0 * s.safety_distance
    names, cfg = channel(comms_faults=[10.0, 5.0, 0.5, 1.0, 20.0, -1.0, 1.0, -1.0])
    assert names == tuple(FLEET) and cfg.n_vehicles == 3
    assert [(f.start_step, f.end_step, f.dropout, f.vehicle) for f in cfg.faults] == [
        (100, 150, 0.5, 1), (200, -1, 1.0, -1)]
    assert schedule_settings({**defaults(SCHEDULE_PARAMETERS), 'dt': 0.1}, 3) is not None
    assert hold_windows('hold', [1.0, 2.0, 5.0, 0.5], 0.1) == [(10, 30), (50, 55)]
    assert hold_windows('hold', [0.0], 0.1) == [] and comms_faults([-1.0], 0.1) == ()


@pytest.mark.parametrize('build, key, value', [
    (lambda: formation(dt=1.5), 'dt', 1.5),
    (lambda: formation(blend_time=2.0, min_blend=3.0), 'min_blend', 3.0),
    (lambda: formation(frame_id=''), 'frame_id', ''),
    (lambda: formation(range=-5.0), 'range', -5.0),
    (lambda: formation(sync_weight=float('nan')), 'sync_weight', None),
    (lambda: formation_settings({**defaults(FORMATION_PARAMETERS), 'vehicles': FLEET},
                                'auv9'), 'name', 'auv9'),
    (lambda: channel(model='smoke-signals'), 'model', 'smoke-signals'),
    (lambda: channel(loss='sometimes'), 'loss', 'sometimes'),
    (lambda: channel(dt=2.0), 'dt', 2.0),
    (lambda: comms_faults([1.0, 2.0, 0.5], 0.1), 'comms_faults', [1.0, 2.0, 0.5]),
    (lambda: comms_faults([1.0, 2.0, 1.5, 0.0], 0.1), 'comms_faults', [1.0, 2.0, 1.5, 0.0]),
    (lambda: comms_faults([1.0, 2.0, 0.5, 0.5], 0.1), 'comms_faults', [1.0, 2.0, 0.5, 0.5]),
    (lambda: schedule_settings({**defaults(SCHEDULE_PARAMETERS), 'dt': 0.1, 'model': 'x'}, 3),
     'model', 'x'),
    (lambda: schedule_settings({**defaults(SCHEDULE_PARAMETERS), 'dt': 0.1, 'delay': -1.0},
                               3), 'delay', -1.0),
    (lambda: hold_windows('leader_hold', [1.0, 2.0, 3.0], 0.1), 'leader_hold', [1.0, 2.0, 3.0]),
    (lambda: hold_windows('leader_hold', [1.0, -2.0], 0.1), 'leader_hold', [1.0, -2.0]),
])
def test_a_bad_value_is_refused_naming_its_parameter_and_the_value(build, key, value):
    with pytest.raises(ConfigError) as err:
        build()
    assert err.value.key == key
    if value is not None:
        assert err.value.value == value
    assert key in str(err.value)
