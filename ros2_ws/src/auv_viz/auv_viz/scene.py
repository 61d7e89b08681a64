"""The mission scene for viewers, as plain values: marker descriptions and the numbers a plot
needs (formation error, theta, link statistics). ``auv-scene`` (scene_node.py) turns them into
messages; nothing here imports ROS.

Positions are metres in the graph's world frame ``map_ned`` (x north, y east, z down), but for
the hulls:

- **hull** of each vehicle: an arrow of the hull's length and diameter along the body x axis,
  in the vehicle's true body frame ``<ns>/ground_truth/base_link_frd`` (tail at x = -L/2, so
  it is centred on the vehicle and its head is the bow), frame-locked: a viewer moves it with
  the frame tree (``/tf`` from odometry) at every step, however seldom the scene is published;
  a **label** with its name above it (z smaller: the body frame's z is down);
- **goal slots**: the leader's goal plus each vehicle's formation offset, a translucent sphere
  of radius ``goal_tolerance`` (where the clock counts the vehicle as arrived);
- **slots**: where each follower should be now, the leader's position plus
  ``o_i - o_leader``;
- **paths**: the planned waypoints of ``/<ns>/path`` as a line strip;
- **obstacles**: spheres, each inside a translucent **safety shell** of radius
  ``r + safety_distance`` (the clearance l_min the plan keeps): the charted static ones of
  ``/obstacles`` (what the planner plans around);
- **world obstacles**: every other obstacle of the true world (``SceneConfig.world``: moving,
  popping up, or missing from the chart), drawn where it is at the scene's time and only once
  it is present, with its shell; a charted one in the obstacles' colour, an uncharted one in
  a lighter magenta (the fleet learns of it by sonar alone);
- **sonar cones**: each vehicle's sonar field of view (``SceneConfig.sonar``) in its sonar
  frame, frame-locked as the hulls: a translucent fan in the sonar's horizontal plane and the
  outline of the whole cone (range, horizontal and vertical opening).

With navigation (``SceneConfig.navigation``: each vehicle's ``odom`` is a filter's estimate,
not the truth) the hulls above stay on the truth and each vehicle with a belief also gets:

- **believed hull**: a translucent ghost of the hull in the frame of what the vehicle believes,
  ``<ns>/base_link_frd`` (``/tf`` from ``odom``), frame-locked as the true one;
- **belief ellipsoid**: the 3-sigma ellipsoid of the believed position's covariance P (the
  position block of ``odom``'s pose covariance), a sphere marker in ``map_ned`` at the believed
  position, its axes along P's eigenvectors and its diameters 2 x 3 sqrt(eigenvalue)
  (:func:`covariance_ellipsoids`), redrawn at every scene since it has no frame to move with;

and, given a USBL station (``SceneConfig.usbl_position``), a marker and a label at the
station, with its ``usbl_max_range`` (the largest slant range with a fix) as a translucent ring
at the surface (z = 0) around it.

Formation error of follower i (leader first, index 0), as the launcher's summary defines it:
``|(p_i - p_0) - (o_i - o_0)|``, from positions of one stamp. Link statistics come from the
channel's ``/comms/stats`` statuses 'comms: a -> b' (values as strings); :func:`link_table`
lays them out as numbers, :data:`LINK_FIELDS` per directed link, links in :func:`links` order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Generic, TypeVar

import numpy as np

from auv_common.checks import name_list, non_negative, positive
from auv_common.errors import ParameterError
from auv_common.frames import body_frame, truth_frame
from auv_common.sonarspec import SonarSpec
from auv_common.world import World

Vec3 = tuple[float, float, float]
T = TypeVar('T')
RGBA = tuple[float, float, float, float]

#: Values per directed link in :func:`link_table`: the channel's counts since start-up (sent,
#: delivered, dropped, and the drops by cause: range, loss, burst; silent: slots with nothing
#: sent), then delivered / sent (NaN before anything was sent).
LINK_FIELDS = ('sent', 'delivered', 'dropped', 'range', 'loss', 'burst', 'silent', 'delivery')
LINK_PREFIX = 'comms: '

#: Vehicle colours (matplotlib's tab10), leader first.
PALETTE: tuple[RGBA, ...] = (
    (0.122, 0.467, 0.706, 1.0), (1.0, 0.498, 0.055, 1.0), (0.173, 0.627, 0.173, 1.0),
    (0.839, 0.153, 0.157, 1.0), (0.580, 0.404, 0.741, 1.0), (0.549, 0.337, 0.294, 1.0),
    (0.890, 0.467, 0.761, 1.0), (0.498, 0.498, 0.498, 1.0), (0.737, 0.741, 0.133, 1.0),
    (0.090, 0.745, 0.812, 1.0))
OBSTACLE_RGBA: RGBA = (0.55, 0.45, 0.35, 0.9)
SHELL_RGBA: RGBA = (0.9, 0.2, 0.2, 0.12)
#: An obstacle missing from the chart: another hue and more translucent than a charted one.
UNCHARTED_RGBA: RGBA = (0.8, 0.25, 0.8, 0.45)
#: Opacity of a sonar cone's fan and of its outline.
CONE_FAN_ALPHA, CONE_EDGE_ALPHA = 0.12, 0.6
#: Largest arc of a sonar cone's drawing between two of its points [deg].
CONE_STEP_DEG = 10.0
#: Opacity of a believed hull (a ghost beside the true one) and of a belief ellipsoid.
GHOST_ALPHA, ELLIPSOID_ALPHA = 0.35, 0.2
#: Standard deviations along each principal axis of a belief ellipsoid.
N_SIGMA = 3.0
#: The USBL station's colour, and its range ring's opacity and segment count.
USBL_RGBA: RGBA = (1.0, 0.85, 0.1, 1.0)
RING_ALPHA, RING_SEGMENTS = 0.35, 96


class Shape(IntEnum):
    """Marker types, numbered as visualization_msgs/Marker numbers them."""

    ARROW = 0
    SPHERE = 2
    LINE_STRIP = 4
    LINE_LIST = 5
    TEXT = 9  # TEXT_VIEW_FACING
    TRIANGLE_LIST = 11


@dataclass(frozen=True)
class MarkerSpec:
    """One marker: namespace and id (unique together), shape, pose in ``frame`` ('': the world
    frame), scale (m; an arrow's is length, shaft and head diameter; a sphere's its diameters;
    a line's x its width; a text's z its height; a triangle list's 1), colour, the points of a
    line strip, a line list (pairs) or a triangle list (triples) or a text's text, and whether
    it moves with its frame (``frame_locked``)."""

    ns: str
    id: int
    shape: Shape
    frame: str = ''
    frame_locked: bool = False
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w
    scale: Vec3 = (1.0, 1.0, 1.0)
    rgba: RGBA = (1.0, 1.0, 1.0, 1.0)
    points: tuple[Vec3, ...] = ()
    text: str = ''


def colour(k: int, alpha: float = 1.0) -> RGBA:
    """Vehicle ``k``'s palette colour (ten, cycling) with opacity ``alpha``."""
    r, g, b, _ = PALETTE[k % len(PALETTE)]
    return r, g, b, alpha


@dataclass(frozen=True)
class SceneConfig:
    """The fleet (names, leader first; offsets (N, 3) m), the leader's goal (None: no goal
    slots), sizes in metres, the true world (its obstacles that are not charted static ones
    are drawn from it; empty: none), the sonar every vehicle carries with each vehicle's
    sonar frame (None: no cones), whether the vehicles navigate (believed hulls and belief
    ellipsoids) and the USBL station's position in map_ned [m] (None: none) and largest slant
    range [m] (0: no ring). Validated at construction: a bad value raises
    :class:`ParameterError` naming the parameter."""

    names: tuple[str, ...]
    offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    goal: Vec3 | None = None
    safety_distance: float = 5.0
    goal_tolerance: float = 2.0
    hull_length: float = 4.215
    hull_diameter: float = 0.81
    label_height: float = 2.0
    line_width: float = 0.4
    slot_diameter: float = 1.0
    world: World = field(default_factory=World)
    sonar: SonarSpec | None = None
    sonar_frames: tuple[str, ...] = ()
    navigation: bool = False
    usbl_position: Vec3 | None = None
    usbl_max_range: float = 0.0
    station_diameter: float = 3.0
    #: Indices in ``world`` of the obstacles drawn from it (all but the charted static ones),
    #: and of those among them that change between whole scenes (moving or popping up).
    drawn: tuple[int, ...] = field(init=False, default=())
    changing: tuple[int, ...] = field(init=False, default=())
    #: The sonar cone's fan and outline points (:func:`cone_geometry`), built once: a whole
    #: scene would otherwise spend most of its time on them.
    cone_points: tuple[tuple[Vec3, ...], tuple[Vec3, ...]] = field(init=False,
                                                                  default=((), ()))
    #: The USBL range ring's points (:func:`ring_points`), built once.
    ring: tuple[Vec3, ...] = field(init=False, default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, 'names', name_list('vehicles', list(self.names)))
        n = len(self.names)
        offsets = np.asarray(self.offsets, dtype=float)
        if offsets.size == 0:
            offsets = np.zeros((n, 3))
        if offsets.size != 3 * n or not np.all(np.isfinite(offsets)):
            raise ParameterError('offsets', f'must be 3 finite numbers per vehicle ({3 * n})',
                                 offsets.ravel().tolist())
        offsets = offsets.reshape(n, 3)
        if np.any(offsets[0] != 0):
            raise ParameterError('offsets', 'the leader (first vehicle) has offset [0, 0, 0]',
                                 offsets[0].tolist())
        object.__setattr__(self, 'offsets', offsets)
        if self.goal is not None and (len(self.goal) != 3
                                      or not all(math.isfinite(v) for v in self.goal)):
            raise ParameterError('goal', 'must be 3 finite numbers (or empty)', self.goal)
        non_negative('safety_distance', self.safety_distance)
        for key in ('goal_tolerance', 'hull_length', 'hull_diameter', 'label_height',
                    'line_width', 'slot_diameter'):
            positive(key, getattr(self, key))
        if not isinstance(self.world, World):
            raise ParameterError('world', 'must be an auv_common.world.World', self.world)
        object.__setattr__(self, 'sonar_frames', tuple(self.sonar_frames))
        if self.sonar is not None and len(self.sonar_frames) != n:
            raise ParameterError('sonar_frames', f'must name one frame per vehicle ({n})',
                                 list(self.sonar_frames))
        obs = self.world.obstacles
        drawn = tuple(i for i, o in enumerate(obs) if not o.charted_static)
        object.__setattr__(self, 'drawn', drawn)
        object.__setattr__(self, 'changing', tuple(
            i for i in drawn if obs[i].moving or obs[i].appear_at is not None))
        if self.sonar is not None:
            fan, edges = cone_geometry(self.sonar)
            object.__setattr__(self, 'cone_points', (tuple(_v3(q) for q in fan),
                                                     tuple(_v3(q) for q in edges)))
        object.__setattr__(self, 'navigation', bool(self.navigation))
        if self.usbl_position is not None:
            p = tuple(self.usbl_position)
            if len(p) != 3 or not all(math.isfinite(v) for v in p):
                raise ParameterError('usbl_position', 'must be 3 finite numbers (or none)',
                                     list(p))
            object.__setattr__(self, 'usbl_position', _v3(p))
        non_negative('usbl_max_range', self.usbl_max_range)
        positive('station_diameter', self.station_diameter)
        if self.usbl_position is not None and self.usbl_max_range > 0:
            object.__setattr__(self, 'ring', tuple(
                _v3(q) for q in ring_points(self.usbl_position, self.usbl_max_range)))


@dataclass(frozen=True)
class Pose:
    """A vehicle's position in map_ned [m] and heading psi [rad]."""

    position: Vec3
    yaw: float


@dataclass(frozen=True)
class Belief:
    """What a vehicle believes of its position: the estimate in map_ned [m] and the upper
    triangle (xx, xy, xz, yy, yz, zz) of its covariance [m^2]."""

    position: Vec3
    covariance: tuple[float, float, float, float, float, float]


def _v3(p) -> Vec3:
    return float(p[0]), float(p[1]), float(p[2])


def hull(k: int, cfg: SceneConfig) -> MarkerSpec:
    """Vehicle k's hull in its true body frame: x forward, centred on the origin."""
    d = cfg.hull_diameter
    return MarkerSpec('hulls', k, Shape.ARROW, frame=truth_frame(body_frame(cfg.names[k])),
                      frame_locked=True,
                      position=(-0.5 * cfg.hull_length, 0.0, 0.0),
                      scale=(cfg.hull_length, d, 1.5 * d), rgba=colour(k))


def belief_hull(k: int, cfg: SceneConfig) -> MarkerSpec:
    """Vehicle k's hull where it believes it is: the hull's arrow, translucent (ns
    ``belief_hulls``), in the believed body frame ``<ns>/base_link_frd``, frame-locked."""
    d = cfg.hull_diameter
    return MarkerSpec('belief_hulls', k, Shape.ARROW, frame=body_frame(cfg.names[k]),
                      frame_locked=True,
                      position=(-0.5 * cfg.hull_length, 0.0, 0.0),
                      scale=(cfg.hull_length, d, 1.5 * d), rgba=colour(k, GHOST_ALPHA))


def label(k: int, cfg: SceneConfig, version: int = 0) -> MarkerSpec:
    """Vehicle k's name above it, in its body frame (z down: above is z < 0), with the
    version of the path it flies once it has re-planned (``version`` > 0)."""
    h = cfg.label_height
    text = cfg.names[k] + (f' (path v{version})' if version else '')
    return MarkerSpec('labels', k, Shape.TEXT, frame=truth_frame(body_frame(cfg.names[k])),
                      frame_locked=True,
                      position=(0.0, 0.0, -(cfg.hull_diameter + h)), scale=(h, h, h),
                      rgba=(1.0, 1.0, 1.0, 1.0), text=text)


def sphere(ns: str, k: int, center, diameter: float, rgba: RGBA) -> MarkerSpec:
    """A sphere marker in the world frame: ``center`` (3,) [m], ``diameter`` [m]."""
    return MarkerSpec(ns, k, Shape.SPHERE, position=_v3(center),
                      scale=(diameter, diameter, diameter), rgba=rgba)


def goal_slots(cfg: SceneConfig) -> list[MarkerSpec]:
    """A sphere of radius ``goal_tolerance`` at each vehicle's goal slot; none without a goal."""
    if cfg.goal is None:
        return []
    d = 2.0 * cfg.goal_tolerance
    return [sphere('goal_slots', k, np.add(cfg.goal, cfg.offsets[k]), d, colour(k, 0.3))
            for k in range(len(cfg.names))]


def slots(cfg: SceneConfig, leader: Pose | None) -> list[MarkerSpec]:
    """Where each follower should be now: the leader's position plus its offset."""
    if leader is None:
        return []
    return [sphere('slots', k, np.add(leader.position, cfg.offsets[k] - cfg.offsets[0]),
                   cfg.slot_diameter, colour(k, 0.5)) for k in range(1, len(cfg.names))]


def path_line(k: int, points, cfg: SceneConfig) -> MarkerSpec:
    """Vehicle ``k``'s planned path, ``points`` (M, 3) [m], as a line strip."""
    pts = tuple(_v3(p) for p in np.reshape(points, (-1, 3)))
    return MarkerSpec('paths', k, Shape.LINE_STRIP, scale=(cfg.line_width, 0.0, 0.0),
                      rgba=colour(k, 0.8), points=pts)


def obstacles(centers, radii, cfg: SceneConfig) -> list[MarkerSpec]:
    """Each sphere (radius r) and its safety shell (radius r + safety_distance)."""
    centers, radii = np.reshape(centers, (-1, 3)), np.ravel(radii)
    out = [sphere('obstacles', i, c, 2.0 * r, OBSTACLE_RGBA)
           for i, (c, r) in enumerate(zip(centers, radii, strict=True))]
    if cfg.safety_distance > 0:
        out += [sphere('safety', i, c, 2.0 * (r + cfg.safety_distance), SHELL_RGBA)
                for i, (c, r) in enumerate(zip(centers, radii, strict=True))]
    return out


def world_obstacles(cfg: SceneConfig, t: float, *, changing_only: bool = False
                    ) -> list[MarkerSpec]:
    """The world's obstacles that are not charted static ones, present at ``t`` [s], each
    where it is then: a sphere (ns ``world``, id its index in the world; charted:
    :data:`OBSTACLE_RGBA`, uncharted: :data:`UNCHARTED_RGBA`) and, with a safety distance,
    its shell (ns ``world_safety``). ``changing_only``: only those that move or pop up (what
    changes between whole scenes)."""
    index = cfg.changing if changing_only else cfg.drawn
    if not index:
        return []
    obs = cfg.world.obstacles
    here = [i for i in index if (at := obs[i].appear_at) is None or t >= at]
    # only a moving obstacle's centre needs working out (the one costly call here)
    centers = {i: obs[i].center_at(t)[0] if obs[i].moving else obs[i].points[0] for i in here}
    out = [sphere('world', i, centers[i], 2.0 * obs[i].radius,
                  OBSTACLE_RGBA if obs[i].known else UNCHARTED_RGBA) for i in here]
    if cfg.safety_distance > 0:
        out += [sphere('world_safety', i, centers[i],
                       2.0 * (obs[i].radius + cfg.safety_distance), SHELL_RGBA) for i in here]
    return out


def cone_geometry(spec: SonarSpec) -> tuple[np.ndarray, np.ndarray]:
    """A sonar cone in its frame (x forward, y starboard, z down; auv_sim.sonar), in metres.

    Returns
    -------
    fan : (3 S, 3) ndarray
        Triangles (origin, two points at ``range``) of the cone's horizontal plane, S of them
        across the horizontal opening, each at most :data:`CONE_STEP_DEG` wide.
    edges : (2 E, 3) ndarray
        Segments (pairs of points) of the cone's outline: the four corner rays from the
        origin, the upper and lower arcs at ``range``, and the arcs that close the far face at
        either side of the horizontal opening.
    """
    h, v = np.radians(spec.fov_deg[0]), np.radians(spec.fov_deg[1])
    step = np.radians(CONE_STEP_DEG)
    az = np.linspace(-h / 2, h / 2, max(2, math.ceil(h / step)) + 1)
    el = np.linspace(-v / 2, v / 2, max(2, math.ceil(v / step)) + 1)

    def at(a, e):
        a, e = np.broadcast_arrays(np.asarray(a, float), np.asarray(e, float))
        return spec.range_m * np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a),
                                        np.sin(e)], axis=-1)

    rim = at(az, 0.0)                                               # (S + 1, 3)
    origin = np.zeros((len(az) - 1, 3))
    fan = np.stack([origin, rim[:-1], rim[1:]], axis=1).reshape(-1, 3)
    corners = at([-h / 2, h / 2, -h / 2, h / 2], [-v / 2, -v / 2, v / 2, v / 2])
    rays = np.stack([np.zeros((4, 3)), corners], axis=1)
    arcs = [at(az, -v / 2), at(az, v / 2), at(-h / 2, el), at(h / 2, el)]
    segments = [np.stack([a[:-1], a[1:]], axis=1) for a in arcs]
    edges = np.concatenate([rays, *segments]).reshape(-1, 3)
    return fan, edges


