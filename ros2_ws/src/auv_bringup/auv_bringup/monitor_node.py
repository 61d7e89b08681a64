"""The launcher's eyes on the graph: collects odometry, paths, tracking errors and clock.

It only listens; everything it keeps is plain Python lists, turned into arrays by
:meth:`MonitorNode.tracks` when the mission ends.
"""

from __future__ import annotations

import math
import time

import numpy as np
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from auv_formation import packets

# Deeper than the publishers' 100: the monitor reads in bursts and must not drop a step.
LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class MonitorNode(Node):
    def __init__(self, names: list[str], **kwargs):
        super().__init__('mission_monitor', **kwargs)
        self.names = names
        self.odom: dict[str, dict[int, tuple]] = {n: {} for n in names}
        self.errors: dict[str, list[tuple]] = {n: [] for n in names}
        self.theta: dict[str, dict[int, float]] = {n: {} for n in names}  # sent stamp -> theta
        self.paths: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.last: dict[str, tuple] = {}
        self.complete: list[int] = []  # stamps (ns) every vehicle has reported, in order
        self.clock_ns = 0
        self.clock_seen: tuple[tuple[float, int], tuple[float, int]] | None = None  # first, last
        self.create_subscription(Clock, '/clock', self._on_clock, CLOCK)
        for n in names:
            self.create_subscription(Odometry, f'/{n}/odom',
                                     lambda m, n=n: self._on_odom(n, m), LOCKSTEP)
            self.create_subscription(Path, f'/{n}/path', lambda m, n=n: self._on_path(n, m),
                                     LATCHED)
            self.create_subscription(JointState, f'/{n}/control/error',
                                     lambda m, n=n: self._on_error(n, m), LOCKSTEP)
            self.create_subscription(Float64MultiArray, f'/{n}/comms/tx',
                                     lambda m, n=n: self._on_tx(n, m), LOCKSTEP)

    def _on_clock(self, msg: Clock) -> None:
        t = _ns(msg.clock)
        if t <= self.clock_ns:
            return
        self.clock_ns = t
        now = (time.monotonic(), t)
        self.clock_seen = (now, now) if self.clock_seen is None else (self.clock_seen[0], now)

    def real_time_factor(self) -> float:
        """Simulated over wall time between the first and the last clock tick heard."""
        if self.clock_seen is None:
            return float('nan')
        (w0, t0), (w1, t1) = self.clock_seen
        return (t1 - t0) * 1e-9 / (w1 - w0) if w1 > w0 else float('nan')

    def _on_odom(self, name: str, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        row = (p.x, p.y, p.z, yaw)
        t = _ns(msg.header.stamp)
        self.odom[name][t] = row
        self.last[name] = (t, row)
        if all(t in self.odom[n] for n in self.names):
            self.complete.append(t)

    def _on_path(self, name: str, msg: Path) -> None:
        pts = np.array([[s.pose.position.x, s.pose.position.y, s.pose.position.z]
                        for s in msg.poses]).reshape(-1, 3)
        times = np.array([_ns(s.header.stamp) * 1e-9 for s in msg.poses])
        self.paths[name] = (pts, times)

    def _on_error(self, name: str, msg: JointState) -> None:
        self.errors[name].append((_ns(msg.header.stamp), *msg.position[:4]))

    def _on_tx(self, name: str, msg: Float64MultiArray) -> None:
        d = msg.data
        if len(d) >= packets.F:  # one packet (auv_formation.packets): sent time and theta
            self.theta[name][packets.seconds_to_ns(d[packets.SENT_TIME])] = float(
                d[packets.THETA])

    def theta_array(self) -> tuple[np.ndarray, np.ndarray]:
        """((T,) seconds, (V, T) theta) on the steps every vehicle reported theta."""
        sets = [set(d) for d in self.theta.values()]
        steps = sorted(set.intersection(*sets)) if sets else []
        th = np.array([[self.theta[n][s] for s in steps] for n in self.names]).reshape(
            len(self.names), len(steps))
        return np.array(steps) * 1e-9, th

    # ------------------------------------------------------------------ results

    def common_steps(self) -> np.ndarray:
        """Stamps (ns) at which every vehicle reported odometry, sorted."""
        sets = [set(d) for d in self.odom.values()]
        common = set.intersection(*sets) if sets else set()
        return np.array(sorted(common), dtype=np.int64)

    def positions_at(self, steps: list[int]) -> np.ndarray:
        """(V, n, 3) positions of every vehicle at the given complete steps."""
        return np.array([[self.odom[n][s][:3] for s in steps] for n in self.names]).reshape(
            len(self.names), len(steps), 3)

    def tracks(self) -> tuple[np.ndarray, np.ndarray]:
        """((T,) seconds, (V, T, 4) [x, y, z, yaw]) on the steps every vehicle reported."""
        steps = self.common_steps()
        arr = np.array([[self.odom[n][s] for s in steps] for n in self.names]).reshape(
            len(self.names), len(steps), 4)
        return steps * 1e-9, arr

    def error_array(self, name: str) -> np.ndarray:
        """(T, 5) [stamp_ns, ex, ey, ez, eyaw] of one vehicle's controller."""
        return np.array(self.errors[name], dtype=float).reshape(-1, 5)
