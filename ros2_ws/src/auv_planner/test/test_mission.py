"""Mission files: a good one loads, and every broken variant is refused naming its key."""

import math

import numpy as np
import pytest
from doctools import with_value

from auv_common.comms import PACKET_BYTES, ChannelModel, LossModel, airtime_s
from auv_planner.errors import ScenarioError
from auv_planner.mission import FaultKind, Plant, parse_mission

GOOD = {
    'name': 'm', 'bounds': {'min': [0, 0, 0], 'max': [200, 200, 200]},
    'safety_distance': 5.0, 'obstacles': [{'center': [100, 100, 100], 'radius': 10}],
    'goal': [150, 150, 150],
    'vehicles': [{'name': 'auv0', 'start': [20, 20, 20]},
                 {'name': 'auv1', 'start': [20, 40, 20], 'offset': [0, 20, 0]}],
}


def variant(path: str, value):
    """GOOD with the dotted ``path`` set to ``value`` (KeyError: the key removed)."""
    return with_value(GOOD, path, value)


def test_defaults_and_derived_values():
    m = parse_mission(GOOD)
    assert m.formation.edges == (('auv0', 'auv1'),)  # complete graph by default
    assert m.comms.model is ChannelModel.BERNOULLI and m.comms.dropout == 0.0
    assert m.comms.loss_law is LossModel.BERNOULLI and m.faults == () and m.plant_mismatch == 0
    assert m.vehicles[1].plant is None
    assert m.timing.dt == 0.1 and m.current.sigma == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(m.goal_of(1), [150, 170, 150])
    assert m.neighbours('auv1') == ['auv0']
    assert m.with_comms(dropout=0.3).comms.dropout == 0.3


BAD = [
    ('unknown key', variant('speed', 3), 'speed'),
    ('missing vehicles', variant('vehicles', KeyError), 'vehicles'),
    ('leader offset', variant('vehicles.0.offset', [1, 0, 0]), 'vehicles[0].offset'),
    ('duplicate name', variant('vehicles.1.name', 'auv0'), 'vehicles[1].name'),
    ('bad name', variant('vehicles.1.name', 'auv-1'), 'vehicles[1].name'),
    ('start in obstacle', variant('vehicles.1.start', [100, 100, 112]), 'vehicles[1].start'),
    ('slot outside', variant('vehicles.1.offset', [0, 60, 0]), 'vehicles[1].offset'),
    ('slots too close', variant('vehicles.1.offset', [0, 5, 0]), 'vehicles[1].offset'),
    ('edge to nobody', variant('formation.edges', [['auv0', 'auv9']]), 'formation.edges[0]'),
    ('range too short', variant('formation.range', 10.0), 'formation.range'),
    ('dropout above 1', variant('comms.dropout', 1.01), 'comms.dropout'),
    ('acoustic key, other model', variant('comms.slot', 2.0), 'comms.slot'),
    ('slot off the step grid', variant('comms', {'model': 'acoustic', 'slot': 1.55}),
     'comms.slot'),
    ('slot shorter than airtime', variant('comms', {'model': 'acoustic', 'bitrate': 80.0}),
     'comms.slot'),
    ('critical beyond max range', variant('comms', {'model': 'acoustic',
                                                    'critical_range': 900.0,
                                                    'max_range': 800.0}), 'comms.critical_range'),
    ('H beyond max range', variant('comms', {'model': 'acoustic', 'max_range': 150.0,
                                             'critical_range': 100.0}), 'formation.range'),
    ('loss law', variant('comms', {'model': 'acoustic', 'loss': 'markov'}), 'comms.loss'),
    ('no path to the leader', {**variant('vehicles', GOOD['vehicles'] + [
        {'name': 'auv2', 'start': [60, 20, 20], 'offset': [0, -20, 0]}]),
        'formation': {'edges': [['auv0', 'auv1']]}}, 'formation.edges'),
    ('plant factor', variant('vehicles.1.plant', {'mass': 0.0}), 'vehicles[1].plant.mass'),
    ('plant key', variant('vehicles.1.plant', {'inertia': 1.1}), 'vehicles[1].plant.inertia'),
    ('mismatch percent', variant('plant_mismatch', 80), 'plant_mismatch'),
    ('fault vehicle', variant('faults', [{'vehicle': 'auv7', 'at': 1.0, 'kind': 'lost'}]),
     'faults[0].vehicle'),
    ('fault time', variant('faults', [{'vehicle': 'auv1', 'at': -1.0, 'kind': 'lost'}]),
     'faults[0].at'),
    ('fault kind', variant('faults', [{'vehicle': 'auv1', 'at': 1.0, 'kind': 'fire'}]),
     'faults[0].kind'),
    ('thrust scale 0', variant('faults', [{'vehicle': 'auv1', 'at': 1.0, 'kind': 'thrust',
                                           'scale': 0.0}]), 'faults[0].scale'),
    ('thrust scale above 1', variant('faults', [{'vehicle': 'auv1', 'at': 1.0,
                                                 'kind': 'thrust', 'scale': 1.5}]),
     'faults[0].scale'),
    ('thrust without scale', variant('faults', [{'vehicle': 'auv1', 'at': 1.0,
                                                 'kind': 'thrust'}]), 'faults[0].scale'),
    ('key of another kind', variant('faults', [{'vehicle': 'auv1', 'at': 1.0, 'kind': 'lost',
                                                'scale': 0.5}]), 'faults[0].scale'),
    ('hold duration', variant('faults', [{'vehicle': 'auv0', 'at': 1.0, 'kind': 'hold',
                                          'duration': 0}]), 'faults[0].duration'),
    ('holds overlap', variant('faults', [
        {'vehicle': 'auv0', 'at': 10.0, 'kind': 'hold', 'duration': 20.0},
        {'vehicle': 'auv0', 'at': 25.0, 'kind': 'hold', 'duration': 5.0}]), 'faults[1].at'),
    ('fault after the loss', variant('faults', [
        {'vehicle': 'auv1', 'at': 10.0, 'kind': 'lost'},
        {'vehicle': 'auv1', 'at': 25.0, 'kind': 'thrust', 'scale': 0.5}]), 'faults[1].at'),
    ('everyone lost', variant('faults', [
        {'vehicle': 'auv0', 'at': 10.0, 'kind': 'lost'},
        {'vehicle': 'auv1', 'at': 25.0, 'kind': 'lost'}]), 'faults'),
    ('loss model', variant('comms.model', 'markov'), 'comms.model'),
    ('dt too long', variant('timing.dt', 2.0), 'timing.dt'),
    ('negative current sigma', variant('current.sigma', [0, -1, 0]), 'current.sigma'),
    ('current key', variant('current.speed', 1), 'current.speed'),
]


