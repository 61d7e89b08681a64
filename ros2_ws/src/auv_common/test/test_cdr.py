"""The CDR field readers against rclpy's own serializer, on messages of every shape."""

import contextlib
import functools
import math

import numpy as np
import pytest

from auv_common import cdr

rclpy_serialization = pytest.importorskip('rclpy.serialization')


def odometry(rng, frame, child):
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = int(rng.integers(0, 2**31)), int(
        rng.integers(0, 10**9))
    m.header.frame_id, m.child_frame_id = frame, child
    p = m.pose.pose.position
    p.x, p.y, p.z = rng.normal(0, 100, 3)
    yaw = rng.uniform(-math.pi, math.pi)
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    m.twist.twist.linear.x = 1.5
    return m, yaw


@pytest.mark.parametrize('frame, child', [('', ''), ('map_ned', 'auv0/base_link_frd'),
                                          ('m', 'abc'), ('a' * 13, 'b' * 6)])
def test_odometry_pose_equals_what_rclpy_wrote(frame, child):
    rng = np.random.default_rng(len(frame) + 7 * len(child))
    for _ in range(20):
        m, yaw = odometry(rng, frame, child)
        t, (x, y, z, psi) = cdr.odometry_pose(rclpy_serialization.serialize_message(m))
        assert t == m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        p = m.pose.pose.position
        assert (x, y, z) == (p.x, p.y, p.z)
        assert psi == pytest.approx(yaw, abs=1e-12)


def reference(rng, names, transforms, rates):
    from geometry_msgs.msg import Transform, Twist
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    m = MultiDOFJointTrajectory()
    m.header.stamp.sec, m.header.frame_id = 12, 'map_ned'
    m.joint_names = names
    pt = MultiDOFJointTrajectoryPoint()
    for _ in range(transforms):
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = rng.normal(0, 50, 3)
        tf.rotation.w = 1.0
        pt.transforms.append(tf)
    pt.velocities = [Twist() for _ in range(rates)]
    pt.accelerations = [Twist() for _ in range(rates)]
    pt.time_from_start.sec, pt.time_from_start.nanosec = -3, 250_000_000
    m.points = [pt]
    return m


@pytest.mark.parametrize('names, transforms, rates', [([], 1, 1), (['base'], 1, 1),
                                                      (['a', 'bcd'], 2, 0), ([], 1, 3)])
def test_reference_point_equals_what_rclpy_wrote(names, transforms, rates):
    m = reference(np.random.default_rng(3), names, transforms, rates)
    t, theta, pos = cdr.reference_point(rclpy_serialization.serialize_message(m))
    tr = m.points[0].transforms[0].translation
    assert t == 12 * 10**9 and theta == -3 * 10**9 + 250_000_000
    assert pos == (tr.x, tr.y, tr.z)


def test_a_reference_without_a_point_or_transform_is_none():
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    m = MultiDOFJointTrajectory()
    assert cdr.reference_point(rclpy_serialization.serialize_message(m)) is None
    m.points = [MultiDOFJointTrajectoryPoint()]
    assert cdr.reference_point(rclpy_serialization.serialize_message(m)) is None


def test_short_or_cut_bytes_raise_cdr_error():
    m, _ = odometry(np.random.default_rng(0), 'map_ned', 'x')
    data = rclpy_serialization.serialize_message(m)
    for cut in (3, 20, 60):
        with pytest.raises(cdr.CdrError):
            cdr.odometry_pose(data[:cut])


