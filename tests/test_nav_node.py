"""Topic level: ``auv-nav`` alone, the test playing the simulator's navigation sensors.

One ``auv-nav`` process (USBL every 1 s, fix latency 2 steps, ``lost_at`` 2 s): the test
publishes ``imu``, ``dvl``, ``depth`` and ``usbl/fix`` as the navigation contract lays them
out (built field by field here), for a vehicle running at 1 m/s along x from 1 m ahead of
where the node believes it was launched, and checks that nothing is published before the
readings of step 0, that every step is answered once with ``odom(t_k)`` in the documented
frames with filled covariances, that a late fix pulls the estimate onto the truth at its
delivery step (the odometry is the filter's estimate as it is, ``nav_handover`` 20 s or not:
the hand-over is the controller's and the formation node's), that a
message stamped off the schedule is ignored (the step waits for the real one), that a
non-finite reading is ignored for its step with one log line, and that the node stops after
the step of ``lost_at``. A second process, with ``ranging`` alone, takes ``usbl/range`` at the
fix's delivery steps: a range pulls the estimate along the line of sight to the station, and
a NaN one is ignored for its step with one log line.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_bad_messages import Stand, lines, stamp

pytestmark = pytest.mark.ros

DT_NS = 100_000_000
LOST_STEP = 20
FIX_AT = {12: 10, 22: 20}                   # delivery step -> measurement step


def truth(k):
    return np.array([1.0 + 0.1 * k, 0.0, 10.0])


def _header(msg, t_ns, frame):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    msg.header.frame_id = frame


def imu(t_ns, accel_x=0.0):
    from sensor_msgs.msg import Imu

    m = Imu()
    _header(m, t_ns, 'navtest/base_link_frd')
    m.orientation.w = 1.0                                   # yaw 0
    m.orientation_covariance[0] = m.orientation_covariance[4] = 1e-6
    m.orientation_covariance[8] = 1e-4
    m.angular_velocity_covariance[8] = 1e-6
    m.linear_acceleration.x = accel_x
    for i in range(3):
        m.linear_acceleration_covariance[4 * i] = 1e-4
    return m


def dvl(t_ns, u=1.0):
    from geometry_msgs.msg import TwistWithCovarianceStamped

    m = TwistWithCovarianceStamped()
    _header(m, t_ns, 'navtest/base_link_frd')
    m.twist.twist.linear.x = u
    m.twist.twist.angular.x = 1.0                           # bottom lock
    for i in range(3):
        m.twist.covariance[7 * i] = 1e-4
        m.twist.covariance[7 * (i + 3)] = -1.0
    return m


def pose(t_ns, position, variance):
    from geometry_msgs.msg import PoseWithCovarianceStamped

    m = PoseWithCovarianceStamped()
    _header(m, t_ns, 'map_ned')
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = map(float,
                                                                                 position)
    m.pose.pose.orientation.w = 1.0
    for i, v in enumerate(variance):
        m.pose.covariance[7 * i] = v
    return m


def test_nav_node_steps_on_its_sensors_and_fuses_a_late_fix(processes, ros_context):
    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    # its own namespace, and its node destroyed at the end: a transient-local publisher left
    # alive in this process would replay its messages to a later graph's /auv0 in the domain
    stand = Stand(ros_context, 'stand_in_sensors', '/')
    nav = processes.start('auv-nav', '--ros-args', '-r', '__ns:=/navtest',
                          '-p', 'dt:=0.1', '-p', 'initial_pose:=[0.0, 0.0, 10.0, 0.0]',
                          '-p', 'nav_model:=ins-dvl', '-p', 'nav_fixes:=[usbl]',
                          '-p', 'nav_usbl_period:=1.0', '-p', 'nav_usbl_max_range:=300.0',
                          '-p', 'nav_water_sound_speed:=1500.0', '-p', 'nav_handover:=20.0',
                          '-p', f'lost_at:={LOST_STEP * 0.1}', label='nav')
    pubs = {'imu': stand.pub(Imu, '/navtest/imu'),
            'dvl': stand.pub(TwistWithCovarianceStamped, '/navtest/dvl'),
            'depth': stand.pub(PoseWithCovarianceStamped, '/navtest/depth'),
            'fix': stand.pub(PoseWithCovarianceStamped, '/navtest/usbl/fix')}
    odom: dict[int, list] = {}
    stand.sub(Odometry, '/navtest/odom', lambda m: odom.setdefault(stamp(m), []).append(m))
    assert all(stand.matched(p) for p in pubs.values()), processes.log('nav')

    def log():
        return processes.log('nav')

    def sensors(k, skip=()):
        t = k * DT_NS
        if 'imu' not in skip:
            pubs['imu'].publish(imu(t))
        if k % 2 == 0:
            if 'dvl' not in skip:
                pubs['dvl'].publish(dvl(t))
            pubs['depth'].publish(pose(t, [0.0, 0.0, 10.0], [-1.0, -1.0, 0.0025]))
        if k in FIX_AT:
            m = FIX_AT[k]
            pubs['fix'].publish(pose(m * DT_NS, truth(m), [0.01, 0.01, 0.01]))

    def answered(k, timeout=10.0):
        return stand.until(lambda: k * DT_NS in odom, timeout)

    # nothing before the readings of step 0 are all there
    pubs['imu'].publish(imu(0))
    assert not answered(0, 1.0), 'published before the dvl and depth of step 0'
    sensors(0, skip=('imu',))
    assert answered(0), log()[-2000:]
    for k in range(1, LOST_STEP + 1):
        if k == 5:       # off the grid, absurd: ignored, the step waits for the real one
            pubs['imu'].publish(imu(k * DT_NS + DT_NS // 2, accel_x=100.0))
            assert not answered(k, 1.0), 'stepped on an off-grid stamp'
        if k == 6:       # bytes that hold no stamp: ignored, the step waits for the real one
            pubs['imu'].publish(b'\x00\x01\x00\x00\x07')
            assert not answered(k, 1.0), 'stepped on an unreadable IMU'
        if k == 8:       # a non-finite DVL: ignored for its step, the step still answered
            pubs['dvl'].publish(dvl(k * DT_NS, u=math.nan))
            sensors(k, skip=('dvl',))
        else:
            sensors(k)
        assert answered(k), (k, log()[-2000:])
    # the node is gone after the lost step (exit 0) and never answered another step
    sensors(LOST_STEP + 1)
    nav.wait(timeout=20)
    assert nav.returncode == 0, log()[-2000:]
    assert sorted(odom) == [k * DT_NS for k in range(LOST_STEP + 1)]
    assert all(len(v) == 1 for v in odom.values())

    def state(k):
        m = odom[k * DT_NS][0]
        p = m.pose.pose.position
        return (np.array([p.x, p.y, p.z]), np.array(m.pose.covariance).reshape(6, 6),
                np.array(m.twist.covariance).reshape(6, 6), m)

    for k in range(LOST_STEP + 1):
        pos, pcov, tcov, m = state(k)
        assert m.header.frame_id == 'map_ned' and m.child_frame_id == 'navtest/base_link_frd'
        assert np.allclose(pcov, pcov.T) and np.all(np.diag(pcov)[[0, 1, 2, 5]] > 0)
        assert pcov[3, 3] == pcov[4, 4] == pytest.approx(1e-6)
        assert np.all(np.diag(tcov)[[0, 1, 2, 5]] > 0)
        assert abs(pos[2] - 10.0) < 0.2
        assert abs(m.pose.pose.orientation.z) < 0.05           # heading 0 (AHRS)
        if k >= 6:
            assert m.twist.twist.linear.x == pytest.approx(1.0, abs=0.05), k
    # launched 1 m ahead of the belief: dead reckoning keeps the offset, the fix measured at
    # step 10 and delivered at step 12 removes it there
    before, pcov11, _, _ = state(11)
    after, pcov12, _, _ = state(12)
    assert abs(before[0] - truth(11)[0]) > 0.9
    assert abs(after[0] - truth(12)[0]) < 0.1
    assert pcov12[0, 0] < 0.1 * pcov11[0, 0]
    # an off-grid absurd IMU never reached the filter; the NaN DVL was logged once
    assert len(lines(log(), 'imu: stamp off its schedule')) == 1
    assert len(lines(log(), 'dvl: non-finite value')) == 1
    assert len(lines(log(), 'imu: unreadable message')) == 1, log()
    assert 'the step waits for its real one' in lines(log(), 'imu: unreadable message')[0]
    assert 'imu valid again after 1 bad message' in log()
    assert 'dvl valid again after 1 bad message' in log()
    stand.node.destroy_node()


def test_nav_node_ranges_to_the_station_at_the_broadcasts_sending_time(processes,
                                                                       ros_context):
    from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, PointCloud2, Range

    from auv_common import cdr
    from auv_common.navreadings import RANGE_FIELDS

    station = np.array([100.0, 0.0, 10.0])                    # straight ahead along x
    lost_step = 25
    stand = Stand(ros_context, 'stand_in_station', '/')
    nav = processes.start('auv-nav', '--ros-args', '-r', '__ns:=/navrange',
                          '-p', 'dt:=0.1', '-p', 'initial_pose:=[0.0, 0.0, 10.0, 0.0]',
                          '-p', 'nav_model:=ins-dvl', '-p', 'nav_fixes:=[ranging]',
                          '-p', 'nav_usbl_period:=1.0', '-p', 'nav_usbl_max_range:=300.0',
                          '-p', 'nav_usbl_position:=[100.0, 0.0, 10.0]',
                          '-p', 'nav_water_sound_speed:=1500.0',
                          '-p', f'lost_at:={lost_step * 0.1}', label='nav')
    pubs = {'imu': stand.pub(Imu, '/navrange/imu'),
            'dvl': stand.pub(TwistWithCovarianceStamped, '/navrange/dvl'),
            'depth': stand.pub(PoseWithCovarianceStamped, '/navrange/depth'),
            'ranges': stand.pub(PointCloud2, '/navrange/nav/ranges'),
            'station': stand.pub(Range, '/navrange/usbl/range')}
    odom: dict[int, list] = {}
    stand.sub(Odometry, '/navrange/odom', lambda m: odom.setdefault(stamp(m), []).append(m))
    assert all(stand.matched(p) for p in pubs.values()), processes.log('nav')

    def station_range(m, rho):
        r = Range()
        _header(r, m * DT_NS, 'navrange/base_link_frd')
        r.max_range, r.range = 300.0, rho
        return r

    for k in range(lost_step + 1):
        t = k * DT_NS
        pubs['imu'].publish(imu(t))
        if k % 2 == 0:
            pubs['dvl'].publish(dvl(t))
            pubs['depth'].publish(pose(t, [0.0, 0.0, 10.0], [-1.0, -1.0, 0.0025]))
        if k >= 1:                                       # nothing heard from other vehicles
            pubs['ranges'].publish(cdr.cloud_bytes(t - DT_NS, 'map_ned', np.zeros((0, 8)),
                                                   RANGE_FIELDS, double=True))
        if k in FIX_AT:                                  # delivered 2 steps after sending
            m = FIX_AT[k]
            rho = float(np.linalg.norm(truth(m) - station)) if k == 12 else math.nan
            pubs['station'].publish(station_range(m, rho))
        assert stand.until(lambda t=t: t in odom, 10.0), (k, processes.log('nav')[-2000:])
    nav.wait(timeout=20)
    assert nav.returncode == 0, processes.log('nav')[-2000:]

    def x_and_var(k):
        m = odom[k * DT_NS][0]
        return m.pose.pose.position.x, m.pose.covariance[0], m.pose.covariance[7]

    # launched 1 m ahead of the belief; the range sent at step 10 and heard by step 12 (its
    # sigma 0.5 m + 0.2 %) pulls the estimate towards the station's sphere along the line of
    # sight (x), and leaves the across-track variance (y) as it was
    (x11, xx11, yy11), (x12, xx12, yy12) = x_and_var(11), x_and_var(12)
    e11, e12 = abs(x11 - truth(11)[0]), abs(x12 - truth(12)[0])
    assert e11 > 0.9 and e12 < 0.5 * e11, (e11, e12)
    assert xx12 < 0.5 * xx11 and yy12 == pytest.approx(yy11, rel=0.05)
    # the NaN range of step 22 is logged once and that step still answered
    assert len(lines(processes.log('nav'), 'station: not a distance')) == 1
    assert sorted(odom) == [k * DT_NS for k in range(lost_step + 1)]
    stand.node.destroy_node()


def test_the_ranges_cloud_is_read_from_its_bytes_and_a_wrong_one_refused():
    from auv_common import cdr
    from auv_common.errors import InputError
    from auv_common.navreadings import RANGE_FIELDS
    from auv_nav.nav_node import ranges_rows

    rows = np.arange(16.0).reshape(2, 8)
    data = cdr.cloud_bytes(DT_NS, 'map_ned', rows, RANGE_FIELDS, double=True)
    assert ranges_rows(data).tolist() == rows.tolist()
    assert ranges_rows(cdr.cloud_bytes(0, 'map_ned', np.zeros((0, 8)), RANGE_FIELDS,
                                       double=True)).shape == (0, 8)
    with pytest.raises(InputError, match='expected'):            # float32 fields
        ranges_rows(cdr.cloud_bytes(0, 'map_ned', rows, RANGE_FIELDS))
    with pytest.raises(InputError, match='expected'):            # other names
        ranges_rows(cdr.cloud_bytes(0, 'map_ned', rows, [f'f{i}' for i in range(8)],
                                    double=True))
    for cut in (5, len(data) // 2, len(data) - 3):
        with pytest.raises((cdr.CdrError, InputError)):
            ranges_rows(data[:cut])
