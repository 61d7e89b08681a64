"""Topic level: bad messages published into running nodes.

For every kind of bad run-time input a node can receive, the test plays the rest of the graph
and checks four things: the node stays alive and keeps answering the lockstep; a burst of
several bad messages gives exactly one log line naming the reason; the node answers them the
way its README's "Bad input" table says (checked against the model, the control law or the
previous output, computed here); valid input afterwards is used again, with one recovery line.
One process per node serves all of its cases.
"""

from __future__ import annotations

import math
import struct
import time

import pytest
from rostools import obstacles_msg, odom_msg, path_msg, reference_msg, spin_until

pytestmark = pytest.mark.ros

NS = 1_000_000_000
DT = 0.1
DT_NS = 100_000_000
NAN = float('nan')
PACKET = struct.Struct('<BBIfh3f')               # the documented 24-byte packet
HEADER, RECORD = struct.Struct('<I'), struct.Struct('<BBIIQBB')
PACKET_V = 0


def stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def lines(log: str, text: str) -> list[str]:
    return [line for line in log.splitlines() if text in line]


class Stand:
    """The test's node: publishers and subscriptions standing in for the rest of the graph."""

    def __init__(self, ros_context, name='bad_messages_test', namespace='/v1'):
        from rclpy.executors import SingleThreadedExecutor

        from auv_common import qos

        rclpy, ctx = ros_context
        self.node = rclpy.create_node(name, namespace=namespace, context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.qos = qos

    def pub(self, cls, topic, profile=None):
        return self.node.create_publisher(cls, topic, profile or self.qos.LOCKSTEP)

    def sub(self, cls, topic, callback, profile=None):
        return self.node.create_subscription(cls, topic, callback,
                                             profile or self.qos.LOCKSTEP)

    def until(self, predicate, timeout=10.0) -> bool:
        return spin_until(self.ex, predicate, timeout)

    def matched(self, publisher, timeout=20.0) -> bool:
        return self.until(lambda: publisher.get_subscription_count() > 0, timeout)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


@pytest.fixture
def stand(ros_context):
    s = Stand(ros_context)
    yield s
    s.close()


def wrench(t_ns, tau):
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)
    msg.header.frame_id = 'v1/base_link_frd'
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.z = (float(v) for v in tau)
    return msg