def test_full_odometry_reference_and_wrench_equal_the_converters():
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from auv_common import convert
    from auv_common.reference import Reference

    rng = np.random.default_rng(11)
    ser, des = rclpy_serialization.serialize_message, rclpy_serialization.deserialize_message
    for frame in ('', 'map_ned', 'auv12/base_link_frd'):
        for _ in range(10):
            eta, nu = tuple(rng.normal(0, 9, 4)), tuple(rng.normal(0, 2, 4))
            odom = convert.fill_odometry(convert.new_odometry(frame), 123_400_000, eta, nu)
            odom.pose.covariance = list(rng.normal(size=36))
            data = ser(odom)
            assert cdr.odometry_state(data) == convert.odometry_of(des(data, Odometry))
            ref = Reference(tuple(rng.normal(0, 9, 4)), tuple(rng.normal(0, 1, 4)),
                            tuple(rng.normal(0, 1, 4)))
            msg = convert.fill_reference(convert.new_reference(), 5 * 10**8, ref, -7 * 10**8)
            data = ser(msg)
            t, theta, pose, vel, acc = cdr.reference_full(data)
            t0, ref0 = convert.reference_of(des(data, MultiDOFJointTrajectory))
            assert (t, pose, vel, acc) == (t0, ref0.pose, ref0.velocity, ref0.acceleration)
            assert theta == -7 * 10**8
            w = convert.fill_wrench(convert.new_wrench(frame), 42, tuple(rng.normal(0, 99, 4)))
            data = ser(w)
            assert cdr.wrench(data) == convert.wrench_of(des(data, WrenchStamped))


def test_a_reference_without_rates_reads_them_as_zero():
    from geometry_msgs.msg import Transform
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    m = MultiDOFJointTrajectory()
    m.points = [MultiDOFJointTrajectoryPoint(transforms=[Transform()])]
    m.points[0].transforms[0].rotation.w = 1.0
    _, _, pose, vel, acc = cdr.reference_full(rclpy_serialization.serialize_message(m))
    assert pose == (0.0, 0.0, 0.0, 0.0) and vel == acc == (0.0,) * 4


# ---------------------------------------------------------------- writers against rclpy

def same_message(data: bytes, msg) -> bool:
    """rclpy reads ``data`` as ``msg``, at the length rclpy writes it (rclpy leaves whatever
    was in memory in the padding bytes, so bytes are compared through the message; ours are
    zero, so a step's bytes never depend on the heap)."""
    expected = rclpy_serialization.serialize_message(msg)
    return (len(data) == len(expected) and
            rclpy_serialization.deserialize_message(data, type(msg)) == msg)


FRAMES = [('', ''), ('map_ned', 'auv0/base_link_frd'), ('m', 'abc'), ('a' * 13, 'b' * 6)]


def _stamps(rng):
    return [0, 100_000_000, 2**31 * 10**9 - 1, int(rng.integers(0, 2**31 * 10**9))]


@pytest.mark.parametrize('frame, child', FRAMES)
def test_the_odometry_writer_writes_what_rclpy_serialises(frame, child):
    from auv_common import convert

    rng = np.random.default_rng(len(frame) * 7 + len(child))
    write = cdr.OdometryWriter(frame, child)
    for t_ns in _stamps(rng) + [int(rng.integers(0, 2**31 * 10**9)) for _ in range(20)]:
        eta, nu = rng.normal(0, 100, 4), rng.normal(0, 2, 4)
        msg = convert.new_odometry(child)
        msg.header.frame_id = frame
        msg = convert.fill_odometry(msg, t_ns, eta, nu)
        assert same_message(write(t_ns, eta, nu), msg)


@pytest.mark.parametrize('frame', [f for f, _ in FRAMES])
def test_the_wrench_writer_writes_what_rclpy_serialises(frame):
    from auv_common import convert

    rng = np.random.default_rng(len(frame))
    write = cdr.WrenchWriter(frame)
    for t_ns in _stamps(rng):
        tau = rng.normal(0, 300, 4)
        msg = convert.fill_wrench(convert.new_wrench(frame), t_ns, tau)
        assert same_message(write(t_ns, tau), msg)


@pytest.mark.parametrize('names', [['x', 'y', 'z', 'yaw'], ['a'], ['joint_one', 'b', 'cc']])
def test_the_joint_state_writer_writes_what_rclpy_serialises(names):
    from auv_common import convert

    rng = np.random.default_rng(len(names))
    write = cdr.JointStateWriter(names)
    for t_ns in _stamps(rng):
        rows = rng.normal(0, 1, (3, len(names)))
        msg = convert.fill_joint_state(convert.new_joint_state(names), t_ns, *rows)
        assert same_message(write(t_ns, *rows), msg)


