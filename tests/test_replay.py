"""auv-replay as a real process: a recording replayed into auv-record gives the same bytes per
topic; QoS (transient-local) is kept so late subscribers get latched messages; /clock follows the
recording's timeline and a recorded /clock is not republished; SIGINT stops it with exit 0."""

from __future__ import annotations

import signal
import time

import pytest

from auv_bringup import bag

pytestmark = pytest.mark.ros
DT = 100_000_000  # 0.1 s steps
STEPS = 60
LOCKSTEP = bag.Qos('reliable', 'transient_local', 'keep_last', 100)
LATCHED = bag.Qos('reliable', 'transient_local', 'keep_last', 1)
VOLATILE = bag.Qos('reliable', 'volatile', 'keep_last', 10)


def write_recording(path) -> dict[str, list[bytes]]:
    """A lockstep-like recording on the sim timeline (log times t_k = k * DT, from 1 s)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    sent: dict[str, list[bytes]] = {'/r/odom': [], '/r/latched': [], '/r/stats': []}
    with bag.BagWriter(path) as w:
        ch = {
            '/clock': w.add_topic(bag.TopicInfo('/clock', 'rosgraph_msgs/msg/Clock', (LATCHED,))),
            '/r/odom': w.add_topic(bag.TopicInfo('/r/odom', 'nav_msgs/msg/Odometry',
                                                 (LOCKSTEP,))),
            '/r/latched': w.add_topic(bag.TopicInfo('/r/latched', 'std_msgs/msg/String',
                                                    (LATCHED,))),
            '/r/stats': w.add_topic(bag.TopicInfo('/r/stats',
                                                  'diagnostic_msgs/msg/DiagnosticArray',
                                                  (VOLATILE,))),
        }

        def put(topic, t, msg):
            data = serialize_message(msg)
            w.write(ch[topic], t, data)
            if topic in sent:
                sent[topic].append(data)

        t_start = 10 * DT
        put('/r/latched', t_start, String(data='the plan'))
        for k in range(STEPS):
            t = t_start + k * DT
            stamp = Time(sec=t // 10**9, nanosec=t % 10**9)
            put('/clock', t, Clock(clock=stamp))
            odom = Odometry()
            odom.header.stamp = stamp
            odom.pose.pose.position.x = float(k)
            put('/r/odom', t, odom)
            if k % 5 == 0:
                put('/r/stats', t, DiagnosticArray(status=[DiagnosticStatus(
                    name='link 0->1', values=[KeyValue(key='delivered', value=str(k))])]))
    return sent


def replay_into_record(processes, src, dst, label):
    """Play ``src`` at 4x into a fresh sim-time auv-record writing ``dst``; return its messages."""
    rec = processes.start('auv-record', '-o', str(dst), '--use-sim-time', '--exclude',
                          '^/(rosout|parameter_events)$', label=f'record-{label}')
    time.sleep(1.0)
    play = processes.start('auv-replay', str(src), '--rate', '4', '--wait-for-subscribers',
                           label=f'replay-{label}')
    assert play.wait(60) == 0, processes.log(f'replay-{label}')
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(10) == 0, processes.log(f'record-{label}')
    got: dict[str, list[bytes]] = {}
    log_times: dict[str, list[int]] = {}
    for m in bag.read_messages(dst):
        got.setdefault(m.topic, []).append(m.data)
        log_times.setdefault(m.topic, []).append(m.log_time)
    return got, log_times


def wire(data: bytes) -> bytes:
    """CDR as it comes off Fast DDS: padded with zeros to a multiple of 4 bytes."""
    return data + bytes(-len(data) % 4)


def test_replay_into_record_gives_the_same_bytes(processes, tmp_path):
    """Synthetic bag -> replay -> record B -> replay -> record C: C holds B's bytes exactly
    (and B holds the synthetic bytes as DDS carries them, padded to 4 bytes)."""
    src, b_dir, c_dir = tmp_path / 'a', tmp_path / 'b', tmp_path / 'c'
    sent = write_recording(src)
    got_b, times_b = replay_into_record(processes, src, b_dir, 'b')
    for topic, data in sent.items():
        assert got_b.get(topic) == [wire(d) for d in data], topic
    got_c, _ = replay_into_record(processes, b_dir, c_dir, 'c')
    for topic in sent:
        assert got_c[topic] == got_b[topic], topic
    info = bag.bag_info(c_dir)
    assert info.topic('/r/odom').qos_profiles[0].durability == 'transient_local'
    assert info.topic('/r/latched').qos_profiles[0].durability == 'transient_local'
    assert info.topic('/r/stats').qos_profiles[0].durability == 'volatile'
    # /clock came from the player (the recorded one was skipped): the recording's timeline,
    # monotonic, from the first message time to the last
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    clocks = [(c := deserialize_message(d, Clock).clock).sec * 10**9 + c.nanosec
              for d in got_b['/clock']]
    assert clocks == sorted(clocks)
    assert clocks[0] >= 10 * DT and clocks[-1] == (10 + STEPS - 1) * DT
    ticks = {10 * DT + k * DT for k in range(STEPS)}
    assert ticks <= set(clocks)  # one tick before each step's messages, at least
    # the recorder ran on the replayed sim time: odom log times track the originals
    expected = [10 * DT + k * DT for k in range(STEPS)]
    lag = [b - a for a, b in zip(expected, times_b['/r/odom'], strict=True)]
    assert max(abs(x) for x in lag) <= 2 * DT, lag


def test_late_subscriber_gets_latched_and_clock_follows(processes, ros_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from rostools import spin_until
    from std_msgs.msg import String

    rclpy, ctx = ros_context
    src = tmp_path / 'a'
    write_recording(src)
    play = processes.start('auv-replay', str(src), '--rate', '1', '--delay', '0',
                           label='replay')
    time.sleep(2.5)  # the latched message (first in the recording) has been published
    node = rclpy.create_node('late_listener', context=ctx)
    latched, clocks = [], []
    latched_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, '/r/latched', lambda m: latched.append(m.data), latched_qos)
    node.create_subscription(Clock, '/clock',
                             lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    assert spin_until(executor, lambda: latched and len(clocks) >= 10, 15.0), (latched, clocks)
    assert latched == ['the plan']
    assert clocks == sorted(clocks)
    assert clocks[0] >= 10 * DT and clocks[-1] <= (10 + STEPS) * DT
    t_wall0, t_sim0 = time.monotonic(), clocks[-1]
    spin_until(executor, lambda: False, 1.0)
    rate = (clocks[-1] - t_sim0) / 1e9 / (time.monotonic() - t_wall0)
    assert 0.6 < rate < 1.4, rate  # the timeline advances at about --rate 1
    play.send_signal(signal.SIGINT)
    assert play.wait(10) == 0
    executor.shutdown()
    node.destroy_node()
