"""``auv-scene``: the mission as a viewer sees it, on one MarkerArray topic, plus the numbers a
plot needs.

Subscribes ``/obstacles``, every ``/<ns>/path`` (with a sonar also ``/<ns>/path/flown``, the
path as re-planned, and ``/<ns>/replan/events``, whose path version the vehicle's label
names), ``/<ns>/ground_truth/odom`` (the truth) and
``/<ns>/reference`` (raw, best effort, volatile: it never holds a lockstep writer back, needs
only recent samples, and deserialises only the ones it draws) and ``/comms/stats``. Every
``period`` of simulated time (the odometry stamps, so the rate follows the lockstep at any
speed and the node needs no timer) it publishes, stamped with the newest stamp every live
vehicle has reported:

- ``/scene`` (visualization_msgs/MarkerArray): the whole scene, a DELETEALL, then hulls and
  labels (in each true body frame ``<ns>/ground_truth/base_link_frd``, frame-locked: they
  move with ``/tf`` from odometry at every step), goal slots, current slots, paths,
  obstacles and safety shells (in ``map_ned``; auv_viz.scene), the true world's other
  obstacles where they are at the scene's stamp and sonar cones (in each ``<ns>/sonar``,
  frame-locked), at once when a path or the obstacles arrive, when a vehicle joins or drops
  out of it, and every ``refresh``; in between only what moves without ``/tf`` (ADD: each
  replaces its namesake): the current slots and the obstacles that move or pop up.
  Redrawing every path each time was most of the launcher's CPU; a viewer joining late
  still finds a whole scene in the history (``refresh`` / ``period`` messages back, within
  its depth of 100);
- ``/scene/formation_error`` (std_msgs/Float64MultiArray): one value per follower, metres;
- ``/scene/theta`` (Float64MultiArray): theta of each vehicle (``points[0].time_from_start``
  of its reference: nominal seconds along the path), from the newest common reference stamp;

and on every ``/comms/stats``, ``/scene/links`` (Float64MultiArray): ``scene.LINK_FIELDS``
(8 values) per directed link, links sender-major in fleet order (``scene.links``); layout dims
``link`` (size L, stride 8 L) and ``field`` (size 8, stride 8).

With ``navigation`` (the vehicles' ``odom`` is a navigation filter's estimate, not the truth)
it also reads ``/<ns>/odom`` (raw, best effort, as the references; handed in by a host through
:meth:`SceneNode.on_belief`) and adds to each whole scene the believed hulls (in
``<ns>/base_link_frd``, frame-locked, translucent) and, in every scene, each vehicle's
3-sigma belief ellipsoid from the position block of ``odom``'s pose covariance, at the
belief of the scene's stamp (or the newest before it). With ``usbl_position`` the whole
scenes carry the USBL station and, with ``usbl_max_range``, its range ring at the surface.

With a ``world`` parameter it also latches, once, ``/scene/world`` (Float64MultiArray): that
world as :func:`auv_common.world.world_parameters` encodes it (layout dim ``world``), so a
recording carries the truth its figures measure against (``auv-plot``'s clearance).

All outputs are reliable, transient-local, depth 100 (a recorder or viewer that is slow to
acknowledge loses nothing; one that joins late gets the history). A vehicle
whose odometry is ``stale`` simulated seconds older than the newest is left out (a lost
vehicle does not freeze the scene). Parameters: see PARAMETERS.
"""

from __future__ import annotations

import math
import sys
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from auv_common import cdr, convert, qos
from auv_common.checks import finite, name_list, non_negative, positive
from auv_common.errors import ParameterError
from auv_common.frames import BELIEF_TOPIC, TRUTH_TOPIC, WORLD_FRAME
from auv_common.node import run
from auv_common.params import Param, declare_parameters
from auv_common.sonarspec import SonarSpec
from auv_common.stamps import NS_PER_S, seconds_to_ns, stamp_or_none
from auv_common.world import World, world_from_parameters, world_parameters
from auv_sim.params import load_vehicle_params
from auv_sim.sonar import sonar_frame
from auv_viz import scene

PROG = 'auv-scene'
#: Sea water, as vehicle.yaml derives the hull's radius from its displaced volume.
SEAWATER_DENSITY = 1025.0  # kg/m^3
#: Recent samples are enough, and a best-effort reader never holds a reliable writer back.
SAMPLES = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                     reliability=ReliabilityPolicy.BEST_EFFORT,
                     durability=DurabilityPolicy.VOLATILE)