def sonar_cone(k: int, cfg: SceneConfig) -> list[MarkerSpec]:
    """Vehicle ``k``'s sonar cone in its sonar frame, frame-locked: the fan (ns ``sonar``,
    a triangle list) and the outline (ns ``sonar_edges``, a line list), in its colour; none
    without a sonar."""
    if cfg.sonar is None:
        return []
    fan, edges = cfg.cone_points
    frame = cfg.sonar_frames[k]
    return [MarkerSpec('sonar', k, Shape.TRIANGLE_LIST, frame=frame, frame_locked=True,
                       rgba=colour(k, CONE_FAN_ALPHA), points=fan),
            MarkerSpec('sonar_edges', k, Shape.LINE_LIST, frame=frame, frame_locked=True,
                       scale=(0.5 * cfg.line_width, 0.0, 0.0), rgba=colour(k, CONE_EDGE_ALPHA),
                       points=edges)]


def _quaternion_map() -> np.ndarray:
    """(9, 16): a flattened rotation matrix times it is Bar-Itzhack's symmetric 4 x 4 matrix K
    (flattened), whose eigenvector of the largest eigenvalue is the quaternion (x, y, z, w)."""
    # K's entries as (sign, row, col) terms of R, divided by 3
    terms = {(0, 0): '+00 -11 -22', (0, 1): '+10 +01', (0, 2): '+20 +02', (0, 3): '+21 -12',
             (1, 1): '+11 -00 -22', (1, 2): '+21 +12', (1, 3): '+02 -20',
             (2, 2): '+22 -00 -11', (2, 3): '+10 -01', (3, 3): '+00 +11 +22'}
    w = np.zeros((9, 4, 4))
    for (a, b), text in terms.items():
        for term in text.split():
            i, j = int(term[1]), int(term[2])
            w[3 * i + j, a, b] = w[3 * i + j, b, a] = (1.0 if term[0] == '+' else -1.0) / 3.0
    return w.reshape(9, 16)


