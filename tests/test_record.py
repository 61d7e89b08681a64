"""auv-record as a real process: nothing lost under load, QoS and type hashes recorded, late and
transient-local topics, sim-time log times, frames (/tf_static from a file, /tf from odometry),
splits by log time, clean finish on SIGINT/SIGTERM (exit 130/143), kill -9 + recovery, and a
bag that cannot be written (exit 1, one line, what was flushed recoverable).

Every bag is read back with rosbags (Reader + typestore) and with mcap's reader (CRCs on).
Synchronisation waits on conditions (subscriptions matched, counts in metadata.yaml), never on
a fixed sleep."""

from __future__ import annotations

import contextlib
import io
import math
import resource
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rostools import wait_until

from auv_bag import QosDurability, QosReliability, type_hash
from auv_bag.metadata import metadata_counts as recorded

pytestmark = pytest.mark.ros
TS = get_typestore(Stores.ROS2_JAZZY)
FAST = ('--flush-period', '0.05', '--ros-args', '-p', 'metadata_period:=0.05')


def qos(reliable=True, latched=False, depth=1000):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def wait_matched(proc, pubs, timeout=15.0) -> None:
    wait_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout,
               'the recorder to subscribe', proc)


def stop(proc, sig=signal.SIGINT, timeout=10.0) -> int:
    proc.send_signal(sig)
    return proc.wait(timeout)


def rosbags_messages(path, topic):
    """(log time, message) of ``topic``, decoded with a typestore built from the bag's own
    schema (so a type rosbags' store lacks decodes too)."""
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(conns[0].msgdef.data, conns[0].msgtype))
        return [(t, store.deserialize_cdr(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=conns)]


def mcap_counts(path) -> dict[str, int]:
    """Messages per topic by mcap's reader with CRCs, over every file; each ends in a Footer."""
    counts: dict[str, int] = {}
    for f in sorted(Path(path).glob('*.mcap')):
        with open(f, 'rb') as stream:
            for _, ch, _ in make_reader(stream, validate_crcs=True).iter_messages():
                counts[ch.topic] = counts.get(ch.topic, 0) + 1
        with open(f, 'rb') as stream:
            assert isinstance(list(StreamReader(stream, validate_crcs=True).records)[-1], Footer)
    return counts


def auv_bag(*args) -> subprocess.CompletedProcess:
    """``auv-bag ARGS`` in this process (its process-level behaviour has tests of its own):
    the exit status and what it printed on stdout and stderr."""
    from auv_bag.cli import main

    out, err = io.StringIO(), io.StringIO()
    previous = signal.getsignal(signal.SIGTERM)   # main() turns SIGTERM into an exception
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in args])
    finally:
        signal.signal(signal.SIGTERM, previous)
    return subprocess.CompletedProcess(['auv-bag', *map(str, args)], code, out.getvalue(),
                                       err.getvalue())