def hull_defaults() -> tuple[float, float]:
    """(length, diameter) [m] of the simulated vehicle: Table 2's length; the diameter of the
    cylinder of that length whose volume is the displaced volume m / rho (vehicle.yaml)."""
    p = load_vehicle_params()
    radius = math.sqrt(p.mass / SEAWATER_DENSITY / (math.pi * p.length))
    return p.length, 2.0 * radius


def finite_list(name: str, value) -> list[float]:
    """Check a parameter is a list of finite numbers; returns them as floats."""
    return [finite(name, v) for v in value]


_LENGTH, _DIAMETER = hull_defaults()
PARAMETERS = {
    'vehicles': Param(['auv0'], 'fleet names (ROS namespaces), leader first', name_list),
    'offsets': Param([0.0], 'formation offset of every vehicle, [x, y, z, ...] m, leader '
                     '[0, 0, 0] ([0.0]: all zero)', finite_list),
    'goal': Param([0.0], "the leader's goal [x, y, z] m ([0.0]: no goal slots)", finite_list),
    'safety_distance': Param(5.0, 'l_min: obstacle safety shell thickness [m]; 0: no shells',
                             non_negative),
    'goal_tolerance': Param(2.0, 'radius of the goal-slot spheres [m]', positive),
    'hull_length': Param(_LENGTH, 'hull length [m] (Table 2)', positive),
    'hull_diameter': Param(_DIAMETER, 'hull diameter [m]', positive),
    'period': Param(0.5, 'simulated seconds between scenes', positive),
    'refresh': Param(10.0, 'simulated seconds between whole scenes (in between: the current '
                     'slots only)', positive),
    'stale': Param(2.0, 'simulated seconds after which a silent vehicle is left out', positive),
    'frame_id': Param(WORLD_FRAME, 'frame of the markers (the graph world frame)'),
    'world': Param([0.0], 'the true world as auv_common.world.world_parameters encodes it '
                   '([0.0]: none; its charted static obstacles come from /obstacles)',
                   finite_list),
    'sonar_range': Param(0.0, 'sonar range [m] of the cone drawn on every vehicle (0: none)',
                         non_negative),
    'sonar_fov': Param([130.0, 20.0], 'sonar cone, horizontal and vertical opening [deg]',
                       finite_list),
    'navigation': Param(False, "the vehicles' odom is a navigation filter's estimate: draw "
                        'the believed hulls and their 3-sigma ellipsoids'),
    'usbl_position': Param([0.0], 'the USBL station [x, y, z] m in map_ned ([0.0]: none)',
                           finite_list),
    'usbl_max_range': Param(0.0, "the station's largest slant range [m], a ring at the "
                            'surface (0: none)', non_negative),
}


def settings(v: dict) -> scene.SceneConfig:
    """The SceneConfig of the declared parameters ``v`` (``[0.0]``: no offsets, no goal)."""
    n = len(v['vehicles'])
    offsets = [] if v['offsets'] == [0.0] else v['offsets']
    if offsets and len(offsets) != 3 * n:
        raise ParameterError('offsets', f'must hold 3 numbers per vehicle ({3 * n})', offsets)
    goal = None if v['goal'] == [0.0] else v['goal']
    if goal is not None and len(goal) != 3:
        raise ParameterError('goal', 'must be [x, y, z] (or [0.0]: none)', goal)
    try:
        world = World() if v['world'] == [0.0] else world_from_parameters(v['world'])
    except ValueError as exc:
        raise ParameterError('world', str(exc), v['world']) from None
    sonar = SonarSpec.from_parameters({'sonar_range': v['sonar_range'],
                                       'sonar_fov': v['sonar_fov']})
    usbl = None if v['usbl_position'] == [0.0] else v['usbl_position']
    if usbl is not None and len(usbl) != 3:
        raise ParameterError('usbl_position', 'must be [x, y, z] (or [0.0]: none)', usbl)
    return scene.SceneConfig(v['vehicles'], np.reshape(np.asarray(offsets, dtype=float), (-1, 3)),
                             goal if goal is None else (goal[0], goal[1], goal[2]),
                             safety_distance=v['safety_distance'],
                             goal_tolerance=v['goal_tolerance'], hull_length=v['hull_length'],
                             hull_diameter=v['hull_diameter'], world=world, sonar=sonar,
                             sonar_frames=tuple(sonar_frame(n) for n in v['vehicles']),
                             navigation=v['navigation'],
                             usbl_position=None if usbl is None else (usbl[0], usbl[1], usbl[2]),
                             usbl_max_range=v['usbl_max_range'])


