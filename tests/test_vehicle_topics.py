"""Topic-level tests of auv-sim, auv-clock and auv-controller as real processes over DDS."""

from __future__ import annotations

import math

import pytest
from rostools import spin_until

from auv_sim.params import load_vehicle_params

pytestmark = pytest.mark.ros

NS = 1_000_000_000
DT_NS = 100_000_000


@pytest.fixture
def graph(ros_context):
    """A test node in /v1 with the lockstep QoS helpers; yields a small namespace object."""
    from rclpy.executors import SingleThreadedExecutor

    from auv_common.qos import CLOCK as CLOCK_QOS
    from auv_common.qos import LOCKSTEP as LOCKSTEP_QOS

    rclpy, ctx = ros_context
    node = rclpy.create_node('vehicle_test', namespace='/v1', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)

    class Graph:
        pass

    g = Graph()
    g.node, g.executor, g.lockstep, g.clock_qos = node, executor, LOCKSTEP_QOS, CLOCK_QOS
    g.spin_until = lambda pred, timeout: spin_until(executor, pred, timeout)
    yield g
    executor.shutdown()
    node.destroy_node()




def stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def wrench(t_ns: int, x: float = 0.0):
    from geometry_msgs.msg import WrenchStamped

    from auv_common.convert import set_time as set_stamp

    msg = WrenchStamped()
    set_stamp(msg.header.stamp, t_ns)
    msg.wrench.force.x = x
    return msg


def test_sim_answers_a_thrust_with_odometry_of_the_next_step(processes, graph):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from auv_common.convert import clock_msg as clock_message

    odom = {}
    graph.node.create_subscription(Odometry, 'odom', lambda m: odom.setdefault(stamp(m), m),
                                   graph.lockstep)
    thrust = graph.node.create_publisher(WrenchStamped, 'thrust', graph.lockstep)
    clock = graph.node.create_publisher(Clock, '/clock', graph.clock_qos)
    processes.start('auv-sim', '--ros-args', '-r', '__ns:=/v1',
                    '-p', 'initial_pose:=[1.0, 2.0, 5.0, 0.5]', label='sim')

    assert graph.spin_until(lambda: 0 in odom, 20.0), processes.log('sim')
    first = odom[0]
    assert first.header.frame_id == 'map_ned' and first.child_frame_id == 'v1/base_link_frd'
    assert (first.pose.pose.position.x, first.pose.pose.position.z) == (1.0, 5.0)
    q = first.pose.pose.orientation
    assert math.atan2(2 * q.w * q.z, 1 - 2 * q.z * q.z) == pytest.approx(0.5)

    # A thrust with the wrong stamp is ignored; the right one waits for /clock >= t_0.
    thrust.publish(wrench(7 * DT_NS, 150.0))
    thrust.publish(wrench(0, 150.0))
    assert not graph.spin_until(lambda: DT_NS in odom, 1.0)
    clock.publish(clock_message(0))
    assert graph.spin_until(lambda: DT_NS in odom, 5.0), processes.log('sim')
    u = odom[DT_NS].twist.twist.linear.x
    m11 = load_vehicle_params().m11                                  # m - X_udot
    assert u == pytest.approx(150.0 / m11 * 0.1, rel=0.02)          # m11 u_dot = X from rest
    assert 'ignoring thrust stamped 0.700 s' in processes.log('sim')
    # Exactly one step per thrust: nothing beyond t_1 until thrust(t_1) and /clock(t_1).
    assert not graph.spin_until(lambda: 2 * DT_NS in odom, 0.5)
    thrust.publish(wrench(DT_NS, 150.0))
    clock.publish(clock_message(DT_NS))
    assert graph.spin_until(lambda: 2 * DT_NS in odom, 5.0)
    assert odom[2 * DT_NS].twist.twist.linear.x > u


def test_controller_drives_the_vehicle_onto_a_reference(processes, graph):
    from nav_msgs.msg import Odometry
    from rostools import reference_msg as reference_to_msg
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common.reference import Reference

    target = Reference.hold((1.0, -0.5, 5.5, 0.2))
    pub = graph.node.create_publisher(MultiDOFJointTrajectory, 'reference', graph.lockstep)
    odom, errors = {}, {}

    def on_odom(msg):
        t = stamp(msg)
        if t not in odom:
            odom[t] = msg
            pub.publish(reference_to_msg(t, target))

    graph.node.create_subscription(Odometry, 'odom', on_odom, graph.lockstep)
    graph.node.create_subscription(JointState, 'control/error',
                                   lambda m: errors.setdefault(stamp(m), m), graph.lockstep)
    processes.start('auv-clock', '--ros-args', '-p', "vehicles:=['v1']", label='clock')
    processes.start('auv-sim', '--ros-args', '-r', '__ns:=/v1',
                    '-p', 'initial_pose:=[0.0, 0.0, 5.0, 0.0]', label='sim')
    processes.start('auv-controller', '--ros-args', '-r', '__ns:=/v1', label='controller')

    steps = 600                                                      # 60 s of sim time
    done = graph.spin_until(lambda: steps * DT_NS in odom, 40.0)
    logs = {n: processes.log(n)[-1500:] for n in ('clock', 'sim', 'controller')}
    assert done, logs
    assert all(k * DT_NS in odom for k in range(steps + 1))         # no step skipped
    end = odom[steps * DT_NS].pose.pose
    assert math.dist((end.position.x, end.position.y, end.position.z), target.pose[:3]) < 0.05
    q = end.orientation
    assert math.atan2(2 * q.w * q.z, 1 - 2 * q.z * q.z) == pytest.approx(0.2, abs=0.01)
    first = errors[0]
    assert list(first.name) == ['x', 'y', 'z', 'yaw']
    assert list(first.position) == pytest.approx([-1.0, 0.5, -0.5, -0.2])
    assert 'no reference' not in logs['controller']                # every step had its own


