"""Topic level: the formation node re-plans in the lockstep around what its sonar sees.

Two ``auv-formation`` processes of the leader auv0 (namespaces ``/auv0`` and ``/b/auv0``),
given the same inputs step by step: the test plays the simulator (odometry at the reference,
``sonar/detections`` of an uncharted sphere on the path every ping), the planner (the paths)
and the channel (auv1's frames every step). The leader confirms the sphere, decides a
re-plan at that world-model update, flies the new path exactly a budget later clear of the
sphere by l_min, tells it in a path-change packet until auv1 reports the version, drops a
rogue path-change packet with one log line; both processes publish the same bytes on
``reference`` and ``comms/tx``. A submersible crossing the path is tracked, re-planned around
in space and time and passed beyond l_min. A box too narrow to pass makes the leader hold and
say so. A follower cut off by a comms fault before any path change reaches it clears
the sphere on its own path with its own sonar, world model and re-planner.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from rostools import obstacles_msg, odom_msg, path_msg
from test_bad_messages import HEADER, PACKET_V, RECORD, Stand, lines, stamp
from test_world_model_node import cloud

pytestmark = pytest.mark.ros

DT, DT_NS = 0.1, 100_000_000
PING_STEPS = 5                                   # 2 Hz at dt 0.1 s
BUDGET_STEPS = 20                                # replan_budget 2.0 s
PACKET = struct.Struct('<BBIfh3f')               # the documented 24-byte state packet
TRACK_SIZE, DETOUR_SIZE = 32, 26                 # kind 1 and kind 2, kind byte included
L_MIN, RADIUS = 5.0, 4.0
TARGET = np.array([40.0, 0.0, 10.0])             # uncharted, on auv0's path [m, map_ned]
#: Steps flown: enough for the reference (2 m/s along the line from theta = -2 s) to go
#: around the sphere and 10 m past it.
STEPS = 320
LINE, TIMES = [[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]], [0.0, 100.0]
AUV1 = np.array([0.0, 20.0, 0.0])                # auv1's slot from auv0's
ROGUE = bytes((2, 0xF1)) + bytes(24)             # a path-change packet of an unknown layout


def seen(pos, target=TARGET):
    """The sphere at ``target`` as the sonar sees it from ``pos`` (yaw 0: sonar axes = map
    axes), if in its 130 x 20 deg cone within 120 m."""
    d = np.asarray(target) - pos
    rng = float(np.linalg.norm(d))
    inside = (rng < 120.0 and abs(np.degrees(np.arctan2(d[1], d[0]))) < 65.0
              and abs(np.degrees(np.arcsin(d[2] / rng))) < 10.0)
    return [[*d, RADIUS, 1.0]] if inside else []


def parameters(extra=()):
    args = ['-p', 'vehicles:=[auv0,auv1]', '-p', 'blend_time:=2.0', '-p', 'period:=0.1',
            '-p', 'delay:=0.1', '-p', 'sonar_range:=120.0', '-p', 'sonar_rate:=2.0',
            '-p', f'safety_distance:={L_MIN}', '-p', 'replan_enabled:=true',
            '-p', 'reactive_enabled:=true', '-p', 'seed:=11']
    for a in extra:
        args += ['-p', a]
    return args


class Leader:
    """One formation process of auv0 under ``ns`` and what it publishes."""

    def __init__(self, stand, processes, ns, extra=()):
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry, Path
        from sensor_msgs.msg import PointCloud2
        from std_msgs.msg import UInt8MultiArray
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        self.label = f'formation{ns.replace("/", "_")}'
        self.proc = processes.start('auv-formation', '--ros-args', '-r', f'__ns:={ns}',
                                    *parameters(extra), label=self.label)
        self.processes = processes
        self.path = stand.pub(Path, f'{ns}/path', stand.qos.LATCHED)
        self.odom = stand.pub(Odometry, f'{ns}/odom')
        self.rx = stand.pub(UInt8MultiArray, f'{ns}/comms/rx')
        self.sonar = stand.pub(PointCloud2, f'{ns}/sonar/detections')
        self.refs, self.tx, self.events = {}, {}, []
        stand.sub(MultiDOFJointTrajectory, f'{ns}/reference',
                  lambda m: self.refs.setdefault(stamp(m), m))
        stand.sub(UInt8MultiArray, f'{ns}/comms/tx',
                  lambda m: self.tx.setdefault(PACKET.unpack_from(bytes(m.data))[2],
                                               bytes(m.data)))
        stand.sub(DiagnosticArray, f'{ns}/replan/events', self.events.append)
        self.flown = []
        stand.sub(Path, f'{ns}/path/flown', self.flown.append, stand.qos.LATCHED)
        self.publishers = (self.path, self.odom, self.rx, self.sonar)

    def log(self):
        return self.processes.log(self.label)

    def events_named(self, what):
        return [(stamp(m) // DT_NS, s) for m in self.events for s in m.status
                if s.message == what]


def fly(stand, processes, leaders, steps, *, confirm_at=None, rogue_at=(), target_at=None):
    """Drive every leader through ``steps`` steps with the same inputs (odometry at leader 0's
    reference); auv1 reports path version 1 from ``confirm_at`` on; ``target_at``: where the
    sphere is at time t [s] (None: still at TARGET)."""
    from nav_msgs.msg import Path
    from std_msgs.msg import UInt8MultiArray
    from visualization_msgs.msg import MarkerArray

    obstacles = stand.pub(MarkerArray, '/obstacles', stand.qos.LATCHED)
    auv1_path = stand.pub(Path, '/auv1/path', stand.qos.LATCHED)
    assert all(stand.matched(p) for lead in leaders for p in lead.publishers), (
        [lead.log() for lead in leaders])
    assert stand.matched(obstacles) and stand.matched(auv1_path)
    obstacles.publish(obstacles_msg())
    auv1_path.publish(path_msg([np.add(p, AUV1) for p in LINE], TIMES))
    for lead in leaders:
        lead.path.publish(path_msg(LINE, TIMES))
    pos, theta = np.array(LINE[0]), -2.0
    for k in range(steps):
        if k > 0:
            flags = 0x10 if confirm_at is not None and k - 1 >= confirm_at else 0
            payload = PACKET.pack(1, flags, k - 1, theta, 10000, *(pos + AUV1))
            if k in rogue_at:
                payload += ROGUE
            data = HEADER.pack(k) + RECORD.pack(PACKET_V, 1, k - 1, k, 0, 0,
                                                len(payload)) + payload
            for lead in leaders:
                lead.rx.publish(UInt8MultiArray(data=data))
        for lead in leaders:
            if k % PING_STEPS == 0:
                where = TARGET if target_at is None else target_at(k * DT)
                lead.sonar.publish(cloud(k * DT_NS, seen(pos, where)))
            lead.odom.publish(odom_msg(k * DT_NS, pos))
        assert stand.until(lambda k=k: all(k * DT_NS in lead.refs and k in lead.tx
                                           for lead in leaders), 10.0), (
            k, [lead.log()[-3000:] for lead in leaders])
        point = leaders[0].refs[k * DT_NS].points[0]
        p = point.transforms[0].translation
        pos = np.array([p.x, p.y, p.z])
        theta = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9


def test_an_uncharted_sphere_is_seen_replanned_around_told_and_flown_the_same_twice(
        processes, ros_context, tmp_path):
    stand = Stand(ros_context, 'stand_in_replan', '/')
    report = tmp_path / 'replans.jsonl'            # the first only: no topic depends on it
    leaders = [Leader(stand, processes, '/auv0', extra=(f'replan_report:={report}',)),
               Leader(stand, processes, '/b/auv0')]
    confirm_at = 60
    fly(stand, processes, leaders, STEPS, confirm_at=confirm_at, rogue_at=(80, 81))
    a, b = leaders
    assert stand.until(lambda: len(a.events_named('switched')) == 1, 5.0), a.log()
    decided, switched = a.events_named('decided'), a.events_named('switched')
    # decided at the world-model update that confirmed the sphere, flown a budget later
    assert [k for k, _ in decided] == [PING_STEPS], decided
    k_switch = switched[0][0]
    assert k_switch == PING_STEPS + BUDGET_STEPS
    values = {kv.key: kv.value for kv in switched[0][1].values}
    assert values['version'] == '1' and values['detour'].startswith('seq 1')
    assert 'blocks the path' in values['why'] and 'cpu' not in ''.join(values)
    # the reference: on the old line before the switch, off it after, clear by l_min
    ref = {k: np.array([(t := m.points[0].transforms[0].translation).x, t.y, t.z])
           for k, m in ((s // DT_NS, m) for s, m in a.refs.items())}
    assert all(abs(ref[k][1]) < 1e-9 and abs(ref[k][2] - 10.0) < 1e-9
               for k in range(k_switch))
    assert max(np.hypot(ref[k][1], ref[k][2] - 10.0) for k in ref) > 2.0
    clearance = min(np.linalg.norm(p - TARGET) - RADIUS for p in ref.values())
    assert clearance >= L_MIN, clearance
    assert max(p[0] for p in ref.values()) > TARGET[0] + 10.0          # and went past it
    # the path as flown from the switch on, whole: the line's start and end, the detour
    # between, its nominal times increasing
    assert len(a.flown) == 1, len(a.flown)
    flown = a.flown[0]
    assert stamp(flown) == k_switch * DT_NS and flown.header.frame_id == 'map_ned'
    pts = np.array([(q.pose.position.x, q.pose.position.y, q.pose.position.z)
                    for q in flown.poses])
    nominal = [q.header.stamp.sec + q.header.stamp.nanosec * 1e-9 for q in flown.poses]
    assert np.allclose(pts[0], LINE[0]) and np.allclose(pts[-1], LINE[1])
    assert len(pts) > 2 and np.max(np.hypot(pts[:, 1], pts[:, 2] - 10.0)) > 2.0
    assert np.all(np.diff(nominal) > 0)
    # the frames: version 1 in the flags from the switch; the detour until auv1 confirms
    for k, data in a.tx.items():
        assert PACKET.unpack_from(data)[1] >> 4 == (1 if k >= k_switch else 0), k
        told = len(data) >= 24 + DETOUR_SIZE and data[24] == 2
        # auv1's report of step confirm_at is taken at confirm_at + 1, before that frame
        assert told == (k_switch <= k <= confirm_at), (k, data[24:26])
        assert (len(data) - 24 - (DETOUR_SIZE if told else 0)) % TRACK_SIZE == 0
    # the rogue path-change packet: dropped, one line for two
    text = 'comms/rx: a path-change packet that is not a detour'
    assert len(lines(a.log(), text)) == 1, a.log()
    # the same inputs, the same bytes
    from rclpy.serialization import serialize_message

    assert sorted(a.refs) == sorted(b.refs) == [k * DT_NS for k in range(STEPS)]
    assert all(serialize_message(a.refs[s]) == serialize_message(b.refs[s]) for s in a.refs)
    assert a.tx == b.tx
    assert [serialize_message(m) for m in a.flown] == [serialize_message(m) for m in b.flown]
    assert [(k, s.message) for k, s in a.events_named('switched')] == \
        [(k, s.message) for k, s in b.events_named('switched')]
    rows = [json.loads(line) for line in report.read_text().splitlines()]
    assert [(r['at_s'], r['vehicle'], r['version']) for r in rows] == [(0.5, 'auv0', 0)]
    assert rows[0]['cpu_s'] > 0 and rows[0]['wall_s'] > 0
    for lead in leaders:
        assert lead.proc.poll() is None and 'Traceback' not in lead.log()
    stand.close()


def crossing(t):
    """A submersible crossing the leader's line at x = 40 m, 1 m/s towards +y, on the line
    at t = 22 s, when the leader's nominal reference (2 m/s from theta = -2 s) is there."""
    return np.array([40.0, t - 22.0, 10.0])


