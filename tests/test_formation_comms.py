"""Topic level: the channel process and a formation process, each against a test stand-in.

The packets are built here from the documented layout (a 24-byte state packet ``<BBIfh3f``,
then packets of a kind byte and a fixed body) and the rx framing is read here too (``<I``
step, then ``<BBIIQBB`` records with their payload), so the tests check the nodes against
ARCHITECTURE.md, not against their own encoders. The stand-in plays the simulators too: the
channel's physics comes from the truth it publishes on ``/<ns>/ground_truth/odom``, never from
the positions the frames claim.

1. ``auv-comms``, fixed-delay model: a frame per vehicle every period, verdicts exactly the
   delay later, along edges only, range losses named; bad tx frames ignored and counted.
2. ``auv-comms``, acoustic model: TDMA slots, deliveries at ceil((t + airtime + d / c) / dt)
   for the true distance d, announced by a PENDING verdict at the verdict step, each carrying
   the exact travel time in nanoseconds.
3. ``auv-comms``, frames of two kinds: a state packet and a track cross with the frame's own
   airtime and the verdict at its fixed step; a frame over the slot's budget is cut at a
   whole packet; a packet of an unknown kind goes as sent, is counted and logged once, and no
   step stalls.
4. ``auv-formation``: a packet from an unknown sender, one claiming to be the vehicle itself,
   a broken rx message and an unknown kind after a state packet move nothing, while a
   neighbour's report does.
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
HEADER, RECORD = struct.Struct('<I'), struct.Struct('<BBIIQBB')
TRACK = struct.Struct('<BH3f3ffB')                # kind byte 1, then the track's 31 bytes
PACKET_V, PENDING_V, LOST_V = 0, 1, 2            # verdicts
RANGE_R = 1                                      # a reason


def packet(sender, step, theta, pos, rate=1.0, flags=0):
    return PACKET.pack(sender, flags, step, theta, round(rate * 1e4), *map(float, pos))


def parse_rx(data):
    """(step, [(verdict, sender, sent, due, reason, payload, travel_ns), ...])"""
    data = bytes(data)
    (step,) = HEADER.unpack_from(data, 0)
    at, out = HEADER.size, []
    while at < len(data):
        verdict, sender, sent, due, travel, reason, n = RECORD.unpack_from(data, at)
        at += RECORD.size
        out.append((verdict, sender, sent, due, reason, data[at:at + n], travel))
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
        from nav_msgs.msg import Odometry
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
        self.truth = {n: self.node.create_publisher(Odometry, f'/{n}/ground_truth/odom',
                                                    lockstep_qos()) for n in names}

    def _on_rx(self, n, msg):
        step, records = parse_rx(msg.data)
        assert step not in self.rx[n], f'two rx messages for {n} at step {step}'
        self.rx[n][step] = records

    def send(self, name, data):
        self.tx[name].publish(bytes_msg(data))

    def true_at(self, name, step, pos):
        """The simulator's part: where ``name`` truly is at ``step``."""
        self.truth[name].publish(odom_msg(step * DT_NS, pos))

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
            sent[i, j] = packet(i, j, 0.1 * j, (0.0, 0.0, 0.0))   # frames' claims: ignored
            stand.true_at(n, j, pos)
            stand.send(n, sent[i, j])
        assert stand.until(lambda j=j: all(j + latency in stand.rx[n] for n in names)), (
            j, processes.log('comms')[-600:])
    assert stand.until(lambda: stand.stats and stand.stats[-1].header.stamp.sec == 5)
    stand.node.destroy_node()

    for n in names:  # an rx message exactly at every verdict step, nowhere else
        assert sorted(stand.rx[n]) == [j + latency for j in sends], n
    heard = {n: [(step, *r) for step, rs in stand.rx[n].items() for r in rs] for n in names}
    for n in names:
        for step, verdict, sender, sent_step, due, _, payload, travel in heard[n]:
            assert step == sent_step + latency == due
            assert travel == 0, 'a fixed-delay model has no travel time'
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
                                       'fault': 0, 'silent': 0}
    assert last['comms: a1 -> a2']['range'] == out_of_range     # the truth is symmetric
    links = 4                                                    # a0-a1 and a1-a2, both ways
    assert last['comms: kind state'] == {
        'sent': links * len(sends), 'delivered': links * len(sends) - 2 * out_of_range,
        'dropped': 2 * out_of_range, 'overflow': 0}
    assert 'comms: a0 -> a2' not in last
    assert last['comms: unknown senders']['ignored'] == bad
    assert processes.log('comms').count('ignored a tx packet') == 1


