"""The three vehicle nodes composed in one process (as a large fleet runs them): lockstep,
max_time and the real-time pace of the clock."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros

DT_NS = 100_000_000


@pytest.mark.parametrize('realtime', [False, True])
def test_composed_vehicle_runs_to_max_time(ros_context, realtime):
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rostools import reference_msg as reference_to_msg
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common.node import make_executor
    from auv_common.qos import LOCKSTEP as LOCKSTEP_QOS
    from auv_common.reference import Reference
    from auv_control.controller_node import ControllerNode
    from auv_sim.clock_node import ClockNode
    from auv_sim.sim_node import SimNode

    rclpy, ctx = ros_context
    start = time.monotonic()
    clock = ClockNode(context=ctx, parameter_overrides=[
        Parameter('vehicles', value=['c1']), Parameter('max_time', value=2.0),
        Parameter('realtime', value=realtime), Parameter('rate', value=4.0)])
    sim = SimNode(context=ctx, namespace='/c1',
                  parameter_overrides=[Parameter('initial_pose', value=[0.0, 0.0, 3.0, 0.0])])
    controller = ControllerNode(context=ctx, namespace='/c1')
    formation = rclpy.create_node('formation', namespace='/c1', context=ctx)
    pub = formation.create_publisher(MultiDOFJointTrajectory, 'reference', LOCKSTEP_QOS)
    stamps = []

    arrivals = []

    def on_odom(msg):
        t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        stamps.append(t)
        arrivals.append(time.monotonic())
        pub.publish(reference_to_msg(t, Reference.hold((0.5, 0.0, 3.0, 0.0))))

    formation.create_subscription(Odometry, 'odom', on_odom, LOCKSTEP_QOS)
    executor = make_executor(context=ctx)
    executor.add_node(clock)
    # the clock alone first, as while a mission plans: a paced clock must not owe this second
    # back at full speed once the vehicle comes
    executor.spin_until_future_complete(clock.done, timeout_sec=1.0)
    for node in (sim, controller, formation):
        executor.add_node(node)
    try:
        while not clock.done.done() and time.monotonic() - start < 30.0:
            executor.spin_until_future_complete(clock.done, timeout_sec=0.5)
        wall = time.monotonic() - start
        assert clock.done.done() and clock.exit_code == 0
        # the run ends at step 20 = max_time / dt, the last state: /clock stays at t_19
        assert clock.end_step == 20 and clock.k == 19 and sim.k == 20
        assert stamps[:20] == [k * DT_NS for k in range(20)]   # every step, in order
        assert sim.eta[0] > 0.0                          # the controller pushed it forward
        # realtime: the 19 steps from the first tick, 1.9 s of sim time at 4x real time, take
        # at least 0.475 s of wall time, however long the clock waited for the vehicle
        flown = arrivals[-1] - arrivals[0]
        assert wall >= 1.0 and flown >= (1.9 / 4.0 - 0.05 if realtime else 0.0), flown
    finally:
        executor.shutdown()
        for node in (clock, sim, controller, formation):
            node.destroy_node()


@pytest.mark.parametrize('gate, stranger', [
    (('listeners', 1), False),
    (('listener_nodes', ['launcher']), True),
], ids=['a-count', 'by-name-beside-a-stranger'])
def test_the_clock_ticks_first_once_its_verdict_has_its_reader(ros_context, gate, stranger):
    """The vehicle is ready at t_0, yet nothing advances until the verdict's reader is matched
    (a short run once ended before the launcher could hear how). By name, a reader of
    /lockstep/end from another node (a second recorder beside the graph) is matched first and
    does not stand in for the launcher's (such a run once ended, and its clock exited, before
    the launcher had the verdict)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from rclpy.task import Future
    from rostools import reference_msg as reference_to_msg
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common.lockstep import END_TOPIC
    from auv_common.node import make_executor
    from auv_common.qos import HISTORY
    from auv_common.qos import LOCKSTEP as LOCKSTEP_QOS
    from auv_common.reference import Reference
    from auv_control.controller_node import ControllerNode
    from auv_sim.clock_node import ClockNode
    from auv_sim.sim_node import SimNode

    rclpy, ctx = ros_context
    clock = ClockNode(context=ctx, parameter_overrides=[
        Parameter('vehicles', value=['c2']), Parameter('max_time', value=1.0),
        Parameter(gate[0], value=gate[1])])
    sim = SimNode(context=ctx, namespace='/c2')
    controller = ControllerNode(context=ctx, namespace='/c2')
    formation = rclpy.create_node('formation', namespace='/c2', context=ctx)
    pub = formation.create_publisher(MultiDOFJointTrajectory, 'reference', LOCKSTEP_QOS)

    def on_odom(msg):
        t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        pub.publish(reference_to_msg(t, Reference.hold((0.0, 0.0, 0.0, 0.0))))

    formation.create_subscription(Odometry, 'odom', on_odom, LOCKSTEP_QOS)
    executor = make_executor(context=ctx)
    extra = []                                        # nodes made in the test: the listeners
    for node in (clock, sim, controller, formation):
        executor.add_node(node)
    try:
        if stranger:
            extra.append(rclpy.create_node('recorder', context=ctx))
            extra[-1].create_subscription(DiagnosticArray, END_TOPIC, lambda m: None, HISTORY)
            executor.add_node(extra[-1])
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            executor.spin_until_future_complete(clock.done, timeout_sec=0.1)
        if stranger:
            assert clock._pub_end.get_subscription_count() >= 1, 'the stranger was matched'
        # the simulator integrated step 0 (/clock = t_0 comes at once) and waits for t_1
        assert clock.k == 0 and sim.k == 1 and not clock.done.done(), 'it stepped unheard'
        assert clock._got.get(1), "the vehicle's odometry for step 1 was there all along"
        verdicts = []
        extra.append(rclpy.create_node('launcher', context=ctx))
        extra[-1].create_subscription(DiagnosticArray, END_TOPIC, verdicts.append, HISTORY)
        executor.add_node(extra[-1])
        deadline, idle = time.monotonic() + 30.0, Future()
        while not (clock.done.done() and verdicts) and time.monotonic() < deadline:
            executor.spin_until_future_complete(idle, timeout_sec=0.1)
        assert clock.done.done() and clock.end_step == 10
        assert verdicts and verdicts[0].status[0].message == 'max_time'
    finally:
        executor.shutdown()
        for node in (clock, sim, controller, formation, *extra):
            node.destroy_node()


def test_listener_names_are_fully_qualified():
    from auv_common.errors import ParameterError
    from auv_sim.clock_node import full_name, node_names

    assert node_names('listener_nodes', ['recorder', '/mission_monitor', '/ns/rec']) == (
        '/recorder', '/mission_monitor', '/ns/rec')
    assert full_name('/', 'recorder') == '/recorder' and full_name('/ns', 'rec') == '/ns/rec'
    for bad in ('/', '', 'a b', '/ns//x'):
        with pytest.raises(ParameterError):
            node_names('listener_nodes', [bad])
