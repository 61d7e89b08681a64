"""The one place where auv_control's core types meet ROS messages.

Reference (trajectory_msgs/MultiDOFJointTrajectory, one point, README topic table):
``header.stamp`` = t_k; ``points[0].transforms[0]`` = pose in map_ned (translation, yaw from the
rotation quaternion); ``velocities[0]`` = linear world-frame velocity, ``angular.z`` = yaw rate;
``accelerations[0]`` likewise (both optional: missing means zero).
"""

from __future__ import annotations

import math

from geometry_msgs.msg import Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from auv_sim.messages import body_frame, set_stamp, stamp_ns

from .errors import InputError
from .smc import AXES, Reference

WORLD_FRAME = 'map_ned'


def yaw_of(q) -> float:
    """Yaw [rad] of a quaternion (z-axis rotation; roll and pitch are taken as zero)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def odom_to_state(msg: Odometry) -> tuple[int, tuple, tuple]:
    """(stamp [ns], eta = [x, y, z, psi] map_ned, nu = [u, v, w, r] body) from odometry."""
    p = msg.pose.pose.position
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return (stamp_ns(msg.header.stamp), (p.x, p.y, p.z, yaw_of(msg.pose.pose.orientation)),
            (lin.x, lin.y, lin.z, ang.z))


def _rate(tw: Twist) -> tuple[float, float, float, float]:
    return (tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.z)


def reference_from_msg(msg: MultiDOFJointTrajectory) -> tuple[int, Reference]:
    """(stamp [ns], Reference); raises `InputError` for a malformed or non-finite message."""
    if not msg.points or not msg.points[0].transforms:
        raise InputError('reference has no point with a transform')
    point = msg.points[0]
    tf = point.transforms[0]
    t = tf.translation
    ref = Reference(
        pose=(t.x, t.y, t.z, yaw_of(tf.rotation)),
        velocity=_rate(point.velocities[0]) if point.velocities else (0.0, 0.0, 0.0, 0.0),
        acceleration=(_rate(point.accelerations[0]) if point.accelerations
                      else (0.0, 0.0, 0.0, 0.0)))
    if not ref.is_finite():
        raise InputError(f'reference is not finite: {ref}')
    return stamp_ns(msg.header.stamp), ref


def reference_to_msg(t_ns: int, ref: Reference, msg: MultiDOFJointTrajectory | None = None
                     ) -> MultiDOFJointTrajectory:
    """The README reference message for ``ref`` at t_ns (refills ``msg`` when given)."""
    if msg is None:
        msg = MultiDOFJointTrajectory()
        msg.header.frame_id = WORLD_FRAME
        msg.joint_names = ['base_link_frd']
        point = MultiDOFJointTrajectoryPoint()
        point.transforms = [Transform()]
        point.velocities = [Twist()]
        point.accelerations = [Twist()]
        msg.points = [point]
    set_stamp(msg.header.stamp, t_ns)
    point = msg.points[0]
    tf = point.transforms[0]
    tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in ref.pose[:3])
    half = 0.5 * float(ref.pose[3])
    tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = (0.0, 0.0, math.sin(half),
                                                                  math.cos(half))
    for twist, values in ((point.velocities[0], ref.velocity),
                          (point.accelerations[0], ref.acceleration)):
        twist.linear.x, twist.linear.y, twist.linear.z = (float(v) for v in values[:3])
        twist.angular.z = float(values[3])
    return msg


class ControlMessages:
    """Preallocated outgoing messages of one controller (refilled every step)."""

    def __init__(self, namespace: str):
        self.thrust = WrenchStamped()
        self.thrust.header.frame_id = body_frame(namespace)
        self.error = JointState()
        self.error.name = list(AXES)
        self.surface = JointState()
        self.surface.name = list(AXES)

    def fill_thrust(self, t_ns: int, tau) -> WrenchStamped:
        set_stamp(self.thrust.header.stamp, t_ns)
        f, m = self.thrust.wrench.force, self.thrust.wrench.torque
        f.x, f.y, f.z = float(tau[0]), float(tau[1]), float(tau[2])
        m.z = float(tau[3])
        return self.thrust

    def fill_error(self, t_ns: int, error, error_rate) -> JointState:
        set_stamp(self.error.header.stamp, t_ns)
        self.error.position = [float(v) for v in error]
        self.error.velocity = [float(v) for v in error_rate]
        return self.error

    def fill_surface(self, t_ns: int, surface) -> JointState:
        set_stamp(self.surface.header.stamp, t_ns)
        self.surface.position = [float(v) for v in surface]
        return self.surface
