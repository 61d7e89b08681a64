"""Topic level: the channel process and a formation process, each against a test stand-in.

1. ``auv-comms`` alone, the test playing three formation nodes on a line graph a0-a1-a2: rx(t_0)
   batches come empty, deliveries follow edges only, stop out of range, arrive exactly D steps
   later; a tx packet with a foreign sender_index is ignored and counted in /comms/stats.
2. ``auv-formation`` alone, the test playing the channel and the vehicle: a packet from an
   unknown sender (and one claiming to come from the vehicle itself) does not move theta,
   while a neighbour's report does.
"""

from __future__ import annotations

import numpy as np
import pytest
from rostools import obstacles_msg, odom_msg, path_msg, spin_until

pytestmark = pytest.mark.ros

DT_NS = 100_000_000




def qos(depth, latched=True, reliable=True):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def packet(i, t_ns, theta, pos):
    return [float(i), t_ns * 1e-9, theta, 1.0, *map(float, pos), *map(float, pos),
            0.0, 0.0, 0.0]


def multiarray(data, offset, n):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    msg = Float64MultiArray()
    msg.layout.data_offset = offset
    msg.layout.dim = [MultiArrayDimension(label='packet', size=n, stride=13 * n),
                      MultiArrayDimension(label='fields', size=13, stride=13)]
    msg.data = [float(x) for x in data]
    return msg