_K = _quaternion_map()
#: Where each entry of a 3 x 3 symmetric matrix sits in its upper triangle (xx xy xz yy yz zz).
_UPPER = [0, 1, 2, 1, 3, 4, 2, 4, 5]


def quaternions_from_matrices(rotations) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices.

    Parameters
    ----------
    rotations : array_like
        (..., 3, 3) proper rotation matrices (orthonormal, determinant +1).

    Returns
    -------
    numpy.ndarray
        (..., 4) quaternions with w >= 0: the eigenvector of the largest eigenvalue of
        Bar-Itzhack's matrix K (one small eigen-decomposition per matrix, and no branch on
        which component is largest).
    """
    R = np.asarray(rotations, dtype=float)
    k = (R.reshape(-1, 9) @ _K).reshape(-1, 4, 4)
    q = np.linalg.eigh(k)[1][..., -1]
    q = np.where(q[:, 3:] < 0, -q, q)
    return q.reshape(*R.shape[:-2], 4)


def covariance_ellipsoids(upper, n_sigma: float = N_SIGMA) -> tuple[np.ndarray, np.ndarray]:
    """The n-sigma ellipsoids of position covariances, as a sphere marker draws them.

    Parameters
    ----------
    upper : array_like
        (V, 6) upper triangles (xx, xy, xz, yy, yz, zz) of covariances [m^2].
    n_sigma : float
        Standard deviations along each principal axis.

    Returns
    -------
    diameters : (V, 3) ndarray
        Full axis lengths 2 n_sigma sqrt(eigenvalue) [m], smallest first (a negative
        eigenvalue of rounding counts as 0).
    orientations : (V, 4) ndarray
        Quaternions (x, y, z, w) turning the marker's x, y, z axes onto the eigenvectors.
    """
    cov = np.asarray(upper, dtype=float).reshape(-1, 6)[:, _UPPER].reshape(-1, 3, 3)
    values, vectors = np.linalg.eigh(cov)
    # eigh's vectors may form a left-handed frame: turn the last axis round
    vectors[..., 2] *= np.sign(np.linalg.det(vectors))[..., None]
    diameters = 2.0 * n_sigma * np.sqrt(np.clip(values, 0.0, None))
    return diameters, quaternions_from_matrices(vectors)


def belief_ellipsoids(cfg: SceneConfig, beliefs: Mapping[int, Belief]) -> list[MarkerSpec]:
    """The 3-sigma ellipsoid of each belief's position (ns ``belief_ellipsoids``, id the
    vehicle), a translucent sphere marker in the world frame at the believed position, in the
    vehicle's colour; none without navigation, or for a covariance that is not finite or is
    zero (a belief that claims to be exact)."""
    if not cfg.navigation:
        return []
    keys = [k for k in sorted(beliefs)
            if all(math.isfinite(c) for c in beliefs[k].covariance)
            and any(beliefs[k].covariance)]
    if not keys:
        return []
    diameters, quats = covariance_ellipsoids([beliefs[k].covariance for k in keys])
    return [MarkerSpec('belief_ellipsoids', k, Shape.SPHERE, position=beliefs[k].position,
                       orientation=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                       scale=_v3(d), rgba=colour(k, ELLIPSOID_ALPHA))
            for k, d, q in zip(keys, diameters, quats, strict=True)]


def ring_points(center, radius: float, n: int = RING_SEGMENTS) -> np.ndarray:
    """(n + 1, 3) points [m] of a closed circle of ``radius`` [m] about ``center``'s x, y at
    the surface (z = 0 of map_ned)."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a),
                     np.zeros_like(a)], axis=-1)