def test_faults_plant_and_acoustic_comms_load_as_written():
    data = {**GOOD, 'plant_mismatch': 10,
            'faults': [{'vehicle': 'auv1', 'at': 60.0, 'kind': 'thrust', 'scale': 0.25},
                       {'vehicle': 'auv0', 'at': 100.0, 'kind': 'hold', 'duration': 40.0},
                       {'vehicle': 'auv1', 'at': 150.0, 'kind': 'lost'}],
            'comms': {'model': 'acoustic', 'loss': 'gilbert-elliott', 'dropout': 1.0}}
    data['vehicles'] = [GOOD['vehicles'][0], {**GOOD['vehicles'][1],
                                               'plant': {'mass': 1.2, 'damping': 0.7}}]
    m = parse_mission(data)
    assert [f.kind for f in m.faults] == [FaultKind.THRUST, FaultKind.HOLD, FaultKind.LOST]
    assert m.faults_of('auv1', FaultKind.THRUST)[0].scale == 0.25
    assert m.faults_of('auv0')[0].duration == 40.0 and m.lost_at('auv1') == 150.0
    assert m.lost_at('auv0') is None
    assert m.vehicles[1].plant == Plant(mass=1.2, added_mass=1.0, damping=0.7)
    assert m.plant_mismatch == 10.0
    c = m.comms
    assert c.model is ChannelModel.ACOUSTIC and c.loss_law is LossModel.GILBERT_ELLIOTT
    assert c.dropout == 1.0                          # the ablation: nothing arrives
    sched = c.schedule(2, m.timing.dt)
    assert sched.slot_steps * m.timing.dt == pytest.approx(c.slot)
    assert sched.latency_steps == math.ceil(airtime_s(c.bitrate) / m.timing.dt - 1e-9)
    assert c.cycle_s(2, m.timing.dt) == pytest.approx(2 * c.slot)
    assert airtime_s(c.bitrate) == pytest.approx(8 * PACKET_BYTES / c.bitrate)


@pytest.mark.parametrize(('case', 'data', 'key'), BAD, ids=[b[0] for b in BAD])
def test_bad_mission_names_the_key(case, data, key):
    with pytest.raises(ScenarioError) as err:
        parse_mission(data)
    assert err.value.key.startswith(key), (case, str(err.value))


def test_auv_mission_refuses_a_bad_file_with_one_line(tmp_path, monkeypatch, capfd):
    from entrypoints import mission_refusal

    bad = variant('comms.dropout', 1.5)
    line = mission_refusal(bad, tmp_path, monkeypatch=monkeypatch, capfd=capfd)
    assert 'comms.dropout' in line and '1.5' in line, line
