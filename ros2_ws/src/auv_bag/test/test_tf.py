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


def believed(t_ns, position, yaw, velocity, variance):
    """A serialized believed odometry of ``auv1`` (pose covariance diagonal ``variance``)."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'map_ned', 'auv1/base_link_frd'
    odom.header.stamp.sec, odom.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    p.x, p.y, p.z = position
    q.z, q.w = math.sin(yaw / 2), math.cos(yaw / 2)
    odom.twist.twist.linear.x, odom.twist.twist.linear.y, odom.twist.twist.linear.z = velocity
    for i in range(3):
        odom.pose.covariance[7 * i] = variance
    return serialize_message(odom)


def test_two_transforms_in_one_message_are_the_typestore_s_byte_for_byte():
    from auv_bag.tf import _stamped, _tf_bytes
    from auv_common import cdr

    poses = [(1.0, -2.0, 3.5, 0.0, 0.0, S, S), (0.25, 0.5, -7.0, 0.1, 0.2, 0.3, 0.9)]
    fast = cdr.transforms_message(7, 99, [(b'map_ned', b'auv1/odom', poses[0]),
                                          (b'auv1/odom', b'auv1/base_link_frd', poses[1])])
    store = get_typestore(Stores.ROS2_JAZZY)
    stamp = store.types['builtin_interfaces/msg/Time'](sec=7, nanosec=99)
    slow = _tf_bytes([_stamped('map_ned', 'auv1/odom', stamp, poses[0][:3], poses[0][3:]),
                      _stamped('auv1/odom', 'auv1/base_link_frd', stamp, poses[1][:3],
                               poses[1][3:])])
    assert fast == slow


def test_a_believed_estimate_goes_through_its_odom_frame_which_is_continuous():
    from auv_bag.tf import BeliefFrames

    frames, yaw = BeliefFrames(), math.pi / 2                   # heading east (y)
    # the truth believed (no covariance): the plain transform, as before
    plain = believed(0, (1.0, 2.0, 3.0), yaw, (1.0, 0.0, 0.0), 0.0)
    assert frames(plain) == odometry_tf(plain)
    # an estimate at 1 m/s east: the odom frame's pose follows it, then a 2 m fix north
    estimates = [(0, (1.0, 2.0, 3.0)), (10**8, (1.0, 2.1, 3.0)), (2 * 10**8, (3.0, 2.2, 3.0))]
    decoded = []
    for t, p in estimates:
        (a, b) = decoder().deserialize_cdr(frames(believed(t, p, yaw, (1.0, 0.0, 0.0), 0.5)),
                                           TF_TYPE).transforms
        assert (a.header.frame_id, a.child_frame_id) == ('map_ned', 'auv1/odom')
        assert (b.header.frame_id, b.child_frame_id) == ('auv1/odom', 'auv1/base_link_frd')
        assert a.header.stamp.nanosec == b.header.stamp.nanosec == t % 10**9
        ta, tb = a.transform.translation, b.transform.translation
        assert (a.transform.rotation.x, a.transform.rotation.w) == (0.0, 1.0)
        assert b.transform.rotation.z == pytest.approx(math.sin(yaw / 2))
        # composed, the two are the estimate
        assert (ta.x + tb.x, ta.y + tb.y, ta.z + tb.z) == pytest.approx(p)
        decoded.append(((ta.x, ta.y, ta.z), (tb.x, tb.y, tb.z)))
    (c0, o0), (c1, o1), (c2, o2) = decoded
    assert c0 == (0.0, 0.0, 0.0) and o0 == (1.0, 2.0, 3.0)      # starts on the estimate
    assert o1 == pytest.approx((1.0, 2.1, 3.0)) and o2 == pytest.approx((1.0, 2.2, 3.0))
    assert c1 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert c2 == pytest.approx((2.0, 0.0, 0.0))                # the fix is map -> odom's
