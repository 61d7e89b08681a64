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
    start = time.monotonic()          # the clock paces from its construction
    clock = ClockNode(context=ctx, parameter_overrides=[
        Parameter('vehicles', value=['c1']), Parameter('max_time', value=2.0),
        Parameter('realtime', value=realtime), Parameter('rate', value=4.0)])
    sim = SimNode(context=ctx, namespace='/c1',
                  parameter_overrides=[Parameter('initial_pose', value=[0.0, 0.0, 3.0, 0.0])])
    controller = ControllerNode(context=ctx, namespace='/c1')
    formation = rclpy.create_node('formation', namespace='/c1', context=ctx)
    pub = formation.create_publisher(MultiDOFJointTrajectory, 'reference', LOCKSTEP_QOS)
    stamps = []

    def on_odom(msg):
        t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        stamps.append(t)
        pub.publish(reference_to_msg(t, Reference.hold((0.5, 0.0, 3.0, 0.0))))

    formation.create_subscription(Odometry, 'odom', on_odom, LOCKSTEP_QOS)
    executor = make_executor(context=ctx)
    for node in (clock, sim, controller, formation):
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
        # realtime: 2 s of sim time at 4x real time take at least half a second of wall time
        assert wall >= (2.0 / 4.0 - 0.05 if realtime else 0.0)
    finally:
        executor.shutdown()
        for node in (clock, sim, controller, formation):
            node.destroy_node()