def usbl_station(cfg: SceneConfig) -> list[MarkerSpec]:
    """The USBL station: a sphere at its position and a label above it (ns ``usbl``, ids 0,
    1) and, with a range, the ring of ``usbl_max_range`` at the surface around it (ns
    ``usbl_range``, a translucent line strip); none without a station."""
    if cfg.usbl_position is None:
        return []
    x, y, z = cfg.usbl_position
    d, h = cfg.station_diameter, cfg.label_height
    out = [MarkerSpec('usbl', 0, Shape.SPHERE, position=(x, y, z), scale=(d, d, d),
                      rgba=USBL_RGBA),
           MarkerSpec('usbl', 1, Shape.TEXT, position=(x, y, z - d - h), scale=(h, h, h),
                      rgba=(1.0, 1.0, 1.0, 1.0), text='USBL')]
    if cfg.ring:
        # a line of the scene's width would vanish on a ring a kilometre across
        width = max(cfg.line_width, 0.002 * cfg.usbl_max_range)
        r, g, b, _ = USBL_RGBA
        out.append(MarkerSpec('usbl_range', 0, Shape.LINE_STRIP, scale=(width, 0.0, 0.0),
                              rgba=(r, g, b, RING_ALPHA), points=cfg.ring))
    return out


def scene_markers(cfg: SceneConfig, poses: Mapping[int, Pose], paths: Mapping[int, object],
                  spheres: tuple[object, object] | None, t: float = 0.0,
                  beliefs: Mapping[int, Belief] | None = None,
                  versions: Mapping[int, int] | None = None) -> list[MarkerSpec]:
    """Every marker of the scene at time ``t`` [s]: ``poses`` and ``paths`` ((M, 3)
    waypoints) by vehicle index (those known so far; a hull, a label and a sonar cone are
    drawn for each vehicle with a pose, whose body frame is then in the frame tree),
    ``spheres`` the charted static obstacles' (centres (K, 3), radii (K,)), then the world's
    other obstacles where they are at ``t``; with navigation, each vehicle of ``beliefs``
    (by index) its believed hull and belief ellipsoid, then the USBL station; ``versions``:
    the path version each vehicle flies (its label names one > 0). Without a world,
    a sonar, navigation or a station in ``cfg`` the markers are those of a frozen world's
    scene, in the same order."""
    out: list[MarkerSpec] = []
    for k in sorted(poses):
        out += [hull(k, cfg), label(k, cfg, (versions or {}).get(k, 0))]
    out += goal_slots(cfg)
    out += slots(cfg, poses.get(0))
    out += [path_line(k, paths[k], cfg) for k in sorted(paths)]
    if spheres is not None:
        out += obstacles(*spheres, cfg)
    out += world_obstacles(cfg, t)
    for k in sorted(poses):
        out += sonar_cone(k, cfg)
    if cfg.navigation and beliefs:
        out += [belief_hull(k, cfg) for k in sorted(beliefs)]
        out += belief_ellipsoids(cfg, beliefs)
    out += usbl_station(cfg)
    return out