def clock_and_data(ros_context, name: str, topic: str):
    """A test node publishing /clock (latched, as auv-clock does) and UInt32 on ``topic``."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt32

    rclpy, ctx = ros_context
    node = rclpy.create_node(name, context=ctx)
    return (node, node.create_publisher(Clock, '/clock', qos(latched=True, depth=1)),
            node.create_publisher(UInt32, topic, qos()))


def test_nothing_lost_under_load(processes, ros_context, tmp_path):
    """Three reliable topics, 4,500 msg/s together for 1 s: published == recorded, per topic."""
    from nav_msgs.msg import Odometry
    from rclpy.duration import Duration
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
        o.pose.pose.position.x, u.data, a.data[0] = float(k), k, float(k)
        p_odom.publish(o)
        p_count.publish(u)
        p_arr.publish(a)
        time.sleep(max(0.0, (k + 1) / rate - (time.perf_counter() - t0)))  # pacing, not sync
    for p in (p_odom, p_count, p_arr):
        assert p.wait_for_all_acked(Duration(seconds=10))
    assert stop(rec) == 130
    expected = {'/load/odom': n, '/load/count': n, '/load/array': n}
    assert recorded(out) == mcap_counts(out) == expected
    assert [m.data for _, m in rosbags_messages(out, '/load/count')] == list(range(n))
    assert [m.pose.pose.position.x for _, m in rosbags_messages(out, '/load/odom')] == [
        float(k) for k in range(n)]
    with Reader(out) as reader:
        odom = next(c for c in reader.connections if c.topic == '/load/odom')
    hashes = {str(i.topic_type_hash) for i in node.get_publishers_info_by_topic('/load/odom')}
    assert hashes == {odom.digest} == {type_hash('nav_msgs/msg/Odometry')}
    assert odom.ext.offered_qos_profiles[0].reliability == QosReliability.RELIABLE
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
                          '/late/best_effort', *FAST)
    wait_until(lambda: recorded(out).get('/early/latched') == 1, 15, 'the latched message', rec)
    late = node.create_publisher(UInt32, '/late/best_effort', qos(reliable=False, depth=10))
    wait_matched(rec, [late])
    for k in range(20):
        late.publish(UInt32(data=k))
        time.sleep(0.01)  # pacing: best effort has no flow control
    wait_until(lambda: recorded(out).get('/late/best_effort', 0) >= 18, 10, 'the late topic')
    assert stop(rec, signal.SIGTERM) == 143
    assert set(mcap_counts(out)) == {'/early/latched', '/late/best_effort'}  # --topics filters
    assert [m.data for _, m in rosbags_messages(out, '/early/latched')] == [
        'said before the recorder existed']
    with Reader(out) as reader:
        profile = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    assert profile['/early/latched'].durability == QosDurability.TRANSIENT_LOCAL
    assert profile['/late/best_effort'].reliability == QosReliability.BEST_EFFORT
    got = [m.data for _, m in rosbags_messages(out, '/late/best_effort')]
    # best effort may drop on a busy machine: in order, no repeats, at most 2 of 20 lost
    assert got == sorted(set(got)) and set(got) <= set(range(20)) and len(got) >= 18
    node.destroy_node()


def test_sim_time_log_times_follow_clock(processes, ros_context, tmp_path):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt32

    node, clock, data = clock_and_data(ros_context, 'clock_publisher', '/sim/data')
    out = tmp_path / 'sim'
    rec = processes.start('auv-record', '-o', str(out), '--use-sim-time', '--topics', '/clock',
                          '/sim/data', *FAST)
    wait_matched(rec, [clock, data])
    steps, t0 = 10, 100
    for k in range(1, steps + 1):
        clock.publish(Clock(clock=Time(sec=t0 + k, nanosec=0)))
        wait_until(lambda k=k: recorded(out).get('/clock') == k, 10, f'/clock tick {k}', rec)
        data.publish(UInt32(data=k))
    wait_until(lambda: recorded(out).get('/sim/data') == steps, 10, 'the data')
    assert stop(rec) == 130
    stamps = [(m.data, t) for t, m in rosbags_messages(out, '/sim/data')]
    assert stamps == [(k, (t0 + k) * 10**9) for k in range(1, steps + 1)]
    node.destroy_node()


def test_static_tf_file_and_tf_from_odometry(processes, ros_context, tmp_path):
    """/tf_static (map -> map_ned, transient-local) before the first message, and one /tf per
    odometry message with its pose and log time."""
    from nav_msgs.msg import Odometry

    rclpy, ctx = ros_context
    frames = tmp_path / 'frames.yaml'
    frames.write_text('- {parent: map, child: map_ned, rpy: [3.141592653589793, 0, '
                      '1.5707963267948966]}\n')
    node = rclpy.create_node('odom_publisher', context=ctx)
    pub = node.create_publisher(Odometry, '/auv0/odom', qos())
    out = tmp_path / 'frames'
    rec = processes.start('auv-record', '-o', str(out), '--topics', '/auv0/odom',
                          '--static-tf', str(frames), '--tf-from-odometry', *FAST)
    wait_matched(rec, [pub])
    n = 5
    for k in range(n):
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'map_ned', 'auv0/base_link_frd'
        msg.header.stamp.sec = k
        msg.pose.pose.position.x, msg.pose.pose.position.z = float(k), 10.0 + k
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(k / 2), math.cos(
            k / 2)
        pub.publish(msg)
    wait_until(lambda: recorded(out).get('/tf') == n, 10, 'the /tf messages', rec)
    assert stop(rec) == 130
    assert mcap_counts(out) == {'/tf_static': 1, '/auv0/odom': n, '/tf': n}
    odom = rosbags_messages(out, '/auv0/odom')
    (t_static, static), = rosbags_messages(out, '/tf_static')
    assert t_static == odom[0][0]  # stamped and logged with the first message
    (s,) = static.transforms
    assert (s.header.frame_id, s.child_frame_id) == ('map', 'map_ned')
    r = s.transform.rotation
    assert (r.x, r.y, r.z, r.w) == pytest.approx((math.sqrt(0.5), math.sqrt(0.5), 0, 0))
    with Reader(out) as reader:
        tf_static = next(c for c in reader.connections if c.topic == '/tf_static')
    assert tf_static.ext.offered_qos_profiles[0].durability == QosDurability.TRANSIENT_LOCAL
    tf = rosbags_messages(out, '/tf')
    assert [t for t, _ in tf] == [t for t, _ in odom]
    for (_, o), (_, m) in zip(odom, tf, strict=True):
        (x,) = m.transforms
        assert (x.header.frame_id, x.child_frame_id) == ('map_ned', 'auv0/base_link_frd')
        assert x.header.stamp.sec == o.header.stamp.sec
        assert (x.transform.translation.x, x.transform.translation.z) == (
            o.pose.pose.position.x, o.pose.pose.position.z)
        assert x.transform.rotation.z == o.pose.pose.orientation.z
    node.destroy_node()


def test_split_by_log_time_on_the_sim_clock(processes, ros_context, tmp_path):
    """Ten sim seconds in a fraction of a wall second, files of 2 s of log time each."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import UInt32

    node, clock, data = clock_and_data(ros_context, 'split_publisher', '/split/data')
    out = tmp_path / 'split'
    rec = processes.start('auv-record', '-o', str(out), '--use-sim-time', '--topics',
                          '/split/data', '--max-bag-duration', '2', *FAST)
    wait_matched(rec, [data])
    n = 0
    for k in range(10):
        clock.publish(Clock(clock=Time(sec=k, nanosec=0)))
        for _ in range(5):
            data.publish(UInt32(data=n))
            n += 1
        time.sleep(0.02)  # pacing
    wait_until(lambda: recorded(out).get('/split/data') == n, 10, 'the data', rec)
    assert stop(rec) == 130
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    names = [f['path'] for f in meta['files']]
    assert names == meta['relative_file_paths'] == sorted(p.name for p in out.glob('*.mcap'))
    assert len(names) >= 3  # 10 s of log time in files of less than 2 s
    spans = []
    for name in names:
        with open(out / name, 'rb') as stream:
            times = [m.log_time for _, _, m in make_reader(stream).iter_messages()]
        assert max(times) - min(times) < 2 * 10**9
        spans.append((min(times), max(times)))
    assert all(a[1] < b[0] for a, b in zip(spans, spans[1:], strict=False))  # in order
    assert mcap_counts(out) == {'/split/data': n}
    assert [m.data for _, m in rosbags_messages(out, '/split/data')] == list(range(n))
    node.destroy_node()


