"""auv-record as a real process: nothing lost under load, QoS and type hashes recorded, late and
transient-local topics, sim-time log times, clean finish on SIGINT/SIGTERM, kill -9 + recovery.

Every bag is read back with rosbags (Reader + Jazzy typestore) and the mcap reader (CRCs on)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from auv_bringup import bag

pytestmark = pytest.mark.ros
TS = get_typestore(Stores.ROS2_JAZZY)


def qos(reliable=True, latched=False, depth=1000):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def wait_matched(proc, pubs, timeout=15.0):
    deadline = time.monotonic() + timeout
    while any(p.get_subscription_count() == 0 for p in pubs):
        assert proc.poll() is None, f'the recorder exited with {proc.returncode}'
        assert time.monotonic() < deadline, 'the recorder never subscribed'
        time.sleep(0.05)


def stop(proc, sig=signal.SIGINT, timeout=10.0) -> int:
    proc.send_signal(sig)
    return proc.wait(timeout)


def rosbags_values(path, topic, field):
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [field(TS.deserialize_cdr(raw, c.msgtype))
                for c, _, raw in reader.messages(connections=conns)]


def mcap_crc_count(path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open(bag.mcap_file(path), 'rb') as f:
        for _, ch, _ in make_reader(f, validate_crcs=True).iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
    with open(bag.mcap_file(path), 'rb') as f:
        assert isinstance(list(StreamReader(f, validate_crcs=True).records)[-1], Footer)
    return counts


def test_nothing_lost_under_load(processes, ros_context, tmp_path):
    """Three reliable topics, 4,500 msg/s together for 1 s: published == recorded, per topic."""
    from nav_msgs.msg import Odometry
    from std_msgs.msg import Float64MultiArray, UInt32

    rclpy, ctx = ros_context
    out = tmp_path / 'load'
    rec = processes.start('auv-record', '--output', str(out), '--exclude', '^/(rosout|param)')
    node = rclpy.create_node('load_publisher', context=ctx)
    p_odom = node.create_publisher(Odometry, '/load/odom', qos())
    p_count = node.create_publisher(UInt32, '/load/count', qos())
    p_arr = node.create_publisher(Float64MultiArray, '/load/array', qos())
    wait_matched(rec, [p_odom, p_count, p_arr])
    n, rate = 1500, 1500.0  # per topic: 4,500 msg/s in all, above a mission's load
    o, u, a = Odometry(), UInt32(), Float64MultiArray(data=[0.0] * 16)
    t0 = time.perf_counter()
    for k in range(n):
        o.pose.pose.position.x = float(k)
        u.data = k
        a.data[0] = float(k)
        p_odom.publish(o)
        p_count.publish(u)
        p_arr.publish(a)
        lag = (k + 1) / rate - (time.perf_counter() - t0)
        if lag > 0:
            time.sleep(lag)
    from rclpy.duration import Duration
    for p in (p_odom, p_count, p_arr):
        assert p.wait_for_all_acked(Duration(seconds=10))
    assert stop(rec) == 0
    expected = {'/load/odom': n, '/load/count': n, '/load/array': n}
    assert bag.bag_info(out).counts == expected
    assert mcap_crc_count(out) == expected
    assert rosbags_values(out, '/load/count', lambda m: m.data) == list(range(n))
    assert rosbags_values(out, '/load/odom', lambda m: m.pose.pose.position.x) == [
        float(k) for k in range(n)]
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == 3 * n
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert {k: v['message_count'] for k, v in topics.items()} == expected
    odom_meta = topics['/load/odom']['topic_metadata']
    hashes = {str(i.topic_type_hash) for i in node.get_publishers_info_by_topic('/load/odom')}
    assert odom_meta['type_description_hash'] in hashes
    assert odom_meta['type_description_hash'].startswith('RIHS01_')
    assert odom_meta['offered_qos_profiles'][0]['reliability'] == 'reliable'
    node.destroy_node()


def test_late_latched_and_best_effort_topics(processes, ros_context, tmp_path):
    """A transient-local message published before the recorder started is recorded, a topic that
    appears later is found, and a best-effort publisher gets a best-effort subscription."""
    from std_msgs.msg import String, UInt32

    rclpy, ctx = ros_context
    node = rclpy.create_node('early_publisher', context=ctx)
    latched = node.create_publisher(String, '/early/latched', qos(latched=True, depth=1))
    latched.publish(String(data='said before the recorder existed'))
    out = tmp_path / 'late'
    rec = processes.start('auv-record', '-o', str(out), '--topics', '/early/latched',
                          '/late/best_effort')
    time.sleep(2.0)
    late = node.create_publisher(UInt32, '/late/best_effort', qos(reliable=False, depth=10))
    wait_matched(rec, [late])
    time.sleep(0.3)
    for k in range(20):
        late.publish(UInt32(data=k))
        time.sleep(0.01)
    time.sleep(0.5)
    assert stop(rec, signal.SIGTERM) == 0
    info = bag.bag_info(out)
    assert set(info.counts) == {'/early/latched', '/late/best_effort'}  # --topics filters
    assert rosbags_values(out, '/early/latched', lambda m: m.data) == [
        'said before the recorder existed']
    assert info.topic('/early/latched').qos_profiles[0].durability == 'transient_local'
    assert info.topic('/late/best_effort').qos_profiles[0].reliability == 'best_effort'
    got = rosbags_values(out, '/late/best_effort', lambda m: m.data)
    assert got == sorted(got) and len(got) >= 15  # best effort on loopback: nearly all
    node.destroy_node()


def test_sim_time_log_times_follow_clock(processes, ros_context, tmp_path):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt32

    rclpy, ctx = ros_context
    node = rclpy.create_node('clock_publisher', context=ctx)
    clock = node.create_publisher(Clock, '/clock', qos(latched=True, depth=1))
    data = node.create_publisher(UInt32, '/sim/data', qos())
    out = tmp_path / 'sim'
    rec = processes.start('auv-record', '-o', str(out), '--use-sim-time', '--topics', '/clock',
                          '/sim/data')
    wait_matched(rec, [clock, data])
    time.sleep(0.5)
    for k in range(1, 21):
        clock.publish(Clock(clock=Time(sec=100 + k, nanosec=0)))
        time.sleep(0.03)  # let the recorder's TimeSource hear the new time
        data.publish(UInt32(data=k))
        time.sleep(0.02)
    time.sleep(0.5)
    assert stop(rec) == 0
    with Reader(out) as reader:
        conn = [c for c in reader.connections if c.topic == '/sim/data']
        stamps = [(TS.deserialize_cdr(raw, c.msgtype).data, t)
                  for c, t, raw in reader.messages(connections=conn)]
    assert [k for k, _ in stamps] == list(range(1, 21))
    for k, t in stamps:  # received after /clock = 100 + k s, before the next tick
        assert t == (100 + k) * 10**9
    node.destroy_node()


def test_kill9_loses_at_most_the_last_second_and_recovers(processes, ros_context, tmp_path):
    from std_msgs.msg import UInt32

    rclpy, ctx = ros_context
    node = rclpy.create_node('steady_publisher', context=ctx)
    pub = node.create_publisher(UInt32, '/steady', qos())
    out = tmp_path / 'killed'
    rec = processes.start('auv-record', '-o', str(out), '--topics', '/steady')
    wait_matched(rec, [pub])
    rate, seconds = 200.0, 3.0
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < seconds:
        pub.publish(UInt32(data=k))
        k += 1
        time.sleep(max(0.0, k / rate - (time.perf_counter() - t0)))
    rec.kill()
    rec.wait(5)
    published = k
    with pytest.raises(bag.BagError):
        bag.bag_info(out)  # cut: no summary
    cp = subprocess.run([processes_bin('auv-bag'), 'recover', str(out)], capture_output=True,
                        text=True, timeout=60)
    assert cp.returncode == 0, cp.stderr
    values = rosbags_values(out, '/steady', lambda m: m.data)
    assert values == list(range(len(values)))  # a prefix, in order, no holes
    assert published - len(values) <= rate * 1.0, (published, len(values))
    assert mcap_crc_count(out) == {'/steady': len(values)}
    assert bag.read_metadata(out).counts == {'/steady': len(values)}
    node.destroy_node()


def processes_bin(name: str) -> str:
    return str(Path(sys.executable).parent / name)
