"""Every conversion between the graph's ROS messages and plain values, in both directions.

One place per message type, so a layout is written once (README "Topics"). Publishers on the
per-step path preallocate a message with ``new_*`` and refill it with ``fill_*``; readers use
``*_of``. Times are integer nanoseconds, lengths metres, angles radians, frames
:mod:`auv_common.frames`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt8MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from auv_common.errors import InputError
from auv_common.frames import BODY_FRAME, WORLD_FRAME
from auv_common.geometry import quaternion_from_yaw, yaw_from_quaternion
from auv_common.lockstep import Lost
from auv_common.navreadings import StationRange
from auv_common.reference import Reference
from auv_common.stamps import NS_PER_S, split_ns

# --------------------------------------------------------------------------- time


def set_time(stamp: Time | Duration, t_ns: int) -> None:
    """Set a Time or Duration message in place to ``t_ns`` [ns]."""
    stamp.sec, stamp.nanosec = split_ns(t_ns)


def time_msg(t_ns: int) -> Time:
    """builtin_interfaces/Time of ``t_ns`` [ns]."""
    sec, nsec = split_ns(t_ns)
    return Time(sec=sec, nanosec=nsec)


def ns_of(stamp: Time | Duration) -> int:
    """A Time or Duration message as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def clock_msg(t_ns: int) -> Clock:
    """rosgraph_msgs/Clock at ``t_ns`` [ns]."""
    msg = Clock()
    set_time(msg.clock, t_ns)
    return msg


# --------------------------------------------------------------------------- odometry


def new_odometry(child_frame: str) -> Odometry:
    """An Odometry in map_ned with the body frame as child, to be refilled every step."""
    msg = Odometry()
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = child_frame
    return msg


def fill_odometry(msg: Odometry, t_ns: int, eta, nu) -> Odometry:
    """Pose eta = [x, y, z, psi] in map_ned; twist nu = [u, v, w, r] in the body frame."""
    set_time(msg.header.stamp, t_ns)
    p = msg.pose.pose.position
    p.x, p.y, p.z = float(eta[0]), float(eta[1]), float(eta[2])
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(float(eta[3]))
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = float(nu[0]), float(nu[1]), float(nu[2])
    ang.x, ang.y, ang.z = 0.0, 0.0, float(nu[3])
    return msg


def odometry_of(msg: Odometry) -> tuple[int, tuple[float, float, float, float],
                                        tuple[float, float, float, float]]:
    """(stamp [ns], eta = [x, y, z, psi] map_ned, nu = [u, v, w, r] body)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return (ns_of(msg.header.stamp), (p.x, p.y, p.z, yaw_from_quaternion(q.x, q.y, q.z, q.w)),
            (lin.x, lin.y, lin.z, ang.z))


# --------------------------------------------------------------------------- reference


def new_reference() -> MultiDOFJointTrajectory:
    """The one-point reference message (README "Topics"), to be refilled every step."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = WORLD_FRAME
    msg.joint_names = [BODY_FRAME]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform()]
    point.velocities = [Twist()]
    point.accelerations = [Twist()]
    msg.points = [point]
    return msg


def fill_reference(msg: MultiDOFJointTrajectory, t_ns: int, ref: Reference,
                   theta_ns: int = 0) -> MultiDOFJointTrajectory:
    """Stamp t_k; ``transforms[0]`` the pose (yaw quaternion), ``velocities[0]`` and
    ``accelerations[0]`` world-frame linear rates with ``angular.z`` the yaw rates;
    ``time_from_start`` the path parameter theta (nominal time along the path, may be < 0)."""
    set_time(msg.header.stamp, t_ns)
    point = msg.points[0]
    set_time(point.time_from_start, theta_ns)
    tf = point.transforms[0]
    tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in ref.pose[:3])
    r = tf.rotation
    r.x, r.y, r.z, r.w = quaternion_from_yaw(float(ref.pose[3]))
    for twist, values in ((point.velocities[0], ref.velocity),
                          (point.accelerations[0], ref.acceleration)):
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in values[:3])
        twist.angular.z = float(values[3])
    return msg


def _rate(tw: Twist) -> tuple[float, float, float, float]:
    return tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.z


