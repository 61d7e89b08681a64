"""Mission files: a good one loads, and every broken variant is refused naming its key."""

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_common.loss import LossModel
from auv_planner.errors import ScenarioError
from auv_planner.mission import parse_mission

GOOD = {
    'name': 'm', 'bounds': {'min': [0, 0, 0], 'max': [200, 200, 200]},
    'safety_distance': 5.0, 'obstacles': [{'center': [100, 100, 100], 'radius': 10}],
    'goal': [150, 150, 150],
    'vehicles': [{'name': 'auv0', 'start': [20, 20, 20]},
                 {'name': 'auv1', 'start': [20, 40, 20], 'offset': [0, 20, 0]}],
}


def variant(path: str, value):
    data = copy.deepcopy(GOOD)
    *head, last = path.split('.')
    node = data
    for k in head:
        node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
    if value is KeyError:
        del node[last]
    else:
        node[int(last) if last.isdigit() else last] = value
    return data


def test_defaults_and_derived_values():
    m = parse_mission(GOOD)
    assert m.formation.edges == (('auv0', 'auv1'),)  # complete graph by default
    assert m.comms.model is LossModel.BERNOULLI and m.comms.dropout == 0.0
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
    ('dropout 1', variant('comms.dropout', 1.0), 'comms.dropout'),
    ('loss model', variant('comms.model', 'markov'), 'comms.model'),
    ('dt too long', variant('timing.dt', 2.0), 'timing.dt'),
    ('negative current sigma', variant('current.sigma', [0, -1, 0]), 'current.sigma'),
    ('current key', variant('current.speed', 1), 'current.speed'),
]


@pytest.mark.parametrize(('case', 'data', 'key'), BAD, ids=[b[0] for b in BAD])
def test_bad_mission_names_the_key(case, data, key):
    with pytest.raises(ScenarioError) as err:
        parse_mission(data)
    assert err.value.key.startswith(key), (case, str(err.value))


def test_auv_mission_refuses_a_bad_file_with_one_line(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text(yaml.safe_dump(variant('comms.dropout', 1.5)))
    exe = Path(sys.executable).parent / 'auv-mission'
    r = subprocess.run([str(exe), str(f)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ''
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and 'comms.dropout' in lines[0] and '1.5' in lines[0], r.stderr