def test_a_graph_type_missing_from_the_typestore_is_recorded(processes, ros_context, tmp_path):
    """nav_msgs/Goals (not in rosbags' Jazzy store): its schema comes from the installed .msg,
    and the hash computed from it is the one the graph announces."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Goals

    rclpy, ctx = ros_context
    node = rclpy.create_node('goals_publisher', context=ctx)
    pub = node.create_publisher(Goals, '/goals', qos())
    out = tmp_path / 'goals'
    rec = processes.start('auv-record', '-o', str(out), '--topics', '/goals', *FAST)
    wait_matched(rec, [pub])
    goal = PoseStamped()
    goal.pose.position.y = 7.5
    pub.publish(Goals(goals=[goal, goal]))
    wait_until(lambda: recorded(out).get('/goals') == 1, 10, 'the goals', rec)
    assert stop(rec) == 130
    ((_, msg),) = rosbags_messages(out, '/goals')
    assert [g.pose.position.y for g in msg.goals] == [7.5, 7.5]
    (info,) = node.get_publishers_info_by_topic('/goals')
    assert type_hash('nav_msgs/msg/Goals') == str(info.topic_type_hash)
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
        time.sleep(max(0.0, k / rate - (time.perf_counter() - t0)))  # pacing
    rec.kill()
    rec.wait(5)
    assert 'cut short' in auv_bag('info', out).stderr
    cp = auv_bag('recover', out)
    assert cp.returncode == 0, cp.stderr
    values = [m.data for _, m in rosbags_messages(out, '/steady')]
    assert values == list(range(len(values)))  # a prefix, in order, no holes
    assert k - len(values) <= rate * 1.0, (k, len(values))  # flushes every 0.5 s
    assert mcap_counts(out) == recorded(out) == {'/steady': len(values)}
    assert f'kept {len(values)} messages' in cp.stdout
    node.destroy_node()


def test_a_bag_folder_that_cannot_be_made_exits_1_naming_it(processes, tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a folder')
    rec = processes.start('auv-record', '-o', str(blocker / 'bag'), label='rec')
    assert rec.wait(30) == 1
    (line,) = processes.log('rec').strip().splitlines()
    assert line == (f'auv-record: {blocker / "bag"}: cannot create the bag folder: '
                    f'{blocker} is not a folder')


def test_a_full_disk_mid_run_exits_1_and_the_flushed_bag_recovers(processes, ros_context,
                                                                   tmp_path):
    """A file-size limit (RLIMIT_FSIZE, set on the running recorder) as the full disk."""
    from std_msgs.msg import Float64MultiArray

    rclpy, ctx = ros_context
    node = rclpy.create_node('big_publisher', context=ctx)
    pub = node.create_publisher(Float64MultiArray, '/big', qos())
    out = tmp_path / 'full'
    # chunks of 64 kB (8 messages): the first ones reach the disk well before the limit
    rec = processes.start('auv-record', '-o', str(out), '--topics', '/big', '--compression',
                          'none', '--ros-args', '-p', 'chunk_size:=65536', label='rec')
    wait_matched(rec, [pub])
    limit = 512 * 1024
    resource.prlimit(rec.pid, resource.RLIMIT_FSIZE, (limit, limit))
    sent = 0
    while rec.poll() is None and sent < 2000:
        pub.publish(Float64MultiArray(data=[float(sent)] * 1000))  # 8 kB each
        sent += 1
        time.sleep(0.005)  # pacing
    assert rec.wait(15) == 1
    errors = [ln for ln in processes.log('rec').splitlines() if ln.startswith('auv-record:')]
    assert errors == [errors[0]] and f'{out / "full_0.mcap"}: cannot write: File too large' \
        in errors[0]
    cp = auv_bag('recover', out)
    assert cp.returncode == 0, cp.stderr
    values = [m.data[0] for _, m in rosbags_messages(out, '/big')]
    assert values == [float(k) for k in range(len(values))] and values
    assert (out / 'full_0.mcap').stat().st_size <= limit + 64 * 1024
    node.destroy_node()