def reference_of(msg: MultiDOFJointTrajectory) -> tuple[int, Reference]:
    """(stamp [ns], Reference); missing velocity or acceleration is zero.

    Raises :class:`InputError` for a message without a point and transform, or not finite.
    """
    if not msg.points or not msg.points[0].transforms:
        raise InputError('reference has no point with a transform')
    point = msg.points[0]
    t, q = point.transforms[0].translation, point.transforms[0].rotation
    zero = (0.0, 0.0, 0.0, 0.0)
    ref = Reference(
        pose=(t.x, t.y, t.z, yaw_from_quaternion(q.x, q.y, q.z, q.w)),
        velocity=_rate(point.velocities[0]) if point.velocities else zero,
        acceleration=_rate(point.accelerations[0]) if point.accelerations else zero)
    if not ref.is_finite():
        raise InputError(f'reference is not finite: {ref}')
    return ns_of(msg.header.stamp), ref


# --------------------------------------------------------------------------- wrench


def new_wrench(frame_id: str) -> WrenchStamped:
    """A WrenchStamped in ``frame_id`` (the body frame), to be refilled every step."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    return msg


def fill_wrench(msg: WrenchStamped, t_ns: int, tau) -> WrenchStamped:
    """Body-frame tau = [X, Y, Z, N] (roll and pitch moments stay zero)."""
    set_time(msg.header.stamp, t_ns)
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = float(tau[0]), float(tau[1]), float(tau[2])
    m.x, m.y, m.z = 0.0, 0.0, float(tau[3])
    return msg


def wrench_of(msg: WrenchStamped) -> tuple[int, tuple[float, float, float, float]]:
    """(stamp [ns], tau = [X, Y, Z, N]); roll and pitch moments are dropped."""
    f, t = msg.wrench.force, msg.wrench.torque
    return ns_of(msg.header.stamp), (f.x, f.y, f.z, t.z)


# --------------------------------------------------------------------------- joint state


def new_joint_state(names: Sequence[str]) -> JointState:
    """A JointState with the joint ``names``, to be refilled every step."""
    msg = JointState()
    msg.name = list(names)
    return msg


def fill_joint_state(msg: JointState, t_ns: int, position=(), velocity=(),
                     effort=()) -> JointState:
    """Stamp ``msg`` with ``t_ns`` [ns] and replace its rows; returns ``msg``.

    ``position``, ``velocity`` and ``effort`` hold one value per joint name (or nothing).
    """
    set_time(msg.header.stamp, t_ns)
    msg.position = [float(v) for v in position]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in effort]
    return msg


# --------------------------------------------------------------------------- path


def path_msg(points, times, *, frame_id: str = WORLD_FRAME) -> Path:
    """(M, 3) waypoints with (M,) nominal times [s] -> nav_msgs/Path.

    Each pose is stamped with its nominal time; its orientation is the heading of the segment
    leaving it (arriving, for the last).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    msg = Path()
    msg.header.frame_id = frame_id
    for i, (p, t) in enumerate(zip(points, times, strict=True)):
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        ps.header.stamp = time_msg(round(float(t) * NS_PER_S))
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in p)
        d = points[i + 1] - p if i + 1 < len(points) else p - points[max(i - 1, 0)]
        q = ps.pose.orientation
        q.x, q.y, q.z, q.w = quaternion_from_yaw(np.arctan2(d[1], d[0]))
        msg.poses.append(ps)
    return msg


def path_of(msg: Path) -> tuple[np.ndarray, np.ndarray]:
    """nav_msgs/Path -> ((M, 3) waypoints [m], (M,) nominal times [s], the pose stamps)."""
    pts = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                    for p in msg.poses], dtype=float).reshape(-1, 3)
    times = np.array([ns_of(p.header.stamp) * 1e-9 for p in msg.poses], dtype=float)
    return pts, times


# --------------------------------------------------------------------------- spheres


def spheres_msg(centers, radii, *, frame_id: str = WORLD_FRAME, ns: str = 'obstacles',
                rgba=(0.8, 0.3, 0.2, 0.6)) -> MarkerArray:
    """Spheres as SPHERE markers (scale = diameter), after a DELETEALL that clears old ones."""
    out = MarkerArray()
    clear = Marker()
    clear.header.frame_id = frame_id
    clear.action = Marker.DELETEALL
    out.markers.append(clear)
    for i, (c, r) in enumerate(zip(np.reshape(centers, (-1, 3)), np.ravel(radii),
                                   strict=True)):
        m = Marker()
        m.header.frame_id = frame_id
        m.ns, m.id = ns, i
        m.type, m.action = Marker.SPHERE, Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in c)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 2.0 * float(r)
        m.color.r, m.color.g, m.color.b, m.color.a = (float(v) for v in rgba)
        out.markers.append(m)
    return out


