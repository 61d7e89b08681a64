"""The in-process twin flies what the graph flies with a sonar and both re-planning layers on.

One short flight through the real graph (``auv-mission``, DDS on localhost) of a two-vehicle
mission with an uncharted sphere on the leader's line and the follower trailing in the
leader's wake (the leader in its sonar's cone), and the twin's flight of the same mission and
seed: the same re-plans (step, vehicle, reason with its track times and clearance, version),
the same end step and the same lengths flown (the end step itself, which only the graph's
formation nodes run, left out). The re-plan reasons carry the tracks' numbers,
so a different sonar draw, world-model update or re-plan seed in either shows here.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from auv_bringup.graph import GraphOptions
from auv_bringup.twin import fly
from auv_planner.mission import load_mission
from auv_viz import metrics

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
#: Simulated seconds flown: two decisions, two switches and the follower's two applications.
UNTIL = 12.0
#: The re-planning test mission (tests/data/replan-mission.yaml) with the follower trailing in
#: the leader's wake (the leader in its sonar's cone) instead of abeam.
MISSION = {**yaml.safe_load((Path(__file__).parent / 'data' / 'replan-mission.yaml').read_text()),
           'name': 'twin-graph-replan',
           'vehicles': [{'name': 'auv0', 'start': [30.0, 40.0, 20.0]},
                        {'name': 'auv1', 'start': [10.0, 40.0, 20.0],
                         'offset': [-20.0, 0.0, 0.0]}],
           'timing': {'dt': 0.1, 'max_time': 70.0}}


@pytest.fixture(scope='module')
def flights(tmp_path_factory):
    """(graph summary, twin run, mission, the graph's log folder) of the mission flown to
    :data:`UNTIL`, seed 1."""
    path = tmp_path_factory.mktemp('twin-graph') / 'mission.yaml'
    path.write_text(yaml.safe_dump(MISSION))
    out = subprocess.run([str(BIN / 'auv-mission'), str(path), '--until', str(UNTIL),
                          '--seed', '1', '--domain', os.environ['ROS_DOMAIN_ID'], '--json'],
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == 0 and out.stdout.strip(), out.stderr[-3000:]
    mission = load_mission(path)
    logs = Path(re.search(r'logs in (\S+)', out.stderr)[1])
    return (json.loads(out.stdout), fly(mission, GraphOptions(seed=1, until=UNTIL)), mission,
            logs)


def test_the_twin_re_plans_as_the_graph_does(flights):
    summary, run, mission, _ = flights
    dt = mission.timing.dt
    # the graph's formation nodes also run the end step (on its odometry, the last state);
    # the twin stops before it: what is decided there is never flown
    graph = [(r['at_s'], r['vehicle'], r['reason'], r['version']) for r in summary['replans']
             if round(r['at_s'] / dt) < run.end_step]
    mine = [(round(e.step * dt, 9), n, e.reason, e.version) for n, e in run.events
            if e.what == 'decided']
    assert len(mine) >= 2 and 'track 0 blocks the path' in mine[0][2]
    assert graph == mine


def test_the_twin_ends_where_the_graph_ends_having_flown_as_far(flights):
    summary, run, mission, _ = flights
    assert summary['outcome'] == 'partial' and summary['steps'] - 1 == run.end_step
    assert any(n == 'auv1' and e.what == 'applied' for n, e in run.events)
    for k, v in enumerate(summary['vehicles']):
        flown = metrics.path_length(run.positions[k])
        assert v['path_length_flown_m'] == pytest.approx(flown, abs=1e-6), v['name']
    assert np.isfinite(run.positions[:, -1]).all()


def test_each_composed_world_model_takes_its_simulators_detections_in_process(flights):
    *_, mission, logs = flights
    said = '\n'.join(f.read_text(errors='replace') for f in sorted(logs.glob('*.log')))
    handed = said.count('detections handed over by the simulator in this process')
    assert handed == len(mission.vehicles), said[-3000:]
    assert 'detections from DDS' not in said
