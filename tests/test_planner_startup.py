"""auv-planner from process start to its first path (issue 12 item 3).

A latched subscriber listens before the planner starts; the wall time from spawn to the first
``/auv0/path`` is printed (the target is 1 s: ``auv-bench startup`` measures it properly, with
repetitions) and asserted only against a generous bound, since other jobs share the machine.
"""

import time

import pytest

pytestmark = pytest.mark.ros

BOUND_S = 3.0        # generous: the target (1 s) is a benchmark figure, not a test


def test_first_path_arrives_soon_after_the_planner_starts(processes, ros_context, capsys):
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    rclpy, ctx = ros_context
    node = rclpy.create_node('startup_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    arrivals = []
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(Path, '/auv0/path',
                             lambda m: arrivals.append((time.monotonic(), len(m.poses))), latched)
    ex.spin_once(timeout_sec=0.1)
    t0 = time.monotonic()
    planner = processes.start('auv-planner', '--ros-args', '-p', 'scenario:=paper-rich')
    deadline = t0 + 30
    while not arrivals and time.monotonic() < deadline:
        assert planner.poll() is None, processes.log('auv-planner')
        ex.spin_once(timeout_sec=0.01)
    ex.shutdown()
    node.destroy_node()
    assert arrivals, processes.log('auv-planner')
    elapsed = arrivals[0][0] - t0
    with capsys.disabled():
        print(f'\n[startup] auv-planner scenario:=paper-rich: first /auv0/path {elapsed:.2f} s '
              f'after spawn (target 1 s)')
    assert arrivals[0][1] >= 3                 # start, interior waypoints, goal
    assert elapsed < BOUND_S, processes.log('auv-planner')
