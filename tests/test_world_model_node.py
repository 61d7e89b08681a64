"""Topic level: the formation node's world model (a sonar configured), against a stand-in graph.

One ``auv-formation`` process with ``sonar_range`` set: the test plays the simulator (odometry
and ``sonar/detections`` every ping), the planner and the channel (auv1's frames, one with a
track packet), and checks that the node waits for each ping, confirms a sphere after two pings,
drops the detection at auv1's reported position, shows auv1's track as heard, sends its own
confirmed track after the state packet (and never the heard one), and answers rogue
detections (wrong frame, NaN, wrong field layout, off the ping grid, out of order) with one
log line each and every step.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from rostools import obstacles_msg, odom_msg, path_msg
from test_bad_messages import HEADER, PACKET_V, RECORD, Stand, lines, stamp

pytestmark = pytest.mark.ros

DT, DT_NS = 0.1, 100_000_000
PING_STEPS = 5                                   # 2 Hz at dt 0.1 s
PACKET = struct.Struct('<BBIfh3f')               # the documented 24-byte state packet
TRACK = struct.Struct('<H3f3ffB')                # kind 1, after its kind byte
FIELDS = ('x', 'y', 'z', 'radius', 'quality')
TARGET = np.array([60.0, 5.0, 10.0])             # an obstacle [m, map_ned]
HEARD = (9, 150.0, -30.0, 10.0, 0.5, 0.0, 0.0, 6.0, 200)


def cloud(t_ns, rows, *, frame='auv0/sonar', names=FIELDS):
    """A detections cloud, built field by field (x, y, z, radius, quality float32)."""
    from sensor_msgs.msg import PointCloud2, PointField

    rows = np.asarray(rows, dtype='<f4').reshape(-1, len(names))
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.header.frame_id = frame
    msg.height, msg.width = 1, len(rows)
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, n in enumerate(names)]
    msg.is_bigendian = False
    msg.point_step = 4 * len(names)
    msg.row_step = msg.point_step * len(rows)
    msg.data = rows.tobytes()
    msg.is_dense = True
    return msg


def auv1_frame(j, tracks=()):
    """auv1's frame sent at step j: its state packet at (DT j, 20, 10), then track packets."""
    data = PACKET.pack(1, 0, j, -2.0 + DT * j, 10000, DT * j, 20.0, 10.0)
    for t in tracks:
        data += bytes((1,)) + TRACK.pack(*t)
    return data