def marker_msg(spec: scene.MarkerSpec, frame_id: str, t_ns: int) -> Marker:
    """The marker of ``spec`` stamped ``t_ns``, in ``frame_id`` unless the spec names one."""
    m = Marker()
    m.header.frame_id = spec.frame or frame_id
    convert.set_time(m.header.stamp, t_ns)
    m.ns, m.id, m.type, m.action = spec.ns, spec.id, int(spec.shape), Marker.ADD
    m.frame_locked = spec.frame_locked
    p, q = m.pose.position, m.pose.orientation
    p.x, p.y, p.z = spec.position
    q.x, q.y, q.z, q.w = spec.orientation
    m.scale.x, m.scale.y, m.scale.z = spec.scale
    m.color.r, m.color.g, m.color.b, m.color.a = spec.rgba
    m.points = [Point(x=x, y=y, z=z) for x, y, z in spec.points]
    m.text = spec.text
    return m


def markers_msg(specs: list[scene.MarkerSpec], frame_id: str, t_ns: int) -> MarkerArray:
    """A MarkerArray: a DELETEALL, then the markers of ``specs``, all stamped ``t_ns`` [ns]."""
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame_id
    convert.set_time(clear.header.stamp, t_ns)
    return MarkerArray(markers=[clear, *(marker_msg(s, frame_id, t_ns) for s in specs)])


