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
  ``r + safety_distance`` (the clearance l_min the plan keeps).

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


class Shape(IntEnum):
    """Marker types, numbered as visualization_msgs/Marker numbers them."""

    ARROW = 0
    SPHERE = 2
    LINE_STRIP = 4
    TEXT = 9  # TEXT_VIEW_FACING


@dataclass(frozen=True)
class MarkerSpec:
    """One marker: namespace and id (unique together), shape, pose in ``frame`` ('': the world
    frame), scale (m; an arrow's is length, shaft and head diameter; a sphere's its diameters;
    a line strip's x its width; a text's z its height), colour, a line strip's points or a
    text's text, and whether it moves with its frame (``frame_locked``)."""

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
    slots), and sizes in metres. Validated at construction: a bad value raises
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


@dataclass(frozen=True)
class Pose:
    """A vehicle's position in map_ned [m] and heading psi [rad]."""

    position: Vec3
    yaw: float


def _v3(p) -> Vec3:
    return float(p[0]), float(p[1]), float(p[2])


def hull(k: int, cfg: SceneConfig) -> MarkerSpec:
    """Vehicle k's hull in its body frame: x forward, centred on the origin."""
    d = cfg.hull_diameter
    return MarkerSpec('hulls', k, Shape.ARROW, frame=truth_frame(body_frame(cfg.names[k])),
                      frame_locked=True,
                      position=(-0.5 * cfg.hull_length, 0.0, 0.0),
                      scale=(cfg.hull_length, d, 1.5 * d), rgba=colour(k))


def label(k: int, cfg: SceneConfig) -> MarkerSpec:
    """Vehicle k's name above it, in its body frame (z down: above is z < 0)."""
    h = cfg.label_height
    return MarkerSpec('labels', k, Shape.TEXT, frame=truth_frame(body_frame(cfg.names[k])),
                      frame_locked=True,
                      position=(0.0, 0.0, -(cfg.hull_diameter + h)), scale=(h, h, h),
                      rgba=(1.0, 1.0, 1.0, 1.0), text=cfg.names[k])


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


def scene_markers(cfg: SceneConfig, poses: Mapping[int, Pose], paths: Mapping[int, object],
                  spheres: tuple[object, object] | None) -> list[MarkerSpec]:
    """Every marker of the scene: ``poses`` and ``paths`` ((M, 3) waypoints) by vehicle
    index (those known so far; a hull is drawn for each vehicle with a pose, whose body frame
    is then in the frame tree), ``spheres`` the obstacles' (centres (K, 3), radii (K,))."""
    out: list[MarkerSpec] = []
    for k in sorted(poses):
        out += [hull(k, cfg), label(k, cfg)]
    out += goal_slots(cfg)
    out += slots(cfg, poses.get(0))
    out += [path_line(k, paths[k], cfg) for k in sorted(paths)]
    if spheres is not None:
        out += obstacles(*spheres, cfg)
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