def test_a_crossing_submersible_is_tracked_replanned_around_and_passed_clear(processes,
                                                                             ros_context):
    stand = Stand(ros_context, 'stand_in_crossing', '/')
    lead = Leader(stand, processes, '/auv0', extra=('reactive_enabled:=false',))
    steps = 360
    fly(stand, processes, [lead], steps, target_at=crossing)
    # the control: flown as planned, the reference would meet it (2 m/s on the line)
    nominal = min(np.linalg.norm(np.array([2.0 * (k * DT - 2.0), 0.0, 10.0]) - crossing(k * DT))
                  for k in range(40, steps)) - RADIUS
    assert nominal < 0.0
    assert stand.until(lambda: lead.events_named('switched'), 5.0), lead.log()
    decided = lead.events_named('decided')
    assert decided and all('blocks the path' in {kv.key: kv.value for kv in s.values}['why']
                           for _, s in decided)
    # re-planned in space and time, the reference passes the moving sphere beyond l_min
    ref = {s // DT_NS: np.array([(t := m.points[0].transforms[0].translation).x, t.y, t.z])
           for s, m in lead.refs.items()}
    clearance = min(np.linalg.norm(p - crossing(k * DT)) - RADIUS for k, p in ref.items())
    assert clearance >= L_MIN, clearance
    assert max(p[0] for p in ref.values()) > 50.0                    # and it went past
    assert lead.proc.poll() is None and 'Traceback' not in lead.log()
    stand.close()


