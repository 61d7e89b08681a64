"""``auv-nav``: the navigation filter of one vehicle (node ``nav``, in the vehicle's namespace).

Step k waits for the sensor messages due at k by the schedule of the navigation contract
(:mod:`auv_nav.schedule`): ``imu``, ``dvl`` and ``depth`` stamped t_k at their sample steps,
and at a USBL delivery step ``usbl/fix`` stamped with its measurement time t_k - L dt (with
ranging, ``usbl/range`` too, the range to the station that step's broadcast gave, fused at its
sending time; and every step the ranges of the frames heard, ``nav/ranges``). It then
converts them to readings (:mod:`auv_common.navreadings`), steps the filter
(:class:`auv_nav.ekf.Navigator`) and publishes ``odom(t_k)`` (nav_msgs/Odometry, frame
``map_ned``, child ``<ns>/base_link_frd``, pose and twist covariances from the filter: the
filter's estimate as it is, corrections included; the controller and the formation node hand
each correction over to what they steer by, :mod:`auv_common.handover`), then waits for
k + 1. Composed beside its simulator and formation node (``auv-vehicle --navigation``), the
node is handed the simulator's ``imu``, ``dvl``, ``depth`` and ``usbl/fix`` bytes and the
formation node's ``nav/ranges`` in process instead of subscribing to them
(:mod:`auv_common.handoff`). Nothing is published before the readings of
step 0 arrive. At ``lost_at`` it publishes that step's odometry and stops, as the simulator
does.

Bad input (logged once per reason until valid input returns, :mod:`auv_common.badinput`): a
message with a non-finite value, or a station range that is no distance (NaN, negative), is
ignored for its step (the filter goes on without that reading: the IMU's last input is
held); a message stamped off its sensor's schedule is ignored and the step waits for the real
one; an older stamp (a transient-local replay) or a second message for a step is ignored
silently.
"""

from __future__ import annotations

import functools
import math
import sys
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Imu, PointCloud2, PointField, Range

from auv_common import cdr, convert, handoff, qos, unreadable
from auv_common.badinput import BadInput
from auv_common.errors import InputError
from auv_common.frames import WORLD_FRAME, body_frame
from auv_common.navreadings import (
    RANGE_FIELDS,
    DepthReading,
    Readings,
    UsblFix,
)
from auv_common.node import run
from auv_common.params import declare_parameters
from auv_common.stamps import NS_PER_S, stamp_from_cdr, step_ns
from auv_nav import config
from auv_nav.ekf import Navigator, reading_is_finite
from auv_nav.schedule import SOURCES

#: Variance written for roll and pitch, which a 4-DOF vehicle does not have [rad^2, rad^2/s^2].
SMALL_VARIANCE = 1e-6
_AXES6 = [0, 1, 2, 5]                    # x, y, z, yaw of a 6x6 ROS covariance
#: Where the 16 entries of a 4x4 [x y z yaw] covariance go in a row-major 6x6 one, and roll's
#: and pitch's variances.
_FLAT6 = np.array([6 * i + j for i in _AXES6 for j in _AXES6])
_ROLL_PITCH6 = np.array([6 * 3 + 3, 6 * 4 + 4])


PARAMETERS = config.PARAMETERS


def depth_reading(data: bytes) -> DepthReading:
    """The reading of a serialized depth pose: z [m] and its variance (covariance[14])."""
    t, (_, _, z), (_, _, var) = cdr.pose_reading(data)
    return DepthReading(t, z, var)


def usbl_fix(data: bytes) -> UsblFix:
    """The fix of a serialized ``usbl/fix`` pose, stamped at its measurement time;
    covariance[0] < 0 is no fix (position None)."""
    t, position, variance = cdr.pose_reading(data)
    if variance[0] < 0:
        return UsblFix(t, None, np.zeros(3))
    return UsblFix(t, np.array(position), np.array(variance))


