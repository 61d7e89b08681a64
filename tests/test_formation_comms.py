"""Topic level: the channel process and a formation process, each against a test stand-in.

The packets are built here from the documented layout (24 bytes, ``<BBIfh3f``) and the rx
framing is read here too (``<I`` step, then ``<BBIIBB`` records with their payload), so the
tests check the nodes against ARCHITECTURE.md, not against their own encoders.

1. ``auv-comms``, fixed-delay model: a packet per vehicle every period, verdicts exactly the
   delay later, along edges only, range losses named; bad tx packets ignored and counted.
2. ``auv-comms``, acoustic model: TDMA slots, deliveries at ceil((t + airtime + d / c) / dt),
   announced by a PENDING verdict at the verdict step.
3. ``auv-formation``: a packet from an unknown sender, one claiming to be the vehicle itself
   and a broken rx message move nothing, while a neighbour's report does.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from rostools import obstacles_msg, odom_msg, path_msg, spin_until

pytestmark = pytest.mark.ros

DT = 0.1
DT_NS = 100_000_000
PACKET = struct.Struct('<BBIfh3f')
HEADER, RECORD = struct.Struct('<I'), struct.Struct('<BBIIBB')
PACKET_V, PENDING_V, LOST_V = 0, 1, 2            # verdicts
RANGE_R = 1                                      # a reason


def packet(sender, step, theta, pos, rate=1.0, flags=0):
    return PACKET.pack(sender, flags, step, theta, round(rate * 1e4), *map(float, pos))


def parse_rx(data):
    """(step, [(verdict, sender, sent, due, reason, payload), ...])"""
    data = bytes(data)
    (step,) = HEADER.unpack_from(data, 0)
    at, out = HEADER.size, []
    while at < len(data):
        *fields, n = RECORD.unpack_from(data, at)
        at += RECORD.size
        out.append((*fields, data[at:at + n]))
        at += n
    return step, out


def lockstep_qos(depth=200, latched=True):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def bytes_msg(data):
    from std_msgs.msg import UInt8MultiArray
    return UInt8MultiArray(data=bytes(data))


class StandIn:
    """A test node that records every vehicle's rx messages and sends their tx."""

    def __init__(self, rclpy, ctx, names):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import UInt8MultiArray

        self.node = rclpy.create_node('stand_in_formation', context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.rx = {n: {} for n in names}           # receiver -> step -> records
        self.stats = []
        for n in names:
            self.node.create_subscription(UInt8MultiArray, f'/{n}/comms/rx',
                                          lambda m, n=n: self._on_rx(n, m), lockstep_qos())
        self.node.create_subscription(DiagnosticArray, '/comms/stats', self.stats.append,
                                      lockstep_qos(10, latched=False))
        self.tx = {n: self.node.create_publisher(UInt8MultiArray, f'/{n}/comms/tx',
                                                 lockstep_qos()) for n in names}

    def _on_rx(self, n, msg):
        step, records = parse_rx(msg.data)
        assert step not in self.rx[n], f'two rx messages for {n} at step {step}'
        self.rx[n][step] = records

    def send(self, name, data):
        self.tx[name].publish(bytes_msg(data))

    def until(self, predicate, timeout=10.0):
        return spin_until(self.ex, predicate, timeout)

    def last_stats(self):
        return {s.name: {kv.key: int(kv.value) for kv in s.values}
                for s in self.stats[-1].status}


def test_fixed_channel_reports_once_a_period_along_edges_in_range(processes, ros_context):
    rclpy, ctx = ros_context
    names = ['a0', 'a1', 'a2']
    processes.start('auv-comms', '--ros-args', '-p', 'vehicles:=[a0,a1,a2]',
                    '-p', 'edges:=[a0-a1,a1-a2]', '-p', 'range:=100.0', '-p', 'delay:=0.25',
                    '-p', 'period:=0.5', '-p', 'dropout:=0.0', '-p', 'dt:=0.1',
                    '-p', 'seed:=3', label='comms')
    stand = StandIn(rclpy, ctx, names)
    period, latency = 5, 3                 # 0.5 s and ceil(0.25 / 0.1) steps
    sends, away = list(range(0, 50, period)), 25   # from step 25 on, a2 is 150 m from a1
    sent = {}
    bad = 0
    for j in sends:
        if j == 10:                        # three bad packets, each ignored and counted
            stand.send('a0', packet(1, j, 0.0, (0, 0, 0)))        # a1's index on a0's topic
            stand.send('a0', b'\x00' * 10)                         # not a packet
            stand.send('a1', packet(1, 7, 0.0, (0, 50, 10)))       # off the schedule
            bad += 3
        for i, n in enumerate(names):
            pos = (0.0, 50.0 * i + (150.0 if i == 2 and j >= away else 0.0), 10.0)
            sent[i, j] = packet(i, j, 0.1 * j, pos)
            stand.send(n, sent[i, j])
        assert stand.until(lambda j=j: all(j + latency in stand.rx[n] for n in names)), (
            j, processes.log('comms')[-600:])
    assert stand.until(lambda: stand.stats and stand.stats[-1].header.stamp.sec == 5)
    stand.node.destroy_node()

    for n in names:  # an rx message exactly at every verdict step, nowhere else
        assert sorted(stand.rx[n]) == [j + latency for j in sends], n
    heard = {n: [(step, *r) for step, rs in stand.rx[n].items() for r in rs] for n in names}
    for n in names:
        for step, verdict, sender, sent_step, due, _, payload in heard[n]:
            assert step == sent_step + latency == due
            if verdict == PACKET_V:
                assert payload == sent[sender, sent_step], 'the bytes sent, untouched'
    assert {r[2] for r in heard['a0']} == {1} == {r[2] for r in heard['a2']}  # a0-a2: no edge
    from_a2 = {r[3]: (r[1], r[5]) for r in heard['a1'] if r[2] == 2}
    assert from_a2 == {j: (PACKET_V, 0) if j < away else (LOST_V, RANGE_R) for j in sends}
    assert all(r[1] == PACKET_V for r in heard['a1'] if r[2] == 0)
    last = stand.last_stats()
    out_of_range = sum(j >= away for j in sends)
    assert last['comms: a2 -> a1']['range'] == out_of_range
    assert last['comms: a2 -> a1']['delivered'] == len(sends) - out_of_range
    assert last['comms: a0 -> a1'] == {'sent': len(sends), 'delivered': len(sends),
                                       'dropped': 0, 'range': 0, 'loss': 0, 'burst': 0,
                                       'silent': 0}
    assert 'comms: a0 -> a2' not in last
    assert last['comms: unknown senders']['ignored'] == bad
    assert processes.log('comms').count('ignored a tx packet') == 1


def test_acoustic_channel_delivers_at_the_computed_step(processes, ros_context):
    """Two vehicles, 1.0 s slots (a0 at steps 0, 20, ..., a1 at 10, 30, ...), 1200 bit/s: a
    packet is due at ceil((t_j + 8 * 24 / 1200 + d / 1500) / dt); its verdict two steps
    (ceil(0.16 / 0.1)) after sending says so."""
    rclpy, ctx = ros_context
    names = ['a0', 'a1']
    processes.start('auv-comms', '--ros-args', '-p', 'vehicles:=[a0,a1]',
                    '-p', 'model:=acoustic', '-p', 'dropout:=0.0', '-p', 'dt:=0.1',
                    '-p', 'critical_range:=1000.0', '-p', 'max_range:=1000.0',
                    '-p', 'initial_positions:=[0.0,0.0,0.0,100.0,0.0,0.0]', label='comms')
    stand = StandIn(rclpy, ctx, names)
    a1_at = [150.0, 600.0, 900.0, 990.0, 40.0, 750.0]    # where a1 reports from, cycle by cycle
    cycles, airtime, c = len(a1_at), 8 * 24 / 1200, 1500.0
    sent = {}
    for n in range(cycles):
        sent[0, 20 * n] = packet(0, 20 * n, 2.0 * n, (0, 0, 0))
        sent[1, 20 * n + 10] = packet(1, 20 * n + 10, 2.0 * n + 1, (a1_at[n], 0, 0))
        stand.send('a0', sent[0, 20 * n])
        stand.send('a1', sent[1, 20 * n + 10])

    def due(j, d):
        return max(j + 2, math.ceil((j * DT + airtime + d / c) / DT - 1e-9))

    expected = {}                          # (sender, sent step) -> arrival step
    for n in range(cycles):                # a0 hears where a1 last said it was (first: start)
        expected[0, 20 * n] = due(20 * n, 100.0 if n == 0 else a1_at[n - 1])
        expected[1, 20 * n + 10] = due(20 * n + 10, a1_at[n])
    assert len(set(e - j for (_, j), e in expected.items())) >= 4, 'distances tell apart'
    receiver = {0: 'a1', 1: 'a0'}
    assert stand.until(lambda: all(expected[s, j] in stand.rx[receiver[s]]
                                   for s, j in expected), 15.0), processes.log('comms')[-600:]
    stand.node.destroy_node()

    for (s, j), arrival in expected.items():
        records = {step: [r for r in rs if r[2] == j] for step, rs in
                   stand.rx[receiver[s]].items()}
        at = {step: rs[0] for step, rs in records.items() if rs}
        assert at[arrival][0] == PACKET_V and at[arrival][5] == sent[s, j], (s, j)
        if arrival > j + 2:
            assert at[j + 2][:4] == (PENDING_V, s, j, arrival), (s, j)
            assert sorted(at) == [j + 2, arrival]
        else:
            assert sorted(at) == [arrival]
    # the rx messages come only at verdict steps and announced arrivals
    for name in names:
        owed = {j + 2 for (s, j) in expected if receiver[s] == name} | {
            e for (s, _), e in expected.items() if receiver[s] == name}
        assert set(stand.rx[name]) == owed, name


def test_formation_ignores_unknown_senders_and_broken_rx(processes, ros_context):
    rclpy, ctx = ros_context
    from nav_msgs.msg import Odometry, Path
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import UInt8MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from visualization_msgs.msg import MarkerArray

    # fixed model, a report every step one step later: the node waits for rx at every k >= 1
    processes.start('auv-formation', '--ros-args', '-r', '__ns:=/auv0',
                    '-p', 'vehicles:=[auv0,auv1]', '-p', 'blend_time:=2.0',
                    '-p', 'period:=0.1', '-p', 'delay:=0.1', label='formation')
    node = rclpy.create_node('stand_in_channel', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    line = np.array([[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]])
    keep = [node.create_publisher(MarkerArray, '/obstacles', lockstep_qos(1))]
    keep[0].publish(obstacles_msg())
    for n, dy in (('auv0', 0.0), ('auv1', 20.0)):
        keep.append(node.create_publisher(Path, f'/{n}/path', lockstep_qos(1)))
        keep[-1].publish(path_msg(line + [0.0, dy, 0.0], [0.0, 100.0]))
    odom = node.create_publisher(Odometry, '/auv0/odom', lockstep_qos())
    rx = node.create_publisher(UInt8MultiArray, '/auv0/comms/rx', lockstep_qos())
    theta, refs = {}, {}
    node.create_subscription(
        UInt8MultiArray, '/auv0/comms/tx',
        lambda m: theta.__setitem__(PACKET.unpack(bytes(m.data))[2], PACKET.unpack(
            bytes(m.data))[3]), lockstep_qos())
    node.create_subscription(
        MultiDOFJointTrajectory, '/auv0/reference',
        lambda m: refs.__setitem__(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m),
        lockstep_qos())

    def record(verdict, sender, sent, payload=b''):
        return RECORD.pack(verdict, sender, sent, sent + 1, 0, len(payload)) + payload

    steps, lagging_from, broken_at = 150, 50, 30
    pos = (0.0, 0.0, 10.0)
    theta0 = -2.0
    for k in range(steps):
        t_ns = k * DT_NS
        nominal = theta0 + DT * k
        if k > 0:
            j = k - 1
            th1 = nominal - DT - (3.0 if k >= lagging_from else 0.0)
            body = (record(PACKET_V, 1, j, packet(1, j, th1, (DT * j, 20.0, 10.0)))
                    + record(PACKET_V, 7, j, packet(7, j, -100.0, (0, 0, 10)))  # unknown
                    + record(PACKET_V, 0, j, packet(0, j, -100.0, (0, 0, 10))))  # itself
            if k == broken_at:
                rx.publish(bytes_msg(HEADER.pack(k) + b'\x07\x01'))   # cut short: ignored
            rx.publish(bytes_msg(HEADER.pack(k) + body))
        odom.publish(odom_msg(t_ns, pos))
        assert spin_until(ex, lambda k=k, t_ns=t_ns: k in theta and t_ns in refs, 10.0), (
            k, processes.log('formation')[-600:])
        point = refs[t_ns].points[0]
        p, v = point.transforms[0].translation, point.velocities[0].linear
        pos = (p.x + DT * v.x, p.y + DT * v.y, p.z + DT * v.z)
    node.destroy_node()

    assert sorted(theta) == list(range(steps)), 'a packet every step, as scheduled'

    def theta_of(k):
        t = refs[k * DT_NS].points[0].time_from_start
        return t.sec + t.nanosec * 1e-9

    th = np.array([theta_of(k) for k in range(steps)])
    nominal = theta0 + DT * np.arange(steps)
    # In step with its one neighbour, theta advances at the nominal rate: the reports at
    # theta = -100 and the broken message changed nothing ...
    assert np.allclose(th[:lagging_from + 1], nominal[:lagging_from + 1], atol=1e-6)
    # ... while the neighbour's report 3 s behind slows it down, as fast as the
    # acceleration limit lets it (0.05 m/s^2 on a 2 m/s path: 1.25 s lost in 10 s).
    assert th[-1] < nominal[-1] - 0.5 and np.all(np.diff(th) >= 0)
    log = processes.log('formation')
    assert log.count('ignored a packet') == 1 and 'sender 7 is not a neighbour' in log
    assert log.count('comms/rx ignored') == 1
