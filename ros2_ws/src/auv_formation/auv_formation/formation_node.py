"""``auv-formation``: one vehicle's formation node (consensus on theta, reference out).

Lockstep: waits for ``odom(t_k)`` and the channel's ``comms/rx(t_k)`` batch, then publishes
``reference(t_k)`` and ``comms/tx(t_k)``. Before the first step it needs every vehicle's
``/<name>/path`` (the corner blends are shared between vehicles, see
:mod:`auv_formation.smoothing`) and ``/obstacles``. Parameters and topics: package README.
"""

from __future__ import annotations

import sys
from functools import partial

from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from auv_common import convert, qos
from auv_common.errors import InputError
from auv_common.node import run
from auv_common.params import Param, declare_parameters, with_sim_time
from auv_common.stamps import seconds_to_ns
from auv_formation import packets as pk
from auv_formation.agent import AgentConfig, FormationAgent
from auv_formation.config import formation_settings
from auv_formation.errors import FormationError
from auv_formation.smoothing import smooth_fleet

PARAMETERS: dict[str, Param] = {
    'vehicles': Param(['auv0'], 'fleet names (ROS namespaces), leader first'),
    'name': Param('', 'own vehicle name; empty: the last token of the node namespace'),
    'edges': Param([], "undirected communication graph as 'a-b' strings; empty: complete "
                   'graph'),
    'range': Param(250.0, 'communication range H, m (condition iii)'),
    'safety_distance': Param(5.0, 'l_min: clearance kept from obstacles by the smoothed '
                             'path, m'),
    'dt': Param(0.1, 'lockstep step, s (must equal the simulator step)'),
    'blend_time': Param(8.0, 'corner blend half-width (max; also start and end), s'),
    'min_blend': Param(0.01, 'smallest corner blend half-width, s'),
    'sync_weight': Param(1.0, 'w: weight of the synchronisation term of alpha_kl'),
    'collision_distance': Param(-1.0, 'rho_c: repulsion singularity, m (negative: 2 l_min)'),
    'separation_margin': Param(2.0, 'repulsion acts below rho_c + this, m'),
    'separation_gain': Param(1.0, 'k_s: repulsion gain'),
    'range_margin': Param(20.0, 'range term acts above H - this, m'),
    'range_gain': Param(1.0, 'k_H: range-keeping gain'),
    'beta': Param(0.1, 'beta of eq. 40: gain on the potential gradient, 1/s'),
    'delta_c': Param(0.1, 'delta_c of eq. 40: gain of the sgn term'),
    'epsilon': Param(0.5, 'boundary layer of the sgn term, s'),
    'theta_dot_max': Param(1.5, 'upper bound of d theta / dt'),
    'max_lead': Param(5.0, 'largest lead of theta over any neighbour estimate, s'),
    'age_limit': Param(5.0, 'a neighbour report older than this stops steering, s'),
    'tau': Param(0.5, 'time constant of the theta_dot lag, s (0: none)'),
    'lag_tolerance': Param(3.0, 'along-path lag behind the reference before theta slows, m'),
    'lag_stop': Param(10.0, 'along-path lag at which theta stops, m'),
    'frame_id': Param('map_ned', 'frame of paths, odometry and the reference'),
}


class FormationNode(Node):
    """Formation node of one vehicle (composable: kwargs go to ``Node``)."""

    def __init__(self, **kwargs):
        super().__init__('formation', **with_sim_time(kwargs))
        values = declare_parameters(self, PARAMETERS)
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

        self._ref = convert.new_reference()
        self._ref.header.frame_id = s.frame_id
        self._pub_ref = self.create_publisher(MultiDOFJointTrajectory, 'reference',
                                              qos.LOCKSTEP)
        self._pub_tx = self.create_publisher(Float64MultiArray, 'comms/tx', qos.LOCKSTEP)
        for i, n in enumerate(s.names):
            topic = 'path' if i == s.index else f'/{n}/path'
            self.create_subscription(Path, topic, partial(self._on_path, i),
                                     qos.LATCHED)
        self.create_subscription(MarkerArray, '/obstacles', self._on_obstacles,
                                 qos.LATCHED)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.LOCKSTEP)
        self.create_subscription(Float64MultiArray, 'comms/rx', self._on_rx, qos.LOCKSTEP)
        self.get_logger().info(
            f'{name}: vehicle {s.index} of {list(s.names)}, neighbours '
            f'{[s.names[n] for n in s.neighbours]}; waiting for paths and /obstacles')

    # ----------------------------------------------------------------- inputs

    def _on_path(self, i: int, msg: Path) -> None:
        pts, times = convert.path_of(msg)
        if len(pts) == 0:
            self.get_logger().warning(f'empty path for {self.settings.names[i]}: ignored')
            return
        self._paths[i] = (pts, times)
        self._rebuild()

    def _on_obstacles(self, msg: MarkerArray) -> None:
        self._obstacles = convert.spheres_of(msg)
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
        t_ns, eta, _ = convert.odometry_of(msg)
        pos = eta[:3]
        if t_ns > self._last_ns:
            self._odom[t_ns] = pos
            self._try_step()

    def _on_rx(self, msg: Float64MultiArray) -> None:
        try:
            t_ns, batch = pk.parse_rx(*convert.float_array_of(msg))
        except InputError as exc:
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
            self._pub_ref.publish(convert.fill_reference(self._ref, t_ns, out.reference,
                                                         seconds_to_ns(out.theta)))
            self._pub_tx.publish(convert.float_array_msg(*pk.tx_payload(out.packet)))
            self._last_ns = t_ns
            self.steps += 1


def main(args=None) -> int:
    return run(FormationNode, prog='auv-formation', args=args)


if __name__ == '__main__':
    sys.exit(main())
