"""``auv-formation``: one vehicle's formation node (consensus on theta, reference out).

Lockstep: waits for ``odom(t_k)`` and the channel's ``comms/rx(t_k)`` batch, then publishes
``reference(t_k)`` and ``comms/tx(t_k)``. Before the first step it needs every vehicle's
``/<name>/path`` (the corner blends are shared between vehicles, see
:mod:`auv_formation.smoothing`) and ``/obstacles``. Parameters and topics: package README.
"""

from __future__ import annotations

import os
import sys

from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from auv_formation import messages as msgs
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.config import MISSION_KEYS, formation_settings, mission_values
from auv_formation.errors import ConfigError, FormationError
from auv_formation.smoothing import smooth_fleet

PARAMETERS: dict[str, tuple[object, str]] = {
    'mission_file': ('', 'mission file (path or shipped name); when set it supplies vehicles, '
                         'edges, range, safety_distance and dt'),
    'vehicles': (['auv0'], 'fleet names (ROS namespaces), leader first'),
    'name': ('', 'own vehicle name; empty: the last token of the node namespace'),
    'edges': ([], "undirected communication graph as 'a-b' strings; empty: complete graph"),
    'range': (250.0, 'communication range H, m (condition iii)'),
    'safety_distance': (5.0, 'l_min: clearance kept from obstacles by the smoothed path, m'),
    'dt': (0.1, 'lockstep step, s (must equal the simulator step)'),
    'blend_time': (8.0, 'corner blend half-width (max; also start and end), s'),
    'min_blend': (0.01, 'smallest corner blend half-width, s'),
    'sync_weight': (1.0, 'w: weight of the synchronisation term of alpha_kl'),
    'collision_distance': (-1.0, 'rho_c: repulsion singularity, m (negative: 2 l_min)'),
    'separation_margin': (2.0, 'repulsion acts below rho_c + this, m'),
    'separation_gain': (1.0, 'k_s: repulsion gain'),
    'range_margin': (20.0, 'range term acts above H - this, m'),
    'range_gain': (1.0, 'k_H: range-keeping gain'),
    'beta': (0.1, 'beta of eq. 40: gain on the potential gradient, 1/s'),
    'delta_c': (0.1, 'delta_c of eq. 40: gain of the sgn term'),
    'epsilon': (0.5, 'boundary layer of the sgn term, s'),
    'theta_dot_max': (1.5, 'upper bound of d theta / dt'),
    'max_lead': (5.0, 'largest lead of theta over any neighbour estimate, s'),
    'age_limit': (5.0, 'a neighbour report older than this stops steering, s'),
    'tau': (0.5, 'time constant of the theta_dot lag, s (0: none)'),
    'lag_tolerance': (3.0, 'along-path lag behind the reference before theta slows, m'),
    'lag_stop': (10.0, 'along-path lag at which theta stops, m'),
    'frame_id': ('map_ned', 'frame of paths, odometry and the reference'),
}


