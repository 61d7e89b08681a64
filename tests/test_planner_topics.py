"""auv-planner at topic level: a late subscriber in another process gets the latched results."""

import time

import numpy as np
import pytest
from rostools import spin_until

from auv_bringup.catalog import find_mission
from auv_planner.mission import load_mission

pytestmark = pytest.mark.ros


def latched():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_late_subscriber_gets_latched_paths_and_obstacles(processes, ros_context):
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from visualization_msgs.msg import Marker, MarkerArray

    rclpy, ctx = ros_context
    path = find_mission('paper-rich-different-sources')
    mission = load_mission(path)
    planner = processes.start('auv-planner', '--ros-args', '-p', f'mission:={path}',
                              '-p', 'seed:=3')
    # Subscribe only after the planner has published: transient-local must carry it over.
    deadline = time.monotonic() + 20
    while 'planned 3 path(s)' not in processes.log('auv-planner'):
        assert planner.poll() is None, processes.log('auv-planner')
        assert time.monotonic() < deadline, processes.log('auv-planner')
        time.sleep(0.1)
    node = rclpy.create_node('probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    paths, obstacles = {}, []
    for name in mission.names:
        node.create_subscription(Path, f'/{name}/path',
                                 lambda m, n=name: paths.__setitem__(n, m), latched())
    node.create_subscription(MarkerArray, '/obstacles', obstacles.append, latched())
    assert spin_until(ex, lambda: len(paths) == 3 and obstacles, 15), (paths.keys(), obstacles)

    spheres = [m for m in obstacles[0].markers if m.type == Marker.SPHERE]
    assert len(spheres) == mission.scenario.n_obstacles
    np.testing.assert_allclose(sorted(m.scale.x / 2 for m in spheres),
                               sorted(mission.scenario.radii))
    for k, name in enumerate(mission.names):
        msg = paths[name]
        assert msg.header.frame_id == 'map_ned'
        pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                        for p in msg.poses])
        stamps = np.array([p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 for p in msg.poses])
        np.testing.assert_allclose(pts[0], mission.vehicles[k].start, atol=1e-9)
        np.testing.assert_allclose(pts[-1], mission.goal_of(k), atol=1e-9)
        assert stamps[0] == 0 and np.all(np.diff(stamps) >= 0)
        gaps = np.linalg.norm(pts[:, None] - mission.scenario.centers, axis=2)
        assert (gaps - mission.scenario.radii).min() >= mission.scenario.safety_distance
    ex.shutdown()
    node.destroy_node()


def test_bad_parameter_stops_startup_with_one_line(processes):
    proc = processes.start('auv-planner', '--ros-args', '-p', 'mission:=no-such-mission')
    assert proc.wait(30) == 2
    out = processes.log('auv-planner').strip().splitlines()
    assert len(out) == 1 and 'no-such-mission' in out[0] and 'Traceback' not in out[0]