def state_of(msg):
    """(eta, nu) of an Odometry message, read field by field."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    psi = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return (p.x, p.y, p.z, psi), (lin.x, lin.y, lin.z, ang.z)


def test_sim_zeroes_nan_thrust_saturates_and_ignores_a_clock_going_back(processes, stand):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from auv_common.convert import clock_msg
    from auv_sim.dynamics import saturate
    from auv_sim.integrator import vehicle_step
    from auv_sim.params import load_vehicle_params

    params = load_vehicle_params()
    odom = {}
    stand.sub(Odometry, 'odom', lambda m: odom.setdefault(stamp(m), m))
    thrust = stand.pub(WrenchStamped, 'thrust')
    clock = stand.pub(Clock, '/clock', stand.qos.CLOCK_PUBLISHER)
    sim = processes.start('auv-sim', '--ros-args', '-r', '__ns:=/v1',
                          '-p', 'initial_pose:=[0.0, 0.0, 5.0, 0.0]', label='sim')
    assert stand.until(lambda: 0 in odom, 20.0), processes.log('sim')

    def step(k, tau, *, tick=True):
        """thrust(t_k) (and /clock = t_k); odom(t_{k+1}) against the model under ``applied``."""
        if tick:
            clock.publish(clock_msg(k * DT_NS))
        thrust.publish(wrench(k * DT_NS, tau))
        assert stand.until(lambda: (k + 1) * DT_NS in odom, 5.0), (k, processes.log('sim'))

    def check(k, applied):
        eta, nu = state_of(odom[k * DT_NS])
        want = vehicle_step(params, eta, nu, applied, DT)
        got_eta, got_nu = state_of(odom[(k + 1) * DT_NS])
        assert got_eta == pytest.approx(tuple(want.eta), abs=1e-9), k
        assert got_nu == pytest.approx(tuple(want.nu), abs=1e-9), k

    push = (150.0, 0.0, 0.0, 100.0)
    step(0, push)
    check(0, push)
    for k in (1, 2, 3):                        # a burst of non-finite wrenches: zero thrust
        step(k, (NAN, 0.0, math.inf, 100.0))
        check(k, (0.0, 0.0, 0.0, 0.0))
    step(4, push)                              # valid again: applied as given
    check(4, push)
    huge = (5e4, -1e4, 3e3, -2e5)
    for k in (5, 6, 7):                        # beyond the limits: saturated
        step(k, huge)
        check(k, tuple(saturate(params, huge)))
    assert tuple(saturate(params, huge)) == (200.0, -400.0, 800.0, -1000.0)
    step(8, push)
    check(8, push)
    # /clock = t_9, then three ticks going back: ignored, so thrust(t_9) still steps (had the
    # sim taken them, it would wait for /clock >= t_9 again and never step).
    clock.publish(clock_msg(9 * DT_NS))
    stand.until(lambda: False, 0.3)
    for k in (2, 0, 5):
        clock.publish(clock_msg(k * DT_NS))
        stand.until(lambda: False, 0.2)
    step(9, push, tick=False)
    check(9, push)
    assert not stand.until(lambda: 11 * DT_NS in odom, 0.5)    # and never twice
    step(10, push)                             # /clock = t_10: valid again
    check(10, push)
    clock.publish(b'\x00\x01\x00\x00\x07')   # bytes too short for a tick: ignored
    stand.until(lambda: False, 0.3)
    step(11, push)                             # /clock = t_11: stepped as ever
    check(11, push)
    assert sim.poll() is None

    log = processes.log('sim')
    assert len(lines(log, 'non-finite wrench')) == 2, log        # the warning, the recovery
    assert len(lines(log, 'thrust: non-finite wrench ([nan, 0.0, inf, 100.0] at t=0.100 s); '
                          'zero thrust')) == 1, log
    assert len(lines(log, 'thrust: beyond the actuator limits')) == 1, log
    assert len(lines(log, 'saturated to the limits')) == 1, log
    recovered = lines(log, 'thrust valid again after 3 bad messages')
    assert len(recovered) == 2 and 'non-finite wrench: 3' in recovered[0], log
    assert 'beyond the actuator limits: 3' in recovered[1], log
    assert len(lines(log, '/clock: went backwards')) == 1, log
    # the /clock reader keeps only the newest tick, so a burst may reach it shortened
    back = lines(log, '/clock valid again after')
    assert len(back) == 2 and any(f'after {n} bad' in back[0] for n in (1, 2, 3)), log
    assert len(lines(log, '/clock: unreadable clock')) == 1, log
    assert back[1].endswith('after 1 bad message (unreadable clock: 1)'), log
    assert 'Traceback' not in log


def test_sim_with_a_sonar_waits_for_the_readable_truth_of_the_vehicle_it_sees(processes,
                                                                               stand):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from auv_common.convert import clock_msg
    from auv_common.frames import FLEET_TRUTH_TOPIC

    odom = {}
    stand.sub(Odometry, 'odom', lambda m: odom.setdefault(stamp(m), m))
    thrust = stand.pub(WrenchStamped, 'thrust')
    clock = stand.pub(Clock, '/clock', stand.qos.CLOCK_PUBLISHER)
    other = stand.pub(Odometry, FLEET_TRUTH_TOPIC)
    processes.start('auv-sim', '--ros-args', '-r', '__ns:=/v1', '-p', 'sonar_range:=120.0',
                    '-p', 'sonar_rate:=2.0', '-p', 'sonar_fleet:=[f1]',
                    '-p', 'initial_pose:=[0.0, 0.0, 5.0, 0.0]', label='sim')
    assert stand.until(lambda: 0 in odom, 20.0) and stand.matched(other), processes.log('sim')

    def step(k):
        clock.publish(clock_msg(k * DT_NS))
        thrust.publish(wrench(k * DT_NS, (100.0, 0.0, 0.0, 0.0)))

    for k in range(4):                     # no ping at steps 1-4: nothing to wait for
        step(k)
        assert stand.until(lambda k=k: (k + 1) * DT_NS in odom, 5.0), processes.log('sim')
    step(4)                                # the ping at step 5 needs f1's truth of step 4
    for _ in range(3):
        other.publish(b'\x00\x01\x00\x00\x07\x07')     # unreadable: too short
    assert not stand.until(lambda: 5 * DT_NS in odom, 1.0)
    truth = odom_msg(4 * DT_NS, (30.0, 0.0, 5.0))
    truth.child_frame_id = 'f1/base_link_frd'
    other.publish(truth)
    assert stand.until(lambda: 5 * DT_NS in odom, 5.0), processes.log('sim')
    log = processes.log('sim')
    assert len(lines(log, '/_ground_truth/fleet: unreadable odometry')) == 1, log
    assert len(lines(log, '/_ground_truth/fleet valid again after')) == 1, log
    assert 'Traceback' not in log


def test_controller_answers_every_step_of_bad_odometry_and_references(processes, stand):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    from auv_common.reference import Reference
    from auv_control.smc import SlidingModeController, SmcGains
    from auv_sim.params import load_vehicle_params

    law = SlidingModeController(load_vehicle_params(), SmcGains())
    thrust, arrived = {}, {}

    def on_thrust(m):
        t = stamp(m)
        thrust.setdefault(t, (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z,
                              m.wrench.torque.z))
        arrived.setdefault(t, time.monotonic())

    stand.sub(WrenchStamped, 'thrust', on_thrust)
    odom_pub = stand.pub(Odometry, 'odom')
    ref_pub = stand.pub(MultiDOFJointTrajectory, 'reference')
    grace = 5.0                                # a bad reference must not wait for it
    controller = processes.start('auv-controller', '--ros-args', '-r', '__ns:=/v1',
                                 '-p', f'reference_grace:={grace}',
                                 '-p', f'start_grace:={grace}', label='controller')
    assert stand.matched(odom_pub) and stand.matched(ref_pub), processes.log('controller')
    ETA, NU = (0.5, 0.2, 5.0, 0.1), (0.3, 0.0, 0.05, 0.01)

    def odom(k, eta=ETA):
        msg = odom_msg(k * DT_NS, eta[:3])
        msg.pose.pose.orientation.z = math.sin(eta[3] / 2)
        msg.pose.pose.orientation.w = math.cos(eta[3] / 2)
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        lin.x, lin.y, lin.z, ang.z = NU
        odom_pub.publish(msg)

    def answered(k, within=5.0):
        start = time.monotonic()
        assert stand.until(lambda: k * DT_NS in thrust, within), (k, processes.log('controller'))
        return arrived[k * DT_NS] - start

    def expected(ref):
        return tuple(law.compute(ETA, NU, ref).tau)

    refs = {k: Reference((2.0 + k, -1.0, 6.0, 0.5), (0.5, 0.0, 0.1, 0.0)) for k in range(12)}
    for k in (0, 1):
        ref_pub.publish(reference_msg(k * DT_NS, refs[k]))
        odom(k)
        answered(k, 20.0)
        assert thrust[k * DT_NS] == pytest.approx(expected(refs[k]))
    for k in (2, 3, 4):                        # non-finite odometry: zero thrust, every step
        ref_pub.publish(reference_msg(k * DT_NS, refs[k]))
        odom(k, (NAN, 0.2, math.inf, 0.1))
        answered(k)
        assert thrust[k * DT_NS] == (0.0, 0.0, 0.0, 0.0)
    ref_pub.publish(reference_msg(5 * DT_NS, refs[5]))
    odom(5)                                    # valid again: tracking its own reference
    answered(5)
    assert thrust[5 * DT_NS] == pytest.approx(expected(refs[5]))

    # Bad references: before their odometry (6), after it (7), without a point (8). Each
    # step is answered at once (no grace wait) from the last valid reference, t_5's.
    bad = reference_msg(6 * DT_NS, refs[6])
    bad.points[0].transforms[0].translation.x = NAN
    ref_pub.publish(bad)
    stand.until(lambda: False, 0.3)
    odom(6)
    assert answered(6) < grace / 2
    odom(7)
    stand.until(lambda: False, 0.3)
    bad = reference_msg(7 * DT_NS, refs[7])
    bad.points[0].accelerations[0].angular.z = math.inf
    ref_pub.publish(bad)
    assert answered(7) < grace / 2
    empty = reference_msg(8 * DT_NS, refs[8])
    empty.points = [MultiDOFJointTrajectoryPoint()]
    ref_pub.publish(empty)
    odom(8)
    assert answered(8) < grace / 2
    for k in (6, 7, 8):
        assert thrust[k * DT_NS] == pytest.approx(expected(refs[5])), k
    ref_pub.publish(reference_msg(9 * DT_NS, refs[9]))
    odom(9)                                    # a valid reference again: tracked
    answered(9)
    assert thrust[9 * DT_NS] == pytest.approx(expected(refs[9]))
    # odometry stamped off the grid, twice, the second after t_10: ignored, so the real
    # odom(t_10) after them is a new step (taken for a step, the one after t_10 made the real
    # odom(t_10) look like a replay, and thrust(t_10) never came: the simulator stalled)
    ref_pub.publish(reference_msg(10 * DT_NS, refs[10]))
    for off_grid in (9 * DT_NS + DT_NS // 2, 10 * DT_NS + DT_NS // 2):
        odom_pub.publish(odom_msg(off_grid, ETA[:3]))
    assert not stand.until(lambda: any(t % DT_NS for t in thrust), 0.5)
    odom(10)
    answered(10)
    assert thrust[10 * DT_NS] == pytest.approx(expected(refs[10]))
    assert not any(t % DT_NS for t in thrust)           # no thrust for an off-grid stamp
    assert controller.poll() is None

    log = processes.log('controller')
    assert len(lines(log, 'odom: non-finite odometry')) == 1, log
    assert 'zero thrust for the step' in lines(log, 'odom: non-finite odometry')[0]
    assert len(lines(log, 'odom valid again after 3 bad messages')) == 1, log
    assert len(lines(log, 'reference: non-finite reference (t=0.600 s')) == 1, log
    assert len(lines(log, 'reference: no point with a transform')) == 1, log
    assert len(lines(log, 'reference valid again after 3 bad messages (non-finite '
                          'reference: 2, no point with a transform: 1)')) == 1, log
    assert len(lines(log, 'odom: stamp off the step grid')) == 1, log
    assert 'ignored (the step waits for the real one)' in lines(log, 'odom: stamp off')[0]
    assert len(lines(log, 'odom valid again after 2 bad messages')) == 1, log
    assert 'using the reference of' not in log            # no per-step fallback lines
    assert 'Traceback' not in log


def test_clock_takes_a_nan_odometry_as_delivered_never_as_arrived(processes, stand):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    ticks, ends = [], []
    stand.sub(Clock, '/clock', lambda m: ticks.append(m.clock.sec * NS + m.clock.nanosec),
              stand.qos.CLOCK)
    stand.sub(DiagnosticArray, '/lockstep/end', ends.append, stand.qos.HISTORY)
    odom = stand.pub(Odometry, 'ground_truth/odom')       # the clock reads the truth
    goal = (10.0, 0.0, 5.0)
    clock = processes.start('auv-clock', '--ros-args', '-p', "vehicles:=['v1']",
                            '-p', f'goals:={list(goal)}', '-p', 'goal_tolerance:=1.0',
                            '-p', 'start_timeout:=60.0', label='clock')
    assert stand.until(lambda: 0 in ticks, 20.0) and stand.matched(odom), processes.log('clock')
    for k in (1, 2, 3):                        # not finite: the step is delivered all the same
        odom.publish(odom_msg(k * DT_NS, (NAN, 0.0, 5.0)))
        assert stand.until(lambda k=k: k * DT_NS in ticks, 5.0), processes.log('clock')
    assert not ends                            # NaN is not "within 1 m of the goal"
    odom.publish(odom_msg(4 * DT_NS, (0.0, 0.0, 5.0)))
    assert stand.until(lambda: 4 * DT_NS in ticks, 5.0)
    for extra in (1, 7, 50_000_000):           # off the grid: ignored, no tick
        odom.publish(odom_msg(5 * DT_NS + extra, goal))
    assert not stand.until(lambda: 5 * DT_NS in ticks or ends, 1.0)
    assert clock.poll() is None
    odom.publish(odom_msg(5 * DT_NS, (0.0, 0.0, 5.0)))
    assert stand.until(lambda: 5 * DT_NS in ticks, 5.0)
    odom.publish(b'\x00\x01\x00\x00\x07\x07')   # no stamp in it: ignored, no tick
    assert not stand.until(lambda: 6 * DT_NS in ticks or ends, 0.5)
    odom.publish(odom_msg(6 * DT_NS, goal))    # at the goal: the run ends, arrived
    assert stand.until(lambda: ends, 5.0)
    assert ends[-1].status[0].message == 'arrived'
    assert clock.wait(10) == 0

    log = processes.log('clock')
    assert len(lines(log, '/v1/ground_truth/odom: non-finite position')) == 1, log
    assert len(lines(log, '/v1/ground_truth/odom: stamp off the step grid')) == 1, log
    again = '/v1/ground_truth/odom valid again after 3 bad messages'
    assert len(lines(log, f'{again} (non-finite')) == 1, log
    assert len(lines(log, f'{again} (stamp off')) == 1, log
    assert len(lines(log, '/v1/ground_truth/odom: unreadable odometry')) == 1, log
    assert 'Traceback' not in log


def packet(sender, step, theta, pos, rate=1.0):
    return PACKET.pack(sender, 0, step, theta, round(rate * 1e4), *map(float, pos))


def record(sender, sent, payload):
    return RECORD.pack(PACKET_V, sender, sent, sent + 1, 0, 0, len(payload)) + payload


def test_formation_keeps_its_path_and_answers_every_step(processes, ros_context):
    from nav_msgs.msg import Odometry, Path
    from std_msgs.msg import UInt8MultiArray
    from trajectory_msgs.msg import MultiDOFJointTrajectory
    from visualization_msgs.msg import MarkerArray

    stand = Stand(ros_context, 'stand_in_graph', '/')
    # a report of auv1 every step, one step later: rx is due at every k >= 1
    formation = processes.start('auv-formation', '--ros-args', '-r', '__ns:=/auv0',
                                '-p', 'vehicles:=[auv0,auv1]', '-p', 'blend_time:=2.0',
                                '-p', 'period:=0.1', '-p', 'delay:=0.1', label='formation')
    latched = stand.qos.LATCHED
    obstacles = stand.pub(MarkerArray, '/obstacles', latched)
    paths = {n: stand.pub(Path, f'/{n}/path', latched) for n in ('auv0', 'auv1')}
    odom = stand.pub(Odometry, '/auv0/odom')
    rx = stand.pub(UInt8MultiArray, '/auv0/comms/rx')
    refs, tx = {}, {}
    stand.sub(MultiDOFJointTrajectory, '/auv0/reference', lambda m: refs.setdefault(stamp(m), m))
    stand.sub(UInt8MultiArray, '/auv0/comms/tx',
              lambda m: tx.setdefault(PACKET.unpack(bytes(m.data))[2], PACKET.unpack(
                  bytes(m.data))))
    assert all(stand.matched(p) for p in (obstacles, *paths.values(), odom, rx)), (
        processes.log('formation'))

    def logged(text, n=1, timeout=5.0):
        return stand.until(lambda: len(lines(processes.log('formation'), text)) >= n, timeout)

    line = [[0.0, 0.0, 10.0], [200.0, 0.0, 10.0]]
    times = [0.0, 100.0]

    def shifted(dy):
        return [[x, y + dy, z] for x, y, z in line]

    obstacles.publish(obstacles_msg())
    paths['auv0'].publish(path_msg(line, times))
    nan_path = path_msg(shifted(20.0), times)   # before the first valid one: still waiting
    nan_path.poses[1].pose.position.y = NAN
    paths['auv1'].publish(nan_path)
    assert logged('/auv1/path: non-finite pose'), processes.log('formation')
    odom.publish(odom_msg(0, (0.0, 0.0, 10.0)))
    assert not stand.until(lambda: 0 in refs, 1.0), 'stepped without auv1\'s path'
    paths['auv1'].publish(path_msg(shifted(20.0), times))
    assert stand.until(lambda: 0 in refs, 10.0), processes.log('formation')

    pos = (0.0, 0.0, 10.0)
    positions = {0: pos}

    def run(k, *, odom_pos=None, body=None, before=()):
        """rx(t_k) (auv1's report, or ``body``) after the ``before`` messages, odom(t_k);
        waits for reference(t_k) and tx(t_k), returns the reference position."""
        nonlocal pos
        if k > 0:
            j = k - 1
            good = record(1, j, packet(1, j, -2.0 + DT * j, (DT * j, 20.0, 10.0)))
            for m in before:
                rx.publish(UInt8MultiArray(data=m))
            rx.publish(UInt8MultiArray(data=HEADER.pack(k) + (body or good)))
        odom.publish(odom_msg(k * DT_NS, odom_pos or pos))
        assert stand.until(lambda: k * DT_NS in refs and k in tx, 10.0), (
            k, processes.log('formation')[-1500:])
        point = refs[k * DT_NS].points[0]
        p, v = point.transforms[0].translation, point.velocities[0].linear
        positions[k] = pos
        pos = (p.x + DT * v.x, p.y + DT * v.y, p.z + DT * v.z)
        return p.x, p.y, p.z

    for k in range(1, 10):
        run(k)
    # Bad paths of its own: the wrong frame, a NaN, no poses; each 30 m off the current one.
    # Ignored: the reference stays on y = 0.
    wrong = path_msg(shifted(30.0), times)
    wrong.header.frame_id = 'odom'
    bad_nan = path_msg(shifted(30.0), times)
    bad_nan.poses[0].pose.position.z = math.inf
    no_poses = path_msg([], [])
    for i, (msg, why) in enumerate(((wrong, 'wrong frame'), (bad_nan, 'non-finite pose'),
                                    (no_poses, 'no poses'))):
        paths['auv0'].publish(msg)
        assert logged(f'/auv0/path: {why}'), processes.log('formation')
        for k in range(10 + 3 * i, 13 + 3 * i):
            assert run(k)[1] == pytest.approx(0.0, abs=1e-9), k
    paths['auv0'].publish(path_msg(shifted(5.0), times))   # valid: used from the next step
    assert logged('/auv0/path valid again after 3 bad messages'), processes.log('formation')
    assert run(19)[1] == pytest.approx(5.0, abs=1e-9)

    # Odometry with NaN: every step still runs, on the last valid position (which its
    # packet reports); then valid odometry again.
    for k in (20, 21, 22):
        run(k, odom_pos=(NAN, 0.0, 10.0))
    for k in (20, 21, 22):
        assert tx[k][5:] == pytest.approx(positions[19], abs=1e-4), k
    run(23)
    assert tx[23][5:] == pytest.approx(positions[23], abs=1e-4)
    # Odometry off the step grid: ignored, the step waits for the real one.
    for extra in (1, 2):
        odom.publish(odom_msg(24 * DT_NS + extra, pos))
    assert logged('odom: stamp off the step grid')
    assert 24 * DT_NS not in refs
    run(24)
    # Odometry cut short after its pose, inside the covariance the step reads beside it:
    # unreadable, ignored (one line for two), the step waits for the real one.
    from rclpy.serialization import serialize_message

    cut = serialize_message(odom_msg(25 * DT_NS, pos))[:-600]
    for _ in range(2):
        odom.publish(cut)
    assert logged('odom: unreadable odometry')
    assert not stand.until(lambda: 25 * DT_NS in refs, 1.0)
    assert len(lines(processes.log('formation'), 'odom: unreadable odometry')) == 1

    # rx batches with packets that are not a neighbour's (too short, unknown sender, not
    # finite) next to auv1's report: dropped, the report used; then a broken rx message.
    for k in (25, 26, 27):
        j = k - 1
        body = (record(1, j, packet(1, j, -2.0 + DT * j, (DT * j, 20.0, 10.0)))
                + record(1, j, b'\x01' * 10)
                + record(7, j, packet(7, j, -50.0, (0, 0, 10)))
                + record(1, j, packet(1, j, NAN, (0, 0, 10))))
        run(k, body=body)
    run(28)
    run(29, before=[HEADER.pack(29) + b'\x07\x01'])   # cut short: ignored
    run(30)

    # bad /obstacles (a NaN centre): ignored, the last valid ones kept
    nan_obstacles = obstacles_msg()
    nan_obstacles.markers[0].pose.position.x = NAN
    obstacles.publish(nan_obstacles)
    assert logged('/obstacles: non-finite sphere')
    run(31)
    obstacles.publish(obstacles_msg())
    assert logged('/obstacles valid again after 1 bad message')
    run(32)
    assert sorted(refs) == [k * DT_NS for k in range(33)]     # every step answered
    assert sorted(tx) == list(range(33))
    assert formation.poll() is None
    stand.close()

    log = processes.log('formation')
    for text in ('/auv1/path: non-finite pose', '/auv0/path: wrong frame',
                 '/auv0/path: non-finite pose', '/auv0/path: no poses',
                 'odom: non-finite position', 'odom: stamp off the step grid',
                 "comms/rx: not a neighbour's packet", 'comms/rx: broken framing',
                 '/obstacles: non-finite sphere'):
        assert len(lines(log, text)) == 1, (text, log)
    packet_line = lines(log, "comms/rx: not a neighbour's packet")[0]
    for why in ('a frame starts with a 24-byte state packet (got 10 bytes)',
                'sender 7 is not a neighbour', 'packet from 1 is not finite'):
        assert why in packet_line, packet_line
    for text in ('/auv1/path valid again after 1 bad message',
                 '/auv0/path valid again after 3 bad messages',
                 'odom valid again after 3 bad messages (non-finite position: 3)',
                 'odom valid again after 2 bad messages (stamp off the step grid: 2)',
                 "comms/rx valid again after 3 bad messages (not a neighbour's packet: 3)",
                 'comms/rx valid again after 1 bad message (broken framing: 1)'):
        assert len(lines(log, text)) == 1, (text, log)
    assert 'Traceback' not in log


def test_channel_ignores_foreign_and_stray_tx_per_topic(processes, ros_context):
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from std_msgs.msg import UInt8MultiArray

    stand = Stand(ros_context, 'stand_in_formations', '/')
    processes.start('auv-comms', '--ros-args', '-p', 'vehicles:=[a0,a1]', '-p', 'dt:=0.1',
                    '-p', 'period:=0.1', '-p', 'delay:=0.1', '-p', 'dropout:=0.0',
                    label='comms')
    tx = {n: stand.pub(UInt8MultiArray, f'/{n}/comms/tx') for n in ('a0', 'a1')}
    truth = {n: stand.pub(Odometry, f'/{n}/ground_truth/odom') for n in ('a0', 'a1')}
    rx: dict[str, set] = {'a0': set(), 'a1': set()}
    stats = []
    for n in rx:
        stand.sub(UInt8MultiArray, f'/{n}/comms/rx',
                  lambda m, n=n: rx[n].add(HEADER.unpack_from(bytes(m.data))[0]))
    stand.sub(DiagnosticArray, '/comms/stats', stats.append, stand.qos.HISTORY)
    assert all(stand.matched(p) for p in tx.values()), processes.log('comms')

    def send(n, data):
        tx[n].publish(UInt8MultiArray(data=data))

    def run(j, bad=()):
        for n, data in bad:
            send(n, data)
        for i, n in enumerate(('a0', 'a1')):
            truth[n].publish(odom_msg(j * DT_NS, (0.0, 10.0 * i, 5.0)))
            send(n, packet(i, j, DT * j, (0.0, 10.0 * i, 5.0)))
        assert stand.until(lambda: all(j + 1 in rx[n] for n in rx)), (
            j, processes.log('comms')[-1000:])

    for j in range(3):
        run(j)
    foreign = [('a0', b'\x00' * 10), ('a0', packet(1, 3, 0.3, (0, 0, 5))),
               ('a0', packet(0, 3, NAN, (0, 0, 5))), ('a0', packet(0, 1, 0.1, (0, 0, 5)))]
    run(3, foreign)                          # 3 not a0's, 1 stray (step 1 is past)
    run(4)
    run(5, [('a1', b'')])                    # a later burst on another topic
    run(6)
    run(7, [('a0', b'\x00' * 20)])           # and on a0 again (short of a state packet)
    for j in (8, 9):                         # /comms/stats at 1 s
        run(j)
    assert stand.until(lambda: stats and stats[-1].header.stamp.sec >= 1)
    values = {s.name: {kv.key: kv.value for kv in s.values} for s in stats[-1].status}
    assert values['comms: unknown senders']['ignored'] == str(len(foreign) + 2)
    stand.close()

    log = processes.log('comms')
    assert len(lines(log, "/a0/comms/tx: not this vehicle's packet")) == 2, log
    assert len(lines(log, '/a0/comms/tx: off its schedule')) == 1, log
    assert len(lines(log, "/a1/comms/tx: not this vehicle's packet")) == 1, log
    assert len(lines(log, "/a0/comms/tx valid again after 4 bad messages (not this "
                          "vehicle's packet: 3, off its schedule: 1)")) == 1, log
    assert len(lines(log, '/a1/comms/tx valid again after 1 bad message')) == 1, log
    assert len(lines(log, '/a0/comms/tx valid again after 1 bad message')) == 1, log
    assert 'Traceback' not in log


def test_a_controller_learning_from_the_imu_waits_for_its_sample_and_survives_bad_ones(
        processes, stand):
    """On an estimate the controller's velocity filter learns its model's error from the IMU:
    a step whose sample is due waits for it; one stamped off its schedule is ignored (the step
    still waits); one not finite lets the step go on without learning; every thrust is the
    law's on the filter fed those same samples, computed here."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common.reference import Reference
    from auv_control.smc import SlidingModeController, SmcGains, VelocityFilter
    from auv_sim.params import load_vehicle_params

    params = load_vehicle_params()
    law = SlidingModeController(params, SmcGains())
    model = VelocityFilter(3.0, params, 5.0)
    thrust = {}
    stand.sub(WrenchStamped, 'thrust', lambda m: thrust.setdefault(stamp(m), (
        m.wrench.force.x, m.wrench.force.y, m.wrench.force.z, m.wrench.torque.z)))
    odom_pub = stand.pub(Odometry, 'odom')
    ref_pub = stand.pub(MultiDOFJointTrajectory, 'reference')
    imu_pub = stand.pub(Imu, 'imu')
    controller = processes.start('auv-controller', '--ros-args', '-r', '__ns:=/v1',
                                 '-p', 'velocity_filter:=3.0', '-p', 'velocity_disturbance:=5.0',
                                 '-p', 'start_grace:=20.0', label='controller')
    assert stand.matched(odom_pub) and stand.matched(imu_pub), processes.log('controller')
    assert stand.matched(ref_pub)
    ETA = (0.5, 0.2, 5.0, 0.1)

    def nu_of(k):
        return (0.3 + 0.01 * k, 0.02, 0.05, 0.01)

    def odom(k):
        msg = odom_msg(k * DT_NS, ETA[:3])
        msg.pose.pose.orientation.z = math.sin(ETA[3] / 2)
        msg.pose.pose.orientation.w = math.cos(ETA[3] / 2)
        lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
        lin.x, lin.y, lin.z, ang.z = nu_of(k)
        odom_pub.publish(msg)

    def imu(t_ns, accel):
        msg = Imu()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)
        a = msg.linear_acceleration
        a.x, a.y, a.z = accel
        imu_pub.publish(msg)

    def expected(k, accel, ref):
        if accel is not None:
            model.measured(accel)
        nu = model(k * DT_NS, nu_of(k))
        tau = tuple(law.compute(ETA, nu, ref).tau)
        model.commanded(tau, k * DT_NS)
        return tau

    refs = {k: Reference((2.0 + k, -1.0, 6.0, 0.5), (0.5, 0.0, 0.1, 0.0)) for k in range(8)}
    samples = {k: (0.05 * k, -0.02, 0.01) for k in range(8)}
    for k in (0, 1):                            # the sample first, as composed beside the sim
        ref_pub.publish(reference_msg(k * DT_NS, refs[k]))
        imu(k * DT_NS, samples[k])
        odom(k)
        assert stand.until(lambda k=k: k * DT_NS in thrust, 20.0), processes.log('controller')
        assert thrust[k * DT_NS] == pytest.approx(expected(k, samples[k], refs[k]))
    # the odometry first: the step waits, through a sample stamped off its schedule, for
    # its own
    ref_pub.publish(reference_msg(2 * DT_NS, refs[2]))
    odom(2)
    imu(2 * DT_NS + DT_NS // 2, (9.0, 9.0, 9.0))
    assert not stand.until(lambda: 2 * DT_NS in thrust, 1.0)
    imu(2 * DT_NS, samples[2])
    assert stand.until(lambda: 2 * DT_NS in thrust, 5.0), processes.log('controller')
    assert thrust[2 * DT_NS] == pytest.approx(expected(2, samples[2], refs[2]))
    for k in (3, 4):                            # not finite: the step goes on, nothing learnt
        ref_pub.publish(reference_msg(k * DT_NS, refs[k]))
        imu(k * DT_NS, (NAN, 0.0, math.inf))
        odom(k)
        assert stand.until(lambda k=k: k * DT_NS in thrust, 5.0), processes.log('controller')
        assert thrust[k * DT_NS] == pytest.approx(expected(k, None, refs[k]))
    ref_pub.publish(reference_msg(5 * DT_NS, refs[5]))
    imu(5 * DT_NS, samples[5])                  # valid again: learnt from
    odom(5)
    assert stand.until(lambda: 5 * DT_NS in thrust, 5.0), processes.log('controller')
    assert thrust[5 * DT_NS] == pytest.approx(expected(5, samples[5], refs[5]))
    # a step whose sample never comes is answered, without learning, when the next step's
    # odometry overtakes it
    for k in (6, 7):
        ref_pub.publish(reference_msg(k * DT_NS, refs[k]))
    odom(6)
    assert not stand.until(lambda: 6 * DT_NS in thrust, 0.5)
    imu(7 * DT_NS, samples[7])
    odom(7)
    assert stand.until(lambda: 7 * DT_NS in thrust, 5.0), processes.log('controller')
    assert thrust[6 * DT_NS] == pytest.approx(expected(6, None, refs[6]))
    assert thrust[7 * DT_NS] == pytest.approx(expected(7, samples[7], refs[7]))
    assert controller.poll() is None
    log = processes.log('controller')
    assert 'learning from the IMU over 5 s' in log
    assert len(lines(log, 'imu: stamp off its schedule')) == 1, log
    assert len(lines(log, 'imu: non-finite acceleration')) == 1, log
    assert 'the step goes on without learning' in lines(log, 'imu: non-finite')[0]
    assert len(lines(log, 'imu valid again')) == 2, log     # after each reason's burst
    assert len(lines(log, 'odometry of the next step arrived first; the step goes on without '
                          'learning from the IMU')) == 1, log
    assert 'Traceback' not in log
