"""The one place where auv_sim's core types meet ROS messages (and lockstep QoS and stamps)."""

from __future__ import annotations

import math
import struct

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

WORLD_FRAME = 'map_ned'
NS_PER_S = 1_000_000_000

#: README "lockstep" QoS: reliable, transient-local, keep-last 100.
LOCKSTEP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: README /clock QoS: reliable, transient-local, depth 1.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
# The clock's publisher keeps a long history: a recorder that subscribes a moment after the
# clock started still receives every tick (subscribers ask for depth 1 and get the newest).
CLOCK_PUBLISHER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)

_STAMP = struct.Struct('<iI')


def body_frame(namespace: str) -> str:
    """``<ns>/base_link_frd`` for a node namespace such as ``/auv1`` (no leading slash)."""
    ns = namespace.strip('/')
    return f'{ns}/base_link_frd' if ns else 'base_link_frd'


def step_ns(dt: float) -> int:
    """The lockstep period in integer nanoseconds."""
    return int(round(dt * NS_PER_S))


def set_stamp(stamp: Time, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(ns, NS_PER_S)


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def stamp_from_cdr(data: bytes) -> int:
    """Header stamp [ns] of a serialized message whose first field is a std_msgs/Header.

    Reads the CDR bytes directly (4-byte encapsulation header, then int32 sec, uint32 nanosec),
    so a node that needs only the stamp skips deserialising the whole message.
    """
    if data[1] == 1:            # CDR little endian (what Fast DDS writes on x86 and ARM)
        sec, nsec = _STAMP.unpack_from(data, 4)
    else:
        sec, nsec = struct.unpack_from('>iI', data, 4)
    return sec * NS_PER_S + nsec


def new_odometry(namespace: str) -> Odometry:
    """An Odometry with the frame ids filled in, to be refilled by `fill_odometry` every step."""
    msg = Odometry()
    msg.header.frame_id = WORLD_FRAME
    msg.child_frame_id = body_frame(namespace)
    return msg


def fill_odometry(msg: Odometry, t_ns: int, eta, nu) -> Odometry:
    """Pose eta = [x, y, z, psi] in map_ned, twist nu = [u, v, w, r] in the body frame."""
    set_stamp(msg.header.stamp, t_ns)
    pos = msg.pose.pose.position
    pos.x, pos.y, pos.z = float(eta[0]), float(eta[1]), float(eta[2])
    q = msg.pose.pose.orientation
    half = 0.5 * float(eta[3])
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(half), math.cos(half)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = float(nu[0]), float(nu[1]), float(nu[2])
    ang.x, ang.y, ang.z = 0.0, 0.0, float(nu[3])
    return msg


def wrench_to_tau(msg: WrenchStamped) -> tuple[int, tuple[float, float, float, float]]:
    """(stamp [ns], tau = [X, Y, Z, N]) from a body-frame wrench (roll/pitch moments dropped)."""
    f, t = msg.wrench.force, msg.wrench.torque
    return stamp_ns(msg.header.stamp), (f.x, f.y, f.z, t.z)


def clock_message(t_ns: int) -> Clock:
    msg = Clock()
    set_stamp(msg.clock, t_ns)
    return msg