def test_the_reference_writer_writes_what_rclpy_serialises_and_the_reader_reads_it():
    from auv_common import convert
    from auv_common.frames import BODY_FRAME, WORLD_FRAME
    from auv_common.reference import Reference

    rng = np.random.default_rng(3)
    write = cdr.ReferenceWriter(WORLD_FRAME, BODY_FRAME)
    for t_ns in _stamps(rng):
        ref = Reference(tuple(rng.normal(0, 50, 4)), tuple(rng.normal(0, 2, 4)),
                        tuple(rng.normal(0, 0.1, 4)))
        theta_ns = int(rng.integers(-10**11, 10**12))
        msg = convert.fill_reference(convert.new_reference(), t_ns, ref, theta_ns)
        data = write(t_ns, ref.pose, ref.velocity, ref.acceleration, theta_ns)
        assert same_message(data, msg)
        assert cdr.reference_full(data)[0] == t_ns


def test_clock_bytes_are_what_rclpy_serialises():
    from auv_common import convert

    for t_ns in (0, 100_000_000, 656_700_000_000, 2**31 * 10**9 - 1):
        assert same_message(cdr.clock_bytes(t_ns), convert.clock_msg(t_ns))


@pytest.mark.parametrize('statuses', [
    {},
    {'end': {}},
    {'link auv0->auv1': {'sent': '12', 'delivered': '9', 'é': 'ü'}, 'x': {'a': ''}},
    {f'link auv{i}->auv{j}': {f'k{n}': str(n * 0.5) for n in range(8)}
     for i in range(4) for j in range(4) if i != j},
])
def test_diagnostics_read_from_bytes_equal_the_converter(statuses):
    from auv_common.convert import diagnostics_msg, diagnostics_of

    for stamp in (0, 1_234_567_891):
        m = diagnostics_msg(stamp, [(name, stamp % 4, 'it said ' * (stamp % 3), values)
                                    for name, values in statuses.items()],
                            hardware_id='comms')
        m.header.frame_id = 'map_ned' * (stamp % 2)
        data = rclpy_serialization.serialize_message(m)
        assert cdr.diagnostics(data) == diagnostics_of(m)
    with pytest.raises(cdr.CdrError):          # cut inside its last string or count
        cdr.diagnostics(data[:len(data) - 3])
    with pytest.raises(cdr.CdrError):
        cdr.diagnostics(data[:6])


@pytest.mark.parametrize('frame', [f for f, _ in FRAMES])
def test_the_navigation_writers_write_what_rclpy_reads_and_the_readers_read_it_back(frame):
    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
    from sensor_msgs.msg import Imu

    from auv_common.navreadings import DvlReading, ImuReading

    rng = np.random.default_rng(len(frame))
    load = rclpy_serialization.deserialize_message
    for t_ns in _stamps(rng):
        imu = ImuReading(t_ns, float(rng.uniform(-3, 3)), 1e-4, float(rng.normal()), 4e-6,
                         rng.normal(0, 0.1, 3), np.array([4e-4, 5e-4, 6e-4]))
        data = cdr.StampedDoublesWriter(frame, cdr.IMU_DOUBLES)(t_ns, cdr.imu_values(imu))
        msg = load(data, Imu)
        assert msg.header.frame_id == frame and msg.angular_velocity.z == imu.rate
        assert msg.orientation_covariance[8] == imu.yaw_var
        assert list(msg.linear_acceleration_covariance[::4]) == list(imu.accel_var)
        back = cdr.imu_reading(data)
        assert back.t_ns == t_ns and math.isclose(back.yaw, imu.yaw, abs_tol=1e-12)
        assert np.array_equal(back.accel, imu.accel) and back.rate_var == imu.rate_var
        assert cdr.imu_acceleration(data) == (t_ns, tuple(imu.accel))
        for lock in (True, False):
            dvl = DvlReading(t_ns, rng.normal(0, 1, 3), np.array([1e-4, 2e-4, 3e-4]), lock)
            data = cdr.StampedDoublesWriter(frame, cdr.TWIST_COV_DOUBLES)(t_ns,
                                                                          cdr.dvl_values(dvl))
            msg = load(data, TwistWithCovarianceStamped)
            assert msg.twist.twist.angular.x == (1.0 if lock else 0.0)
            assert msg.twist.covariance[35] == cdr.NOT_MEASURED
            back = cdr.dvl_reading(data)
            assert back.bottom_lock is lock and np.array_equal(back.velocity, dvl.velocity)
            assert np.array_equal(back.variance, dvl.variance)
        p, var = rng.normal(0, 100, 3), (1.0, 2.0, cdr.NOT_MEASURED)
        data = cdr.StampedDoublesWriter(frame, cdr.POSE_COV_DOUBLES)(t_ns,
                                                                    cdr.pose_values(p, var))
        msg = load(data, PoseWithCovarianceStamped)
        assert msg.pose.pose.orientation.w == 1.0 and msg.pose.covariance[14] == -1.0
        assert cdr.pose_reading(data) == (t_ns, tuple(p), var)