def ranges_rows(data: bytes) -> np.ndarray:
    """The (M, 8) range rows (:data:`auv_common.navreadings.RANGE_FIELDS`) of a serialized
    ``nav/ranges`` cloud; InputError when its fields are not those, as float64, and
    :class:`auv_common.cdr.CdrError` when the bytes are no cloud."""
    points = cdr.cloud_points(data, RANGE_FIELDS, double=True)
    if points is None:                  # not as the formation node writes it: say how
        c = cdr.cloud(data)
        names = tuple(f[0] for f in c.fields)
        if (names != RANGE_FIELDS or any(f[2] != PointField.FLOAT64 for f in c.fields)
                or c.is_bigendian or c.point_step != 8 * len(RANGE_FIELDS)
                or len(c.data) != c.point_step * c.width * max(c.height, 1)):
            raise InputError(f'nav/ranges: fields {list(names)}, expected '
                             f'{list(RANGE_FIELDS)} as little-endian float64')
        payload = c.data
    else:
        payload = points[3]
    return np.frombuffer(payload, dtype='<f8').reshape(-1, len(RANGE_FIELDS))


#: Per input: its message type, topic, reader, and whether the reader takes the serialized
#: bytes (every step's inputs: a deserialised message costs far more, auv_common.cdr).
_READERS = {'imu': (Imu, 'imu', cdr.imu_reading),
            'dvl': (TwistWithCovarianceStamped, 'dvl', cdr.dvl_reading),
            'depth': (PoseWithCovarianceStamped, 'depth', depth_reading),
            'fix': (PoseWithCovarianceStamped, 'usbl/fix', usbl_fix),
            'station': (Range, 'usbl/range', convert.station_range_of),
            'ranges': (PointCloud2, 'nav/ranges', ranges_rows)}
_RAW = frozenset({'imu', 'dvl', 'depth', 'fix', 'ranges'})


def covariance6(cov4: np.ndarray) -> np.ndarray:
    """A 6x6 ROS covariance [x y z roll pitch yaw] (row-major, (36,)) of a 4x4 one of
    [x y z yaw]; roll and pitch get :data:`SMALL_VARIANCE`."""
    out = np.zeros(36)
    out[_FLAT6] = np.ravel(cov4)
    out[_ROLL_PITCH6] = SMALL_VARIANCE
    return out


