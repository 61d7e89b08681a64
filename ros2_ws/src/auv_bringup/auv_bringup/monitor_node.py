"""The launcher's eyes on the graph: odometry, references (theta, and so the tracking error),
the lockstep's verdicts (who is lost, how the run ended) and the clock.

:class:`Monitor` owns the node's rclpy context and executor, so the launcher itself never
touches rclpy: it spins the monitor in slices, asks it questions, and through it declares a
vehicle or the channel lost when a process dies (``/lockstep/lost``).

It also hosts the mission's scene (auv_viz's ``SceneNode``, still a ROS node of its own, named
``/scene``) when the launcher asks for one, and hands it the odometry and references it reads
anyway: in a process of its own the scene was a fifth reader of every odometry and a third of
every reference (the rich mission with recording: 10 % of the graph's wall time).

What it keeps by design, per step and vehicle: the pose (4 floats) and the reference (theta and
its position, 4 floats) in :class:`auv_bringup.series.StepTable` chunks: 64 B per vehicle and
step, 192 B per step for three vehicles, allocated 4096 steps at a time (``auv-bench soak``
holds the process to it).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import MultiDOFJointTrajectory

from auv_bringup.graph import MONITOR_NAME
from auv_bringup.series import StepTable
from auv_common import cdr, convert, qos
from auv_common.frames import BELIEF_TOPIC, TRUTH_TOPIC
from auv_common.lockstep import END_TOPIC, LOST_TOPIC, Lost
from auv_common.stamps import stamp_or_none

NAME = MONITOR_NAME


def _node_class():
    from rclpy.node import Node

    class MonitorNode(Node):
        def __init__(self, names: list[str], dt_ns: int, navigation: bool = False,
                     **kwargs):
            super().__init__(NAME, **kwargs)
            self.names = names
            self.dt_ns = dt_ns
            self.odom = {n: StepTable(4) for n in names}           # x, y, z, yaw
            # with a navigation filter, what each vehicle believes: x, y, z, yaw and the
            # upper triangle of its position covariance
            self.belief = {n: StepTable(11) for n in names} if navigation else {}
            self.refs = {n: StepTable(4) for n in names}           # theta, x, y, z
            self.paths: dict[str, tuple[np.ndarray, np.ndarray]] = {}
            self.last: dict[str, tuple] = {}
            self.lost: dict[str, Lost] = {}
            self.end: tuple[str, int] | None = None
            self.clock_ns = 0
            self.clock_seen: tuple[tuple[float, int], tuple[float, int]] | None = None
            self.index = {n: k for k, n in enumerate(names)}
            self.scene = None                   # a SceneNode fed what this node reads
            self.create_subscription(Clock, '/clock', self._on_clock, qos.CLOCK, raw=True)
            self.create_subscription(DiagnosticArray, LOST_TOPIC, self._on_lost, qos.HISTORY)
            self.create_subscription(DiagnosticArray, END_TOPIC, self._on_end, qos.HISTORY)
            self._pub_lost = self.create_publisher(DiagnosticArray, LOST_TOPIC, qos.HISTORY)
            # odometry and references every step: read raw, only the fields it keeps (a
            # deserialised message costs 30x more, auv_common.cdr)
            for n in names:
                self.create_subscription(Odometry, f'/{n}/{TRUTH_TOPIC}',
                                         partial(self._on_odom, n), qos.DEEP, raw=True)
                self.create_subscription(Path, f'/{n}/path', partial(self._on_path, n),
                                         qos.LATCHED)
                self.create_subscription(MultiDOFJointTrajectory, f'/{n}/reference',
                                         partial(self._on_reference, n), qos.DEEP, raw=True)
                if navigation:
                    self.create_subscription(Odometry, f'/{n}/{BELIEF_TOPIC}',
                                             partial(self._on_belief, n), qos.DEEP, raw=True)

        def _on_clock(self, data: bytes) -> None:
            t = stamp_or_none(data)                      # rosgraph_msgs/Clock: a bare Time
            if t is None or t <= self.clock_ns:
                return
            self.clock_ns = t
            now = (time.monotonic(), t)
            self.clock_seen = (now, now) if self.clock_seen is None else (self.clock_seen[0],
                                                                          now)

        def _on_odom(self, name: str, data: bytes) -> None:
            try:
                t, eta = cdr.odometry_pose(data)
            except cdr.CdrError:
                return
            if t >= 0 and t % self.dt_ns == 0:
                self.odom[name].put(t // self.dt_ns, eta)
            self.last[name] = (t, eta)
            if self.scene is not None:
                self.scene.on_odom(self.index[name], data)

        def _on_belief(self, name: str, data: bytes) -> None:
            try:
                t, eta, cov, yaw_var = cdr.odometry_belief_yaw(data)
            except cdr.CdrError:
                return
            if t >= 0 and t % self.dt_ns == 0:
                self.belief[name].put(t // self.dt_ns, (*eta, *cov, yaw_var))
            if self.scene is not None:
                self.scene.on_belief(self.index[name], data)

        def _on_path(self, name: str, msg: Path) -> None:
            self.paths[name] = convert.path_of(msg)

        def _on_reference(self, name: str, data: bytes) -> None:
            try:
                point = cdr.reference_point(data)
            except cdr.CdrError:
                return
            if point is None:
                return
            t, theta_ns, p = point
            if t >= 0 and t % self.dt_ns == 0:
                self.refs[name].put(t // self.dt_ns, (theta_ns * 1e-9, *p))
            if self.scene is not None:
                self.scene.on_reference(self.index[name], data)

        def _on_lost(self, msg: DiagnosticArray) -> None:
            for e in convert.lost_of(msg):
                if e.step < 0:   # the launcher's word: gone from the step the clock is at
                    e = Lost(e.name, self.clock_ns // self.dt_ns + 1, e.reason)
                    if e.name in self.lost:
                        continue
                self.lost[e.name] = e

        def _on_end(self, msg: DiagnosticArray) -> None:
            _, statuses = convert.diagnostics_of(msg)
            for s in msg.status:
                if s.name == 'end':
                    self.end = (s.message, int(statuses['end'].get('step', '0')))

        def declare(self, entry: Lost) -> None:
            self._pub_lost.publish(convert.lost_msg(self.clock_ns, [entry]))

    return MonitorNode


class Monitor:
    """A MonitorNode in an rclpy context of its own, on ``domain``; call :meth:`close`.

    ``scene_args`` (ROS arguments: the params file that holds ``/scene``'s parameters) add the
    scene node, fed by the monitor."""

    def __init__(self, names: list[str], domain: int, dt: float,
                 scene_args: Sequence[str] | None = None, navigation: bool = False):
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions
        from rclpy.task import Future

        from auv_common.dds import dds_defaults
        from auv_common.node import make_executor

        self._rclpy = rclpy
        self.names = names
        self.dt_ns = round(dt * 1e9)
        self.context = Context()
        dds_defaults()          # this process's participant too: loopback only, our profile
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = _node_class()(names, self.dt_ns, navigation, context=self.context)
        self.executor = make_executor(context=self.context)
        self.executor.add_node(self.node)
        if scene_args is not None:
            from rclpy.logging import LoggingSeverity, set_logger_level

            from auv_viz.scene_node import SceneNode

            # its info lines are for a process of its own, not the launcher's terminal
            set_logger_level('scene', LoggingSeverity.WARN)
            self.node.scene = SceneNode(listen=False, context=self.context,
                                        cli_args=list(scene_args))
            self.executor.add_node(self.node.scene)
        self._never = Future()            # spun against for a slice of wall time

    def spin(self, seconds: float) -> None:
        """Handle what arrived, for about ``seconds`` of wall time."""
        self.executor.spin_until_future_complete(self._never, timeout_sec=max(seconds, 0.0))

    def nodes_up(self) -> set[str]:
        """Fully qualified names (``/ns/name``) of the nodes discovery knows of now."""
        return {('/' + n if ns == '/' else f'{ns}/{n}')
                for n, ns in self.node.get_node_names_and_namespaces()}

    def subscribers(self, topic: str) -> set[str]:
        """Names (without namespace) of the nodes subscribed to ``topic``."""
        return {i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}

    def readers(self, topic: str) -> set[str]:
        """Fully qualified names of the nodes subscribed to ``topic``."""
        return {f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                for i in self.node.get_subscriptions_info_by_topic(topic)}

    def declare(self, name: str, reason: str) -> None:
        """Tell the graph that ``name`` (a vehicle, or the channel) is gone."""
        self.node.declare(Lost(name, -1, reason))

    def close(self) -> None:
        """Stop the executor, destroy the scene and monitor nodes and shut the context down."""
        self.executor.shutdown()
        if self.node.scene is not None:
            self.node.scene.destroy_node()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)

    # ------------------------------------------------------------------ what it heard

    @property
    def clock_ns(self) -> int:
        """Stamp of the newest ``/clock`` tick heard [ns] (0 before the first)."""
        return self.node.clock_ns

    @property
    def end(self) -> tuple[str, int] | None:
        """(reason, step) once the clock has said the run is over."""
        return self.node.end

    @property
    def lost(self) -> dict[str, Lost]:
        """Participants declared gone on ``/lockstep/lost``, by name.

        A launcher's declaration (step -1) is given the step after the clock's current one.
        """
        return self.node.lost

    @property
    def paths(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each vehicle's planned path: ((M, 3) waypoints [m], (M,) nominal times [s])."""
        return self.node.paths

    @property
    def last(self) -> dict[str, tuple]:
        """Each vehicle's newest odometry: (stamp [ns], (x, y, z, yaw) in m and rad)."""
        return self.node.last

    def real_time_factor(self) -> float:
        """Simulated over wall time between the first and the last clock tick heard."""
        seen = self.node.clock_seen
        if seen is None:
            return float('nan')
        (w0, t0), (w1, t1) = seen
        return (t1 - t0) * 1e-9 / (w1 - w0) if w1 > w0 else float('nan')

    def newest_step(self, name: str) -> int:
        """The step of the newest odometry of ``name`` (-1: none yet)."""
        last = self.node.last.get(name)
        return -1 if last is None else last[0] // self.dt_ns

    def positions(self, first: int, last: int) -> np.ndarray:
        """(V, n, 3) positions at steps first..last (NaN where a vehicle has none)."""
        odom = self.node.odom
        return np.stack([odom[n].rows(first, last)[:, :3] for n in self.names])

    def tracks(self, last: int) -> tuple[np.ndarray, np.ndarray]:
        """((T,) seconds, (V, T, 4) [x, y, z, yaw]) for steps 0..last, NaN where missing."""
        odom = self.node.odom
        arr = np.stack([odom[n].rows(0, last) for n in self.names])
        return np.arange(last + 1) * self.dt_ns * 1e-9, arr

    def beliefs(self, last: int) -> np.ndarray | None:
        """(V, T, 10) [x, y, z, yaw, position covariance xx, xy, xz, yy, yz, zz] of what each
        vehicle believed at steps 0..last (NaN where missing); None without navigation."""
        belief = self.node.belief
        if not belief:
            return None
        return np.stack([belief[n].rows(0, last) for n in self.names])

    def _refs(self, last: int) -> np.ndarray:
        """(V, T, 4) [theta, x, y, z] of the references for steps 0..last (NaN: none)."""
        refs = self.node.refs
        return np.stack([refs[n].rows(0, last) for n in self.names])

    def tracking_errors(self, last: int) -> np.ndarray:
        """(V, T) |position - reference position| [m] for steps 0..last (NaN: not both)."""
        _, tracks = self.tracks(last)
        return np.linalg.norm(tracks[..., :3] - self._refs(last)[..., 1:], axis=-1)

    def theta_array(self, last: int) -> np.ndarray:
        """(V, T) theta for steps 0..last (NaN where a vehicle has none)."""
        return self._refs(last)[..., 0]
