"""Navigation without GPS through the real graph: one short flight of a paper mission's
navigation twin, recorded, flown twice with the same seed.

The vehicles fly on their filters' estimates: the belief and the truth differ, the flying
nodes still read only the belief (the running graph is asked who reads the truth), the
sensors speak on their schedules, a USBL fix arrives late by the longest travel time and is
stamped with its measurement time, and the same seed gives the same bytes.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from rostools import bag_messages

BIN = Path(sys.executable).parent
MISSION = 'paper-moderate-same-source-ins'
UNTIL = 21.0                  # the fix measured at 20 s arrives at 20.7 s
DT = 0.1
STEPS = round(UNTIL / DT) + 1
#: Topics of each vehicle that the lockstep decides, compared between two flights.
LOCKSTEP = ('ground_truth/odom', 'odom', 'imu', 'dvl', 'depth', 'usbl/fix', 'reference',
            'thrust', 'comms/tx', 'comms/rx')


def fly(bag: Path) -> dict:
    out = subprocess.run([str(BIN / 'auv-mission'), MISSION, '--until', str(UNTIL), '--bag',
                          str(bag), '--json'], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)



@pytest.fixture(scope='module')
def flights(tmp_path_factory):
    root = tmp_path_factory.mktemp('navigation')
    first, second = fly(root / 'a'), fly(root / 'b')
    return (first, bag_messages(root / 'a')), (second, bag_messages(root / 'b'))


@pytest.mark.ros
def test_the_vehicles_fly_on_an_estimate_that_is_not_the_truth(flights):
    from auv_common import cdr

    (summary, recorded), _ = flights
    assert summary['outcome'] == 'partial' and summary['steps'] == STEPS
    for v in summary['vehicles']:
        n, nav = v['name'], v['navigation']
        truth, belief = recorded[f'/{n}/ground_truth/odom'], recorded[f'/{n}/odom']
        assert len(truth) == len(belief) == STEPS
        assert sum(a != b for a, b in zip(truth, belief, strict=True)) >= STEPS - 1, n
        assert 0.0 < nav['error_rms_m'] < 10.0 and 0.0 <= nav['consistency'] <= 1.0, nav
        for data in belief[1:]:
            _, _, (xx, _, _, yy, _, zz) = cdr.odometry_belief(data)
            assert xx > 0 and yy > 0 and zz > 0
    assert summary['formation_error_believed_rms_m'] is not None


@pytest.mark.ros
def test_nothing_that_flies_a_vehicle_reads_its_truth(flights):
    (summary, _), _ = flights
    readers = set(summary['truth_readers'])
    assert readers <= {'/comms', '/recorder', '/mission_monitor'}, readers
    assert '/comms' in readers                       # the channel's physics
    assert not any(r.endswith(('/controller', '/formation', '/nav', '/clock'))
                   for r in readers), readers


@pytest.mark.ros
def test_the_sensors_speak_on_their_schedules_and_a_fix_arrives_late(flights):
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    (summary, recorded), _ = flights
    for v in summary['vehicles']:
        n = v['name']
        assert len(recorded[f'/{n}/imu']) == STEPS                  # 10 Hz: every step
        assert len(recorded[f'/{n}/dvl']) == len(recorded[f'/{n}/depth']) == STEPS // 2 + 1
        fixes = [store.deserialize_cdr(d, 'geometry_msgs/msg/PoseWithCovarianceStamped')
                 for d in recorded[f'/{n}/usbl/fix']]
        # measured every 10 s from t = 10 s, delivered ceil(1000 m / 1500 m/s / dt) steps later
        assert [f.header.stamp.sec for f in fixes] == [10, 20]
        for f in fixes:
            assert f.pose.covariance[0] > 0                         # in range: a fix
            assert math.isclose(f.pose.covariance[0], f.pose.covariance[7])


@pytest.mark.ros
def test_the_same_seed_gives_the_same_bytes_with_navigation(flights):
    (a, first), (b, second) = flights
    names = [v['name'] for v in a['vehicles']]
    for n in names:
        for topic in LOCKSTEP:
            assert first[f'/{n}/{topic}'] == second[f'/{n}/{topic}'], (n, topic)
    assert [v['navigation'] for v in a['vehicles']] == [v['navigation'] for v in b['vehicles']]