def test_no_feasible_path_makes_the_leader_hold_and_say_so(processes, ros_context):
    stand = Stand(ros_context, 'stand_in_hold', '/')
    # a box too narrow to pass the sphere at l_min
    lead = Leader(stand, processes, '/auv0',
                  extra=('bounds:=[-50.0,-6.0,8.0,300.0,6.0,12.0]', 'reactive_enabled:=false'))
    steps = PING_STEPS + BUDGET_STEPS + 12
    fly(stand, processes, [lead], steps)
    k_hold = PING_STEPS + BUDGET_STEPS
    assert stand.until(lambda: lead.events_named('no-path'), 5.0), lead.log()
    assert [k for k, _ in lead.events_named('no-path')] == [k_hold]
    status = lead.events_named('no-path')[0][1]
    assert status.level == bytes([1]) and 'holding' in status.message + ''.join(
        kv.value for kv in status.values)
    assert lines(lead.log(), 'no-path at t=2.5 s') and 'holding' in lead.log()
    # the hold is in the state packets from then on (flags bit 0), not before
    for k, data in lead.tx.items():
        assert bool(PACKET.unpack_from(data)[1] & 1) == (k >= k_hold), k
    # and it tries again at the next world-model update
    assert [k for k, _ in lead.events_named('decided')] == [PING_STEPS, k_hold]
    assert lead.proc.poll() is None and 'Traceback' not in lead.log()
    stand.close()