class SceneNode(Node):
    """The scene of one fleet (module docstring); composable: kwargs go to ``Node``.

    ``listen=False`` leaves out its odometry and reference subscriptions: a host that already
    reads those topics (the launcher's monitor) hands it their bytes through :meth:`on_odom`,
    :meth:`on_reference` and, with navigation, :meth:`on_belief`, so the graph's writers
    deliver each message to one reader less.
    """

    def __init__(self, listen: bool = True, **kwargs):
        # data, not time, paces it (stamps come from odometry): no /clock subscription
        super().__init__('scene', **kwargs)
        v = declare_parameters(self, PARAMETERS)
        self.cfg = cfg = settings(v)
        self.frame_id = v['frame_id']
        self.period_ns, self.stale_ns = seconds_to_ns(v['period']), seconds_to_ns(v['stale'])
        n = len(cfg.names)
        # serialized odometry and references by stamp: only those drawn are deserialized
        self.odom = [scene.History[bytes]() for _ in range(n)]
        self.refs = [scene.History[bytes]() for _ in range(n)]
        self.beliefs = [scene.History[bytes]() for _ in range(n)]   # odom, with navigation
        self.planned: dict[int, np.ndarray] = {}       # start-up plans, and the paths
        self.flown: dict[int, np.ndarray] = {}         # flown since a re-plan (drawn first)
        self.versions: dict[int, int] = {}                     # path versions, re-planned
        self.spheres: tuple[np.ndarray, np.ndarray] | None = None
        self.next_ns = 0
        self.poses: dict[int, scene.Pose] = {}
        self.belief_of: dict[int, scene.Belief] = {}             # of the last scene
        self.stamp_ns = 0                                      # of the last scene
        self.refresh_ns = seconds_to_ns(v['refresh'])
        self.whole_ns: int | None = None                       # of the last whole scene
        self.drawn: frozenset[int] = frozenset()               # vehicles it drew
        self.drawn_beliefs: frozenset[int] = frozenset()       # believed hulls it drew
        self.pub_scene = self.create_publisher(MarkerArray, '/scene', qos.HISTORY)
        self.pub_error = self.create_publisher(Float64MultiArray, '/scene/formation_error',
                                               qos.HISTORY)
        self.pub_theta = self.create_publisher(Float64MultiArray, '/scene/theta', qos.HISTORY)
        self.pub_links = self.create_publisher(Float64MultiArray, '/scene/links', qos.HISTORY)
        if len(cfg.world):
            self.pub_world = self.create_publisher(Float64MultiArray, '/scene/world',
                                                   qos.LATCHED)
            encoded = world_parameters(cfg.world)
            self.pub_world.publish(convert.float_array_msg(
                encoded, [('world', len(encoded), len(encoded))]))
        self.published = 0
        for k, name in enumerate(cfg.names):
            self.create_subscription(Path, f'/{name}/path', partial(self.on_path, k),
                                     qos.LATCHED)
            if cfg.sonar is not None:         # a fleet that sees can re-plan
                self.create_subscription(Path, f'/{name}/path/flown', partial(self.on_flown, k),
                                         qos.LATCHED)
                self.create_subscription(DiagnosticArray, f'/{name}/replan/events',
                                         partial(self.on_events, k), qos.LOCKSTEP, raw=True)
            if listen:
                self.create_subscription(Odometry, f'/{name}/{TRUTH_TOPIC}',
                                         partial(self.on_odom, k), SAMPLES, raw=True)
                self.create_subscription(MultiDOFJointTrajectory, f'/{name}/reference',
                                         partial(self.on_reference, k), SAMPLES, raw=True)
                if cfg.navigation:
                    self.create_subscription(Odometry, f'/{name}/{BELIEF_TOPIC}',
                                             partial(self.on_belief, k), SAMPLES, raw=True)
        self.create_subscription(MarkerArray, '/obstacles', self.on_obstacles, qos.LATCHED)
        self.create_subscription(DiagnosticArray, '/comms/stats', self.on_stats, qos.HISTORY,
                                 raw=True)
        self.get_logger().info(f'scene of {list(cfg.names)} every {v["period"]:g} s of sim '
                               f'time on /scene (frame {self.frame_id})')

    # ----------------------------------------------------------------- inputs

    def on_path(self, k: int, msg: Path) -> None:
        """Vehicle ``k``'s start-up plan: drawn until a re-planned path comes, whatever the
        order the two latched topics reach a scene started late."""
        self.planned[k], _ = convert.path_of(msg)
        self.publish_scene(self.stamp_ns)

    def on_flown(self, k: int, msg: Path) -> None:
        """The path vehicle ``k`` flies since its last re-plan: drawn in place of the plan."""
        self.flown[k], _ = convert.path_of(msg)
        self.publish_scene(self.stamp_ns)

    def paths(self) -> dict[int, np.ndarray]:
        """The path drawn for each vehicle: the one flown since its last re-plan, else its
        plan."""
        return {**self.planned, **self.flown}

    def on_events(self, k: int, data: bytes) -> None:
        """Vehicle ``k``'s re-planning events, serialized: a new path version in the last one
        redraws the whole scene (its label names the version); unreadable bytes are
        ignored (the formation node is their only writer)."""
        try:
            _, statuses = cdr.diagnostics(data)
            versions = [int(v['version']) for v in statuses.values() if 'version' in v]
        except (cdr.CdrError, ValueError):
            return
        if versions and versions[-1] != self.versions.get(k, 0):
            self.versions[k] = versions[-1]
            self.publish_scene(self.stamp_ns)

    def on_obstacles(self, msg: MarkerArray) -> None:
        """The obstacles: keep their spheres (centres, radii) and redraw the whole scene."""
        self.spheres = convert.spheres_of(msg)
        self.publish_scene(self.stamp_ns)

    def on_odom(self, k: int, data: bytes) -> None:
        """Vehicle ``k``'s odometry, serialized (bytes without a stamp: nothing to draw)."""
        t_ns = stamp_or_none(data)
        if t_ns is None:
            return
        self.odom[k].add(t_ns, data)
        if t_ns >= self.next_ns:
            self.next_ns = (t_ns // self.period_ns + 1) * self.period_ns
            self.publish_numbers()

    def on_reference(self, k: int, data: bytes) -> None:
        """Vehicle ``k``'s reference, serialized."""
        t_ns = stamp_or_none(data)
        if t_ns is not None:
            self.refs[k].add(t_ns, data)

    def on_belief(self, k: int, data: bytes) -> None:
        """Vehicle ``k``'s believed odometry (``/<ns>/odom``), serialized; ignored without
        navigation (it is then the truth's bytes again)."""
        t_ns = stamp_or_none(data) if self.cfg.navigation else None
        if t_ns is not None:
            self.beliefs[k].add(t_ns, data)

    def belief(self, k: int, t_ns: int) -> scene.Belief | None:
        """Vehicle ``k``'s belief at ``t_ns`` [ns], or its newest before (the filter's odom
        may trail the truth by a step); None if it has none, or bytes that do not read."""
        held = self.beliefs[k].values
        if t_ns not in held:
            t_ns = max((s for s in held if s <= t_ns), default=-1)
            if t_ns < 0:
                return None
        try:
            _, eta, u = cdr.odometry_belief(held[t_ns])
        except cdr.CdrError:
            return None
        return scene.Belief((eta[0], eta[1], eta[2]), (u[0], u[1], u[2], u[3], u[4], u[5]))

    def pose(self, k: int, t_ns: int) -> scene.Pose:
        """Vehicle ``k``'s pose from its odometry stamped ``t_ns`` [ns], which it must hold."""
        _, eta = cdr.odometry_pose(self.odom[k].values[t_ns])
        return scene.Pose((eta[0], eta[1], eta[2]), eta[3])

    def theta(self, k: int, t_ns: int) -> float:
        """Vehicle ``k``'s theta [s] at ``t_ns``; NaN for a reference without a point or a
        transform (no publisher of ours sends one; the launcher's monitor drops them)."""
        point = cdr.reference_point(self.refs[k].values[t_ns])
        return point[1] / NS_PER_S if point is not None else math.nan

    def on_stats(self, data: bytes) -> None:
        """The channel's link statistics, serialized (read without a message object: a
        fleet of ten has 90 links of eight values)."""
        try:
            _, statuses = cdr.diagnostics(data)
        except cdr.CdrError:
            return
        table = scene.link_table(self.cfg.names, statuses)
        n_links, width = len(scene.links(self.cfg.names)), len(scene.LINK_FIELDS)
        self.pub_links.publish(convert.float_array_msg(
            table, [('link', n_links, n_links * width), ('field', width, width)]))

    # ----------------------------------------------------------------- outputs

    def publish_numbers(self) -> None:
        """The scene, formation errors and theta at the newest common stamps."""
        t_ns, live = scene.newest_common(self.odom, self.stale_ns)
        if t_ns is None:
            return
        poses = {k: self.pose(k, t_ns) for k, ok in enumerate(live) if ok}
        nan = (math.nan,) * 3
        positions = [poses[k].position if k in poses else nan for k in range(len(live))]
        errors = scene.formation_errors(positions, self.cfg.offsets)
        self.pub_error.publish(convert.float_array_msg(
            errors, [('follower', len(errors), len(errors))]))
        t_ref, live_ref = scene.newest_common(self.refs, self.stale_ns)
        if t_ref is not None:
            theta = [self.theta(k, t_ref) if ok else math.nan for k, ok in enumerate(live_ref)]
            self.pub_theta.publish(convert.float_array_msg(
                theta, [('vehicle', len(theta), len(theta))]))
        self.poses = poses
        if self.cfg.navigation:
            found = {k: self.belief(k, t_ns) for k in poses}
            self.belief_of = {k: b for k, b in found.items() if b is not None}
        if (self.whole_ns is None or frozenset(poses) != self.drawn
                or frozenset(self.belief_of) != self.drawn_beliefs
                or t_ns - self.whole_ns >= self.refresh_ns):
            self.publish_scene(t_ns)
        else:
            self.publish_slots(t_ns)

    def publish_scene(self, t_ns: int) -> None:
        """The whole scene at ``t_ns`` with the poses of the last scene (a path or the
        obstacles arriving redraw it)."""
        self.stamp_ns = self.whole_ns = t_ns
        self.drawn = frozenset(self.poses)
        self.drawn_beliefs = frozenset(self.belief_of)
        self.published += 1
        specs = scene.scene_markers(self.cfg, self.poses, self.paths(), self.spheres,
                                    t_ns / NS_PER_S, self.belief_of, self.versions)
        self.pub_scene.publish(markers_msg(specs, self.frame_id, t_ns))

    def publish_slots(self, t_ns: int) -> None:
        """What moves without ``/tf`` (the current slots, the obstacles that move or pop up,
        the belief ellipsoids): everything else in the last whole scene still holds."""
        self.stamp_ns = t_ns
        self.published += 1
        specs = scene.moving_markers(self.cfg, self.poses.get(0), t_ns / NS_PER_S,
                                     self.belief_of)
        self.pub_scene.publish(MarkerArray(
            markers=[marker_msg(spec, self.frame_id, t_ns) for spec in specs]))

    def destroy_node(self) -> None:
        """Log how many scenes were published and the last one's stamp, then destroy the node."""
        self.get_logger().info(f'{self.published} scenes published, the last at '
                               f'{self.stamp_ns / NS_PER_S:.1f} s')
        super().destroy_node()


def main(args=None) -> int:
    """Run the ``auv-scene`` node until shutdown; returns the exit status."""
    return run(SceneNode, prog=PROG, args=args)


if __name__ == '__main__':
    sys.exit(main())