class NavNode(Node):
    """Navigation filter node (default name ``nav``; run it in the vehicle's namespace)."""

    def __init__(self, **kwargs):
        # paced by its sensors' stamps (from the step counter), like the controller: no /clock
        super().__init__('nav', **kwargs)
        v = declare_parameters(self, PARAMETERS)
        self.dt_ns = step_ns(v['dt'])
        setup = config.from_parameters(v, checked=True)
        self.schedule = s = setup.schedule
        self.setup = setup
        self.nav = Navigator(setup.config)
        self.lost_ns = (int(round(v['lost_at'] * NS_PER_S)) if v['lost_at'] >= 0 else None)
        self.done = Future()
        self.exit_code = 0
        self.k = 0
        self._pending: dict[str, dict[int, Any]] = {src: {} for src in SOURCES}
        self._due: tuple[int, tuple[str, ...]] = (-1, ())
        self._stale: tuple[str, ...] = ()
        self.bad = BadInput(self.get_logger().warning, self.get_logger().info)
        self._write_odom = cdr.OdometryWriter(WORLD_FRAME, body_frame(self.get_namespace()))
        self._odom_pub = self.create_publisher(Odometry, 'odom', qos.LOCKSTEP)
        for src in SOURCES:
            if (src == 'fix' and not s.usbl) or (src in ('station', 'ranges')
                                                 and not s.ranging):
                continue
            cls, topic, _ = _READERS[src]
            if src in _RAW:       # handed over by the simulator or the formation node here
                handoff.subscribe(self, cls, topic, functools.partial(self._on, src),
                                  qos.LOCKSTEP)
            else:
                self.create_subscription(cls, topic, functools.partial(self._on, src),
                                         qos.LOCKSTEP)
        usbl = f'every {s.period} steps, latency {s.latency}' if s.usbl else 'off'
        self.get_logger().info(f'navigation filter: imu every {s.imu}, dvl every {s.dvl}, '
                               f'depth every {s.depth} steps; usbl {usbl}; buffer '
                               f'{setup.config.buffer_steps} steps')

    def _on(self, source: str, msg) -> None:
        if self.done.done():
            return
        t = (unreadable.read(self.bad, source, stamp_from_cdr, msg, 'message', 'real one')
             if source in _RAW else convert.ns_of(msg.header.stamp))
        if t is None:
            return
        step, off = divmod(t, self.dt_ns)
        if off or t < 0 or not self.schedule.is_sample(source, step):
            self.bad.bad(source, 'stamp off its schedule', 'ignored (the step waits for the '
                         'real one)', f't={t / 1e9:.3f} s')
            return
        at = (step + self.schedule.latency if source in ('fix', 'station') else
              step + 1 if source == 'ranges' else step)
        if at < self.k or at in self._pending[source]:
            return                                   # a transient-local replay, a duplicate
        try:
            reading: Any = _READERS[source][2](msg)
        except (InputError, cdr.CdrError) as exc:
            self.bad.bad(source, 'wrong layout', 'ignored for the step', str(exc))
            reading = None
        if reading is None:
            pass
        elif source == 'station':
            if reading.range is not None and not (math.isfinite(reading.range)
                                                  and reading.range >= 0):
                self.bad.bad(source, 'not a distance', 'ignored for the step (the filter goes '
                             'on without it)', f't={t / 1e9:.3f} s: range {reading.range}')
                reading = None
            else:
                self.bad.valid(source)
        elif source == 'ranges':
            if not np.isfinite(reading).all():
                self.bad.bad(source, 'non-finite value', 'ignored for the step (the filter '
                             'goes on without them)', f't={t / 1e9:.3f} s')
                reading = None
            else:
                self.bad.valid(source)
        elif not reading_is_finite(reading):
            self.bad.bad(source, 'non-finite value', 'ignored for the step (the filter goes '
                         'on without it)', f't={t / 1e9:.3f} s: {reading}')
            reading = None
        else:
            self.bad.valid(source)
        self._pending[source][at] = reading
        self._try_step()

    def _try_step(self) -> None:
        while not self.done.done():
            k = self.k
            if self._due[0] != k:                    # asked once per step, not per input
                self._due = (k, self.schedule.due(k))
            due = self._due[1]
            if any(k not in self._pending[src] for src in due):
                return
            got = {src: self._pending[src].pop(k) for src in due}
            rows = got.get('ranges')
            if rows is not None:
                self._fuse_ranges(rows)
            try:
                self.setup.fuse_station(self.nav, got.get('station'))
            except InputError as exc:
                self.bad.bad('station', 'refused by the filter', 'that range left out',
                             str(exc))
            readings = Readings(imu=got.get('imu'), dvl=got.get('dvl'), depth=got.get('depth'),
                                fix=got.get('fix'))
            try:
                est = self.nav.step(k, readings)
            except InputError as exc:                # a fix off the grid cannot reach here
                self.bad.bad('readings', 'refused by the filter', 'the step goes on without '
                             'them', str(exc))
                est = self.nav.step(k, Readings())
            self._publish(est)
            if est.stale != self._stale:
                if est.stale:
                    self.get_logger().warning(f't={est.t_ns / 1e9:.1f} s: stale sensors '
                                              f'{list(est.stale)}')
                self._stale = est.stale
            if self.lost_ns is not None and k * self.dt_ns >= self.lost_ns:
                self.get_logger().info(f'lost as planned at t={k * self.dt_ns / 1e9:.1f} s')
                self.done.set_result(0)
                return
            self.k = k + 1

    def _fuse_ranges(self, rows: np.ndarray) -> None:
        """Fuse the ranges heard at the step before, each at the step its frame was sent."""
        for sent, rho, bx, by, bz, sx, sy, sz in rows.tolist():
            try:
                self.nav.fuse_range((bx, by, bz), np.diag([sx * sx, sy * sy, sz * sz]), rho,
                                    self.setup.range_sigma(rho), at_step=int(sent))
            except InputError as exc:
                self.bad.bad('ranges', 'refused by the filter', 'that range left out',
                             str(exc))

    def _publish(self, est) -> None:
        self._odom_pub.publish(self._write_odom(
            est.t_ns, (*est.position, est.yaw), est.velocity, covariance6(est.pose_cov),
            covariance6(est.velocity_cov)))


def main(args=None) -> int:
    """Entry point of ``auv-nav``: run one vehicle's navigation filter node, return its status."""
    return run(NavNode, prog='auv-nav', args=args)


if __name__ == '__main__':
    sys.exit(main())