def test_a_follower_cut_off_before_any_path_change_clears_the_sphere_on_its_own(processes,
                                                                            ros_context):
    """auv1 alone: the test plays the leader's frames for three steps, then the channel's
    verdicts of a comms fault (lost, reason 5) for every one after; the sphere sits on auv1's
    own path. It never hears of a path change, so only its sonar, world model and layers
    can keep it clear."""
    from nav_msgs.msg import Path
    from std_msgs.msg import UInt8MultiArray
    from visualization_msgs.msg import MarkerArray

    stand = Stand(ros_context, 'stand_in_cut', '/')
    me = Leader(stand, processes, '/auv1')
    obstacles = stand.pub(MarkerArray, '/obstacles', stand.qos.LATCHED)
    auv0_path = stand.pub(Path, '/auv0/path', stand.qos.LATCHED)
    assert all(stand.matched(p) for p in (*me.publishers, obstacles, auv0_path)), me.log()
    obstacles.publish(obstacles_msg())
    auv0_path.publish(path_msg(LINE, TIMES))
    mine = [list(np.add(p, AUV1)) for p in LINE]
    me.path.publish(path_msg(mine, TIMES))
    target = TARGET + AUV1
    cut_at, steps = 3, STEPS
    pos, theta = np.array(mine[0]), -2.0
    for k in range(steps):
        if 0 < k <= cut_at:
            payload = PACKET.pack(0, 0, k - 1, theta, 10000, *(pos - AUV1))
            data = HEADER.pack(k) + RECORD.pack(PACKET_V, 0, k - 1, k, 0, 0,
                                                len(payload)) + payload
            me.rx.publish(UInt8MultiArray(data=data))
        elif k > cut_at:                         # lost: a comms fault on the link
            me.rx.publish(UInt8MultiArray(data=HEADER.pack(k) + RECORD.pack(
                2, 0, k - 1, k, 0, 5, 0)))
        if k % PING_STEPS == 0:
            me.sonar.publish(cloud(k * DT_NS, seen(pos, target), frame='auv1/sonar'))
        me.odom.publish(odom_msg(k * DT_NS, pos))
        assert stand.until(lambda k=k: k * DT_NS in me.refs, 10.0), (k, me.log()[-3000:])
        point = me.refs[k * DT_NS].points[0]
        p = point.transforms[0].translation
        pos = np.array([p.x, p.y, p.z])
        theta = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
    ref = {s // DT_NS: np.array([(t := m.points[0].transforms[0].translation).x, t.y, t.z])
           for s, m in me.refs.items()}
    # the control: its path as planned runs through the sphere
    assert np.hypot(*(target - mine[0])[1:]) < RADIUS
    clearance = min(np.linalg.norm(p - target) - RADIUS for p in ref.values())
    assert clearance >= L_MIN, (clearance, me.events_named('decided'))
    assert max(p[0] for p in ref.values()) > target[0] + 10.0          # and went past it
    decided = me.events_named('decided')
    assert decided and all(k > cut_at for k, _ in decided), decided
    assert me.proc.poll() is None and 'Traceback' not in me.log()
    stand.close()