def test_acoustic_channel_delivers_at_the_computed_step(processes, ros_context):
    """Two vehicles, 1.0 s slots (a0 at steps 0, 20, ..., a1 at 10, 30, ...), 1200 bit/s: a
    frame is due at ceil((t_j + 8 * 24 / 1200 + d / 1500) / dt) for the true distance d at the
    sending step, whatever the frame claims; its verdict two steps (ceil(0.16 / 0.1)) after
    sending says so, and the record carries the exact travel time."""
    rclpy, ctx = ros_context
    names = ['a0', 'a1']
    processes.start('auv-comms', '--ros-args', '-p', 'vehicles:=[a0,a1]',
                    '-p', 'model:=acoustic', '-p', 'dropout:=0.0', '-p', 'dt:=0.1',
                    '-p', 'critical_range:=1000.0', '-p', 'max_range:=1000.0',
                    '-p', 'initial_positions:=[0.0,0.0,0.0,100.0,0.0,0.0]', label='comms')
    stand = StandIn(rclpy, ctx, names)
    a1_at = [150.0, 600.0, 900.0, 990.0, 40.0, 750.0]    # where a1 truly is, cycle by cycle
    cycles, airtime, c = len(a1_at), 8 * 24 / 1200, 1500.0
    sent = {}
    for n in range(cycles):
        for j in (20 * n, 20 * n + 10):   # the truth at both sending steps of the cycle
            stand.true_at('a0', j, (0.0, 0.0, 0.0))
            stand.true_at('a1', j, (a1_at[n], 0.0, 0.0))
        # what the frames claim of their senders' positions is a lie the physics ignores
        sent[0, 20 * n] = packet(0, 20 * n, 2.0 * n, (5000.0, 0, 0))
        sent[1, 20 * n + 10] = packet(1, 20 * n + 10, 2.0 * n + 1, (-5000.0, 0, 0))
        stand.send('a0', sent[0, 20 * n])
        stand.send('a1', sent[1, 20 * n + 10])

    def due(j, d):
        return max(j + 2, math.ceil((j * DT + airtime + d / c) / DT - 1e-9))

    expected, distance = {}, {}            # (sender, sent step) -> arrival step, true d
    for n in range(cycles):
        for s, j in ((0, 20 * n), (1, 20 * n + 10)):
            distance[s, j] = a1_at[n]
            expected[s, j] = due(j, a1_at[n])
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
        assert at[arrival][6] == round((airtime + distance[s, j] / c) * 1e9), (s, j)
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


def track(code=1, ident=7):
    """A track packet as the kind table lays it out: kind byte, then 31 bytes."""
    return TRACK.pack(code, ident, 100.0, 200.0, 50.0, 0.5, -0.5, 0.0, 12.0, 200)


