"""The acoustic channel's range loss in the real graph: the shipped wide-area mission.

Its vehicles start 600 m and more apart (the followers 850 m), beyond the modem's
``critical_range`` of 500 m, so from the first TDMA cycle on a packet is lost with a probability
growing from 0 at 500 m to 1 at ``max_range`` (1000 m). ``auv-mission wide-area-acoustic --until
60`` is flown once, with a recording; ``/comms/stats`` (the channel node's counts per directed
link since start-up) must show range drops, and the run ends as ``--until`` documents it:
outcome ``partial``, exit 0.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from auv_bringup.catalog import find_mission
from auv_planner.mission import load_mission

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
MISSION = 'wide-area-acoustic'
UNTIL_S = 60.0
TYPES = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def flight(tmp_path_factory):
    """``auv-mission wide-area-acoustic --until 60 --bag DIR --json``, once: exit code, summary,
    and the last ``/comms/stats`` as {link name: {key: value}}."""
    bag = tmp_path_factory.mktemp('range-loss') / 'bag'
    out = subprocess.run([str(BIN / 'auv-mission'), MISSION, '--until', f'{UNTIL_S:g}',
                          '--bag', str(bag), '--json', '--domain', os.environ['ROS_DOMAIN_ID']],
                         capture_output=True, text=True, timeout=600)
    assert out.stdout.strip(), out.stderr[-3000:]
    last = None
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/comms/stats']
        for conn, _, raw in reader.messages(connections=conns):
            last = TYPES.deserialize_cdr(raw, conn.msgtype)
    assert last is not None, 'no /comms/stats in the recording'
    stats = {s.name: {kv.key: kv.value for kv in s.values} for s in last.status}
    return out.returncode, json.loads(out.stdout), stats


def test_the_wide_area_mission_starts_beyond_the_critical_range():
    m = load_mission(find_mission(MISSION))
    starts = np.array([v.start for v in m.vehicles])
    gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1)[np.triu_indices(3, 1)]
    assert m.comms.model.value == 'acoustic'
    assert m.comms.critical_range < gaps.min() and gaps.max() < m.comms.max_range


def test_range_loss_fires_and_the_run_ends_as_until_says(flight):
    code, summary, stats = flight
    assert code == 0 and summary['outcome'] == 'partial', summary.get('reason')
    assert summary['sim_time_s'] == pytest.approx(UNTIL_S, abs=0.2)
    links = {name: v for name, v in stats.items() if '->' in name}
    assert len(links) == 6                                      # three vehicles, both ways
    dropped = {name: int(v['range']) for name, v in links.items()}
    assert sum(dropped.values()) > 0, dropped
    # the followers, 850 m apart, lose more to range than the leader-follower links at 600 m
    far = dropped['comms: auv1 -> auv2'] + dropped['comms: auv2 -> auv1']
    near = dropped['comms: auv0 -> auv1'] + dropped['comms: auv1 -> auv0']
    assert far > near
    # every range drop is a packet that was sent and not delivered
    for name, v in links.items():
        assert int(v['sent']) >= int(v['delivered']) + int(v['range']), name
