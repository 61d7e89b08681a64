"""auv-planner from process start to its first path.

A latched subscriber listens before the planner starts; the wall time from spawn to the first
``/auv0/path`` is printed (the target is 1 s: ``auv-bench startup`` measures it properly, with
repetitions). Asserted are only bounds that load on the machine cannot break: the CPU the
planner had used by then (about 0.8 s here; other jobs stretch wall time, not CPU time) and a
wall time that only a hang would exceed.
"""

import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

CPU_BOUND_S = 3.0     # generous: imports, planning, DDS start-up take about 0.8 s of CPU
WALL_BOUND_S = 30.0   # a hang, not a slow machine


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process (/proc/<pid>/stat, USER_HZ = 100)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0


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
    # a process of its own, as a user starts it (not forked from the session's warm zygote)
    planner = processes.start('auv-planner', '--ros-args', '-p', 'scenario:=paper-rich',
                              env={'AUV_ZYGOTE': '0'})
    deadline = t0 + WALL_BOUND_S
    while not arrivals and time.monotonic() < deadline:
        assert planner.poll() is None, processes.log('auv-planner')
        ex.spin_once(timeout_sec=0.01)
    cpu = cpu_s(planner.pid)
    ex.shutdown()
    node.destroy_node()
    assert arrivals, processes.log('auv-planner')
    elapsed = arrivals[0][0] - t0
    with capsys.disabled():
        print(f'\n[startup] auv-planner scenario:=paper-rich: first /auv0/path {elapsed:.2f} s '
              f'after spawn (target 1 s), {cpu:.2f} s of CPU by then')
    assert arrivals[0][1] >= 3                 # start, interior waypoints, goal
    assert cpu < CPU_BOUND_S, processes.log('auv-planner')
