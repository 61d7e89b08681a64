"""Whole missions through the real graph: entry points as processes, DDS on localhost.

Each test runs ``auv-mission`` as a user would and checks what it leaves behind: its exit code
and summary, and the recording, read back with two independent readers.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.ros

DATA = Path(__file__).parent / 'data'
BIN = Path(sys.executable).parent
LOCKSTEP_TOPICS = [f'/{v}/{t}' for v in ('auv0', 'auv1') for t in ('odom', 'reference', 'thrust')]


def mission_cmd(mission: str, bag: Path, *extra: str) -> list[str]:
    return [str(BIN / 'auv-mission'), str(DATA / mission), '--bag', str(bag), '--domain',
            os.environ['ROS_DOMAIN_ID'], *extra]


def run_mission(mission: str, bag: Path, *extra: str, timeout: float = 240) -> tuple[int, dict]:
    out = subprocess.run(mission_cmd(mission, bag, '--json', *extra), capture_output=True,
                         text=True, timeout=timeout)
    assert out.stdout.strip(), out.stderr[-3000:]
    return out.returncode, json.loads(out.stdout)


def mcap_messages(bag: Path) -> dict[str, list[bytes]]:
    """Per-topic message bytes, read by the mcap library with CRC checks on."""
    from mcap.reader import make_reader

    files = sorted(bag.glob('*.mcap'))
    assert len(files) == 1, files
    out: dict[str, list[bytes]] = {}
    with open(files[0], 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            out.setdefault(channel.topic, []).append(message.data)
    return out


def test_short_mission_completes_and_its_bag_reads_back(tmp_path):
    bag = tmp_path / 'short'
    code, summary = run_mission('short-mission.yaml', bag)
    assert code == 0 and summary['completed'], summary
    assert [v['name'] for v in summary['vehicles']] == ['auv0', 'auv1']
    for v in summary['vehicles']:
        assert v['final_error_m'] <= 2.0
        assert v['path_length_flown_m'] >= v['path_length_planned_m'] * 0.95
    assert summary['min_clearance_m'] >= summary['safety_distance_m']
    assert summary['min_separation_m'] >= 2 * summary['safety_distance_m']

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    types = {t['topic_metadata']['name']: t['topic_metadata']['type']
             for t in meta['topics_with_message_count']}
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    expected = {'/clock': 'rosgraph_msgs/msg/Clock', '/obstacles':
                'visualization_msgs/msg/MarkerArray', '/comms/stats':
                'diagnostic_msgs/msg/DiagnosticArray'}
    for v in ('auv0', 'auv1'):
        expected |= {f'/{v}/path': 'nav_msgs/msg/Path', f'/{v}/odom': 'nav_msgs/msg/Odometry',
                     f'/{v}/reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                     f'/{v}/thrust': 'geometry_msgs/msg/WrenchStamped',
                     f'/{v}/control/error': 'sensor_msgs/msg/JointState',
                     f'/{v}/comms/tx': 'std_msgs/msg/Float64MultiArray',
                     f'/{v}/comms/rx': 'std_msgs/msg/Float64MultiArray'}
    for topic, type_ in expected.items():
        assert types.get(topic) == type_, topic

    # Second reader: the mcap library, CRCs checked; counts agree with metadata.yaml.
    by_topic = mcap_messages(bag)
    assert {t: len(m) for t, m in by_topic.items()} == {t: c for t, c in counts.items() if c}
    steps = summary['steps']
    for v in ('auv0', 'auv1'):
        assert counts[f'/{v}/path'] == 1
        # one odometry per step; the graph runs on for a moment while the launcher stops it,
        # and the stamps checked below show there is no gap
        assert counts[f'/{v}/odom'] >= steps
        assert counts[f'/{v}/thrust'] >= steps - 2

    # Third: rosbags deserialises every odometry, stamps strictly increasing by dt.
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/auv1/odom']
        stamps = [store.deserialize_cdr(raw, c.msgtype).header.stamp
                  for c, _, raw in reader.messages(connections=conns)]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert ns[0] == 0 and all(b - a == 100_000_000 for a, b in zip(ns, ns[1:], strict=False))


def test_same_seed_gives_the_same_messages_byte_for_byte(tmp_path):
    runs = []
    for i in range(2):
        code, summary = run_mission('tiny-mission.yaml', tmp_path / f'run{i}', '--seed', '7')
        assert code == 0, summary
        runs.append(mcap_messages(tmp_path / f'run{i}'))
    for topic in LOCKSTEP_TOPICS:
        a, b = runs[0][topic], runs[1][topic]
        # The launcher stops a run some wall-clock moment after the goal is reached, so one run
        # may hold a few more steps than the other: every step both hold must be identical.
        n = min(len(a), len(b))
        assert n > 100, topic
        assert a[:n] == b[:n], f'{topic} differs between two runs with the same seed'


def test_another_seed_gives_other_messages(tmp_path):
    """The determinism test above would pass for a graph ignoring its seed; this one would not."""
    bags = []
    for seed in (7, 8):
        code, _ = run_mission('tiny-mission.yaml', tmp_path / f's{seed}', '--seed', str(seed))
        assert code == 0
        bags.append(mcap_messages(tmp_path / f's{seed}'))
    assert bags[0]['/auv0/comms/rx'] != bags[1]['/auv0/comms/rx']


def start(mission: str, bag: Path) -> subprocess.Popen:
    return subprocess.Popen(mission_cmd(mission, bag, '--json'), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def recorded(bag: Path, topic: str) -> int:
    """Messages on ``topic`` so far, from the metadata.yaml the recorder refreshes as it goes."""
    try:
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return 0
    return sum(t['message_count'] for t in meta.get('topics_with_message_count') or []
               if t['topic_metadata']['name'] == topic)


def wait_for_progress(proc: subprocess.Popen, bag: Path, steps: int = 150,
                      timeout: float = 90) -> None:
    """Wait until the recording holds ``steps`` odometry messages of the leader."""
    deadline = time.monotonic() + timeout
    while recorded(bag, '/auv0/odom') < steps:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, 'the mission made no progress'
        time.sleep(0.2)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_signal_stops_everything_and_leaves_a_finalised_bag(tmp_path, sig):
    bag = tmp_path / 'interrupted'
    proc = start('short-mission.yaml', bag)
    wait_for_progress(proc, bag)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    summary = json.loads(out)
    assert summary['reason'] == 'interrupted' and not summary['completed']
    assert (bag / 'metadata.yaml').exists()
    by_topic = mcap_messages(bag)  # finished file: summary section, CRCs good
    assert len(by_topic['/auv0/odom']) > 50
    assert_no_children_left(bag)


def assert_no_children_left(bag: Path) -> None:
    ps = subprocess.run(['ps', '-eo', 'args'], capture_output=True, text=True).stdout
    params = str(bag.parent / f'.{bag.name}.logs' / 'params.yaml')
    assert params not in ps, 'a node of the mission is still running'


def test_a_killed_node_is_reported_by_name(tmp_path):
    bag = tmp_path / 'killed'
    proc = start('short-mission.yaml', bag)
    wait_for_progress(proc, bag)
    params = str(bag.parent / f'.{bag.name}.logs' / 'params.yaml')
    ps = subprocess.run(['pgrep', '-f', f'auv-controller.*{params}.*__ns:=/auv1'],
                        capture_output=True, text=True).stdout.split()
    assert len(ps) == 1, ps
    os.kill(int(ps[0]), signal.SIGKILL)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    summary = json.loads(out)
    assert 'auv1/controller died' in summary['reason'] and '-9' in summary['reason']
    mcap_messages(bag)  # the recording is finalised all the same
    assert_no_children_left(bag)


def test_composed_vehicles_fly_the_same_mission(tmp_path):
    """--compose runs each vehicle's three nodes in one auv-vehicle process, same messages."""
    code, summary = run_mission('tiny-mission.yaml', tmp_path / 'composed', '--seed', '7',
                                '--compose')
    assert code == 0 and summary['completed'], summary
    composed = mcap_messages(tmp_path / 'composed')
    code, _ = run_mission('tiny-mission.yaml', tmp_path / 'separate', '--seed', '7')
    assert code == 0
    separate = mcap_messages(tmp_path / 'separate')
    a, b = composed['/auv1/odom'], separate['/auv1/odom']
    n = min(len(a), len(b))
    assert n > 100 and a[:n] == b[:n]
