"""Loss over time: a ``comms`` fault on one follower cuts it off as the whole-run ablation
(``--dropout 1``) cuts off everyone, while the others keep their formation; its keys are
validated like every fault's.

The flights are the in-process twin's (the graph flies the same cores; an e2e test checks that
the two end at the same step): the slow-follower case, auv1's thrust at 25 % from 30 s (the
fleet formed and cruising), flown 110 s on.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from auv_bringup.catalog import find_mission
from auv_bringup.graph import GraphOptions, comms_faults
from auv_bringup.twin import fly, with_faults
from auv_planner.errors import ScenarioError
from auv_planner.mission import Fault, FaultKind, load_mission, parse_mission
from auv_planner.validate import read_yaml
from auv_viz import metrics

FAULT_AT, UNTIL = 30.0, 140.0
SLOW = Fault('auv1', FAULT_AT, FaultKind.THRUST, scale=0.25)
CUT = Fault('auv1', FAULT_AT, FaultKind.COMMS, duration=math.inf, dropout=1.0)


@pytest.fixture(scope='module')
def errors():
    """Per-vehicle formation error RMS [m] after the fault, for the three flights."""
    m = load_mission(find_mission('paper-moderate-same-source'))
    offsets = np.array([v.offset for v in m.vehicles])
    flights = {'linked': with_faults(m, [SLOW]),
               'cut off': with_faults(m, [SLOW, CUT]),
               'ablation': replace(with_faults(m, [SLOW]), comms=replace(m.comms, dropout=1.0))}
    out = {}
    for label, mission in flights.items():
        run = fly(mission, GraphOptions(seed=1, until=UNTIL))
        e = metrics.formation_errors(run.positions, offsets)[:, run.t >= FAULT_AT]
        out[label] = np.sqrt(np.mean(e[1:] ** 2, axis=1))          # the followers
    return out


def test_a_follower_cut_off_falls_behind_as_in_the_ablation(errors):
    linked, cut, ablation = errors['linked'][0], errors['cut off'][0], errors['ablation'][0]
    assert linked < 1.0, 'with its links, the fleet waits for the slow follower'
    assert cut > 10.0 * linked and cut > 10.0, 'cut off, nobody waits for it'
    assert cut == pytest.approx(ablation, rel=0.05), 'as with no communication at all'


def test_the_others_keep_their_formation(errors):
    assert errors['cut off'][1] < 0.5 and errors['linked'][1] < 0.5


def test_a_comms_fault_reaches_the_channel_as_its_parameter():
    m = load_mission(find_mission('paper-moderate-same-source'))
    m = with_faults(m, [CUT, Fault('', 10.0, FaultKind.COMMS, duration=5.0, dropout=0.5)])
    assert comms_faults(m) == [FAULT_AT, -1.0, 1.0, 1.0, 10.0, 5.0, 0.5, -1.0]
    assert comms_faults(with_faults(m, [])) == [-1.0]


def mission_with(*faults: dict) -> dict:
    doc = read_yaml(find_mission('paper-moderate-same-source'))
    return {**doc, 'faults': list(faults)}


@pytest.mark.parametrize('fault, key, text', [
    ({'kind': 'comms', 'at': 60.0}, 'faults[0].dropout', 'is required'),
    ({'kind': 'comms', 'at': 60.0, 'dropout': 1.5}, 'faults[0].dropout', 'in [0, 1]'),
    ({'kind': 'comms', 'at': 60.0, 'dropout': -0.1}, 'faults[0].dropout', ''),
    ({'kind': 'comms', 'at': 60.0, 'dropout': 0.5, 'duration': 0}, 'faults[0].duration', ''),
    ({'kind': 'comms', 'at': 60.0, 'dropout': 0.5, 'vehicle': 'auv9'}, 'faults[0].vehicle',
     'must be one of'),
    ({'kind': 'comms', 'at': 60.0, 'dropout': 0.5, 'scale': 0.5}, 'faults[0].scale',
     'does not apply'),
    ({'kind': 'thrust', 'at': 60.0, 'scale': 0.5}, 'faults[0].vehicle', 'is required'),
    ({'kind': 'comms', 'at': -1.0, 'dropout': 0.5}, 'faults[0].at', ''),
])
def test_bad_comms_faults_are_refused_naming_the_key(fault, key, text):
    with pytest.raises(ScenarioError) as info:
        parse_mission(mission_with(fault))
    assert info.value.key == key and text in str(info.value)


def test_comms_faults_may_overlap_and_hit_every_link():
    m = parse_mission(mission_with({'kind': 'comms', 'at': 10.0, 'dropout': 0.3},
                                   {'kind': 'comms', 'at': 20.0, 'dropout': 1.0,
                                    'duration': 30.0, 'vehicle': 'auv2'}))
    assert [(f.vehicle, f.at, f.duration, f.dropout) for f in m.faults] == [
        ('', 10.0, math.inf, 0.3), ('auv2', 20.0, 30.0, 1.0)]