class FormationNode(Node):
    """Formation node of one vehicle (composable: kwargs go to ``Node``)."""

    def __init__(self, **kwargs):
        super().__init__('formation', **kwargs)
        values = msgs.declare_parameters(self, PARAMETERS)
        if values['mission_file']:
            values.update(_load_mission(values['mission_file']))
        name = values['name'] or self.get_namespace().rstrip('/').split('/')[-1]
        self.settings = s = formation_settings(values, name)
        self.name = name
        self._paths: dict[int, tuple] = {}
        self._obstacles = None
        self._agent: FormationAgent | None = None
        self._odom: dict[int, tuple[float, float, float]] = {}
        self._rx: dict[int, list[list[float]]] = {}
        self._last_ns = -1
        self._warned_unknown = False
        self.steps = 0

        self._pub_ref = self.create_publisher(MultiDOFJointTrajectory, 'reference',
                                              msgs.LOCKSTEP_QOS)
        self._pub_tx = self.create_publisher(Float64MultiArray, 'comms/tx', msgs.LOCKSTEP_QOS)
        for i, n in enumerate(s.names):
            topic = 'path' if i == s.index else f'/{n}/path'
            self.create_subscription(Path, topic, lambda m, i=i: self._on_path(i, m),
                                     msgs.LATCHED_QOS)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles,
                                 msgs.LATCHED_QOS)
        self.create_subscription(Odometry, 'odom', self._on_odom, msgs.LOCKSTEP_QOS)
        self.create_subscription(Float64MultiArray, 'comms/rx', self._on_rx, msgs.LOCKSTEP_QOS)
        self.get_logger().info(
            f'{name}: vehicle {s.index} of {list(s.names)}, neighbours '
            f'{[s.names[n] for n in s.neighbours]}; waiting for paths and /obstacles')

    # ----------------------------------------------------------------- inputs

    def _on_path(self, i: int, msg: Path) -> None:
        pts, times = msgs.path_from_msg(msg)
        if len(pts) == 0:
            self.get_logger().warning(f'empty path for {self.settings.names[i]}: ignored')
            return
        self._paths[i] = (pts, times)
        self._rebuild()

    def _on_obstacles(self, msg: MarkerArray) -> None:
        self._obstacles = msgs.obstacles_from_msg(msg)
        self._rebuild()

    def _rebuild(self) -> None:
        s = self.settings
        if self._obstacles is None or len(self._paths) < len(s.names):
            return
        try:
            curves, report = smooth_fleet([self._paths[i] for i in range(len(s.names))],
                                          *self._obstacles, safety_distance=s.safety_distance,
                                          blend_time=s.blend_time, min_blend=s.min_blend)
        except FormationError as exc:
            self.get_logger().error(f'cannot use the paths: {exc}')
            return
        curve = curves[s.index]
        k = s.index
        self.get_logger().info(
            f'reference ready: {curve.length:.1f} m, theta {curve.theta_start:.1f}..'
            f'{curve.theta_end:.1f} s, clearance {report.min_clearance[k]:.2f} m (polyline '
            f'{report.polyline_clearance[k]:.2f} m), smallest blend '
            f'{report.min_half_width[k]:.2f} s')
        if report.min_clearance[k] < s.safety_distance:
            self.get_logger().warning(
                f'smoothed path clearance {report.min_clearance[k]:.3f} m is below '
                f'safety_distance {s.safety_distance:g} m')
        if self._agent is None:
            self._agent = FormationAgent(AgentConfig(k, s.neighbours, s.consensus,
                                                     s.theta_start), curve)
        else:
            self._agent.set_path(curve)
        self._try_step()

    def _on_odom(self, msg: Odometry) -> None:
        t_ns, pos = msgs.odom_position(msg)
        if t_ns > self._last_ns:
            self._odom[t_ns] = pos
            self._try_step()

    def _on_rx(self, msg: Float64MultiArray) -> None:
        try:
            t_ns, batch = msgs.parse_rx(msg)
        except msgs.MessageError as exc:
            self.get_logger().warning(f'comms/rx ignored: {exc}', once=True)
            return
        if t_ns > self._last_ns:
            self._rx.setdefault(t_ns, []).extend(batch)
            self._try_step()

    # ----------------------------------------------------------------- the step

    def _try_step(self) -> None:
        agent = self._agent
        if agent is None:
            return
        while True:
            ready = [t for t in self._odom if t in self._rx]
            if not ready:
                return
            t_ns = min(ready)
            pos = self._odom.pop(t_ns)
            batch = self._rx.pop(t_ns)
            for d in (self._odom, self._rx):
                for old in [t for t in d if t < t_ns]:
                    del d[old]
            if agent.receive(batch) and not self._warned_unknown:
                self._warned_unknown = True
                self.get_logger().warning(
                    f'ignored a packet from an unknown sender or a malformed packet at '
                    f't={t_ns * 1e-9:.3f} s (logged once; neighbours are '
                    f'{[self.settings.names[n] for n in self.settings.neighbours]})')
            out = agent.step(t_ns, self.settings.dt, pos)
            self._pub_ref.publish(msgs.reference_msg(t_ns, out.reference,
                                                     self.settings.frame_id))
            self._pub_tx.publish(msgs.tx_msg(out.packet))
            self._last_ns = t_ns
            self.steps += 1


def _load_mission(path: str) -> dict[str, object]:
    from auv_planner.errors import ScenarioError
    from auv_planner.mission import load_mission
    try:
        mission = load_mission(path)
    except ScenarioError as exc:
        raise ConfigError('mission_file', str(exc), path) from None
    values = mission_values(mission)
    return {k: values[k] for k in MISSION_KEYS if k in values}


def spin(node) -> None:
    """Spin on rclpy's EventsExecutor: about twice the message rate of the single-threaded one
    here, which is what a lockstep step costs. Its ``spin()`` never runs a callback in rclpy
    7.1.6, so it is spun in bounded slices; ``AUV_EXECUTOR=single`` falls back."""
    import rclpy
    if os.environ.get('AUV_EXECUTOR', 'events') == 'single':
        rclpy.spin(node)
        return
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=1.0)
    finally:
        executor.shutdown()


def run(node_class, prog: str, args=None) -> None:
    """Shared ``main`` body: LOCALHOST discovery, spin, one-line exit on a bad parameter."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_class()
        spin(node)
    except ConfigError as exc:
        print(f'{prog}: bad parameter {exc}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code:
        sys.exit(code)


def main(args=None) -> None:
    run(FormationNode, 'auv-formation', args)


if __name__ == '__main__':
    main()
