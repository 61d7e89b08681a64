"""The tracking benchmark's stand-in for the formation layer: a node that answers each
``odom(t_k)`` with the manoeuvre's ``reference(t_k)`` and records odometry, thrust and the
sliding surface per step (arrays indexed by the step k = stamp / dt)."""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from auv_common import convert, qos
from auv_common.reference import Reference


def make_node(context, namespace: str, ref, dt_ns: int):
    """The node, in ``context``; ``ref`` = (t, pose, velocity, acceleration) on the step grid."""
    from rclpy.node import Node

    class TrackingBench(Node):
        def __init__(self):
            super().__init__('tracking_bench', namespace=namespace, context=context)
            t, self.pose, self.vel, self.acc = ref
            n = len(t)
            self.steps = n - 1
            self.odom = np.full((n, 8), np.nan)
            self.thrust = np.full((n, 4), np.nan)
            self.surface = np.full((n, 4), np.nan)
            self.wall = np.full(n, np.nan)
            self._ref = convert.new_reference()
            self._pub = self.create_publisher(MultiDOFJointTrajectory, 'reference',
                                              qos.LOCKSTEP)
            self.create_subscription(Odometry, 'odom', self._on_odom, qos.LOCKSTEP)
            self.create_subscription(WrenchStamped, 'thrust', self._on_thrust, qos.LOCKSTEP)
            self.create_subscription(JointState, 'control/error', self._on_surface,
                                     qos.LOCKSTEP)

        def _on_odom(self, msg: Odometry) -> None:
            t_ns, eta, nu = convert.odometry_of(msg)
            k = t_ns // dt_ns
            if k > self.steps or not np.isnan(self.wall[k]):
                return
            self.wall[k] = time.monotonic()
            self.odom[k] = (*eta, *nu)
            r = Reference(tuple(self.pose[k]), tuple(self.vel[k]), tuple(self.acc[k]))
            self._pub.publish(convert.fill_reference(self._ref, k * dt_ns, r))

        def _on_thrust(self, msg: WrenchStamped) -> None:
            t_ns, tau = convert.wrench_of(msg)
            if t_ns // dt_ns <= self.steps:
                self.thrust[t_ns // dt_ns] = tau

        def _on_surface(self, msg: JointState) -> None:
            t_ns = convert.ns_of(msg.header.stamp)
            if t_ns // dt_ns <= self.steps:
                self.surface[t_ns // dt_ns] = msg.effort    # s rides in the effort field

        @property
        def reached(self) -> int:
            """Steps whose odometry has arrived."""
            return int(np.sum(~np.isnan(self.wall)))

        @property
        def finished(self) -> bool:
            return not np.isnan(self.wall[self.steps])

    return TrackingBench()


class Harness:
    """The bench node in an rclpy context of its own on ``domain``; :meth:`close` when done."""

    def __init__(self, domain: int, namespace: str, ref, dt_ns: int):
        import rclpy
        from rclpy.context import Context

        from auv_common.dds import dds_defaults
        from auv_common.node import make_executor

        self._rclpy = rclpy
        self.context = Context()
        dds_defaults()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = make_node(self.context, namespace, ref, dt_ns)
        self.executor = make_executor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        """Spin once, waiting up to ``seconds`` [s] of wall time for work."""
        self.executor.spin_once(timeout_sec=seconds)

    def close(self) -> None:
        """Shut down the executor, the node and the harness's rclpy context."""
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