def test_channel_delivers_along_edges_in_range_with_delay(processes, ros_context):
    rclpy, ctx = ros_context
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    names = ['a0', 'a1', 'a2']
    processes.start('auv-comms', '--ros-args', '-p', 'vehicles:=[a0,a1,a2]',
                    '-p', 'edges:=[a0-a1,a1-a2]', '-p', 'range:=100.0', '-p', 'delay:=0.25',
                    '-p', 'dropout:=0.0', '-p', 'dt:=0.1', '-p', 'seed:=3', label='comms')
    node = rclpy.create_node('stand_in_formation', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    rx = {n: {} for n in names}
    stats = []
    for n in names:
        node.create_subscription(
            Float64MultiArray, f'/{n}/comms/rx',
            lambda m, n=n: rx[n].__setitem__(int(round(m.data[0] * 1e9)), list(m.data[1:])),
            qos(100))
    node.create_subscription(DiagnosticArray, '/comms/stats', stats.append, qos(10, False))
    tx = {n: node.create_publisher(Float64MultiArray, f'/{n}/comms/tx', qos(100)) for n in names}

    steps, away = 40, 20           # from step 20 on, a2 is 150 m from a1: out of range
    bogus = 0
    for k in range(steps):
        t_ns = k * DT_NS
        assert spin_until(ex, lambda t_ns=t_ns: all(t_ns in rx[n] for n in names), 10.0), (
            k, processes.log('comms')[-500:])
        if k == 0:
            assert all(rx[n][0] == [] for n in names)
        for i, n in enumerate(names):
            pos = (0.0, 50.0 * i + (150.0 if i == 2 and k >= away else 0.0), 10.0)
            tx[n].publish(multiarray(packet(i, t_ns, float(k), pos), 0, 1))
        if k % 4 == 0:
            tx['a0'].publish(multiarray(packet(7, t_ns, -100.0, (0, 0, 0)), 0, 1))
            bogus += 1
    assert spin_until(ex, lambda: all(steps * DT_NS in rx[n] for n in names), 10.0)
    spin_until(ex, lambda: len(stats) >= 4, 3.0)
    node.destroy_node()

    heard = {n: [] for n in names}        # (delivery step, sender, sent step)
    for n in names:
        for t_ns, data in rx[n].items():
            for j in range(0, len(data), 13):
                heard[n].append((t_ns // DT_NS, int(data[j]), int(round(data[j + 1] * 10))))
    for n in names:
        assert all(d - s == 3 for d, _, s in heard[n]), 'delay 0.25 s -> 3 whole steps'
        assert all(sender != 7 for _, sender, _ in heard[n])
    assert {s for _, s, _ in heard['a0']} == {1}                # a0-a2 is not an edge
    assert {s for _, s, _ in heard['a2']} == {1}
    from_a2 = sorted(s for _, sender, s in heard['a1'] if sender == 2)
    assert from_a2 == list(range(away)), 'delivered while in range only, every step'
    from_a0 = sorted(s for _, sender, s in heard['a1'] if sender == 0)
    assert from_a0 == list(range(steps - 2))                    # sent up to t_37, due by t_40
    last = {s.name: {kv.key: int(kv.value) for kv in s.values} for s in stats[-1].status}
    assert last['comms: a1 -> a2']['out_of_range'] == steps - away
    assert last['comms: a0 -> a1']['dropped'] == 0
    assert 'comms: a0 -> a2' not in last
    assert last['comms: unknown senders']['ignored'] == bogus
    assert processes.log('comms').count('ignored a tx packet') == 1


def test_formation_ignores_a_packet_from_an_unknown_sender(processes, ros_context):
    rclpy, ctx = ros_context
    from nav_msgs.msg import Odometry, Path
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from visualization_msgs.msg import MarkerArray

    processes.start('auv-formation', '--ros-args', '-r', '__ns:=/auv0',
                    '-p', 'vehicles:=[auv0,auv1]', '-p', 'blend_time:=2.0', label='formation')
    node = rclpy.create_node('stand_in_channel', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    line = np.array([[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]])
    keep = [node.create_publisher(MarkerArray, '/obstacles', qos(1))]
    keep[0].publish(obstacles_msg())
    for n, dy in (('auv0', 0.0), ('auv1', 20.0)):
        keep.append(node.create_publisher(Path, f'/{n}/path', qos(1)))
        keep[-1].publish(path_msg(line + [0.0, dy, 0.0], [0.0, 100.0]))
    odom = node.create_publisher(Odometry, '/auv0/odom', qos(100))
    rx = node.create_publisher(Float64MultiArray, '/auv0/comms/rx', qos(100))
    theta, refs = {}, {}
    node.create_subscription(
        Float64MultiArray, '/auv0/comms/tx',
        lambda m: theta.__setitem__(int(round(m.data[1] * 1e9)), m.data[2]), qos(100))
    node.create_subscription(
        MultiDOFJointTrajectory, '/auv0/reference',
        lambda m: refs.__setitem__(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m),
        qos(100))

    steps, lagging_from = 80, 50
    pos = (0.0, 0.0, 10.0)
    theta0 = -2.0
    for k in range(steps):
        t_ns = k * DT_NS
        nominal = theta0 + 0.1 * k
        batch = []
        if k > 0:
            sent = (k - 1) * DT_NS
            th1 = nominal - 0.1 - (3.0 if k >= lagging_from else 0.0)
            batch += packet(1, sent, th1, (0.1 * (k - 1), 20.0, 10.0))        # the neighbour
            batch += packet(7, sent, -100.0, (0.0, 0.0, 10.0))                # unknown sender
            batch += packet(0, sent, -100.0, (0.0, 0.0, 10.0))                # not a neighbour
        rx.publish(multiarray([t_ns * 1e-9, *batch], 1, len(batch) // 13))
        odom.publish(odom_msg(t_ns, pos))
        assert spin_until(ex, lambda t_ns=t_ns: t_ns in theta and t_ns in refs, 10.0), (
            k, processes.log('formation')[-600:])
        point = refs[t_ns].points[0]
        p, v = point.transforms[0].translation, point.velocities[0].linear
        pos = (p.x + 0.1 * v.x, p.y + 0.1 * v.y, p.z + 0.1 * v.z)
    node.destroy_node()

    th = np.array([theta[k * DT_NS] for k in range(steps)])
    nominal = theta0 + 0.1 * np.arange(steps)
    # In sync with its one neighbour, theta advances at the nominal rate exactly: the two
    # packets at theta = -100 changed nothing ...
    assert np.allclose(th[:lagging_from + 1], nominal[:lagging_from + 1], atol=1e-9)
    # ... while a neighbour's report 3 s behind does slow it down (the test can tell).
    assert th[-1] < nominal[-1] - 0.2
    assert processes.log('formation').count('unknown sender') == 1