def spheres_of(msg: MarkerArray) -> tuple[np.ndarray, np.ndarray]:
    """((K, 3) centres, (K,) radii) of the SPHERE markers; DELETEALL and DELETE apply in order,
    other marker types are ignored."""
    spheres: dict[tuple[str, int], tuple[tuple[float, float, float], float]] = {}
    for m in msg.markers:
        if m.action == Marker.DELETEALL:
            spheres.clear()
        elif m.action == Marker.DELETE:
            spheres.pop((m.ns, m.id), None)
        elif m.type == Marker.SPHERE and m.action == Marker.ADD:
            p = m.pose.position
            spheres[(m.ns, m.id)] = ((p.x, p.y, p.z), 0.5 * m.scale.x)
    centers = np.array([c for c, _ in spheres.values()], dtype=float).reshape(-1, 3)
    radii = np.array([r for _, r in spheres.values()], dtype=float)
    return centers, radii


# --------------------------------------------------------------------------- float arrays


def float_array_msg(data: Iterable[float], dims: Sequence[tuple[str, int, int]] = (),
                    offset: int = 0) -> Float64MultiArray:
    """std_msgs/Float64MultiArray with ``layout.dim`` = (label, size, stride) per dimension."""
    msg = Float64MultiArray()
    msg.layout.data_offset = offset
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                      for label, size, stride in dims]
    msg.data = [float(x) for x in data]
    return msg


# --------------------------------------------------------------------------- diagnostics


def diagnostics_msg(t_ns: int, statuses: Iterable[tuple[str, int, str, Mapping[str, object]]],
                    *, hardware_id: str = '') -> DiagnosticArray:
    """One DiagnosticStatus per (name, level, message, values); values become KeyValue strings.

    Levels are DiagnosticStatus.OK / WARN / ERROR / STALE (0-3).
    """
    msg = DiagnosticArray()
    set_time(msg.header.stamp, t_ns)
    for name, level, text, values in statuses:
        msg.status.append(DiagnosticStatus(
            level=bytes([level]), name=name, message=text, hardware_id=hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()]))
    return msg


def diagnostics_of(msg: DiagnosticArray) -> tuple[int, dict[str, dict[str, str]]]:
    """(stamp [ns], status name -> {key: value})."""
    return ns_of(msg.header.stamp), {s.name: {kv.key: kv.value for kv in s.values}
                                     for s in msg.status}


# --------------------------------------------------------------------------- bytes


def bytes_msg(data: bytes) -> UInt8MultiArray:
    """std_msgs/UInt8MultiArray carrying ``data`` (a packet) as it is."""
    msg = UInt8MultiArray()
    msg.data = bytes(data)
    return msg


def bytes_of(msg: UInt8MultiArray) -> bytes:
    """The payload of a UInt8MultiArray as bytes."""
    return bytes(msg.data)


# --------------------------------------------------------------------------- lockstep


def lost_msg(t_ns: int, entries: Iterable[Lost]) -> DiagnosticArray:
    """``/lockstep/lost``: one ERROR status per gone participant, its step and reason."""
    return diagnostics_msg(t_ns, ((e.name, 2, e.reason, {'step': e.step}) for e in entries),
                           hardware_id='lockstep')


def lost_of(msg: DiagnosticArray) -> list[Lost]:
    """The participants a ``/lockstep/lost`` message declares gone, one :class:`Lost` per status.

    A missing or unreadable ``step`` value reads as -1 (from whatever step its waiters are at).
    """
    out = []
    for s in msg.status:
        values = {kv.key: kv.value for kv in s.values}
        try:
            step = int(values.get('step', '-1'))
        except ValueError:
            step = -1
        out.append(Lost(s.name, step, s.message))
    return out


# --------------------------------------------------------------------------- station range


def station_range_msg(t_sent_ns: int, frame: str, reading: StationRange,
                      max_range: float) -> Range:
    """The sensor_msgs/Range of a range to the USBL station, stamped with the broadcast's
    sending time in the vehicle's ``frame``: ``range`` the range [m] (float32), +inf when
    nothing was heard (REP 117's "nothing within max_range"); ``max_range`` the station's."""
    msg = Range()
    set_time(msg.header.stamp, t_sent_ns)
    msg.header.frame_id = frame
    msg.radiation_type = Range.ULTRASOUND
    msg.min_range, msg.max_range = 0.0, float(max_range)
    msg.range = float('inf') if reading.range is None else float(reading.range)
    return msg


def station_range_of(msg: Range) -> StationRange:
    """The station range of a ``usbl/range`` message, as it says it (+inf: nothing heard, so
    None; a NaN or a negative range is left for the reader to refuse)."""
    rho = float(msg.range)
    return StationRange(ns_of(msg.header.stamp), None if rho == float('inf') else rho)
