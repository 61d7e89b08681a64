"""Planner core types to and from ROS messages: the one place where the two meet.

- a planned path -> nav_msgs/Path in ``map_ned``; each pose's header.stamp is the waypoint's
  nominal time (fleet.py), its orientation the heading of the segment leaving it;
- a scenario's obstacles -> visualization_msgs/MarkerArray of SPHERE markers (scale = diameter).
"""

from __future__ import annotations

import math
import os

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from visualization_msgs.msg import Marker, MarkerArray

from auv_planner.scenario import Scenario

FRAME = 'map_ned'


def localhost_only() -> None:
    """Keep DDS discovery on this machine (the project's network rule), before rclpy.init."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def to_time(seconds: float) -> Time:
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def path_to_msg(points: np.ndarray, times: np.ndarray, *, frame_id: str = FRAME) -> Path:
    """(M, 3) waypoints with (M,) nominal times (s) -> nav_msgs/Path."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = to_time(0.0)
    for i, (p, t) in enumerate(zip(points, times, strict=True)):
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        ps.header.stamp = to_time(float(t))
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in p)
        nxt = points[min(i + 1, len(points) - 1)]
        prv = points[max(i - 1, 0)]
        d = nxt - p if i + 1 < len(points) else p - prv
        yaw = math.atan2(d[1], d[0])
        ps.pose.orientation.z = math.sin(yaw / 2)
        ps.pose.orientation.w = math.cos(yaw / 2)
        msg.poses.append(ps)
    return msg


def path_from_msg(msg: Path) -> tuple[np.ndarray, np.ndarray]:
    """nav_msgs/Path -> ((M, 3) points, (M,) nominal times in s)."""
    pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                    for p in msg.poses]).reshape(-1, 3)
    times = np.array([from_time(p.header.stamp) for p in msg.poses])
    return pts, times


def obstacles_to_msg(scenario: Scenario, *, frame_id: str = FRAME) -> MarkerArray:
    """Spherical obstacles as SPHERE markers (namespace 'obstacles', id = index)."""
    out = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    clear.header.frame_id = frame_id
    out.markers.append(clear)
    for i, (c, r) in enumerate(zip(scenario.centers, scenario.radii, strict=True)):
        m = Marker()
        m.header.frame_id = frame_id
        m.ns = 'obstacles'
        m.id = i
        m.type = Marker.SPHERE
        m.action = Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in c)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 2.0 * float(r)
        m.color.r, m.color.g, m.color.b, m.color.a = 0.8, 0.3, 0.2, 0.6
        m.lifetime = Duration()
        out.markers.append(m)
    return out


def obstacles_from_msg(msg: MarkerArray) -> tuple[np.ndarray, np.ndarray]:
    """SPHERE markers -> ((K, 3) centres, (K,) radii); other markers are skipped."""
    spheres = [m for m in msg.markers if m.type == Marker.SPHERE and m.action == Marker.ADD]
    centers = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                        for m in spheres]).reshape(-1, 3)
    radii = np.array([m.scale.x / 2.0 for m in spheres])
    return centers, radii