def moving_markers(cfg: SceneConfig, leader: Pose | None, t: float,
                   beliefs: Mapping[int, Belief] | None = None) -> list[MarkerSpec]:
    """What moves at time ``t`` [s] without ``/tf``, for the scenes between whole ones (ADD:
    each replaces its namesake): the current slots, the world's obstacles that move or pop
    up, present at ``t`` (an obstacle never vanishes, so nothing is deleted), and with
    navigation the belief ellipsoids of ``beliefs``."""
    out = slots(cfg, leader) + world_obstacles(cfg, t, changing_only=True)
    if beliefs:
        out += belief_ellipsoids(cfg, beliefs)
    return out


# --------------------------------------------------------------------------- numbers


def formation_errors(positions, offsets) -> np.ndarray:
    """(N - 1,) ``|(p_i - p_0) - (o_i - o_0)|`` [m] for followers i = 1..N-1, from (N, 3)
    positions of one stamp (NaN rows: unknown, giving NaN) and (N, 3) offsets."""
    p, o = np.asarray(positions, dtype=float), np.asarray(offsets, dtype=float)
    return np.linalg.norm((p[1:] - p[0]) - (o[1:] - o[0]), axis=1)


def links(names: Sequence[str]) -> list[tuple[str, str]]:
    """Every directed link (a, b), a != b, sender-major in fleet order: for auv0..auv2,
    auv0->auv1, auv0->auv2, auv1->auv0, auv1->auv2, auv2->auv0, auv2->auv1."""
    return [(a, b) for a in names for b in names if a != b]