def test_world_model_tracks_shares_and_survives_rogue_detections(processes, ros_context):
    from nav_msgs.msg import Odometry, Path
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import UInt8MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from visualization_msgs.msg import MarkerArray

    stand = Stand(ros_context, 'stand_in_world', '/')
    formation = processes.start('auv-formation', '--ros-args', '-r', '__ns:=/auv0',
                                '-p', 'vehicles:=[auv0,auv1]', '-p', 'blend_time:=2.0',
                                '-p', 'period:=0.1', '-p', 'delay:=0.1',
                                '-p', 'sonar_range:=120.0', '-p', 'sonar_rate:=2.0',
                                label='formation')
    latched = stand.qos.LATCHED
    obstacles = stand.pub(MarkerArray, '/obstacles', latched)
    paths = {n: stand.pub(Path, f'/{n}/path', latched) for n in ('auv0', 'auv1')}
    odom = stand.pub(Odometry, '/auv0/odom')
    rx = stand.pub(UInt8MultiArray, '/auv0/comms/rx')
    sonar = stand.pub(PointCloud2, '/auv0/sonar/detections')
    refs, tx, tracks = {}, {}, {}
    stand.sub(MultiDOFJointTrajectory, '/auv0/reference', lambda m: refs.setdefault(stamp(m), m))
    stand.sub(UInt8MultiArray, '/auv0/comms/tx',
              lambda m: tx.setdefault(PACKET.unpack_from(bytes(m.data))[2], bytes(m.data)))
    stand.sub(MarkerArray, '/auv0/world/tracks',
              lambda m: tracks.setdefault(stamp(m.markers[0]), m))
    assert all(stand.matched(p) for p in (obstacles, *paths.values(), odom, rx, sonar)), (
        processes.log('formation'))

    def log():
        return processes.log('formation')

    def logged(text, timeout=5.0):
        return stand.until(lambda: len(lines(log(), text)) >= 1, timeout)

    line, times = [[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]], [0.0, 100.0]
    obstacles.publish(obstacles_msg())
    paths['auv0'].publish(path_msg(line, times))
    paths['auv1'].publish(path_msg([[x, y + 20.0, z] for x, y, z in line], times))
    pos = np.array([0.0, 0.0, 10.0])

    def detections(k):
        """What the sonar sees at step k from ``pos`` (yaw 0: body axes = map axes): the
        obstacle, and from step 1 on (once auv1 reported itself) auv1 where it reported itself
        last (step k - 1)."""
        auv1 = np.array([DT * (k - 1), 20.0, 10.0])
        rows = [[*(TARGET - pos), 4.0, 1.0]]
        return rows + ([[*(auv1 - pos), 2.1, 1.0]] if k > 0 else [])

    def run(k, *, ping=None, heard=(), before=()):
        """rx(t_k), the ping of step k (``ping``: its message, else a valid one), odom(t_k);
        waits for reference(t_k) and tx(t_k)."""
        nonlocal pos
        if k > 0:
            payload = auv1_frame(k - 1, heard)
            rx.publish(UInt8MultiArray(data=HEADER.pack(k) + RECORD.pack(
                PACKET_V, 1, k - 1, k, 0, 0, len(payload)) + payload))
        for m in before:
            sonar.publish(m)
        if k % PING_STEPS == 0:
            sonar.publish(ping if ping is not None else cloud(k * DT_NS, detections(k)))
        odom.publish(odom_msg(k * DT_NS, pos))
        assert stand.until(lambda: k * DT_NS in refs and k in tx, 10.0), (k, log()[-2000:])
        if k % PING_STEPS == 0:
            assert stand.until(lambda: k * DT_NS in tracks, 5.0), (k, log()[-2000:])
        p = refs[k * DT_NS].points[0].transforms[0].translation
        pos = np.array([p.x, p.y, p.z])

    # the node waits for the ping of step 0 before it answers the step
    obstacles.publish(obstacles_msg())
    odom.publish(odom_msg(0, pos))
    assert not stand.until(lambda: 0 in refs, 1.0), 'stepped without the ping of step 0'
    sonar.publish(cloud(0, detections(0)))
    assert stand.until(lambda: 0 in refs and 0 in tx, 10.0), log()[-2000:]
    assert stand.until(lambda: 0 in tracks, 5.0)
    own0 = [m for m in tracks[0].markers[1:] if m.ns.startswith('own/')]
    assert [m.ns for m in own0] == ['own/tentative']
    assert len(tx[0]) == 24                               # nothing confirmed: the state alone
    for k in range(1, 12):
        run(k, heard=[HEARD] if k == 3 else ())
    # confirmed on the second ping (step 5): one own track, at the obstacle; auv1 dropped
    own = [m for m in tracks[5 * DT_NS].markers[1:] if m.ns.startswith('own/')]
    assert [m.ns for m in own] == ['own/confirmed'], [m.ns for m in own]
    p = own[0].pose.position
    assert np.allclose([p.x, p.y, p.z], TARGET, atol=1e-3)
    assert own[0].scale.x == pytest.approx(8.0, abs=1e-3)
    heard = [m for m in tracks[5 * DT_NS].markers[1:] if m.ns == 'heard/auv1']
    assert [m.id for m in heard] == [9]
    assert heard[0].pose.position.x == pytest.approx(150.0 + 0.5 * (0.5 - 0.2), abs=1e-3)
    # frames before the confirmation carry the state alone, after it one track packet each
    assert all(len(tx[k]) == 24 for k in range(0, 5))
    for k in range(5, 12):
        assert len(tx[k]) == 24 + 32 and tx[k][24] == 1, k
        tid, cx, cy, cz, *_ = TRACK.unpack_from(tx[k], 25)
        assert tid == own[0].id and np.allclose([cx, cy, cz], TARGET, atol=1e-3)

    # rogue detections: each answered, its step run, one line each
    run(12)
    run(13)
    run(14)
    run(15, ping=cloud(15 * DT_NS, detections(15), frame='auv0/base_link_frd'))
    bad = np.asarray(detections(20), float)
    bad[0, 0] = np.nan
    for k in range(16, 20):
        run(k)
    run(20, ping=cloud(20 * DT_NS, bad))
    for k in range(21, 25):
        run(k)
    run(25, ping=cloud(25 * DT_NS, np.asarray(detections(25))[:, :3], names=('x', 'y', 'z')))
    run(26)
    run(27, before=[cloud(27 * DT_NS, detections(27))])        # off the ping grid
    run(28, before=[cloud(5 * DT_NS, detections(5))])          # a step already answered
    run(29, before=[b'\x00\x01\x00\x00' + b'\xff' * 16])     # not a cloud at all
    run(30)                                                    # valid again
    for text in ('sonar/detections: unreadable', 'sonar/detections: wrong frame',
                 'sonar/detections: non-finite field',
                 'sonar/detections: wrong field layout',
                 'sonar/detections: stamp off the ping grid',
                 'sonar/detections: stamp out of order'):
        assert logged(text), (text, log())
        assert len(lines(log(), text)) == 1, (text, log())
    assert logged('sonar/detections valid again')
    assert sorted(refs) == [k * DT_NS for k in range(31)]       # every step answered
    assert sorted(tracks) == [k * DT_NS for k in range(0, 31, PING_STEPS)]
    # the track coasted over the bad pings and is still the one, confirmed
    own = [m for m in tracks[30 * DT_NS].markers[1:] if m.ns.startswith('own/')]
    assert [(m.ns, m.id) for m in own] == [('own/confirmed', own0[0].id)]
    # the heard track is never sent on
    for k, data in tx.items():
        for at in range(25, len(data), 32):
            assert TRACK.unpack_from(data, at)[0] != 9 or data[at - 1] != 1, k
    assert formation.poll() is None
    assert 'Traceback' not in log()
    stand.close()
