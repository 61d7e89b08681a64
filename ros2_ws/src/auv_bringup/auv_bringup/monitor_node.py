"""The launcher's eyes on the graph: odometry, paths, tracking errors, theta and the clock.

:class:`MonitorNode` only listens and keeps plain Python lists, turned into arrays when the
mission ends. :class:`Monitor` owns the node's rclpy context and executor, so the launcher
itself never touches rclpy: it spins the monitor in slices and asks it questions.
"""

from __future__ import annotations

import time
from functools import partial

import numpy as np
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from auv_common import convert, qos
from auv_common.stamps import seconds_to_ns
from auv_formation import packets

NAME = 'mission_monitor'


def _node_class():
    from rclpy.node import Node

    class MonitorNode(Node):
        def __init__(self, names: list[str], **kwargs):
            super().__init__(NAME, **kwargs)
            self.names = names
            self.odom: dict[str, dict[int, tuple]] = {n: {} for n in names}
            self.errors: dict[str, list[tuple]] = {n: [] for n in names}
            self.theta: dict[str, dict[int, float]] = {n: {} for n in names}
            self.paths: dict[str, tuple[np.ndarray, np.ndarray]] = {}
            self.last: dict[str, tuple] = {}
            self.complete: list[int] = []  # stamps (ns) every vehicle has reported, in order
            self.clock_ns = 0
            self.clock_seen: tuple[tuple[float, int], tuple[float, int]] | None = None
            self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK)
            for n in names:
                self.create_subscription(Odometry, f'/{n}/odom',
                                         partial(self._on_odom, n), qos.DEEP)
                self.create_subscription(Path, f'/{n}/path',
                                         partial(self._on_path, n), qos.LATCHED)
                self.create_subscription(JointState, f'/{n}/control/error',
                                         partial(self._on_error, n), qos.DEEP)
                self.create_subscription(Float64MultiArray, f'/{n}/comms/tx',
                                         partial(self._on_tx, n), qos.DEEP)

        def _on_clock(self, msg: Clock) -> None:
            t = convert.ns_of(msg.clock)
            if t <= self.clock_ns:
                return
            self.clock_ns = t
            now = (time.monotonic(), t)
            self.clock_seen = (now, now) if self.clock_seen is None else (self.clock_seen[0],
                                                                          now)

        def _on_odom(self, name: str, msg: Odometry) -> None:
            t, eta, _ = convert.odometry_of(msg)
            self.odom[name][t] = eta
            self.last[name] = (t, eta)
            if all(t in self.odom[n] for n in self.names):
                self.complete.append(t)

        def _on_path(self, name: str, msg: Path) -> None:
            self.paths[name] = convert.path_of(msg)

        def _on_error(self, name: str, msg: JointState) -> None:
            self.errors[name].append((convert.ns_of(msg.header.stamp), *msg.position[:4]))

        def _on_tx(self, name: str, msg: Float64MultiArray) -> None:
            d = msg.data
            if len(d) >= packets.F:  # one packet (auv_formation.packets): sent time and theta
                self.theta[name][seconds_to_ns(d[packets.SENT_TIME])] = float(d[packets.THETA])

    return MonitorNode


class Monitor:
    """A MonitorNode in an rclpy context of its own, on ``domain``; call :meth:`close`."""

    def __init__(self, names: list[str], domain: int):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = _node_class()(names, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        """Handle what arrived, for about ``seconds`` of wall time."""
        until = time.monotonic() + seconds
        while True:
            left = until - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.02))

    def nodes_up(self) -> set[str]:
        return {('/' + n if ns == '/' else f'{ns}/{n}')
                for n, ns in self.node.get_node_names_and_namespaces()}

    def subscribers(self, topic: str) -> set[str]:
        return {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)

    # ------------------------------------------------------------------ what it heard

    @property
    def clock_ns(self) -> int:
        return self.node.clock_ns

    @property
    def complete(self) -> list[int]:
        return self.node.complete

    @property
    def paths(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return self.node.paths

    @property
    def last(self) -> dict[str, tuple]:
        return self.node.last

    def real_time_factor(self) -> float:
        """Simulated over wall time between the first and the last clock tick heard."""
        seen = self.node.clock_seen
        if seen is None:
            return float('nan')
        (w0, t0), (w1, t1) = seen
        return (t1 - t0) * 1e-9 / (w1 - w0) if w1 > w0 else float('nan')

    def positions_at(self, steps: list[int]) -> np.ndarray:
        """(V, n, 3) positions of every vehicle at the given complete steps."""
        odom, names = self.node.odom, self.node.names
        return np.array([[odom[n][s][:3] for s in steps] for n in names]).reshape(
            len(names), len(steps), 3)

    def tracks(self) -> tuple[np.ndarray, np.ndarray]:
        """((T,) seconds, (V, T, 4) [x, y, z, yaw]) on the steps every vehicle reported."""
        odom, names = self.node.odom, self.node.names
        common = set.intersection(*(set(d) for d in odom.values())) if odom else set()
        steps = np.array(sorted(common), dtype=np.int64)
        arr = np.array([[odom[n][s] for s in steps] for n in names]).reshape(
            len(names), len(steps), 4)
        return steps * 1e-9, arr

    def error_array(self, name: str) -> np.ndarray:
        """(T, 5) [stamp_ns, ex, ey, ez, eyaw] of one vehicle's controller."""
        return np.array(self.node.errors[name], dtype=float).reshape(-1, 5)

    def theta_array(self) -> tuple[np.ndarray, np.ndarray]:
        """((T,) seconds, (V, T) theta) on the steps every vehicle reported theta."""
        theta, names = self.node.theta, self.node.names
        sets = [set(d) for d in theta.values()]
        steps = sorted(set.intersection(*sets)) if sets else []
        th = np.array([[theta[n][s] for s in steps] for n in names]).reshape(
            len(names), len(steps))
        return np.array(steps) * 1e-9, th