def link_of(status_name: str) -> tuple[str, str] | None:
    """('a', 'b') of a status named 'comms: a -> b', else None."""
    if not status_name.startswith(LINK_PREFIX) or ' -> ' not in status_name:
        return None
    a, b = status_name[len(LINK_PREFIX):].split(' -> ', 1)
    return a.strip(), b.strip()


def _number(text: str | None) -> float:
    try:
        return float(text) if text is not None else math.nan
    except ValueError:
        return math.nan


def link_table(names: Sequence[str], statuses: Mapping[str, Mapping[str, str]]) -> list[float]:
    """The link statistics as numbers: for each link of :func:`links`, the values of
    :data:`LINK_FIELDS` (NaN for a link the statuses do not have, or a value not a number)."""
    by_link = {link: values for name, values in statuses.items()
               if (link := link_of(name)) is not None}
    out: list[float] = []
    for link in links(names):
        values = by_link.get(link, {})
        row = [_number(values.get(f)) for f in LINK_FIELDS[:-1]]
        sent, delivered = row[0], row[1]
        row.append(delivered / sent if sent > 0 else math.nan)
        out += row
    return out


class History(Generic[T]):
    """A vehicle's newest values by stamp [ns], at most ``keep`` of them."""

    def __init__(self, keep: int = 200):
        self.keep = keep
        self.values: dict[int, T] = {}

    def add(self, stamp: int, value: T) -> None:
        """Keep ``value`` at ``stamp`` [ns]; beyond ``keep`` values, the oldest is dropped."""
        self.values[stamp] = value
        if len(self.values) > self.keep:      # stamps come in order: the first is the oldest
            del self.values[next(iter(self.values))]

    @property
    def newest(self) -> int | None:
        """The newest stamp held [ns], or None if there is none."""
        return max(self.values) if self.values else None


def newest_common(histories: Sequence[History[T]], stale_ns: int) -> tuple[int | None, list[bool]]:
    """The newest stamp every live history has, and which histories are live: those whose
    newest stamp is within ``stale_ns`` of the newest of all (a vehicle that stopped reporting
    is left out, so the others go on). (None, ...) if there is no such stamp."""
    newest = [h.newest for h in histories]
    known = [t for t in newest if t is not None]
    if not known:
        return None, [False] * len(histories)
    top = max(known)
    live = [t is not None and top - t <= stale_ns for t in newest]
    common = set.intersection(*(set(h.values) for h, ok in zip(histories, live, strict=True)
                                if ok))
    return (max(common) if common else None), live