def test_the_odometry_writer_writes_covariances_when_given():
    write = cdr.OdometryWriter('map_ned', 'auv0/base_link_frd')
    pose_cov, twist_cov = np.arange(36.0), -np.arange(36.0)
    data = write(5, (1.0, 2.0, 3.0, 0.5), (0.1, 0.0, 0.0, 0.01), pose_cov, twist_cov)
    from nav_msgs.msg import Odometry

    msg = rclpy_serialization.deserialize_message(data, Odometry)
    assert list(msg.pose.covariance) == list(pose_cov)
    assert list(msg.twist.covariance) == list(twist_cov)
    assert cdr.odometry_belief(data)[2] == (0.0, 1.0, 2.0, 7.0, 8.0, 14.0)
    assert cdr.odometry_belief_yaw(data) == (*cdr.odometry_belief(data), 35.0)   # [yaw, yaw]
    # the estimate: the belief with the body velocity, as odometry_state reads it
    t, eta, cov, nu = cdr.odometry_estimate(data)
    assert (t, eta, cov) == cdr.odometry_belief(data)
    assert nu == cdr.odometry_state(data)[2] == (0.1, 0.0, 0.0, 0.01)
    assert nu == (msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z,
                  msg.twist.twist.angular.z)
    with pytest.raises(cdr.CdrError):
        cdr.odometry_estimate(data[:-36 * 8 - 8])          # its twist cut short
    assert write(5, (1.0, 2.0, 3.0, 0.5), (0.1, 0.0, 0.0, 0.01))[100:] != data[100:]


def test_a_station_range_round_trips_and_nothing_heard_is_infinity():
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Range

    from auv_common import convert
    from auv_common.navreadings import StationRange

    heard = convert.station_range_msg(2_000_000_000, 'auv1/base_link_frd',
                                      StationRange(2_000_000_000, 412.5), 1000.0)
    silent = convert.station_range_msg(3_000_000_000, 'auv1/base_link_frd',
                                       StationRange(3_000_000_000, None), 1000.0)
    assert (heard.radiation_type, heard.max_range) == (Range.ULTRASOUND, 1000.0)
    assert silent.range == math.inf                    # REP 117: nothing within max_range
    for msg, want in ((heard, StationRange(2_000_000_000, 412.5)),
                      (silent, StationRange(3_000_000_000, None))):
        back = deserialize_message(serialize_message(msg), Range)
        assert convert.station_range_of(back) == want
    heard.range = math.nan                            # left for the reader to refuse
    assert math.isnan(convert.station_range_of(heard).range)


@pytest.mark.parametrize('names, double', [(('x', 'y', 'z'), False),
                                           (('x', 'y', 'z', 'radius', 'quality'), False),
                                           (('range', 'sigma'), True)])
