"""The start-up benchmark's probe: a latched ``/<vehicle>/path`` subscriber that notes the
monotonic wall time at which the first path arrives (for ``auv-bench startup``).

A node module because it is the one piece of that benchmark that speaks ROS
(ARCHITECTURE.md: rclpy and messages only in ``*_node.py`` modules and auv_common).
"""

from __future__ import annotations

import time

from nav_msgs.msg import Path

from auv_common import qos


class PathProbe:
    """A node in an rclpy context of its own on ``domain``, subscribed (latched, as the
    formation nodes subscribe) to ``/<vehicle>/path``; :meth:`close` when done.

    Create it *before* the planner starts, so the time measured is the planner's, not the
    probe's own start-up.
    """

    def __init__(self, domain: int, vehicle: str = 'auv0'):
        import rclpy
        from rclpy.context import Context

        from auv_common.dds import dds_defaults
        from auv_common.node import make_executor

        self._rclpy = rclpy
        self.context = Context()
        dds_defaults()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('startup_probe', context=self.context)
        self.arrivals: list[tuple[float, int]] = []     # (time.monotonic(), poses)
        self.node.create_subscription(Path, f'/{vehicle}/path', self._on_path, qos.LATCHED)
        self.executor = make_executor(context=self.context)
        self.executor.add_node(self.node)

    def _on_path(self, msg: Path) -> None:
        self.arrivals.append((time.monotonic(), len(msg.poses)))

    def reset(self) -> None:
        """Forget the paths that have arrived, ready for the next measurement."""
        self.arrivals.clear()

    def wait(self, timeout: float) -> float | None:
        """Spin until a path has arrived (its monotonic arrival time) or ``timeout`` passes."""
        deadline = time.monotonic() + timeout
        while not self.arrivals and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)
        return self.arrivals[0][0] if self.arrivals else None

    def close(self) -> None:
        """Shut down the executor, the node and the probe's rclpy context."""
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
