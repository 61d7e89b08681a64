"""auv-foxglove as a real process beside a real graph, read by a WebSocket client that speaks the
Foxglove protocol (subprotocol foxglove.sdk.v1: serverInfo, advertise, subscribe, then binary
frames: opcode 1, u32 subscription id, u64 log time, payload).

The graph is one vehicle (auv-clock, auv-sim, auv-controller) with this test playing its
formation node (a hold reference per odometry step). What the client decodes (rosbags'
typestore) is compared with what an rclpy subscriber got for the same stamp; waits are on
predicates with timeouts, never fixed sleeps."""

from __future__ import annotations

import ipaddress
import json
import re
import struct
import time
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore
from rostools import reference_msg, spin_until
from websockets.sync.client import ClientConnection, connect

from auv_bag import message_definition
from auv_bag.tf import load_static_transforms
from auv_common.stamps import stamp_from_cdr

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
FRAMES = ROOT / 'ros2_ws' / 'src' / 'auv_viz' / 'foxglove' / 'frames.yaml'
TS = get_typestore(Stores.ROS2_JAZZY)
SUBPROTOCOL = 'foxglove.sdk.v1'
ODOM = 'nav_msgs/msg/Odometry'
TF = 'tf2_msgs/msg/TFMessage'
NS = 1_000_000_000


def wait_for(predicate, timeout: float, what: str):
    """The predicate's first truthy value within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.05)


def served_port(processes, label: str) -> int:
    """The port auv-foxglove says it serves on (it was started with --port 0)."""
    found = wait_for(lambda: re.search(r'serving ws://127\.0\.0\.1:(\d+)',
                                       processes.log(label)), 20.0, 'the server to listen')
    return int(found.group(1))


def listening_addresses(port: int) -> list[str]:
    """Addresses of the sockets listening on ``port`` (TCP, IPv4 and IPv6), from /proc."""
    out = []
    for table in ('/proc/net/tcp', '/proc/net/tcp6'):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].rsplit(':', 1)
            if int(hex_port, 16) == port and fields[3] == '0A':             # 0A: LISTEN
                raw = bytes.fromhex(address)
                words = b''.join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
                out.append(str(ipaddress.ip_address(words)))
    return out


class Client:
    """A Foxglove WebSocket client: channels from advertise, frames by subscription id."""

    def __init__(self, ws: ClientConnection):
        self.ws = ws
        self.info = json.loads(ws.recv(timeout=10))
        self.channels: dict[str, dict] = {}                    # topic -> advertised channel
        self.frames: dict[int, list[tuple[int, bytes]]] = {}    # subscription -> (t, data)
        self.times: list[int] = []                              # the server's clock [ns]

    def pump(self, timeout: float = 0.2) -> None:
        """Read what arrives within ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                msg = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            if isinstance(msg, bytes) and msg[0] == 2:                 # time (sim time)
                self.times.append(struct.unpack_from('<Q', msg, 1)[0])
            elif isinstance(msg, bytes):
                assert msg[0] == 1, f'opcode {msg[0]}'                 # message data
                sub, log_time = struct.unpack_from('<IQ', msg, 1)
                self.frames.setdefault(sub, []).append((log_time, msg[13:]))
            else:
                op = json.loads(msg)
                if op['op'] == 'advertise':
                    self.channels.update({c['topic']: c for c in op['channels']})

    def advertised(self, *topics: str, timeout: float = 20.0) -> None:
        def have():
            self.pump()
            return all(t in self.channels for t in topics)
        wait_for(have, timeout, f'advertise of {topics}')

    def subscribe(self, sub_id: int, topic: str) -> None:
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': self.channels[topic]['id']}]}))

    def received(self, sub_id: int, count: int = 1, timeout: float = 20.0):
        def have():
            self.pump()
            return len(self.frames.get(sub_id, [])) >= count
        wait_for(have, timeout, f'{count} frames on subscription {sub_id}')
        return self.frames[sub_id]