@pytest.mark.parametrize('frame', ['auv1/sonar', 'map_ned', ''])
def test_cloud_bytes_are_what_rclpy_serialises_the_cloud_to(names, double, frame):
    from sensor_msgs.msg import PointCloud2, PointField

    from auv_common import convert

    size, kind, dtype = (8, PointField.FLOAT64, '<f8') if double else (4, PointField.FLOAT32,
                                                                       '<f4')
    rng = np.random.default_rng(len(names) + len(frame))
    for t_ns, n in zip(_stamps(rng), (0, 1, 7, 40), strict=True):
        rows = rng.normal(0, 100, (n, len(names)))
        msg = PointCloud2(height=1, width=n, is_bigendian=False, point_step=size * len(names),
                          row_step=size * len(names) * n, is_dense=True,
                          data=rows.astype(dtype).tobytes(),
                          fields=[PointField(name=f, offset=size * i, datatype=kind, count=1)
                                  for i, f in enumerate(names)])
        msg.header.frame_id = frame
        msg.header.stamp = convert.time_msg(t_ns)
        assert same_message(cdr.cloud_bytes(t_ns, frame, rows, names, double=double), msg)


@pytest.mark.parametrize('height, width, dense', [(1, 0, True), (1, 5, True), (3, 4, False)])
def test_a_cloud_read_from_bytes_has_every_field_rclpy_wrote(height, width, dense):
    from sensor_msgs.msg import PointCloud2, PointField

    from auv_common import convert

    rng = np.random.default_rng(height * 10 + width)
    fields = [PointField(name='x', offset=0, datatype=PointField.FLOAT32, count=1),
              PointField(name='radius', offset=8, datatype=PointField.FLOAT64, count=2),
              PointField(name='q', offset=24, datatype=PointField.UINT8, count=1)]
    data = rng.integers(0, 256, 28 * width * height, dtype=np.uint8).tobytes()
    msg = PointCloud2(height=height, width=width, fields=fields, is_bigendian=False,
                      point_step=28, row_step=28 * width, data=data, is_dense=dense)
    msg.header.frame_id = 'auv2/sonar'
    msg.header.stamp = convert.time_msg(3_500_000_000)
    raw = rclpy_serialization.serialize_message(msg)
    c = cdr.cloud(raw)
    assert (c.t_ns, c.frame_id, c.height, c.width, c.is_bigendian, c.point_step, c.row_step,
            c.data, c.is_dense) == (3_500_000_000, 'auv2/sonar', height, width, False, 28,
                                    28 * width, data, dense)
    assert c.fields == (('x', 0, 7, 1), ('radius', 8, 8, 2), ('q', 24, 2, 1))
    for cut in (3, 30, len(raw) - 2):
        with pytest.raises(cdr.CdrError):
            cdr.cloud(raw[:cut])


@pytest.mark.parametrize('double', [False, True])
def test_the_points_of_a_cloud_in_its_own_layout_are_read_whole_and_any_other_declined(double):
    names = ('sent_step', 'range', 'x')
    rows = np.arange(12.0).reshape(4, 3)
    raw = cdr.cloud_bytes(2_500_000_000, 'map_ned', rows, names, double=double)
    c = cdr.cloud(raw)
    assert cdr.cloud_points(raw, names, double=double) == (c.t_ns, c.frame_id, c.width, c.data)
    assert cdr.cloud_points(cdr.cloud_bytes(0, 'f', rows[:0], names, double=double), names,
                            double=double) == (0, 'f', 0, b'')
    # another layout is left to cdr.cloud: other names, the other float size, big endian
    assert cdr.cloud_points(raw, ('sent_step', 'range', 'y'), double=double) is None
    assert cdr.cloud_points(raw, names, double=not double) is None
    assert cdr.cloud_points(b'\x00\x00' + raw[2:], names, double=double) is None
    with pytest.raises(cdr.CdrError):
        cdr.cloud_points(raw[:-3], names, double=double)


