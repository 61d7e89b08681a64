"""auv-record as a real process under a burst and when it lags: a burst of 10 000 messages
from publishers with the graph's lockstep QoS is recorded whole; a recorder that lags its
publishers (the single-threaded executor, the slower one) writes its
whole backlog when stopped the moment the publishers have their acknowledgements, as the
launcher stops it last at the end of a mission; and ``--custom-data`` reaches the bag's
metadata, a bad pair refused in one line.

Counts are read back from the bag with the mcap library and rosbags (every message once, in
order); nothing waits on a fixed time."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rostools import wait_until

from auv_common.qos import LOCKSTEP

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent
TS = get_typestore(Stores.ROS2_JAZZY)
#: Topics and messages per topic of the burst.
TOPICS, BURST = 20, 500


def burst(ros_context, rec, name: str, count: int = BURST) -> dict[str, int]:
    """Publish ``count`` odometry messages on each of TOPICS lockstep topics as fast as rclpy
    can, once the recorder has subscribed; returns after every message is acknowledged, with
    the counts published."""
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration

    rclpy, ctx = ros_context
    node = rclpy.create_node(name, context=ctx)
    pubs = [node.create_publisher(Odometry, f'/{name}/v{k}/odom', LOCKSTEP)
            for k in range(TOPICS)]
    wait_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), 60,
               'the recorder to subscribe', rec)
    msg = Odometry()
    for i in range(count):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 10**8, 10**9)
        msg.pose.pose.position.x = float(i)
        for p in pubs:
            p.publish(msg)
    for p in pubs:
        assert p.wait_for_all_acked(Duration(seconds=60))
    node.destroy_node()
    return {f'/{name}/v{k}/odom': count for k in range(TOPICS)}


def recorded(bag: Path, topics) -> dict[str, list[float]]:
    """Each topic's odometry x, in the order the bag holds them (rosbags' reader)."""
    out: dict[str, list[float]] = {t: [] for t in topics}
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        for c, _, raw in reader.messages(connections=conns):
            out[c.topic].append(TS.deserialize_cdr(raw, c.msgtype).pose.pose.position.x)
    return out


def mcap_counts(bag: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for f in sorted(bag.glob('*.mcap')):
        with open(f, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        assert summary is not None and summary.statistics is not None
        for cid, n in summary.statistics.channel_message_counts.items():
            topic = summary.channels[cid].topic
            counts[topic] = counts.get(topic, 0) + n
    return counts


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_a_burst_is_recorded_whole_even_by_a_recorder_stopped_while_it_lags(
        processes, ros_context, tmp_path, executor):
    bag = tmp_path / 'bag'
    rec = processes.start('auv-record', '-o', str(bag), '--executor', executor, '--exclude',
                          '^/(rosout|parameter_events)$')
    sent = burst(ros_context, rec, f'burst_{executor}')
    # stopped at once, as the launcher stops it: what it has not written yet is its backlog
    rec.send_signal(signal.SIGINT)
    assert rec.wait(120) == 130
    assert mcap_counts(bag) == sent
    xs = recorded(bag, sent)
    assert all(x == [float(i) for i in range(BURST)] for x in xs.values())


def test_custom_data_reaches_the_bags_metadata(processes, tmp_path, capsys):
    bag = tmp_path / 'bag'
    rec = processes.start('auv-record', '-o', str(bag), '--custom-data',
                          'optimizer=i-gwo (auv_planner 0.1.0)', 'site=tank')
    wait_until(lambda: (bag / 'metadata.yaml').is_file(), 60, 'the bag', rec)
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(60) == 143
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['custom_data'] == {'optimizer': 'i-gwo (auv_planner 0.1.0)', 'site': 'tank'}
    # auv-bag info in this process (its process-level behaviour has tests of its own)
    from auv_bag.cli import main

    capsys.readouterr()
    previous = signal.getsignal(signal.SIGTERM)   # main() turns SIGTERM into an exception
    try:
        assert main(['info', str(bag)]) == 0
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert '  optimizer: i-gwo (auv_planner 0.1.0)' in capsys.readouterr().out.splitlines()


@pytest.mark.parametrize('pair', ['no-equals', '=value'])
def test_a_custom_data_entry_that_is_not_key_value_exits_2_in_one_line(tmp_path, pair):
    p = subprocess.run([str(Path(sys.executable).parent / 'auv-record'), '-o',
                        str(tmp_path / 'bag'), '--custom-data', pair], capture_output=True,
                       text=True, timeout=60)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and 'Traceback' not in p.stderr, p.stderr
    assert 'custom_data' in lines[0] and pair in lines[0]
    assert not (tmp_path / 'bag').exists()


def test_messages_a_stopped_recorder_never_gets_are_reported_lost(processes, ros_context,
                                                                  tmp_path):
    """A publisher keeping only its last message (keep-last 1) sends 5000 while the recorder
    is stopped (SIGSTOP): far more than the transport holds for a stopped reader, so the
    middleware cannot give it the overwritten ones, and the recorder says how many were lost,
    once in its log, and exactly in its closing lines."""
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    bag = tmp_path / 'bag'
    rec = processes.start('auv-record', '-o', str(bag), '--exclude',
                          '^/(rosout|parameter_events)$')
    rclpy, ctx = ros_context
    node = rclpy.create_node('lossy', context=ctx)
    pub = node.create_publisher(Odometry, '/lossy/odom',
                                QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    wait_until(lambda: pub.get_subscription_count() > 0, 60, 'the recorder to subscribe', rec)
    msg = Odometry()
    pub.publish(msg)
    assert pub.wait_for_all_acked(Duration(seconds=30))
    rec.send_signal(signal.SIGSTOP)
    try:
        for i in range(1, 5001):
            msg.header.stamp.sec = i
            pub.publish(msg)
    finally:
        rec.send_signal(signal.SIGCONT)
    assert pub.wait_for_all_acked(Duration(seconds=30))
    wait_until(lambda: 'message(s) lost' in processes.log('auv-record'), 30,
               'the loss to be reported', rec)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(60) == 130
    node.destroy_node()
    log = processes.log('auv-record')
    assert log.count('/lossy/odom: ') == 1 and 'message(s) lost before they reached us' in log
    kept = mcap_counts(bag)['/lossy/odom']
    assert kept < 5001                              # the control: some were lost indeed
    assert f'{5001 - kept} messages lost before they reached the recorder, on 1 topics' in log, log


def test_a_recorder_that_cannot_finish_its_bag_exits_1_whatever_stopped_it(ros_context, tmp_path):
    # it holds everything until it is stopped (no flush before: --flush-period 1000), and a
    # file-size limit below what it then writes refuses the end of the bag: stopped by SIGINT,
    # it must still say the bag is not whole (exit 1, not the 130 of a finished bag)
    import resource

    limit = 5_000

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / 'bag'
    rec = subprocess.Popen([str(BIN / 'auv-record'), '-o', str(bag), '--flush-period', '1000',
                            '--exclude', '^/(rosout|parameter_events)$'],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=small_files)
    try:
        burst(ros_context, rec, 'burst_limit', count=30)      # 600 messages: no chunk full
        assert rec.poll() is None                    # nothing written yet: still recording
        rec.send_signal(signal.SIGINT)
        _, err = rec.communicate(timeout=120)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.communicate()
    assert rec.returncode == 1, err[-2000:]
    assert 'File too large' in err and 'Traceback' not in err, err[-2000:]
    assert sum(f.stat().st_size for f in bag.glob('*.mcap')) <= limit