@pytest.fixture
def vehicle(processes, ros_context):
    """One vehicle /v1 stepping through the lockstep; yields the rclpy copies of its odometry
    (stamp -> serialized bytes) and a spin function."""
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common.qos import LOCKSTEP
    from auv_common.reference import Reference

    rclpy, ctx = ros_context
    node = rclpy.create_node('foxglove_test', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    target = Reference.hold((20.0, -5.0, 8.0, 0.4))
    ref = node.create_publisher(MultiDOFJointTrajectory, '/v1/reference', LOCKSTEP)
    odom: dict[int, bytes] = {}

    def on_odom(data: bytes) -> None:
        t = stamp_from_cdr(data)
        if t not in odom:
            odom[t] = data
            ref.publish(reference_msg(t, target))

    node.create_subscription(Odometry, '/v1/odom', on_odom, LOCKSTEP, raw=True)
    processes.start('auv-sim', '--ros-args', '-r', '__ns:=/v1',
                    '-p', 'initial_pose:=[0.0, 0.0, 5.0, 0.0]', label='sim')
    processes.start('auv-controller', '--ros-args', '-r', '__ns:=/v1', label='controller')
    processes.start('auv-clock', '--ros-args', '-p', "vehicles:=['v1']", label='clock')

    class Vehicle:
        pass

    v = Vehicle()
    v.odom, v.node = odom, node
    v.spin = lambda predicate, timeout: spin_until(executor, predicate, timeout)
    yield v
    executor.shutdown()
    node.destroy_node()


def test_odometry_reaches_a_client_byte_for_byte_with_frames(processes, vehicle):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    processes.start('auv-foxglove', '--port', '0', '--use-sim-time', '--static-tf', str(FRAMES),
                    '--tf-from-odometry', label='foxglove')
    port = served_port(processes, 'foxglove')
    assert listening_addresses(port) == ['127.0.0.1']        # loopback only, no IPv6 either
    assert vehicle.spin(lambda: len(vehicle.odom) > 20, 40.0), processes.log('clock')

    with connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                 open_timeout=10) as ws:
        client = Client(ws)
        assert client.info['op'] == 'serverInfo' and ws.subprotocol == SUBPROTOCOL
        client.advertised('/tf_static', '/tf', '/v1/odom')
        odom = client.channels['/v1/odom']
        assert (odom['encoding'], odom['schemaName'], odom['schemaEncoding']) == (
            'cdr', ODOM, 'ros2msg')
        assert odom['schema'] == message_definition(ODOM)
        assert client.channels['/tf_static']['schemaName'] == TF

        client.subscribe(1, '/v1/odom')
        frames = client.received(1, count=5)
        for log_time, payload in frames:
            stamp = stamp_from_cdr(payload)
            assert vehicle.spin(lambda s=stamp: s in vehicle.odom, 10.0)
            assert payload == vehicle.odom[stamp]              # relayed as published
            ours = TS.deserialize_cdr(payload, ODOM)
            theirs = deserialize_message(vehicle.odom[stamp], Odometry)
            p, q = ours.pose.pose.position, theirs.pose.pose.position
            assert (p.x, p.y, p.z) == (q.x, q.y, q.z)
            assert ours.header.stamp.sec * NS + ours.header.stamp.nanosec == stamp
            assert ours.child_frame_id == theirs.child_frame_id == 'v1/base_link_frd'
            assert abs(log_time - stamp) < 5 * NS              # log time is /clock time
        assert client.times and abs(client.times[-1] - max(vehicle.odom)) < 5 * NS

        # subscribed late: the static transforms still come (the backlog of /tf_static)
        client.subscribe(2, '/tf_static')
        (_, static), *_ = client.received(2)
        (expected,) = load_static_transforms(FRAMES)
        (tf,) = TS.deserialize_cdr(static, TF).transforms
        r = tf.transform.rotation
        assert (tf.header.frame_id, tf.child_frame_id) == (expected.parent, expected.child)
        assert (r.x, r.y, r.z, r.w) == pytest.approx(expected.rotation)

        client.subscribe(3, '/tf')                             # a transform per relayed odom
        (_, data), *_ = client.received(3)
        (body,) = TS.deserialize_cdr(data, TF).transforms
        assert (body.header.frame_id, body.child_frame_id) == ('map_ned', 'v1/base_link_frd')
        t = body.header.stamp.sec * NS + body.header.stamp.nanosec
        assert vehicle.spin(lambda: t in vehicle.odom, 10.0)
        odom_at_t = deserialize_message(vehicle.odom[t], Odometry).pose.pose.position
        tr = body.transform.translation
        assert (tr.x, tr.y, tr.z) == (odom_at_t.x, odom_at_t.y, odom_at_t.z)


def test_a_fast_topic_is_thinned_for_the_view_and_a_latched_one_is_kept(processes,
                                                                          ros_context):
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String, UInt32

    rclpy, ctx = ros_context
    node = rclpy.create_node('foxglove_load', context=ctx)
    fast = node.create_publisher(UInt32, '/load/count', 100)
    latched = node.create_publisher(String, '/load/latched', QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(String(data='said once, before anyone listened'))
    max_rate, burst = 20.0, 5.0
    processes.start('auv-foxglove', '--port', '0', '--max-rate', str(max_rate),
                    '--ros-args', '-p', f'burst:={burst}', label='foxglove')
    port = served_port(processes, 'foxglove')
    with connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL]) as ws:
        client = Client(ws)
        wait_for(lambda: fast.get_subscription_count() > 0, 20.0, 'the bridge to subscribe')
        client.advertised('/load/count', '/load/latched')
        client.subscribe(1, '/load/count')
        client.subscribe(2, '/load/latched')
        (_, said), = client.received(2)
        assert TS.deserialize_cdr(said, 'std_msgs/msg/String').data == \
            'said once, before anyone listened'
        rate, seconds = 400.0, 2.0                           # 20x the view's limit
        t0 = time.perf_counter()
        for k in range(int(rate * seconds)):
            fast.publish(UInt32(data=k))
            time.sleep(max(0.0, (k + 1) / rate - (time.perf_counter() - t0)))  # pacing
            if k % 50 == 0:
                client.pump(0.0)
        wall = time.perf_counter() - t0
        client.pump(1.0)                                     # what is still on its way
        got = [TS.deserialize_cdr(d, 'std_msgs/msg/UInt32').data for _, d in client.frames[1]]
    assert got == sorted(got)                                # in order, none twice
    assert len(got) <= max_rate * wall + burst + 1
    assert len(got) >= 0.5 * max_rate * seconds              # thinned, not starved
    node.destroy_node()


def test_a_port_in_use_fails_with_one_line(processes):
    first = processes.start('auv-foxglove', '--port', '0', label='first')
    port = served_port(processes, 'first')
    second = processes.start('auv-foxglove', '--port', str(port), label='second')
    assert second.wait(30) == 1
    lines = [line for line in processes.log('second').splitlines() if 'auv-foxglove' in line]
    assert lines == [f'auv-foxglove: cannot listen on 127.0.0.1:{port}: Failed to bind port: '
                     'Address already in use (os error 98)'], processes.log('second')
    assert first.poll() is None


def test_a_bad_parameter_stops_start_up_with_one_line(processes):
    proc = processes.start('auv-foxglove', '--max-rate', '-1', label='bad')
    assert proc.wait(30) == 2
    lines = processes.log('bad').strip().splitlines()
    assert len(lines) == 1 and 'max_rate' in lines[0], lines
