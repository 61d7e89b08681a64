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


def fly(processes, ros_context, tmp_path, ns: str, fleet: dict | None = None,
        on_step=None) -> dict:
    """Step one auv-sim in ``ns`` through STEPS steps (``fleet``: more of its parameters,
    ``on_step``: :func:`rostools.step_sim`'s); what it said on its sonar topics, and the true
    position of each step."""
    from sensor_msgs.msg import PointCloud2

    mission = parse_mission(MISSION)
    v = mission.vehicles[0]
    params = {'dt': 0.1, 'seed': 7, 'initial_pose': [*v.start, 0.0],
              **sonar.sim_parameters(mission.sonar, mission.world), **(fleet or {})}
    pings = STEPS // 5 + 1
    got = step_sim(processes, ros_context, tmp_path, ns, params,
                   {'sonar': (PointCloud2, True), 'sonar/detections': (PointCloud2, True)},
                   steps=STEPS, force=200.0, on_step=on_step,
                   until=lambda got: len(got['sonar']) >= pings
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


#: The step from which the other vehicle of the fleet test is gone (its last truth: step 14).
GONE = 15


def test_the_sonar_sees_another_vehicle_where_its_truth_said_it_was_a_step_before(
        processes, ros_context, tmp_path):
    """A vehicle of ``sonar_fleet`` 30 m ahead and 15 m to port is seen as a hull at its
    truth of the step before each ping, none at the first ping, and no more once
    /lockstep/lost says it is gone (its truth stops then too: the ping does not wait). Its
    truth comes on /_ground_truth/fleet every step, where a simulator sends it only before a
    ping: the steps between are ignored, and so is a stranger's hull."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from nav_msgs.msg import Odometry
    from rostools import odom_msg

    from auv_common.frames import FLEET_TRUTH_TOPIC
    from auv_common.lockstep import LOST_TOPIC
    from auv_common.qos import HISTORY, LOCKSTEP

    pubs: dict = {}
    beside: dict = {}

    def play_the_other(node, t, truth):
        if not pubs:
            pubs['truth'] = node.create_publisher(Odometry, FLEET_TRUTH_TOPIC, LOCKSTEP)
            pubs['lost'] = node.create_publisher(DiagnosticArray, LOST_TOPIC, HISTORY)
        k = t // DT_NS
        if k == GONE:
            pubs['lost'].publish(DiagnosticArray(status=[DiagnosticStatus(
                name='f3', message='test', values=[KeyValue(key='step', value=str(GONE))])]))
        if k < GONE:
            x = truth.pose.pose.position.x
            beside[t] = np.array([x + 30.0, 235.0, 50.0])
            for name, shift in (('f3', 0.0), ('f9', -10.0)):    # f9 is not in the fleet
                msg = odom_msg(t, beside[t] + [0.0, shift, 0.0])
                msg.child_frame_id = f'{name}/base_link_frd'
                pubs['truth'].publish(msg)

    got = fly(processes, ros_context, tmp_path, 's3', on_step=play_the_other,
              fleet={'sonar_fleet': ['f3'], 'sonar_fleet_lost_at': [-1.0]})
    hulls = {}
    for data in got['sonar/detections']:
        msg, _, rows = cloud(data)
        t = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        x, y, z = got['truth'][t]
        obstacles = 1 + (t >= 1.5 * NS)                   # the pop-up appears at 1.5 s
        seen = t > 0 and t // DT_NS <= GONE
        hulls[t // DT_NS] = seen
        assert len(rows) == obstacles + seen, (t, rows)
        if seen:
            was = beside[t - DT_NS] - [x, y, z]          # heading north: NED = FRD
            assert min(np.linalg.norm(rows[:, :3] - was, axis=1)) < 2.0, (t, rows, was)
    assert hulls == {0: False, 5: True, 10: True, 15: True, 20: False, 25: False}
