"""Topic-level: auv-sim with a mission's ``navigation: {model: ins-dvl}`` publishes the
navigation sensors from the true state per the contract (imu every step, dvl and depth at
their rates, usbl/fix late by its latency and stamped with its measurement time, each with its
frame and covariance layout) and no ``odom``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rostools import step_sim

from auv_planner.mission import parse_mission
from auv_sim import navsensors

pytestmark = pytest.mark.ros

NS = 1_000_000_000
DT_NS = 100_000_000
STEPS = 24

# one vehicle 50 m deep over a 100 m seabed (bottom lock), 150 m from the station: a fix
# measured every 1 s (steps 10, 20) arrives 150 m / 1500 m/s = 1 step later
MISSION = {
    'name': 'nav-tiny', 'bounds': {'min': [0, 0, 0], 'max': [500, 500, 100]},
    'safety_distance': 5.0,
    'goal': [400.0, 250.0, 50.0],
    'vehicles': [{'name': 'auv0', 'start': [10.0, 250.0, 50.0]}],
    'navigation': {'model': 'ins-dvl',
                   'usbl': {'position': [10.0, 250.0, 0.0], 'period': 1.0, 'max_range': 150.0}},
    'timing': {'max_time': 100.0},
}
TOPICS = ('imu', 'dvl', 'depth', 'usbl/fix')


def fly(processes, ros_context, tmp_path, ns: str) -> dict:
    """Step one auv-sim in ``ns`` through STEPS steps; what it said on its sensor topics, and
    the true position, heading and velocity of each step."""
    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    mission = parse_mission(MISSION)
    v = mission.vehicles[0]
    params = {'dt': 0.1, 'seed': 7, 'initial_pose': [*v.start, 0.0],
              **navsensors.sim_parameters(mission.navigation, 0.0, mission.comms.sound_speed)}
    types = {'imu': Imu, 'dvl': TwistWithCovarianceStamped, 'depth': PoseWithCovarianceStamped,
             'usbl/fix': PoseWithCovarianceStamped, 'odom': Odometry}
    got = step_sim(processes, ros_context, tmp_path, ns, params,
                   {topic: (kind, False) for topic, kind in types.items()},
                   steps=STEPS, force=300.0, count=('odom', 'ground_truth/odom'),
                   until=lambda got: len(got['imu']) > STEPS and len(got['usbl/fix']) >= 2)
    got['odom_publishers'] = got['publishers']['odom']
    got['truth_publishers'] = got['publishers']['ground_truth/odom']
    got['truth'] = {t: (np.array([m.pose.pose.position.x, m.pose.pose.position.y,
                                  m.pose.pose.position.z]),
                        2.0 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w),
                        np.array([m.twist.twist.linear.x, m.twist.twist.linear.y,
                                  m.twist.twist.linear.z]))
                    for t, m in got['truth'].items()}
    return got


def stamp(msg) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def test_the_sensors_follow_the_contract_and_odom_is_left_to_the_filter(
        processes, ros_context, tmp_path):
    got = fly(processes, ros_context, tmp_path, 'n1')
    truth = got['truth']
    assert got['odom'] == [] and got['odom_publishers'] == 0 and got['truth_publishers'] == 1

    imu = got['imu']
    assert [stamp(m) for m in imu] == [k * DT_NS for k in range(len(imu))]
    for m in imu:
        _, psi, _ = truth[stamp(m)]
        q = m.orientation
        assert m.header.frame_id == 'n1/base_link_frd' and q.x == q.y == 0.0
        sigma = math.sqrt(m.orientation_covariance[8])
        assert sigma == pytest.approx(math.radians(0.5))
        assert abs(math.remainder(2.0 * math.atan2(q.z, q.w) - psi, 2 * math.pi)) < 5 * sigma
        assert m.orientation_covariance[0] == m.orientation_covariance[4] == 1e-6
        assert m.angular_velocity_covariance[8] == pytest.approx(0.002 ** 2)
        assert list(m.linear_acceleration_covariance[::4]) == pytest.approx([0.02 ** 2] * 3)
    # surging from rest under 300 N: the first acceleration is zero, then forward
    assert imu[0].linear_acceleration.x == pytest.approx(0.0, abs=0.2)
    assert np.mean([m.linear_acceleration.x for m in imu[2:]]) > 0.05

    dvl = got['dvl']
    assert [stamp(m) for m in dvl] == [k * 2 * DT_NS for k in range(len(dvl))]
    for m in dvl:
        velocity = truth[stamp(m)][2]
        v = m.twist.twist.linear
        assert m.header.frame_id == 'n1/base_link_frd'
        assert m.twist.twist.angular.x == 1.0                      # bottom lock at 50 m
        assert list(m.twist.covariance[::7]) == [1e-4] * 3 + [-1.0] * 3
        assert np.linalg.norm(np.array([v.x, v.y, v.z]) - velocity) < 0.06

    depth = got['depth']
    assert [stamp(m) for m in depth] == [k * 2 * DT_NS for k in range(len(depth))]
    for m in depth:
        c = m.pose.covariance
        assert m.header.frame_id == 'map_ned' and m.pose.pose.orientation.w == 1.0
        assert (c[0], c[7], c[14]) == (-1.0, -1.0, pytest.approx(0.05 ** 2))
        assert abs(m.pose.pose.position.z - truth[stamp(m)][0][2]) < 0.25

    fixes = got['usbl/fix'][:2]
    assert [stamp(m) for m in fixes] == [10 * DT_NS, 20 * DT_NS]   # the measurement times
    for m in fixes:
        p, c = m.pose.pose.position, m.pose.covariance
        true = truth[stamp(m)][0]
        sigma = 0.005 * np.linalg.norm(true - [10.0, 250.0, 0.0])
        assert m.header.frame_id == 'map_ned'
        assert list(c[:15:7]) == pytest.approx([sigma ** 2] * 3)
        assert np.linalg.norm(np.array([p.x, p.y, p.z]) - true) < 5 * sigma * math.sqrt(3)