def test_marker_array_bytes_are_what_rclpy_serialises_the_markers_to():
    from visualization_msgs.msg import Marker, MarkerArray

    from auv_common import convert

    rng = np.random.default_rng(5)
    for t_ns, n in zip(_stamps(rng), (0, 1, 3, 9), strict=True):
        plain = [cdr.PlainMarker(action=Marker.DELETEALL)] + [
            cdr.PlainMarker(f'own/{"é" * i}', i, Marker.SPHERE, Marker.ADD,
                            tuple(rng.normal(0, 100, 3)), tuple(rng.normal(0, 1, 4)),
                            tuple(rng.uniform(0, 60, 3)),
                            tuple(float(c) for c in rng.uniform(0, 1, 4).astype(np.float32)),
                            'v=[0.10, 0.20, 0.30] m/s' * (i % 2))
            for i in range(n)]
        msg = MarkerArray()
        for p in plain:
            m = Marker(ns=p.ns, id=p.id, type=p.type, action=p.action, text=p.text)
            m.header.frame_id = 'map_ned'
            m.header.stamp = convert.time_msg(t_ns)
            m.pose.position.x, m.pose.position.y, m.pose.position.z = p.position
            (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
             m.pose.orientation.w) = p.orientation
            m.scale.x, m.scale.y, m.scale.z = p.scale
            m.color.r, m.color.g, m.color.b, m.color.a = p.rgba
            msg.markers.append(m)
        assert same_message(cdr.marker_array_bytes(t_ns, 'map_ned', plain), msg)


def test_every_reader_raises_only_cdr_error_on_cut_or_corrupted_bytes():
    """A node answers CdrError as bad input; any other exception from a reader would kill it.
    Each reader gets every truncation of a valid message of its type and 400 corruptions (a
    byte, or four bytes, overwritten past the encapsulation header)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import (
        PoseWithCovarianceStamped,
        TwistWithCovarianceStamped,
        WrenchStamped,
    )
    from sensor_msgs.msg import Imu

    from auv_common.convert import diagnostics_msg
    from auv_common.stamps import stamp_from_cdr

    serialize = rclpy_serialization.serialize_message
    odom, _ = odometry(np.random.default_rng(1), 'map_ned', 'auv0/base_link_frd')
    diag = diagnostics_msg(5, [('end', 0, 'arrived', {'step': 3}), ('b', 1, '', {})])
    assert isinstance(diag, DiagnosticArray)
    cases = [
        (serialize(odom), (cdr.odometry_pose, cdr.odometry_belief, cdr.odometry_belief_yaw,
                           cdr.odometry_estimate,
                           cdr.odometry_state, cdr.odometry_frames_pose, stamp_from_cdr)),
        (serialize(WrenchStamped()), (cdr.wrench,)),
        (serialize(Imu()), (cdr.imu_reading, cdr.imu_acceleration)),
        (serialize(TwistWithCovarianceStamped()), (cdr.dvl_reading,)),
        (serialize(PoseWithCovarianceStamped()), (cdr.pose_reading,)),
        (cdr.cloud_bytes(100, 'auv0/sonar', np.ones((3, 5), np.float32),
                         ('x', 'y', 'z', 'radius', 'quality')),
         (cdr.cloud, functools.partial(cdr.cloud_points,
                                       names=('x', 'y', 'z', 'radius', 'quality')))),
        (serialize(diag), (cdr.diagnostics,)),
        (cdr.ReferenceWriter('map_ned', 'auv0')(100, (1.0, 2.0, 3.0, 0.1), (0.5, 0, 0, 0),
                                                (0, 0, 0, 0), 7), (cdr.reference_full,
                                                                   cdr.reference_point)),
    ]
    rng = np.random.default_rng(0)
    for data, readers in cases:
        variants = [data[:n] for n in range(len(data))]
        for width in (1, 4):
            for _ in range(200):
                b = bytearray(data)
                at = int(rng.integers(4, len(b) - width + 1))
                b[at:at + width] = rng.integers(0, 256, width).astype(np.uint8).tobytes()
                variants.append(bytes(b))
        for read in readers:
            for v in variants:
                with contextlib.suppress(cdr.CdrError):
                    read(v)
