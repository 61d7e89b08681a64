"""Every conversion between ROS messages and formation core types, and the package's QoS."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from auv_formation import packets as pk
from auv_formation.agent import Reference
from auv_formation.channel import LinkStats
from auv_formation.errors import ConfigError

LOCKSTEP_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          history=HistoryPolicy.KEEP_LAST, depth=100)
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         history=HistoryPolicy.KEEP_LAST, depth=1)
# Transient-local with a long history, so a recorder that subscribes a moment late still gets
# the statistics published before it joined.
STATS_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       history=HistoryPolicy.KEEP_LAST, depth=100)


class MessageError(ValueError):
    """A message does not follow the documented layout."""


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def to_time(t_ns: int) -> Time:
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


# --------------------------------------------------------------------------- inputs


def path_from_msg(msg: Path) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) waypoints in metres and (n,) nominal times in seconds (the pose stamps)."""
    pts = np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                    for p in msg.poses], dtype=float).reshape(-1, 3)
    times = np.array([stamp_ns(p.header.stamp) * 1e-9 for p in msg.poses], dtype=float)
    return pts, times


def obstacles_from_msg(msg: MarkerArray) -> tuple[np.ndarray, np.ndarray]:
    """Sphere centres (k, 3) and radii (k,) in metres: SPHERE markers, radius = scale.x / 2.

    A DELETEALL marker clears what came before it in the same array; other types are ignored.
    """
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


def odom_position(msg: Odometry) -> tuple[int, tuple[float, float, float]]:
    p = msg.pose.pose.position
    return stamp_ns(msg.header.stamp), (p.x, p.y, p.z)


# --------------------------------------------------------------------------- reference


def reference_msg(t_ns: int, ref: Reference, frame_id: str = 'map_ned',
                  joint: str = 'base_link_frd') -> MultiDOFJointTrajectory:
    """One-point trajectory: pose + yaw quaternion, world velocity/acceleration, yaw rates."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = to_time(t_ns)
    msg.header.frame_id = frame_id
    msg.joint_names = [joint]
    tf = Transform()
    tf.translation.x, tf.translation.y, tf.translation.z = ref.position
    tf.rotation.w = math.cos(0.5 * ref.yaw)
    tf.rotation.z = math.sin(0.5 * ref.yaw)
    vel = Twist()
    vel.linear.x, vel.linear.y, vel.linear.z = ref.velocity
    vel.angular.z = ref.yaw_rate
    acc = Twist()
    acc.linear.x, acc.linear.y, acc.linear.z = ref.acceleration
    acc.angular.z = ref.yaw_acceleration
    point = MultiDOFJointTrajectoryPoint(transforms=[tf], velocities=[vel], accelerations=[acc],
                                         time_from_start=Duration())
    msg.points = [point]
    return msg


# --------------------------------------------------------------------------- comms payloads


def _layout(msg: Float64MultiArray, n: int, offset: int) -> None:
    msg.layout.data_offset = offset
    msg.layout.dim = [MultiArrayDimension(label='packet', size=n, stride=n * pk.F),
                      MultiArrayDimension(label=pk.FIELD_LABEL, size=pk.F, stride=pk.F)]


def tx_msg(packet: Sequence[float]) -> Float64MultiArray:
    msg = Float64MultiArray()
    _layout(msg, 1, 0)
    msg.data = [float(x) for x in packet]
    return msg


def parse_tx(msg: Float64MultiArray) -> list[float]:
    data = list(msg.data)
    if msg.layout.data_offset != 0 or len(data) != pk.F:
        raise MessageError(f'a tx message holds one packet of {pk.F} fields at offset 0 '
                           f'(got {len(data)} values at offset {msg.layout.data_offset})')
    return data


def rx_msg(t_ns: int, batch: Iterable[Sequence[float]]) -> Float64MultiArray:
    batch = list(batch)
    msg = Float64MultiArray()
    _layout(msg, len(batch), 1)
    data = [pk.ns_to_seconds(t_ns)]
    for p in batch:
        data.extend(float(x) for x in p)
    msg.data = data
    return msg


def parse_rx(msg: Float64MultiArray) -> tuple[int, list[list[float]]]:
    """(delivery stamp in ns, packets)."""
    data = list(msg.data)
    if msg.layout.data_offset != 1 or not data or (len(data) - 1) % pk.F:
        raise MessageError(f'an rx message holds data[0] = delivery time then packets of '
                           f'{pk.F} fields (got {len(data)} values at offset '
                           f'{msg.layout.data_offset})')
    return pk.seconds_to_ns(data[0]), pk.split_batch(data[1:])


# --------------------------------------------------------------------------- stats


def stats_msg(t_ns: int, names: Sequence[str], stats: dict[tuple[int, int], LinkStats],
              unknown: int) -> DiagnosticArray:
    """One status per directed link (name 'comms: a -> b') with delivered/dropped/
    out_of_range counts since start-up, plus 'comms: unknown senders'."""
    msg = DiagnosticArray()
    msg.header.stamp = to_time(t_ns)
    for (s, r), st in stats.items():
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name=f'comms: {names[s]} -> '
                                  f'{names[r]}', hardware_id='comms')
        status.message = (f'delivered {st.delivered}, dropped {st.dropped}, out of range '
                          f'{st.out_of_range}')
        status.values = [KeyValue(key='delivered', value=str(st.delivered)),
                         KeyValue(key='dropped', value=str(st.dropped)),
                         KeyValue(key='out_of_range', value=str(st.out_of_range))]
        msg.status.append(status)
    level = DiagnosticStatus.WARN if unknown else DiagnosticStatus.OK
    msg.status.append(DiagnosticStatus(level=level, name='comms: unknown senders',
                                       hardware_id='comms', message=f'{unknown} ignored',
                                       values=[KeyValue(key='ignored', value=str(unknown))]))
    return msg


# --------------------------------------------------------------------------- parameters


def declare_parameters(node, spec: dict[str, tuple[object, str]]) -> dict[str, object]:
    """Declare every parameter of ``spec`` (name -> (default, description)) and return the
    values coerced to the type of the default (an int is accepted for a float); a value of the
    wrong type raises ConfigError naming the parameter."""
    out = {}
    for name, (default, description) in spec.items():
        desc = ParameterDescriptor(description=description, dynamic_typing=True)
        value = node.declare_parameter(name, default, desc).value
        out[name] = _coerce(name, value, default)
    return out


def _coerce(name: str, value: object, default: object) -> object:
    if value is None:                      # '-p x:=[]' arrives unset
        value = [] if isinstance(default, list) else default
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, float):
        ok = number
        if ok:
            value = float(value)
            if not math.isfinite(value):
                raise ConfigError(name, 'must be finite', value)
    elif isinstance(default, int):
        ok = number and isinstance(value, int)
    elif isinstance(default, str):
        ok = isinstance(value, str)
    else:
        ok = isinstance(value, list | tuple) and all(isinstance(x, str) for x in value)
        value = list(value) if ok else value
    if not ok:
        raise ConfigError(name, f'must be of type {type(default).__name__}', value)
    return value