def test_frames_of_two_kinds_cross_with_their_airtime_and_unknown_kinds_never_stall(
        processes, ros_context):
    """Slots of 2.0 s give a budget of floor((2.0 - 1000 / 1500) * 1200 / 8) = 200 bytes: a
    state packet and a track (56 bytes) fit and take 8 * 56 / 1200 s on the air; the verdict
    stays two steps after sending. A frame of 24 + 7 tracks (248 bytes) is cut to the five
    that fit. A frame whose second packet is of an unknown kind goes as sent, is counted, and
    the steps after it flow."""
    rclpy, ctx = ros_context
    names = ['a0', 'a1']
    processes.start('auv-comms', '--ros-args', '-p', 'vehicles:=[a0,a1]',
                    '-p', 'model:=acoustic', '-p', 'slot:=2.0', '-p', 'dt:=0.1',
                    '-p', 'stats_period:=2.0', label='comms')
    stand = StandIn(rclpy, ctx, names)
    d, c = 300.0, 1500.0
    frames = {0: packet(0, 0, 0.0, (0, 0, 0)) + track(),
              40: packet(0, 40, 4.0, (0, 0, 0)) + track() * 7,
              80: packet(0, 80, 8.0, (0, 0, 0)) + track() + bytes([99]) + bytes(12),
              120: packet(0, 120, 12.0, (0, 0, 0)) + track()}
    for j in range(0, 160, 20):           # a0 at 0, 40, ...; a1 at 20, 60, ...
        stand.true_at('a0', j, (0.0, 0.0, 0.0))
        stand.true_at('a1', j, (d, 0.0, 0.0))
        if j % 40 == 0:
            stand.send('a0', frames.get(j, packet(0, j, 0.1 * j, (0, 0, 0))))
        else:
            stand.send('a1', packet(1, j, 0.1 * j, (d, 0, 0)))
    assert stand.until(lambda: 126 in stand.rx['a1'] and stand.stats
                       and stand.stats[-1].header.stamp.sec >= 14, 20.0), (
        processes.log('comms')[-800:])
    stand.node.destroy_node()

    got = {(r[2], step): r for step, rs in stand.rx['a1'].items() for r in rs}
    for j, size in ((0, 56), (40, 24 + 5 * 32), (80, 24 + 32 + 13), (120, 56)):
        airtime = 8 * size / 1200
        arrival = math.ceil((j * DT + airtime + d / c) / DT - 1e-9)
        assert got[j, j + 2][0] == (PENDING_V if arrival > j + 2 else PACKET_V), j
        packet_rec = got[j, arrival]
        assert packet_rec[0] == PACKET_V and len(packet_rec[5]) == size, (j, packet_rec)
        assert packet_rec[5] == frames[j][:size], 'the frame as sent, cut to whole packets'
        assert packet_rec[6] == round((airtime + d / c) * 1e9), j
    last = stand.last_stats()
    assert last['comms: kind track']['overflow'] == 2              # the two that did not fit
    assert last['comms: kind track']['delivered'] == 1 + 5 + 1 + 1
    assert last['comms: unknown kinds']['frames'] == 1
    log = processes.log('comms')
    assert log.count('unknown packet kind 99') == 1, 'logged once'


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
        return RECORD.pack(verdict, sender, sent, sent + 1, 0, 0, len(payload)) + payload

    steps, lagging_from, broken_at, unknown_at = 150, 50, 30, 40
    pos = (0.0, 0.0, 10.0)
    theta0 = -2.0
    for k in range(steps):
        t_ns = k * DT_NS
        nominal = theta0 + DT * k
        if k > 0:
            j = k - 1
            th1 = nominal - DT - (3.0 if k >= lagging_from else 0.0)
            tail = bytes([99, 1, 2]) if k == unknown_at else b''   # a kind nobody knows
            body = (record(PACKET_V, 1, j, packet(1, j, th1, (DT * j, 20.0, 10.0)) + tail)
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
    # theta = -100, the broken message and the unknown kind changed nothing ...
    assert np.allclose(th[:lagging_from + 1], nominal[:lagging_from + 1], atol=1e-6)
    # ... while the neighbour's report 3 s behind slows it down, as fast as the
    # acceleration limit lets it (0.05 m/s^2 on a 2 m/s path: 1.25 s lost in 10 s).
    assert th[-1] < nominal[-1] - 0.5 and np.all(np.diff(th) >= 0)
    log = processes.log('formation')
    assert log.count('ignored a packet') == 1 and 'sender 7 is not a neighbour' in log
    assert log.count('comms/rx ignored') == 1
    assert log.count('unknown packet kind 99') == 1, 'logged once'
