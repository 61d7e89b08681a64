"""Frames without ROS: the ENU -> NED rotation of the static-transform example, the file format
and its errors, and TFMessages that decode with a typestore built from their own schema."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from auv_bag import message_definition
from auv_bag.tf import (
    TF_TYPE,
    Transform,
    load_static_transforms,
    odometry_tf,
    quaternion_from_rpy,
    tf_message,
)
from auv_common.errors import ParameterError

S = math.sqrt(0.5)
ENU_TO_NED = (S, S, 0.0, 0.0)  # the README's map -> map_ned rotation


def rotation_matrix(x, y, z, w) -> np.ndarray:
    """The textbook unit-quaternion matrix (Shuster 1993), written out independently."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def decoder():
    """A typestore that knows TFMessage only from the schema text the bag would carry."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(message_definition(TF_TYPE), TF_TYPE))
    return store


def test_enu_to_ned_quaternion_swaps_north_east_and_flips_down():
    R = rotation_matrix(*ENU_TO_NED)  # p_map = R p_map_ned
    for north, east, down in [(1, 0, 0), (0, 1, 0), (0, 0, 1), (3.0, -2.0, 7.5)]:
        assert R @ np.array([north, east, down]) == pytest.approx([east, north, -down])
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_rpy_pi_0_half_pi_is_the_same_rotation():
    q = quaternion_from_rpy(math.pi, 0.0, math.pi / 2)
    assert rotation_matrix(*q) == pytest.approx(rotation_matrix(*ENU_TO_NED), abs=1e-12)


def test_rpy_composes_yaw_after_pitch_after_roll():
    r, p, y = 0.3, -0.4, 1.1
    Rx = rotation_matrix(math.sin(r / 2), 0, 0, math.cos(r / 2))
    Ry = rotation_matrix(0, math.sin(p / 2), 0, math.cos(p / 2))
    Rz = rotation_matrix(0, 0, math.sin(y / 2), math.cos(y / 2))
    assert rotation_matrix(*quaternion_from_rpy(r, p, y)) == pytest.approx(Rz @ Ry @ Rx)


def test_static_file_with_rotation_and_rpy(tmp_path):
    f = tmp_path / 'frames.yaml'
    f.write_text('- {parent: map, child: map_ned, rotation: [1, 1, 0, 0]}\n'
                 '- {parent: map_ned, child: dock, translation: [5, 6, 7], rpy: [0, 0, 0]}\n')
    a, b = load_static_transforms(f)
    assert a == Transform('map', 'map_ned', (0.0, 0.0, 0.0), pytest.approx(ENU_TO_NED))
    assert (b.translation, b.rotation) == ((5.0, 6.0, 7.0), (0.0, 0.0, 0.0, 1.0))


@pytest.mark.parametrize('text, match', [
    ('{parent: a, child: b}', 'list'),
    ('- {parent: a, child: b}', 'either rotation'),
    ('- {parent: a, child: b, rotation: [0, 0, 0, 1], rpy: [0, 0, 0]}', 'either rotation'),
    ('- {parent: a, child: b, rotation: [0, 0, 1]}', r'\[0\].rotation: must be 4'),
    ('- {parent: a, child: b, rotation: [0, 0, 0, 0]}', 'zero quaternion'),
    ('- {parent: a, child: a, rpy: [0, 0, 0]}', 'two frame names'),
    ('- {parent: a, child: b, rpy: [0, 0, .nan]}', 'finite'),
    ('- {parent: a, child: b, rpy: [0, 0, 0], scale: 2}', 'unknown keys'),
    ('- [unclosed', 'cannot read'),
])
def test_bad_static_file_names_the_file_and_the_problem(tmp_path, text, match):
    f = tmp_path / 'frames.yaml'
    f.write_text(text)
    with pytest.raises(ParameterError, match=match) as err:
        load_static_transforms(f)
    assert 'frames.yaml' in str(err.value)


def test_tf_message_decodes_with_its_schema():
    data = tf_message([Transform('map', 'map_ned', (1.0, 2.0, 3.0), ENU_TO_NED)], 12_000_000_345)
    (t,) = decoder().deserialize_cdr(data, TF_TYPE).transforms
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (12, 345)
    assert (t.header.frame_id, t.child_frame_id) == ('map', 'map_ned')
    assert (t.transform.translation.x, t.transform.translation.y,
            t.transform.translation.z) == (1.0, 2.0, 3.0)
    assert (t.transform.rotation.x, t.transform.rotation.w) == (S, 0.0)


def test_odometry_becomes_the_transform_of_its_pose():
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'map_ned', 'auv1/base_link_frd'
    odom.header.stamp.sec, odom.header.stamp.nanosec = 42, 500
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.position.z = 1., 2., 3.
    q = odom.pose.pose.orientation
    q.x, q.y, q.z, q.w = 0.0, 0.0, S, S
    (t,) = decoder().deserialize_cdr(odometry_tf(serialize_message(odom)), TF_TYPE).transforms
    assert (t.header.frame_id, t.child_frame_id) == ('map_ned', 'auv1/base_link_frd')
    assert (t.header.stamp.sec, t.header.stamp.nanosec) == (42, 500)
    p, r = t.transform.translation, t.transform.rotation
    assert (p.x, p.y, p.z, r.x, r.y, r.z, r.w) == (1.0, 2.0, 3.0, 0.0, 0.0, S, S)


@pytest.mark.parametrize('frame, child', [('map_ned', 'auv1/base_link_frd'), ('', ''),
                                          ('m', 'ab'), ('abcd', 'abcdefg'), ('x' * 9, 'y')])
def test_the_fast_transform_is_the_typestore_s_byte_for_byte(frame, child):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from auv_bag.tf import odometry_tf_typestore

    rng = np.random.default_rng(len(frame) * 10 + len(child))
    for _ in range(10):
        odom = Odometry()
        odom.header.frame_id, odom.child_frame_id = frame, child
        odom.header.stamp.sec = int(rng.integers(0, 2**31))
        odom.header.stamp.nanosec = int(rng.integers(0, 10**9))
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = rng.normal(0, 100, 7)
        data = serialize_message(odom)
        assert odometry_tf(data) == odometry_tf_typestore(data)


def test_every_file_of_a_split_recording_opens_with_the_static_transforms(tmp_path, odom):
    from mcap.reader import make_reader

    from auv_bag import BagWriter, Split, TopicInfo
    from auv_bag.recording import Recording

    path = tmp_path / 'split'
    rec = Recording(BagWriter(path, split=Split(max_duration_ns=10**9)),
                    static_tf=[Transform('map', 'map_ned', rotation=ENU_TO_NED)])
    write = rec.sink(TopicInfo('/auv0/odom', 'nav_msgs/msg/Odometry'))
    for k in range(25):  # 2.5 s at 10 Hz: three files
        write(k * 10**8, odom(k))
    rec.close()
    files = sorted(path.glob('*.mcap'))
    assert len(files) == 3
    for f in files:
        with open(f, 'rb') as stream:
            msgs = [(ch.topic, m.log_time, m.data) for _, ch, m in
                    make_reader(stream).iter_messages(log_time_order=False)]
        statics = [(t, data) for topic, t, data in msgs if topic == '/tf_static']
        assert statics == [(msgs[0][1], tf_message(
            [Transform('map', 'map_ned', rotation=ENU_TO_NED)], msgs[0][1]))]
        assert msgs[1][0] == '/tf_static'  # right after the file's first message
