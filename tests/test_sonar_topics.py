"""Topic-level: auv-sim with a mission's ``sonar:`` block pings the true world from the true
pose on /<ns>/sonar and /<ns>/sonar/detections (PointCloud2 in <ns>/sonar, stamped with the
ping's time, every 1 / (rate dt) steps, an empty detection cloud when nothing is seen), and the
same seed gives the same bytes."""

from __future__ import annotations

import numpy as np
import pytest
from rostools import step_sim

from auv_planner.mission import parse_mission
from auv_sim import sonar

pytestmark = pytest.mark.ros

NS = 1_000_000_000
DT_NS = 100_000_000
STEPS = 26                       # pings at steps 0, 5, ..., 25: six

# an uncharted obstacle 70 m ahead of a vehicle heading north (yaw 0), on its depth, and a
# pop-up beside it that appears at t = 1.5 s, so the third ping sees two
MISSION = {
    'name': 'sonar-tiny', 'bounds': {'min': [0, 0, 0], 'max': [500, 500, 200]},
    'safety_distance': 5.0,
    'obstacles': [{'center': [80.0, 250.0, 50.0], 'radius': 10.0, 'known': False},
                  {'center': [70.0, 280.0, 50.0], 'radius': 5.0, 'appear_at': 1.5}],
    'goal': [400.0, 250.0, 50.0],
    'vehicles': [{'name': 'auv0', 'start': [10.0, 250.0, 50.0]}],
    'sonar': {'false_alarm_rate': 0.0, 'detection_probability': 1.0},
    'timing': {'max_time': 100.0},
}


def fly(processes, ros_context, tmp_path, ns: str) -> dict:
    """Step one auv-sim in ``ns`` through STEPS steps; what it said on its sonar topics, and
    the true position of each step."""
    from sensor_msgs.msg import PointCloud2

    mission = parse_mission(MISSION)
    v = mission.vehicles[0]
    params = {'dt': 0.1, 'seed': 7, 'initial_pose': [*v.start, 0.0],
              **sonar.sim_parameters(mission.sonar, mission.world)}
    pings = STEPS // 5 + 1
    got = step_sim(processes, ros_context, tmp_path, ns, params,
                   {'sonar': (PointCloud2, True), 'sonar/detections': (PointCloud2, True)},
                   steps=STEPS, force=200.0, until=lambda got: len(got['sonar']) >= pings
                   and len(got['sonar/detections']) >= pings)
    got['truth'] = {t: (m.pose.pose.position.x, m.pose.pose.position.y,
                        m.pose.pose.position.z) for t, m in got['truth'].items()}
    return got


def cloud(data: bytes):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2

    msg = deserialize_message(data, PointCloud2)
    names = [f.name for f in msg.fields]
    rows = np.frombuffer(bytes(msg.data), '<f4').reshape(msg.width, len(names))
    return msg, names, rows


def test_detections_arrive_in_the_sonar_frame_near_the_true_centre_and_repeat_bytewise(
        processes, ros_context, tmp_path):
    first = fly(processes, ros_context, tmp_path, 's1')
    second = fly(processes, ros_context, tmp_path, 's2')

    stamps = []
    for data in first['sonar/detections']:
        msg, names, rows = cloud(data)
        t = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        stamps.append(t)
        assert msg.header.frame_id == 's1/sonar'
        assert names == list(sonar.DETECTION_FIELDS)
        assert all(f.datatype == 7 and f.count == 1 for f in msg.fields)      # FLOAT32
        x, y, z = first['truth'][t]               # the true pose of the ping's step
        truths = [np.array([80.0 - x, 250.0 - y, 50.0 - z])]   # heading north: NED = FRD
        if t >= 1.5 * NS:
            truths.append(np.array([70.0 - x, 280.0 - y, 50.0 - z]))
        assert len(rows) == len(truths), (t, rows)
        for row, true in zip(rows, truths, strict=True):
            assert np.linalg.norm(row[:3] - true) < 3.0, (t, row, true)
            assert 0 < row[4] <= 1.0
    assert stamps == [k * 5 * DT_NS for k in range(STEPS // 5 + 1)]

    msg, names, rows = cloud(first['sonar'][0])
    assert names == ['x', 'y', 'z'] and msg.header.frame_id == 's1/sonar' and len(rows) > 0
    # the returns lie on the near side of the obstacle 70 m ahead
    assert np.all(np.abs(np.linalg.norm(rows - [70.0, 0.0, 0.0], axis=1) - 10.0) < 3.0)

    for topic in ('sonar', 'sonar/detections'):
        a = [d.replace(b's1/sonar', b's2/sonar') for d in first[topic]]
        assert a == second[topic], topic