def test_controller_falls_back_and_resumes(processes, graph):
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rostools import reference_msg as reference_to_msg
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common.convert import fill_odometry, new_odometry
    from auv_common.reference import Reference

    thrust = {}
    graph.node.create_subscription(WrenchStamped, 'thrust',
                                   lambda m: thrust.setdefault(stamp(m), m.wrench.force.x),
                                   graph.lockstep)
    odom_pub = graph.node.create_publisher(Odometry, 'odom', graph.lockstep)
    ref_pub = graph.node.create_publisher(MultiDOFJointTrajectory, 'reference', graph.lockstep)
    processes.start('auv-controller', '--ros-args', '-r', '__ns:=/v1',
                    '-p', 'start_grace:=0.3', '-p', 'reference_grace:=0.3',
                    '-p', 'reference_timeout:=0.15', label='controller')
    msg = new_odometry('/v1')

    def odom(k, x=0.0):
        odom_pub.publish(fill_odometry(msg, k * DT_NS, (x, 0.0, 5.0, 0.0), (0.0,) * 4))

    odom(0)                                    # never a reference: zero thrust
    assert graph.spin_until(lambda: 0 in thrust, 20.0), processes.log('controller')
    assert thrust[0] == 0.0
    ref_pub.publish(reference_to_msg(DT_NS, Reference.hold((2.0, 0.0, 5.0, 0.0))))
    odom(1)                                    # its own reference: track (forward thrust)
    assert graph.spin_until(lambda: DT_NS in thrust, 5.0)
    assert thrust[DT_NS] > 0.0
    odom(2, x=3.0)                             # reference(t_2) missing, t_1's is fresh enough
    assert graph.spin_until(lambda: 2 * DT_NS in thrust, 5.0)
    assert thrust[2 * DT_NS] < 0.0             # still tracking x = 2 from x = 3
    odom(4, x=3.0)                             # t_1's reference is now stale: hold at x = 3
    odom(5, x=3.5)
    assert graph.spin_until(lambda: 5 * DT_NS in thrust, 5.0)
    assert thrust[5 * DT_NS] < 0.0             # pulled back to the hold pose x = 3
    odom_nan = new_odometry('/v1')
    fill_odometry(odom_nan, 6 * DT_NS, (float('nan'), 0.0, 5.0, 0.0), (0.0,) * 4)
    odom_pub.publish(odom_nan)                 # non-finite state: zero thrust, no crash
    assert graph.spin_until(lambda: 6 * DT_NS in thrust, 5.0)
    assert thrust[6 * DT_NS] == 0.0
    ref_pub.publish(reference_to_msg(7 * DT_NS, Reference.hold((9.0, 0.0, 5.0, 0.0))))
    odom(7, x=3.5)                             # valid input again: tracking resumes
    assert graph.spin_until(lambda: 7 * DT_NS in thrust, 5.0)
    assert thrust[7 * DT_NS] > 0.0
    log = processes.log('controller')
    for why in ('never had a reference', 'using the reference of t=0.100 s',
                'holding position at [3.0', 'non-finite odometry', 'reference back'):
        assert why in log, log


def test_clock_declares_the_vehicle_that_never_answers_lost_and_goes_on(processes, graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    thrust = graph.node.create_publisher(WrenchStamped, 'thrust', graph.lockstep)
    seen = set()
    lost = []

    def on_odom(msg):                          # play a zero-thrust controller for /v1
        t = stamp(msg)
        if t not in seen:
            seen.add(t)
            thrust.publish(wrench(t))

    graph.node.create_subscription(Odometry, 'odom', on_odom, graph.lockstep)
    graph.node.create_subscription(DiagnosticArray, '/lockstep/lost', lost.append,
                                   graph.lockstep)
    processes.start('auv-sim', '--ros-args', '-r', '__ns:=/v1', label='sim')
    clock = processes.start('auv-clock', '--ros-args', '-p', "vehicles:=['v1', 'ghost']",
                            '-p', 'start_timeout:=10.0', '-p', 'max_time:=2.0', label='clock')
    assert graph.spin_until(lambda: clock.poll() is not None, 40.0), processes.log('clock')
    assert clock.returncode == 0, processes.log('clock')   # v1 flew on to max_time
    assert 19 * DT_NS in seen                   # the last state is t_20: its odom ends it
    errors = [line for line in processes.log('clock').splitlines() if 'ERROR' in line]
    assert len(errors) == 1, processes.log('clock')
    assert 'step 1 (t=0.100 s)' in errors[0] and '/ghost' in errors[0]
    assert '/v1' not in errors[0]
    assert 'Traceback' not in processes.log('clock')
    graph.spin_until(lambda: lost, 2.0)
    statuses = [s for msg in lost for s in msg.status]
    assert {s.name for s in statuses} == {'ghost'}
    values = {kv.key: kv.value for kv in statuses[-1].values}
    assert values['step'] == '1', values


@pytest.mark.parametrize('exe, arg, name', [
    ('auv-controller', 'lam:=[1.0, 1.0, 0.0, 1.0]', 'lam'),
    ('auv-sim', 'initial_pose:=[1.0, 2.0]', 'initial_pose'),
    ('auv-clock', 'timeout:=-1.0', 'timeout'),
])
def test_bad_parameter_stops_start_up_with_one_line(processes, exe, arg, name):
    proc = processes.start(exe, '--ros-args', '-p', arg, label='bad')
    assert proc.wait(30) == 2
    lines = processes.log('bad').strip().splitlines()
    assert len(lines) == 1 and name in lines[0], lines
