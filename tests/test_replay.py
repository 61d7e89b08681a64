"""auv-replay as a real process: a recording replayed into auv-record gives the same bytes per
topic; QoS (transient-local) is kept so late subscribers get latched messages; /clock follows the
recording's timeline and a recorded /clock is not republished; a split bag plays file after
file, from --start-offset for --playback-duration, with --remap renaming; SIGINT stops it with
exit 130. What the recorder wrote is read with rosbags' and mcap's readers."""

from __future__ import annotations

import signal
import time

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from auv_bag import BagWriter, QosDurability, Split, TopicInfo, make_qos
from auv_bag.metadata import metadata_counts as recorded

pytestmark = pytest.mark.ros
DT = 100_000_000  # 0.1 s steps
STEPS = 60
T_START = 10 * DT  # the recording's first log time
LOCKSTEP = make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=100)
LATCHED = make_qos(durability=QosDurability.TRANSIENT_LOCAL, depth=1)
VOLATILE = make_qos(depth=10)
EXCLUDE = ('--exclude', '^/(rosout|parameter_events)$')
FAST = ('--flush-period', '0.05', '--ros-args', '-p', 'metadata_period:=0.05')


def write_recording(path, split: Split | None = None) -> dict[str, list[bytes]]:
    """A lockstep-like recording (log times T_START + k DT; odometry x = k); returns the bytes
    written per topic (/clock aside)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    sent: dict[str, list[bytes]] = {'/r/odom': [], '/r/latched': [], '/r/stats': []}
    with BagWriter(path, split=split or Split()) as w:
        types = {'/clock': ('rosgraph_msgs/msg/Clock', LATCHED),
                 '/r/odom': ('nav_msgs/msg/Odometry', LOCKSTEP),
                 '/r/latched': ('std_msgs/msg/String', LATCHED),
                 '/r/stats': ('diagnostic_msgs/msg/DiagnosticArray', VOLATILE)}
        ch = {name: w.add_topic(TopicInfo(name, typ, (q,))) for name, (typ, q) in types.items()}

        def put(topic, t, msg):
            data = serialize_message(msg)
            w.write(ch[topic], t, data)
            sent.get(topic, []).append(data)

        put('/r/latched', T_START, String(data='the plan'))
        for k in range(STEPS):
            t = T_START + k * DT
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


def wait_until(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.02)


def rosbags_read(path) -> tuple[dict[str, list[bytes]], dict[str, list[int]]]:
    """Bytes and log times per topic, by rosbags' reader."""
    data: dict[str, list[bytes]] = {}
    times: dict[str, list[int]] = {}
    with Reader(path) as reader:
        for c, t, raw in reader.messages():
            data.setdefault(c.topic, []).append(raw)
            times.setdefault(c.topic, []).append(t)
    return data, times


def mcap_read(path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    for f in sorted(path.glob('*.mcap')):
        with open(f, 'rb') as stream:
            for _, ch, m in make_reader(stream, validate_crcs=True).iter_messages():
                out.setdefault(ch.topic, []).append(m.data)
    return out


def replay_into_record(processes, src, dst, label, expected: dict[str, int], *play_args):
    """Play ``src`` at 4x into a fresh sim-time auv-record writing ``dst``, until it holds
    ``expected`` messages per topic; return what it wrote (rosbags' view)."""
    rec = processes.start('auv-record', '-o', str(dst), '--use-sim-time', *EXCLUDE, *FAST,
                          label=f'record-{label}')
    play = processes.start('auv-replay', str(src), '--rate', '4', '--wait-for-subscribers',
                           *play_args, label=f'replay-{label}')
    assert play.wait(60) == 0, processes.log(f'replay-{label}')
    wait_until(lambda: all(recorded(dst).get(t) == n for t, n in expected.items()), 10,
               f'{expected} in {dst}')
    rec.send_signal(signal.SIGINT)
    assert rec.wait(10) == 130, processes.log(f'record-{label}')
    got, times = rosbags_read(dst)
    assert {t: got[t] for t in expected} == {t: v for t, v in mcap_read(dst).items()
                                             if t in expected}
    return got, times


def wire(data: bytes) -> bytes:
    """CDR as it comes off Fast DDS: padded with zeros to a multiple of 4 bytes."""
    return data + bytes(-len(data) % 4)


def clock_ns(data: bytes) -> int:
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    c = deserialize_message(data, Clock).clock
    return c.sec * 10**9 + c.nanosec


def test_replay_into_record_gives_the_same_bytes(processes, tmp_path):
    """Synthetic bag -> replay -> record B -> replay -> record C: C holds B's bytes exactly
    (and B holds the synthetic bytes as DDS carries them, padded to 4 bytes)."""
    src, b_dir, c_dir = tmp_path / 'a', tmp_path / 'b', tmp_path / 'c'
    sent = write_recording(src)
    counts = {t: len(v) for t, v in sent.items()}
    got_b, times_b = replay_into_record(processes, src, b_dir, 'b', counts)
    assert {t: got_b[t] for t in sent} == {t: [wire(d) for d in v] for t, v in sent.items()}
    got_c, _ = replay_into_record(processes, b_dir, c_dir, 'c', counts)
    assert {t: got_c[t] for t in sent} == {t: got_b[t] for t in sent}
    with Reader(c_dir) as reader:
        durability = {c.topic: c.ext.offered_qos_profiles[0].durability
                      for c in reader.connections}
    assert durability['/r/odom'] == durability['/r/latched'] == QosDurability.TRANSIENT_LOCAL
    assert durability['/r/stats'] == QosDurability.VOLATILE
    # /clock came from the player (the recorded one was skipped): the recording's timeline,
    # monotonic, a tick before each step's messages, from the first log time to the last
    clocks = [clock_ns(d) for d in got_b['/clock']]
    assert clocks == sorted(clocks)
    assert clocks[0] >= T_START and clocks[-1] == T_START + (STEPS - 1) * DT
    assert {T_START + k * DT for k in range(STEPS)} <= set(clocks)
    # the recorder ran on the replayed sim time: odometry log times track the originals
    lag = [b - (T_START + k * DT) for k, b in enumerate(times_b['/r/odom'])]
    assert max(abs(x) for x in lag) <= 2 * DT, lag


def test_split_bag_plays_its_window_renamed(processes, tmp_path):
    """--start-offset 2 --playback-duration 1.5 on a bag split every second, /r/odom remapped:
    exactly the odometry of steps 20 to 34, on /renamed/odom, and the clock from 2 s in."""
    src, dst = tmp_path / 'split', tmp_path / 'window'
    sent = write_recording(src, Split(max_duration_ns=10 * DT))
    assert len(list(src.glob('*.mcap'))) == STEPS // 10
    first, last = 20, 35  # the window [T_START + 2 s, T_START + 3.5 s) in steps
    got, times = replay_into_record(
        processes, src, dst, 'window', {'/renamed/odom': last - first},
        '--start-offset', '2', '--playback-duration', '1.5', '--remap', '/r/odom:=/renamed/odom')
    assert '/r/odom' not in got
    assert got['/renamed/odom'] == [wire(d) for d in sent['/r/odom'][first:last]]
    assert got['/r/stats'] == [wire(d) for d in sent['/r/stats'][first // 5:last // 5]]
    clocks = [clock_ns(d) for d in got['/clock']]
    assert min(clocks) >= T_START + first * DT and max(clocks) == T_START + (last - 1) * DT
    assert '/r/latched' not in got  # logged at the start, before the window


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
    node = rclpy.create_node('late_listener', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    clocks: list[int] = []
    node.create_subscription(Clock, '/clock',
                             lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    # the latched message is logged at T_START: once the clock is past it, it has been sent
    assert spin_until(executor, lambda: clocks and clocks[-1] > T_START + 2 * DT, 15.0)
    latched: list[str] = []
    node.create_subscription(String, '/r/latched', lambda m: latched.append(m.data),
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert spin_until(executor, lambda: latched, 10.0)
    assert latched == ['the plan']
    t_wall0, t_sim0 = time.monotonic(), clocks[-1]
    spin_until(executor, lambda: clocks[-1] - t_sim0 >= 10**9, 5.0)
    rate = (clocks[-1] - t_sim0) / 1e9 / (time.monotonic() - t_wall0)
    assert 0.7 < rate < 1.3, rate  # the timeline advances at about --rate 1
    assert clocks == sorted(clocks) and clocks[-1] <= T_START + STEPS * DT
    play.send_signal(signal.SIGINT)
    assert play.wait(10) == 130
    executor.shutdown()
    node.destroy_node()
