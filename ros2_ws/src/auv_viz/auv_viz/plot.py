"""``auv-plot``: the paper's figures from a recording alone (matplotlib, Agg, PNG).

    auv-plot BAG [--out DIR] [--format png|pdf|svg] [--dpi N]

Figures (file names in ``DIR``, default ``<BAG>-figures``); every axis names its unit and,
for positions, its frame (``map_ned``: x, y horizontal, z depth, positive down):

- ``paths_3d.png``, ``paths_top.png`` (paper Figs 12-13): planned paths (``/<ns>/path``, thin,
  dashed, drawn on top) and flown tracks (the truth, ``/<ns>/ground_truth/odom``, or
  ``/<ns>/odom`` in a bag without it; wide and light underneath, so both show where they
  coincide) among the obstacle spheres of ``/obstacles``; the z axis is
  inverted so down is down. The top view draws each sphere as the disc it projects to
  (radius r, labelled with its centre depth) inside its safety shell (r + l_min, dashed; l_min
  read from the shells of ``/scene``, none without it), tracks above both, and gives the
  smallest 3D clearance of the flown tracks: a track crossing a disc passes above or below.
- ``tracking_error.png`` (Figs 14-15): x, y, z tracking errors (position minus reference
  position, in ``map_ned``) against time per vehicle, from ``/<ns>/control/error`` (JointState
  names x, y, z, yaw; position = error).
- ``yaw.png`` (Fig 16): yaw from odometry (wide, light) with the reference yaw
  (``/<ns>/reference``, dashed, on top), and the wrapped yaw error from ``control/error``.
- ``formation_error.png``: for each follower i, ``|(p_i(t) - p_L(t)) - d_i|`` with ``d_i`` the
  desired offset to the leader, taken as the difference of the planned paths' final points
  (``path_i[-1] - path_L[-1]``: the goal slots). The leader is the first vehicle namespace in
  natural order (``auv0``), as in the mission contract (K = 0 leads). Positions are joined on
  their header stamps (lockstep: the same step k for every vehicle). The formation phase is
  shaded and a dashed line marks where the mission summary counts the error from
  (``counted_from_s``, :func:`formation_start`: the last follower's join time on the paths
  plus ``metrics.SETTLE_S``, or a planned loss of ``/lockstep/lost`` if earlier); losses are
  dotted lines. When the approach's errors dwarf the counted ones, a second panel shows the
  counted part at its own scale.
- ``link_stats.png``: one panel per directed link of ``/comms/stats`` (one status
  ``comms: a -> b`` per link, cumulative values delivered/dropped/out_of_range), a row per
  sender, shared axes: the shares of the packets sent over a sliding window (about ten packets
  of a link) that were delivered, dropped or out of range, and the link's totals in its title.
- ``clearance.png``: each vehicle's distance from its flown track to the nearest surface of
  the true world at each stamp (:meth:`auv_common.world.World.nearest`: a moving obstacle
  where it is then, a pop-up only once present), with l_min (dashed) and contact (0 m); each
  vehicle's smallest clearance is marked with the obstacle it was measured to. The true world
  is the one the scene latched on ``/scene/world``; a bag without it (a scene given no world)
  is measured against the static spheres of ``/obstacles``, which the title then says. When
  the far clearances hide l_min, a second panel shows the band up to a few l_min.
- ``world_tracks.png``: with ``/<ns>/world/tracks`` (a sonar mission), a top view of the true
  obstacles' centre trajectories over the recording (``/scene/world``; a disc of the radius
  where each ends, uncharted ones in magenta) against each vehicle's own track estimates
  (confirmed: dots in the vehicle's colour; tentative: faint), and, in the title, the median
  distance of the confirmed estimates to the nearest true centre at their stamp. Heard tracks
  (``heard/<sender>``) are the sender's own estimates again and are not drawn.
- ``navigation.png``: with vehicles that navigate (a belief of their own: ``/<ns>/odom`` differs
  from ``/<ns>/ground_truth/odom`` or carries a position covariance), the navigation error
  ``|p_believed - p_true|`` against time per vehicle (a line each) under the filter's bound
  ``3 sqrt(trace P)`` (shaded), P the position block of ``odom``'s pose covariance: trace P is
  the squared error the filter expects, so the bound holds the norm whatever the ellipsoid's
  shape, where the largest eigenvalue would bound only the worst axis. Each USBL fix of
  ``/<ns>/usbl/fix`` is marked at its measurement time (its stamp; a triangle, or a grey cross
  for one out of range or lost, covariance[0] = -1); the legend gives each vehicle's RMS and
  largest error and its consistency (auv_viz.navmetrics). Below, a top view of each vehicle's
  believed track (dashed) against its true one (wide, light), with the fixes and the USBL
  station of ``/scene``. A bag whose vehicles believe the truth draws no such figure.

Progress (``reading BAG (N messages)...``, ``drawing yaw.png (4/6)``) goes to stderr; stdout
carries only the paths of the figures written.

A figure whose topics are missing is skipped with a note. Messages are read with auv_bag (every
chunk's CRC checked) and deserialised with rosbags' Jazzy typestore; times are header stamps
(simulated seconds).

Exit status: 0 the figures were drawn; 2 a bag that is missing, cut short, damaged or not a bag
(nothing is drawn), or a figure folder that cannot be written: one line on stderr naming the file
and the problem. ``auv-bag recover BAG`` keeps what is sound of a damaged bag.
"""

from __future__ import annotations

import argparse
import functools
import re
import struct
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auv_bag import BagError, BagMessage, bag_info, read_messages
from auv_common.cli import pipe_safe
from auv_common.frames import TRUTH_TOPIC, WORLD_FRAME
from auv_common.geometry import yaw_from_quaternion
from auv_common.stop import interruptible
from auv_common.world import Obstacle, World, world_from_parameters
from auv_viz import metrics, navmetrics

ODOM = re.compile(r'^/(?P<ns>[^/]+)/(ground_truth/)?odom$')
NS_TOPICS = ('odom', 'path', 'control/error', 'reference')
BELIEF, FIX = 'belief', 'usbl/fix'
LOST = '/lockstep/lost'
#: The true world the scene latches (auv_viz.scene_node) and each world model's tracks.
WORLD_TOPIC = '/scene/world'
TRACKS = 'world/tracks'


def natural_key(name: str):
    """Sort key that orders ``auv2`` before ``auv10`` (digit runs compare as integers)."""
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', name)]


@dataclass
class Vehicle:
    """Time series of one vehicle; times in s (header stamps), positions in m, angles in rad."""

    name: str
    path: np.ndarray | None = None  # (P, 3)
    path_t: np.ndarray | None = None  # (P,): the poses' stamps, the path's nominal times
    odom_t: np.ndarray | None = None  # (N,)
    odom_stamp_ns: np.ndarray | None = None  # (N,) int
    odom_p: np.ndarray | None = None  # (N, 3)
    odom_yaw: np.ndarray | None = None  # (N,)
    err_t: np.ndarray | None = None
    err: np.ndarray | None = None  # (M, 4): x, y, z, yaw
    ref_t: np.ndarray | None = None
    ref_yaw: np.ndarray | None = None
    # what the vehicle believed, when it is not the truth (/<ns>/odom beside ground_truth)
    belief_stamp_ns: np.ndarray | None = None  # (B,) int
    belief_p: np.ndarray | None = None  # (B, 3)
    belief_cov: np.ndarray | None = None  # (B, 3, 3) position covariance [m^2]
    # /<ns>/usbl/fix: measurement times [s], positions (F, 3), and whether each holds a fix
    fix_t: np.ndarray | None = None
    fix_p: np.ndarray | None = None
    fix_ok: np.ndarray | None = None

    @property
    def navigates(self) -> bool:
        """Whether the vehicle had a belief of its own (read by :func:`load_series`)."""
        return self.belief_p is not None


@dataclass
class Tracks:
    """One vehicle's ``world/tracks``, a row per track per message.

    Attributes
    ----------
    t : (K,) ndarray
        Stamp of the message [s].
    center : (K, 3) ndarray
        Estimated centre [m, map_ned].
    radius : (K,) ndarray
        Estimated radius [m].
    kind : (K,) ndarray of str
        ``confirmed``, ``tentative`` (own tracks) or ``heard`` (a neighbour's).
    """

    t: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    kind: np.ndarray


@dataclass
class MissionSeries:
    """Everything the figures need, from one bag."""

    vehicles: dict[str, Vehicle]
    obstacles: np.ndarray | None = None  # (O, 4): x, y, z, radius
    links: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # name -> t, values
    # /lockstep/lost: participant -> (time [s] from which it is gone, reason)
    lost: dict[str, tuple[float, str]] = field(default_factory=dict)
    # l_min [m], the safety shells' thickness (read from /scene's shells); None: not recorded
    safety_distance: float | None = None
    world: World | None = None  # the true world of /scene/world; None: not recorded
    tracks: dict[str, Tracks] = field(default_factory=dict)  # vehicle -> its world/tracks
    usbl: np.ndarray | None = None  # (3,) the USBL station of /scene [m]; None: not drawn

    @property
    def leader(self) -> str | None:
        """The leader: the first vehicle in natural order (``auv0``); None without vehicles."""
        return min(self.vehicles, key=natural_key) if self.vehicles else None


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@functools.cache
def _typestore():
    """rosbags' Jazzy typestore, made once: a store compiles each type's deserialiser on first
    use and keeps it, a new store compiles them all again."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def load_series(path: Path | str, progress=None) -> MissionSeries:
    """Deserialise the topics the figures use (rosbags typestore).

    Parameters
    ----------
    path
        The bag: a rosbag2 folder or one ``.mcap`` file.
    progress
        Called with one line of progress (``reading BAG (N messages)...``); None: silent.

    Returns
    -------
    MissionSeries
        What the figures need; BagError naming the file and the problem if the bag is missing,
        damaged or not a bag.
    """
    info = bag_info(path)  # a missing, cut or unlisted bag: BagError before anything is read
    if progress is not None:
        progress(f'reading {path} ({info.message_count} messages)...')
    names = sorted({m['ns'] for t in info.topics if (m := ODOM.match(t.name))} |
                   {t.name.split('/')[1] for t in info.topics
                    if t.name.endswith('/path') and t.name.count('/') == 2}, key=natural_key)
    vehicles = {n: Vehicle(n) for n in names}
    wanted = {f'/{n}/{s}': (n, s) for n in names for s in (*NS_TOPICS, TRACKS, FIX)}
    # the flown track is the truth where the bag has it (what the vehicle believed otherwise);
    # odom beside it is kept raw: only a belief that is not the truth's bytes is decoded
    topics = {t.name for t in info.topics}
    beliefs, compared = set(), set()
    for n in names:
        if f'/{n}/{TRUTH_TOPIC}' in topics:
            wanted[f'/{n}/odom'] = (n, BELIEF)
            wanted[f'/{n}/{TRUTH_TOPIC}'] = (n, 'odom')
            beliefs.add(f'/{n}/odom')
            compared |= {f'/{n}/odom', f'/{n}/{TRUTH_TOPIC}'}
    kept: dict[tuple[str, str], list[BagMessage]] = defaultdict(list)
    usbl = None
    store = _typestore()
    raw: dict[tuple[str, str], list] = defaultdict(list)
    obstacles = None
    links: dict[str, dict[str, list]] = {}
    lost_msgs: list = []
    safety = None
    world = None
    # Every message is read, not only the figures' topics: a chunk that fails its CRC refuses
    # the bag wherever it is (as in every bag tool), and a recording's chunks hold every topic
    # anyway. auv_bag's reader says which file and what, where rosbags' raises mid-iteration.
    total, marks = info.message_count, [75, 50, 25]
    for n, record in enumerate(read_messages(info.path, info=info), start=1):
        if progress is not None and marks and 100 * n >= marks[-1] * total:
            progress(f'read {marks.pop()} % ({n} of {total} messages)')
        topic = record.topic
        if topic == '/scene':
            if safety is None:  # the first whole scene says how thick the shells are
                msg = _deserialize(store, record, info.path)
                safety = _shell_thickness(msg)
                usbl = _station(msg) if usbl is None else usbl
            continue
        if topic in compared:
            kept[wanted[topic]].append(record)
            if topic in beliefs:
                continue
        if topic not in wanted and topic not in ('/obstacles', '/comms/stats', LOST,
                                                 WORLD_TOPIC):
            continue
        msg = _deserialize(store, record, info.path)
        if topic == WORLD_TOPIC:
            world = _world(msg, record, info.path)  # latched: the last one holds
        elif topic == '/obstacles':
            obstacles = _spheres(msg)  # latched: the last one holds
        elif topic == '/comms/stats':
            _add_stats(links, msg)
        elif topic == LOST:
            lost_msgs.append(msg)
        else:
            raw[wanted[topic]].append(msg)
    for (name, kind), msgs in raw.items():
        v = vehicles[name]
        if kind == 'path' and msgs:
            poses = msgs[-1].poses
            v.path = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                               for p in poses]).reshape(-1, 3)
            v.path_t = np.array([_stamp(p) for p in poses], dtype=float) * 1e-9
        elif kind == 'odom':
            v.odom_stamp_ns = np.array([_stamp(m) for m in msgs], dtype=np.int64)
            v.odom_t = v.odom_stamp_ns * 1e-9
            v.odom_p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                                  m.pose.pose.position.z] for m in msgs]).reshape(-1, 3)
            v.odom_yaw = np.array([yaw_from_quaternion(q.x, q.y, q.z, q.w)
                                   for q in (m.pose.pose.orientation for m in msgs)])
        elif kind == 'control/error':
            v.err_t = np.array([_stamp(m) for m in msgs]) * 1e-9
            v.err = np.array([_joint_values(m) for m in msgs]).reshape(-1, 4)
        elif kind == 'reference':
            pts = [(m, m.points[0].transforms[0].rotation) for m in msgs
                   if m.points and m.points[0].transforms]
            v.ref_t = np.array([_stamp(m) for m, _ in pts]) * 1e-9
            v.ref_yaw = np.array([yaw_from_quaternion(q.x, q.y, q.z, q.w) for _, q in pts])
    tracks = {name: _tracks(msgs) for (name, kind), msgs in raw.items() if kind == TRACKS}
    for name, v in vehicles.items():
        believed, true = kept.get((name, BELIEF), []), kept.get((name, 'odom'), [])
        # the same bytes: the belief is the truth
        if believed and [r.data for r in believed] != [r.data for r in true]:
            _add_belief(v, [_deserialize(store, r, info.path) for r in believed])
        fixes = raw.get((name, FIX))
        if fixes:
            v.fix_t = np.array([_stamp(m) for m in fixes], dtype=float) * 1e-9
            v.fix_p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                                 m.pose.pose.position.z] for m in fixes]).reshape(-1, 3)
            v.fix_ok = np.array([m.pose.covariance[0] >= 0 for m in fixes], dtype=bool)
    return MissionSeries(vehicles=vehicles, obstacles=obstacles,
                         links={k: {f: np.asarray(a) for f, a in d.items()}
                                for k, d in links.items()},
                         lost=_lost(lost_msgs, vehicles), safety_distance=safety,
                         world=world, tracks=tracks, usbl=usbl)


def _add_belief(v: Vehicle, msgs: list) -> None:
    """Keep ``msgs`` (``/<ns>/odom``) as ``v``'s belief if it is one of its own: a position
    covariance somewhere, or a position other than the truth's at a stamp both have."""
    stamps = np.array([_stamp(m) for m in msgs], dtype=np.int64)
    p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                  for m in msgs], dtype=float).reshape(-1, 3)
    cov = np.array([np.asarray(m.pose.covariance, dtype=float).reshape(6, 6)[:3, :3]
                    for m in msgs]).reshape(-1, 3, 3)
    differs = bool(np.any(cov != 0))
    if not differs and v.odom_stamp_ns is not None and v.odom_p is not None:
        _, i, j = np.intersect1d(stamps, v.odom_stamp_ns, return_indices=True)
        differs = bool(np.any(p[i] != v.odom_p[j]))
    if differs:
        v.belief_stamp_ns, v.belief_p, v.belief_cov = stamps, p, cov


def _station(msg) -> np.ndarray | None:
    """The USBL station's position of a scene (marker ``usbl`` 0, auv_viz.scene), or None."""
    for m in msg.markers:
        if m.ns == 'usbl' and m.id == 0 and m.action == 0:
            return np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
    return None


def _world(msg, record: BagMessage, bag: Path) -> World:
    """The world a ``/scene/world`` message encodes; BagError if it encodes none."""
    try:
        return world_from_parameters(np.asarray(msg.data, dtype=float))
    except ValueError as exc:
        raise BagError(bag, f'{record.topic} at {record.log_time / 1e9:.9f} s is not a world '
                       f'({exc})') from None


def _tracks(msgs: list) -> Tracks:
    """A vehicle's ``world/tracks`` messages as rows (each message replaces the last's
    tracks: a DELETEALL, then a sphere per track, every marker stamped with the ping); the
    kind from the marker's ``ns``."""
    SPHERE, ADD = 2, 0
    rows = [(_stamp(m) * 1e-9, m) for msg in msgs for m in msg.markers
            if m.type == SPHERE and m.action == ADD]
    return Tracks(
        t=np.array([t for t, _ in rows], dtype=float),
        center=np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                         for _, m in rows], dtype=float).reshape(-1, 3),
        radius=np.array([0.5 * m.scale.x for _, m in rows], dtype=float),
        kind=np.array(['heard' if m.ns.startswith('heard/') else m.ns.rpartition('/')[2]
                       for _, m in rows], dtype=str))


def _step_s(vehicles: dict[str, Vehicle]) -> float | None:
    """The lockstep period [s]: the median spacing of the odometry stamps (None without)."""
    for v in vehicles.values():
        if v.odom_t is not None and len(v.odom_t) > 1:
            return float(np.median(np.diff(v.odom_t)))
    return None


def _lost(msgs: list, vehicles: dict[str, Vehicle]) -> dict[str, tuple[float, str]]:
    """``/lockstep/lost`` (auv_common.lockstep): participant -> (time gone [s], reason).

    The time is ``step * dt``, the step from which it no longer delivers (a planned loss at
    ``t`` is step ``round(t / dt)``); the message's stamp when the step is unknown (-1).
    """
    dt = _step_s(vehicles)
    out: dict[str, tuple[float, str]] = {}
    for msg in msgs:  # transient-local history: each message lists every loss so far
        for st in msg.status:
            if st.name in out:
                continue
            values = {kv.key: kv.value for kv in st.values}
            try:
                step = int(values.get('step', '-1'))
            except ValueError:
                step = -1
            at = step * dt if step >= 0 and dt is not None else _stamp(msg) * 1e-9
            out[st.name] = (at, st.message)
    return out


def _shell_thickness(msg) -> float | None:
    """l_min from a scene (auv_viz.scene.obstacles): shell radius minus sphere radius, or 0 for
    a whole scene with obstacles but no shells; None if ``msg`` holds no obstacles."""
    spheres = {(m.ns, m.id): 0.5 * m.scale.x for m in msg.markers
               if m.ns in ('obstacles', 'world')}
    shells = {({'safety': 'obstacles'}.get(m.ns, 'world'), m.id): 0.5 * m.scale.x
              for m in msg.markers if m.ns in ('safety', 'world_safety')}
    if not spheres:
        return None
    both = [shells[i] - r for i, r in spheres.items() if i in shells]
    return float(np.median(both)) if both else 0.0


def _deserialize(store, m: BagMessage, bag: Path):
    """One message from its CDR bytes; BagError if they are not what its type says (a writer
    without CRCs, or a type whose definition changed)."""
    try:
        return store.deserialize_cdr(m.data, m.type)
    except (ValueError, TypeError, KeyError, IndexError, AssertionError, struct.error) as exc:
        raise BagError(bag, f'a {m.type} message on {m.topic} at {m.log_time / 1e9:.9f} s '
                       f'cannot be decoded ({str(exc).strip() or type(exc).__name__})') from None


def _joint_values(msg) -> list[float]:
    pos = dict(zip(msg.name, msg.position, strict=False))
    return [float(pos.get(k, np.nan)) for k in ('x', 'y', 'z', 'yaw')]


def _spheres(msg) -> np.ndarray:
    SPHERE, ADD = 2, 0
    rows = [[m.pose.position.x, m.pose.position.y, m.pose.position.z, 0.5 * m.scale.x]
            for m in msg.markers if m.type == SPHERE and m.action == ADD]
    return np.array(rows).reshape(-1, 4)


def _add_stats(links: dict, msg) -> None:
    t = _stamp(msg) * 1e-9
    for st in msg.status:
        if '->' not in st.name:
            continue  # 'comms: unknown senders' and the like
        vals = {kv.key: kv.value for kv in st.values}
        d = links.setdefault(st.name.removeprefix('comms: '), defaultdict(list))
        d['t'].append(t)
        for key in ('delivered', 'dropped', 'out_of_range'):
            try:
                d[key].append(float(vals.get(key, 'nan')))
            except ValueError:
                d[key].append(float('nan'))


def formation_error(series: MissionSeries) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Follower -> (t [s], |(p_i - p_L) - d_i| [m]) on the stamps both have (see docstring)."""
    lead = series.vehicles.get(series.leader) if series.leader else None
    if lead is None or lead.path is None or lead.odom_p is None or not len(lead.path):
        return {}
    assert lead.odom_stamp_ns is not None and lead.odom_t is not None
    index = {int(s): k for k, s in enumerate(lead.odom_stamp_ns)}
    out = {}
    for name, v in series.vehicles.items():
        if (name == lead.name or v.path is None or v.odom_p is None or v.odom_t is None
                or v.odom_stamp_ns is None or not len(v.path)):
            continue
        d = v.path[-1] - lead.path[-1]
        pairs = [(k, index[int(s)]) for k, s in enumerate(v.odom_stamp_ns) if int(s) in index]
        if not pairs:
            continue
        i, j = np.array(pairs).T
        # the launcher's summary uses the same definition (metrics.formation_errors)
        e = metrics.formation_errors(np.stack([lead.odom_p[j], v.odom_p[i]]),
                                     np.stack([np.zeros(3), d]))[1]
        out[name] = (v.odom_t[i], e)
    return out


def formation_start(series: MissionSeries) -> tuple[float, float]:
    """When the formation error starts to count, as the launcher's summary counts it.

    Parameters
    ----------
    series
        The recording's series.

    Returns
    -------
    formed_at : float
        The last follower's :func:`~auv_viz.metrics.join_time` (its path becomes the leader's
        translated by its offset, ``path_i[-1] - path_L[-1]``) plus
        :data:`~auv_viz.metrics.SETTLE_S` [s]; inf if one never joins.
    counted_from : float
        The earlier of ``formed_at`` and the first planned loss in ``/lockstep/lost``: the
        summary's ``counted_from_s`` (its other faults, thrust and hold, are not recorded).
    """
    lead = series.vehicles.get(series.leader) if series.leader else None
    names, paths, offsets = [], {}, []
    if lead is not None and lead.path is not None and len(lead.path):
        for name, v in series.vehicles.items():
            if v.path is None or not len(v.path) or v.path_t is None:
                continue
            names.append(name)
            paths[name] = (v.path, v.path_t)
            offsets.append(v.path[-1] - lead.path[-1])
        names.remove(lead.name)
        names.insert(0, lead.name)
        offsets.insert(0, offsets.pop(list(paths).index(lead.name)))
    formed = metrics.formed_at(paths, names, np.array(offsets).reshape(-1, 3))
    planned = [at for at, why in series.lost.values() if why == 'planned loss']
    return formed, min(planned, default=formed)


def true_world(series: MissionSeries) -> tuple[World | None, bool]:
    """The world the clearance is measured against.

    Returns
    -------
    world : World or None
        The recorded truth (``/scene/world``); else the static spheres of ``/obstacles``; None
        with neither.
    recorded : bool
        True when ``world`` is the recorded truth.
    """
    if series.world is not None:
        return series.world, True
    if series.obstacles is None:
        return None, False
    return World(tuple(Obstacle(r, center=(x, y, z)) for x, y, z, r in series.obstacles)), False


def clearance_series(series: MissionSeries, world: World
                     ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Each vehicle's clearance to the nearest obstacle surface of ``world`` over time.

    Parameters
    ----------
    series
        The recording's series; vehicles without odometry are left out.
    world
        The world measured against: each obstacle where it is at each stamp, and only from
        when it is present (:meth:`~auv_common.world.World.nearest`).

    Returns
    -------
    dict
        Vehicle -> (t (N,) [s], clearance (N,) [m], negative inside an obstacle, +inf with
        none present; index (N,) of the nearest obstacle in ``world``, -1 where none).
    """
    out = {}
    for name, v in series.vehicles.items():
        if v.odom_p is None or v.odom_t is None or not len(v.odom_t):
            continue
        gap, index = world.nearest(v.odom_p, v.odom_t)
        out[name] = (v.odom_t, gap, index)
    return out


def track_errors(tracks: Tracks, world: World, kind: str = 'confirmed') -> np.ndarray:
    """Distance [m] from each estimate of ``kind`` to the nearest centre of ``world`` present
    at its stamp, (K,); +inf where none is present."""
    sel = tracks.kind == kind
    t, c = tracks.t[sel], tracks.center[sel]
    if not len(world) or not len(t):
        return np.full(len(t), np.inf)
    d = np.linalg.norm(world.centers_at(t) - c[:, None, :], axis=-1)     # (K, M)
    return np.where(world.present(t), d, np.inf).min(axis=1)


#: The navigation figure's bound on the error, in multiples of sqrt(trace P).
NAV_SIGMAS = 3.0


def error_bound(cov, n_sigma: float = NAV_SIGMAS) -> np.ndarray:
    """The filter's bound on the norm of its position error: ``n_sigma sqrt(trace P)``.

    Parameters
    ----------
    cov : array_like
        (..., 3, 3) position covariances P [m^2].
    n_sigma : float
        Multiple of sqrt(trace P): the RMS error the filter expects.

    Returns
    -------
    numpy.ndarray
        (...,) bounds [m]; NaN where the trace is negative or not finite.
    """
    tr = np.trace(np.asarray(cov, dtype=float), axis1=-2, axis2=-1)
    with np.errstate(invalid='ignore'):
        return np.where(tr >= 0, n_sigma * np.sqrt(np.abs(tr)), np.nan)


@dataclass
class NavigationSeries:
    """One vehicle's belief against its truth, on the stamps both have.

    Attributes
    ----------
    t : (N,) ndarray
        Stamps [s].
    truth, belief : (N, 3) ndarray
        True and believed positions [m, map_ned].
    cov : (N, 3, 3) ndarray
        Covariance of the believed position [m^2].
    error : (N,) ndarray
        ``|belief - truth|`` [m].
    bound : (N,) ndarray
        :func:`error_bound` of ``cov`` [m].
    figures : auv_viz.navmetrics.NavigationFigures
        RMS, largest and final error, drift and consistency over the recording.
    """

    t: np.ndarray
    truth: np.ndarray
    belief: np.ndarray
    cov: np.ndarray
    error: np.ndarray
    bound: np.ndarray
    figures: navmetrics.NavigationFigures


def navigation_series(series: MissionSeries) -> dict[str, NavigationSeries]:
    """Vehicle -> its :class:`NavigationSeries`, for every vehicle with a belief of its own
    and a truth (empty for a bag whose vehicles believe the truth)."""
    out = {}
    for name, v in series.vehicles.items():
        if (v.belief_stamp_ns is None or v.belief_p is None or v.belief_cov is None
                or v.odom_stamp_ns is None or v.odom_p is None):
            continue
        stamps, i, j = np.intersect1d(v.belief_stamp_ns, v.odom_stamp_ns,
                                      return_indices=True)
        if not len(stamps):
            continue
        truth, belief, cov = v.odom_p[j], v.belief_p[i], v.belief_cov[i]
        out[name] = NavigationSeries(
            t=stamps * 1e-9, truth=truth, belief=belief, cov=cov,
            error=navmetrics.navigation_errors(truth, belief), bound=error_bound(cov),
            figures=navmetrics.figures(truth, belief, cov))
    return out


@dataclass
class FigureReport:
    """What ``make_figures`` did: the files written, and each figure skipped with the reason."""
    written: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


#: How the figures draw a planned (or reference) line and a flown one: the flown wide and
#: light underneath, the planned thin, dashed and on top, so both show where they coincide.
PLANNED: dict[str, Any] = {'ls': '--', 'lw': 1.3, 'zorder': 4}
FLOWN: dict[str, Any] = {'ls': '-', 'lw': 3.5, 'alpha': 0.35, 'zorder': 3,
                         'solid_capstyle': 'round'}
OBSTACLE_COLOR = '0.45'
UNCHARTED_COLOR = 'm'
SHELL_COLOR = '#d9a441'
W = WORLD_FRAME


def _style_legend(ax, names: list[str], planned: str = 'planned path', **kw):
    """A legend naming the vehicles by colour, then the two line styles."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=f'C{k % 10}', lw=2, label=n) for k, n in enumerate(names)]
    handles += [Line2D([], [], color='k', **{k: v for k, v in PLANNED.items() if k != 'zorder'},
                       label=f'{planned} (dashed)'),
                Line2D([], [], color='k', **{k: v for k, v in FLOWN.items() if k != 'zorder'},
                       label='flown (wide, light)')]
    return ax.legend(handles=handles, fontsize=7, **kw)


def _sphere_mesh(x, y, z, r, n=12):
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    return (x + r * np.cos(u) * np.sin(w), y + r * np.sin(u) * np.sin(w), z + r * np.cos(w))


def fig_paths_3d(series: MissionSeries):
    """Figure: planned paths (dashed, on top), flown tracks (wide, light) and obstacles in 3D,
    map_ned metres with depth downward."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection='3d')
    ax.computed_zorder = False  # draw in zorder: spheres, then tracks, then the planned paths
    if series.obstacles is not None:
        for x, y, z, r in series.obstacles:
            ax.plot_surface(*_sphere_mesh(x, y, z, r), color=OBSTACLE_COLOR, alpha=0.25,
                            linewidth=0, zorder=1)
    for k, (_, v) in enumerate(series.vehicles.items()):
        if v.odom_p is not None and len(v.odom_p):
            ax.plot(*v.odom_p.T, color=f'C{k % 10}', **FLOWN)
    for k, (_, v) in enumerate(series.vehicles.items()):
        color = f'C{k % 10}'
        if v.path is not None and len(v.path):
            ax.plot(*v.path.T, color=color, **PLANNED)
            ax.scatter(*v.path[0], color=color, marker='o', s=20, zorder=5)
            ax.scatter(*v.path[-1], color=color, marker='*', s=60, zorder=5)
    ax.set_xlabel(f'x [m] ({W})')
    ax.set_ylabel(f'y [m] ({W})')
    ax.set_zlabel(f'z, depth [m] ({W}, down)')
    ax.invert_zaxis()  # NED: depth grows downwards
    ax.set_title('Planned paths and flown tracks (o start, * goal slot; grey: obstacles)')
    _style_legend(ax, list(series.vehicles), loc='upper left', ncol=2)
    return fig


def fig_paths_top(series: MissionSeries):
    """Figure: planned paths and flown tracks from above (x-y, map_ned metres), each obstacle
    sphere as the disc it projects to, inside its safety shell (r + l_min, dashed)."""
    import matplotlib.pyplot as plt
    from matplotlib.artist import Artist
    from matplotlib.colors import to_rgba
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch

    fig, ax = plt.subplots(figsize=(7.5, 7))
    sd = series.safety_distance
    if series.obstacles is not None:
        for x, y, z, r in series.obstacles:
            if sd:
                ax.add_patch(Circle((x, y), r + sd, facecolor=to_rgba(SHELL_COLOR, 0.2),
                                    edgecolor=SHELL_COLOR, ls='--', lw=1, zorder=1))
            ax.add_patch(Circle((x, y), r, facecolor=OBSTACLE_COLOR, alpha=0.55,
                                edgecolor='0.25', lw=0.8, zorder=1.5))
            ax.text(x, y, f'z {z:.0f}', ha='center', va='center', fontsize=7, color='0.1',
                    zorder=1.6)
    tracks = []
    for k, (_, v) in enumerate(series.vehicles.items()):
        if v.odom_p is not None and len(v.odom_p):
            ax.plot(v.odom_p[:, 0], v.odom_p[:, 1], color=f'C{k % 10}', **FLOWN)
            tracks.append(v.odom_p)
    for k, (_, v) in enumerate(series.vehicles.items()):
        if v.path is not None and len(v.path):
            ax.plot(v.path[:, 0], v.path[:, 1], color=f'C{k % 10}', **PLANNED)
            gx, gy = v.path[-1, :2]
            ax.scatter(gx, gy, color=f'C{k % 10}', marker='*', s=60, zorder=5)
    ax.set_xlabel(f'x [m] ({W})')
    ax.set_ylabel(f'y [m] ({W})')
    ax.set_aspect('equal', adjustable='datalim')
    title = 'Top view (x-y); obstacles are spheres seen from above'
    if series.obstacles is not None and len(series.obstacles):
        title += ',\nlabelled with their centre depth z [m]: tracks pass above or below them'
        if tracks:
            clear = metrics.min_clearance(np.concatenate(tracks), series.obstacles[:, :3],
                                          series.obstacles[:, 3])
            title += f'\n(smallest 3D clearance of the flown tracks: {clear:.1f} m'
            title += f', l_min {sd:g} m)' if sd else ')'
    ax.set_title(title, fontsize=10)
    leg = _style_legend(ax, list(series.vehicles), loc='upper left', ncol=2)
    ax.add_artist(leg)
    if series.obstacles is not None and len(series.obstacles):
        extra: list[Artist] = [Patch(facecolor=OBSTACLE_COLOR, alpha=0.55, edgecolor='0.25',
                                     label='obstacle (sphere radius r)')]
        if sd:
            extra.append(Patch(facecolor=to_rgba(SHELL_COLOR, 0.2), edgecolor=SHELL_COLOR,
                               ls='--', label=f'safety shell (r + l_min, l_min = {sd:g} m)'))
        extra.append(Line2D([], [], color='k', marker='*', ls='', label='goal slot'))
        ax.legend(handles=extra, fontsize=7, loc='lower right')
    ax.grid(True, alpha=0.3)
    return fig


def fig_tracking_error(series: MissionSeries):
    """Figure: x, y, z tracking errors (position minus reference position, map_ned) [m] against
    time [s], a panel each, a line per vehicle."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for k, (name, v) in enumerate(series.vehicles.items()):
        if v.err is None:
            continue
        for row in range(3):
            axes[row].plot(v.err_t, v.err[:, row], color=f'C{k % 10}', lw=1, label=name)
    for row, axis in enumerate('xyz'):
        axes[row].set_ylabel(f'e_{axis} = {axis} - {axis}_ref\n[m] ({W})')
        axes[row].grid(True, alpha=0.3)
        axes[row].axhline(0.0, color='0.3', lw=0.6, zorder=0)
    axes[-1].set_xlabel('time [s] (simulated)')
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title(f'Tracking errors: position minus reference position, world frame {W} '
                      '(z: depth, down)', fontsize=10)
    return fig


def fig_yaw(series: MissionSeries):
    """Figure: yaw and reference yaw above, yaw error below, in degrees against time [s]."""
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for k, (_, v) in enumerate(series.vehicles.items()):
        if v.odom_yaw is not None:
            a0.plot(v.odom_t, np.degrees(np.unwrap(v.odom_yaw)), color=f'C{k % 10}', **FLOWN)
    for k, (_, v) in enumerate(series.vehicles.items()):
        if v.ref_yaw is not None and len(v.ref_yaw):
            a0.plot(v.ref_t, np.degrees(np.unwrap(v.ref_yaw)), color=f'C{k % 10}', **PLANNED)
    for k, (name, v) in enumerate(series.vehicles.items()):
        if v.err is not None:
            a1.plot(v.err_t, np.degrees(v.err[:, 3]), color=f'C{k % 10}', lw=1, label=name)
    a0.set_ylabel(f'yaw psi [deg]\n({W}: from x towards y)')
    a1.set_ylabel('yaw error [deg]\ne_psi = psi - psi_ref, wrapped')
    a1.set_xlabel('time [s] (simulated)')
    for a in (a0, a1):
        a.grid(True, alpha=0.3)
    if a0.lines:
        _style_legend(a0, list(series.vehicles), planned='reference', ncol=3)
    if a1.lines:  # without control/error a1 has no lines
        a1.axhline(0.0, color='0.3', lw=0.6, zorder=0)
        a1.legend(fontsize=7, ncol=3)
    a0.set_title('Yaw (odometry) with its reference, and the yaw error')
    return fig


def _s(t: float) -> str:
    """A time [s] as the mission summary prints it (whole seconds; 3 digits below 10 s)."""
    return f'{t:.0f}' if abs(t) >= 10 else f'{t:.3g}'


def _panels(zoom: bool, **two):
    """A figure of one 8 x 4.5 in panel, or with ``zoom`` of two stacked (8 x 6.5 in; ``two``
    goes to ``plt.subplots``), the second for a zoomed view. Returns (fig, ax, az or None)."""
    import matplotlib.pyplot as plt

    if zoom:
        fig, (ax, az) = plt.subplots(2, 1, figsize=(8, 6.5), **two)
        return fig, ax, az
    fig, ax = plt.subplots(figsize=(8, 4.5))
    return fig, ax, None


def _present(*axes):
    """The axes of ``axes`` that are not None."""
    return [a for a in axes if a is not None]


def fig_formation(errors: dict[str, tuple[np.ndarray, np.ndarray]], leader: str,
                  counted_from: float | None = None, lost: dict | None = None):
    """Figure: each follower's formation error [m] against time [s].

    With ``counted_from`` the time before it (the formation phase: followers flying to their
    slots) is shaded and a line marks where the error counts from; when the formation phase's
    errors dwarf the counted ones, a second panel shows the counted part at its own scale.

    Parameters
    ----------
    errors
        Follower -> (t (N,) [s], error (N,) [m]), as :func:`formation_error` returns them.
    leader
        The leader's name, for the title.
    counted_from
        The time [s] the formation error counts from (:func:`formation_start`); None: not
        marked; inf: the fleet never formed.
    lost
        Participant -> (time [s], reason), marked as vertical lines (``MissionSeries.lost``).
    """
    t_all = np.concatenate([t for t, _ in errors.values()]) if errors else np.zeros(1)
    t0, t1 = float(t_all.min()), float(t_all.max())
    zoom = counted_from is not None and t0 < counted_from < t1
    if zoom:  # a second panel only if the formation phase hides the counted part's scale
        before = [e[t < counted_from] for t, e in errors.values()]
        after = [e[t >= counted_from] for t, e in errors.values()]
        peak = [float(np.nanmax(x, initial=0.0)) for x in (np.concatenate(before),
                                                            np.concatenate(after))]
        zoom = peak[0] > 5 * peak[1]
    fig, ax, az = _panels(zoom, height_ratios=(1, 1))
    for a in _present(ax, az):
        for k, (name, (t, e)) in enumerate(errors.items()):
            sel = slice(None) if a is ax else t >= counted_from
            a.plot(t[sel], e[sel], color=f'C{(k + 1) % 10}', lw=1.2, label=name)
        a.set_ylabel(f'formation error [m]\n({W} positions)')
        a.set_xlabel('time [s] (simulated)')
        a.grid(True, alpha=0.3)
    if counted_from is not None and np.isfinite(counted_from):
        ax.axvspan(t0, min(counted_from, t1), color='0.85', zorder=0,
                   label='formation phase (not counted):\nfollowers join their slots, '
                         f'+ {metrics.SETTLE_S:g} s settling')
        ax.axvline(min(counted_from, t1), color='k', ls='--', lw=1,
                   label=f'counted from t = {_s(counted_from)} s (as the mission summary)'
                         + (': after the recording' if counted_from > t1 else ''))
    elif counted_from is not None:
        ax.text(0.5, 0.95, 'the fleet never formed: no formation error is counted',
                transform=ax.transAxes, ha='center', va='top', fontsize=8)
    for name, (at, why) in sorted((lost or {}).items()):
        for a in (ax, az):
            if a is not None and t0 <= at <= t1 and (a is ax or at >= counted_from):
                a.axvline(at, color='C3', ls=':', lw=1.2,
                          label=f'{name} lost at {_s(at)} s ({why})' if a is ax else None)
    ax.set_title(f'Formation error of each follower i: |(p_i - p_{leader}) - d_i|, d_i = its '
                 f'goal slot minus {leader}\'s', fontsize=10)
    ax.legend(fontsize=7, loc='best')
    if az is not None and counted_from is not None:
        az.set_xlim(counted_from, t1)
        az.set_title(f'From t = {_s(counted_from)} s on: the part the summary\'s RMS and max '
                     'count (to the leader\'s arrival)', fontsize=9)
    return fig


def fig_clearance(clear: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
                  safety_distance: float | None, recorded: bool = True):
    """Figure: each vehicle's clearance to the nearest true obstacle surface [m] against time
    [s], with l_min and contact drawn; each vehicle's smallest is marked, and its legend entry
    says how small, when and to which obstacle (its index in the world).

    Parameters
    ----------
    clear
        Vehicle -> (t, clearance, nearest index), as :func:`clearance_series` returns them.
    safety_distance
        l_min [m], drawn dashed; None: not known (not drawn).
    recorded
        Whether the world is the recorded truth (:func:`true_world`); False says in the title
        that only the static spheres of ``/obstacles`` were measured.
    """
    finite = np.concatenate([g[np.isfinite(g)] for _, g, _ in clear.values()] or [np.zeros(0)])
    band = 4.0 * safety_distance if safety_distance else 20.0
    zoom = finite.size > 0 and float(finite.max()) > 10.0 * band
    fig, ax, az = _panels(zoom, sharex=True)
    for a in _present(ax, az):
        for k, (name, (t, g, index)) in enumerate(clear.items()):
            shown = np.where(np.isfinite(g), g, np.nan)
            label = name
            if np.isfinite(g).any():
                j = int(np.nanargmin(shown))
                a.scatter(t[j], g[j], color=f'C{k % 10}', s=25, zorder=5)
                label += (f': smallest {g[j]:.1f} m at t = {_s(t[j])} s '
                          f'(obstacle {index[j]} of the world)')
            a.plot(t, shown, color=f'C{k % 10}', lw=1.2, label=label if a is ax else None)
        if safety_distance:
            a.axhline(safety_distance, color=SHELL_COLOR, ls='--', lw=1.2,
                      label=f'l_min = {safety_distance:g} m' if a is ax else None)
        a.axhline(0.0, color='C3', ls=':', lw=1, label='contact (0 m)' if a is ax else None)
        a.set_ylabel(f'clearance [m]\n(to the nearest surface, {W})')
        a.grid(True, alpha=0.3)
    (az or ax).set_xlabel('time [s] (simulated)')
    if az is not None:
        low = min(0.0, float(finite.min())) - 1.0
        az.set_ylim(low, band)
        az.set_title(f'Up to {band:g} m, where l_min shows', fontsize=9)
    what = ('the true world (/scene/world): moving obstacles where they are at each time, '
            'pop-ups once present' if recorded else
            'the static spheres of /obstacles (the bag has no /scene/world: the true world '
            'was not recorded)')
    ax.set_title(f'Clearance of each vehicle to the nearest obstacle of\n{what}', fontsize=9)
    ax.legend(fontsize=7, loc='best')
    return fig


def fig_world_tracks(series: MissionSeries, world: World | None):
    """Figure: top view (x-y, map_ned metres) of the true obstacles' centre trajectories over
    the recording against each vehicle's own track estimates (module docstring)."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(7.5, 7))
    times = [v.odom_t for v in series.vehicles.values() if v.odom_t is not None and len(v.odom_t)]
    times += [tr.t for tr in series.tracks.values() if len(tr.t)]
    t0 = min((float(t.min()) for t in times), default=0.0)
    t1 = max((float(t.max()) for t in times), default=0.0)
    for k, (_, v) in enumerate(series.vehicles.items()):
        if v.odom_p is not None and len(v.odom_p):
            ax.plot(v.odom_p[:, 0], v.odom_p[:, 1], color=f'C{k % 10}', lw=1, alpha=0.3,
                    zorder=2)
    for i, o in enumerate(world.obstacles if world is not None else ()):
        ts, ps = o.motion(t0, t1)
        if not len(ts):
            continue
        color = OBSTACLE_COLOR if o.known else UNCHARTED_COLOR
        ax.plot(ps[:, 0], ps[:, 1], color=color, lw=2, zorder=3)
        ax.add_patch(Circle((ps[-1, 0], ps[-1, 1]), o.radius, fill=False, edgecolor=color,
                            lw=1, ls='-' if o.known else '--', zorder=3))
        ax.scatter(ps[0, 0], ps[0, 1], color=color, marker='o', s=15, zorder=3)
        note = f'{i}' + (f' (from t = {_s(o.appear_at)} s)' if o.appear_at is not None else '')
        ax.text(ps[-1, 0], ps[-1, 1], note, fontsize=7, ha='center', va='center', zorder=6)
    errors = []
    for k, name in enumerate(series.vehicles):
        tr = series.tracks.get(name)
        if tr is None:
            continue
        for kind, size, alpha in (('tentative', 4, 0.15), ('confirmed', 6, 0.6)):
            sel = tr.kind == kind
            ax.scatter(tr.center[sel, 0], tr.center[sel, 1], color=f'C{k % 10}', s=size,
                       alpha=alpha, lw=0, zorder=4)
        if world is not None:
            errors.append(track_errors(tr, world))
    ax.set_xlabel(f'x [m] ({W})')
    ax.set_ylabel(f'y [m] ({W})')
    ax.set_aspect('equal', adjustable='datalim')
    title = 'Top view: world model tracks (dots, own estimates) against the true obstacles'
    err = np.concatenate(errors) if errors else np.zeros(0)
    err = err[np.isfinite(err)]
    if world is None:
        title += '\n(no /scene/world in the bag: the true obstacles were not recorded)'
    elif err.size:
        title += (f'\nconfirmed estimates: median {np.median(err):.1f} m from the nearest true '
                  f'centre at their time ({err.size} estimates)')
    ax.set_title(title, fontsize=9)
    handles = [Line2D([], [], color=f'C{k % 10}', marker='o', ls='', label=f'{n} tracks')
               for k, n in enumerate(series.vehicles) if n in series.tracks]
    handles += [Line2D([], [], color=OBSTACLE_COLOR, lw=2, label='true centre, charted (o start, '
                       'circle: radius at the end)'),
                Line2D([], [], color=UNCHARTED_COLOR, lw=2, label='true centre, uncharted')]
    ax.legend(handles=handles, fontsize=7, loc='best')
    ax.grid(True, alpha=0.3)
    return fig


def fig_navigation(series: MissionSeries, nav: dict[str, NavigationSeries]):
    """Figure: above, each navigating vehicle's navigation error [m] against time [s] under
    its bound ``3 sqrt(trace P)`` (shaded), with its USBL fixes marked at their measurement
    times; below, the top view (x-y, map_ned metres) of its believed track (dashed) against
    its true one (wide, light), with the fixes and the USBL station (module docstring)."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, (ae, at) = plt.subplots(2, 1, figsize=(8, 10.5), height_ratios=(1, 1.5))
    colours = {name: f'C{k % 10}' for k, name in enumerate(series.vehicles)}
    lost_fix = False
    for name, n in nav.items():
        c, f = colours[name], n.figures
        ae.fill_between(n.t, 0.0, n.bound, where=np.isfinite(n.bound), color=c, alpha=0.15,
                        lw=0, zorder=1)
        ae.plot(n.t, n.bound, color=c, lw=0.6, alpha=0.5, zorder=2)
        consistency = (f'{100 * f.consistency:.0f} % of steps inside the 3-sigma ellipsoid'
                       if np.isfinite(f.consistency) else 'consistency unknown')
        ae.plot(n.t, n.error, color=c, lw=1.3, zorder=3,
                label=f'{name}: RMS {f.error_rms_m:.2f} m, max {f.error_max_m:.2f} m; '
                      f'{consistency}')
        v = series.vehicles[name]
        if v.fix_t is not None and v.fix_ok is not None and len(v.fix_t):
            ok = v.fix_ok
            ae.scatter(v.fix_t[ok], np.interp(v.fix_t[ok], n.t, n.error), marker='^', s=28,
                       color=c, edgecolor='k', lw=0.4, zorder=4)
            ae.scatter(v.fix_t[~ok], np.zeros(int((~ok).sum())), marker='x', s=22,
                       color='0.5', zorder=4)
            lost_fix |= bool((~ok).any())
    ae.set_xlabel('time [s] (simulated)')
    ae.set_ylabel(f'navigation error [m]\n|p_believed - p_true| ({W})')
    ae.set_ylim(bottom=0.0)
    ae.grid(True, alpha=0.3)
    handles, _ = ae.get_legend_handles_labels()
    handles += [Patch(color='0.5', alpha=0.3, label=f'bound {NAV_SIGMAS:g} sqrt(trace P), P: '
                      'position covariance of odom'),
                Line2D([], [], color='0.3', marker='^', ls='', label='USBL fix (at its '
                       'measurement time)')]
    if lost_fix:
        handles.append(Line2D([], [], color='0.5', marker='x', ls='',
                              label='USBL: no fix (out of range or lost)'))
    ae.legend(handles=handles, fontsize=7, loc='upper left')
    ae.set_title('Navigation error of each vehicle: what it believes (/<ns>/odom) against '
                 'the truth', fontsize=10)
    for name, n in nav.items():
        c = colours[name]
        at.plot(n.truth[:, 0], n.truth[:, 1], color=c, **FLOWN)
        at.plot(n.belief[:, 0], n.belief[:, 1], color=c, **PLANNED)
        v = series.vehicles[name]
        if v.fix_p is not None and v.fix_ok is not None and v.fix_ok.any():
            at.scatter(v.fix_p[v.fix_ok, 0], v.fix_p[v.fix_ok, 1], color=c, marker='^', s=22,
                       edgecolor='k', lw=0.4, zorder=5)
    title = 'Top view: believed track (dashed) against the true one (wide, light)'
    if series.usbl is not None:
        pts = np.concatenate([np.concatenate([n.truth, n.belief]) for n in nav.values()])
        lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
        margin = 0.5 * max(float(np.max(hi - lo)), 1.0)
        x, y = series.usbl[:2]
        if np.all(series.usbl[:2] >= lo - margin) and np.all(series.usbl[:2] <= hi + margin):
            at.scatter(x, y, color='k', marker='*', s=90, zorder=6, label='USBL station')
            at.legend(fontsize=7, loc='best')
        else:  # a far station would shrink the tracks to a dot
            title += f'\n(USBL station at x {x:.0f}, y {y:.0f} m, outside the view)'
    at.set_title(title, fontsize=10)
    at.set_xlabel(f'x [m] ({W})')
    at.set_ylabel(f'y [m] ({W})')
    at.set_aspect('equal', adjustable='datalim')
    at.grid(True, alpha=0.3)
    return fig


def _window_shares(d: dict[str, np.ndarray], window: float):
    """Delivered, dropped and out-of-range shares of the packets sent over the ``window`` s
    before each stats time (from the cumulative counts); NaN where none was sent."""
    t = d['t']
    cum = {k: np.nan_to_num(d[k]) for k in ('delivered', 'dropped', 'out_of_range')}
    sent = cum['delivered'] + cum['dropped'] + cum['out_of_range']
    before = np.searchsorted(t, t - window, side='right') - 1  # last time <= t - window
    def back(a):
        return a - np.where(before >= 0, a[np.clip(before, 0, None)], 0.0)
    n = back(sent)
    with np.errstate(invalid='ignore', divide='ignore'):
        return {k: np.where(n > 0, back(a) / n, np.nan) for k, a in cum.items()}, n


def _link_window(links: dict[str, dict[str, np.ndarray]]) -> float:
    """A sliding window [s] holding about ten packets of a typical link (at least one stats
    period, at most a quarter of the recording)."""
    rates, periods, spans = [], [], []
    for d in links.values():
        t = d['t']
        if len(t) < 2:
            continue
        sent = (np.nan_to_num(d['delivered']) + np.nan_to_num(d['dropped'])
                + np.nan_to_num(d['out_of_range']))
        span = float(t[-1] - t[0])
        periods.append(float(np.median(np.diff(t))))
        spans.append(span)
        if span > 0 and sent[-1] > 0:
            rates.append(sent[-1] / (t[-1] if t[-1] > 0 else span))
    if not periods:
        return 1.0
    period = min(periods)
    w = 10.0 / float(np.median(rates)) if rates else period
    return float(np.clip(w, period, max(period, 0.25 * max(spans))))


def _link_grid(names: list[str]) -> tuple[list[str], int]:
    """Rows of the link panels: one per sender (``a -> b``) when every sender has a few links,
    else a near-square grid; returns the senders (or '' rows) and the column count."""
    senders = sorted({n.split(' -> ')[0] for n in names}, key=natural_key)
    cols = max(sum(1 for n in names if n.split(' -> ')[0] == s) for s in senders)
    if len(senders) * cols <= 2 * len(names) and cols <= 6:
        return senders, cols
    cols = int(np.ceil(np.sqrt(len(names))))
    return [''] * int(np.ceil(len(names) / cols)), cols


def fig_links(links: dict[str, dict[str, np.ndarray]]):
    """Figure: one panel per directed link of ``/comms/stats`` (shared axes): the share of the
    packets sent over a sliding window that were delivered, dropped or out of range.

    Each panel's title gives the link's totals over the recording; a row holds one sender's
    links.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    names = sorted(links, key=natural_key)
    rows, cols = _link_grid(names)
    fig, axes = plt.subplots(len(rows), cols, sharex=True, sharey=True, squeeze=False,
                             figsize=(max(3.2 * cols + 1.2, 5.5), 1.9 * len(rows) + 1.5),
                             layout='constrained')
    window = _link_window(links)
    cells = ([(r, c) for r, s in enumerate(rows) for c, n in enumerate(
        [n for n in names if n.split(' -> ')[0] == s])] if rows[0] else
        [divmod(i, cols) for i in range(len(names))])
    used = set()
    for (r, c), name in zip(cells, names, strict=True):
        a = axes[r][c]
        used.add((r, c))
        d = links[name]
        share, _ = _window_shares(d, window)
        lo = np.zeros_like(d['t'], dtype=float)
        for key, color in (('delivered', 'C2'), ('dropped', 'C3'), ('out_of_range', '0.6')):
            hi = lo + np.nan_to_num(share[key])
            a.fill_between(d['t'], lo, hi, where=np.isfinite(share[key]), step='post',
                           color=color, alpha=0.45 if key != 'delivered' else 0.3, lw=0)
            lo = hi
        a.step(d['t'], share['delivered'], where='post', color='C2', lw=1.2)
        ok, drop = np.nan_to_num(d['delivered'][-1]), np.nan_to_num(d['dropped'][-1])
        oor = np.nan_to_num(d['out_of_range'][-1])
        sent = ok + drop + oor
        pct = f'{100 * ok / sent:.0f} %' if sent else '-'
        a.set_title(f'{name}: {ok:.0f}/{sent:.0f} delivered ({pct})\n'
                    f'{drop:.0f} dropped, {oor:.0f} out of range', fontsize=8)
        a.set_ylim(-0.03, 1.03)
        a.grid(True, alpha=0.3)
    for r in range(len(rows)):
        for c in range(cols):
            if (r, c) not in used:
                axes[r][c].set_visible(False)
            elif c == 0:
                axes[r][c].set_ylabel('share of sent [-]')
    for c in range(cols):
        bottom = max((r for r, cc in used if cc == c), default=None)
        if bottom is not None:
            axes[bottom][c].set_xlabel('time [s] (simulated)')
            axes[bottom][c].tick_params(labelbottom=True)
    fig.suptitle('Communication links (/comms/stats), one panel per directed link:\n'
                 f'share of the packets sent in the last {window:.0f} s (sliding window)',
                 fontsize=10)
    fig.legend(handles=[Patch(color='C2', alpha=0.5, label='delivered'),
                        Patch(color='C3', alpha=0.45, label='dropped'),
                        Patch(color='0.6', alpha=0.45, label='out of range')],
               loc='outside lower center', ncol=3, fontsize=8, frameon=False)
    return fig


@dataclass
class FigurePlan:
    """The figures a recording has data for, in drawing order, and those it has not.

    ``todo`` holds ``(name, draw)`` pairs, ``draw()`` returning the matplotlib figure;
    ``skipped`` maps a figure's name to the reason it is not drawn.
    """
    todo: list[tuple[str, Callable[[], Any]]] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def figure_plan(series: MissionSeries) -> FigurePlan:
    """Decide which figures ``series`` can draw, without drawing them.

    Parameters
    ----------
    series
        The recording's series (:func:`load_series`).

    Returns
    -------
    FigurePlan
        The figures to draw, each with the callable that draws it, and each figure skipped
        with the reason; :func:`make_figures` draws and writes the first in order.
    """
    plan = FigurePlan()
    todo, skipped = plan.todo, plan.skipped
    vs = list(series.vehicles.values())
    errors = formation_error(series)
    if any(v.path is not None or v.odom_p is not None for v in vs):
        todo += [('paths_3d', lambda: fig_paths_3d(series)),
                 ('paths_top', lambda: fig_paths_top(series))]
        if series.obstacles is None:
            skipped['obstacles'] = 'no /obstacles topic: paths drawn without obstacles'
    else:
        skipped['paths_3d'] = 'no /<ns>/path or /<ns>/odom topics'
    if any(v.err is not None for v in vs):
        todo.append(('tracking_error', lambda: fig_tracking_error(series)))
    else:
        skipped['tracking_error'] = 'no /<ns>/control/error topics'
    if any(v.odom_yaw is not None or v.err is not None for v in vs):
        todo.append(('yaw', lambda: fig_yaw(series)))
    else:
        skipped['yaw'] = 'no /<ns>/odom or /<ns>/control/error topics'
    if errors:
        todo.append(('formation_error', lambda: fig_formation(
            errors, series.leader or '', formation_start(series)[1], series.lost)))
    else:
        skipped['formation_error'] = ('needs /<ns>/path and /<ns>/odom of the leader '
                                      'and at least one follower')
    if series.links:
        todo.append(('link_stats', lambda: fig_links(series.links)))
    else:
        skipped['link_stats'] = 'no /comms/stats topic (or no link statuses)'
    world, recorded = true_world(series)
    clear = clearance_series(series, world) if world is not None and len(world) else {}
    if clear:
        todo.append(('clearance', lambda: fig_clearance(clear, series.safety_distance,
                                                        recorded)))
    else:
        skipped['clearance'] = ('needs /<ns>/odom and obstacles (/scene/world or '
                                '/obstacles)')
    if series.tracks:
        todo.append(('world_tracks', lambda: fig_world_tracks(series, series.world)))
    else:
        skipped['world_tracks'] = 'no /<ns>/world/tracks topics (a mission without sonar)'
    nav = navigation_series(series)
    if nav:
        todo.append(('navigation', lambda: fig_navigation(series, nav)))
    else:
        skipped['navigation'] = ('no belief of its own: /<ns>/odom is the truth (a '
                                 'mission without navigation)')
    return plan


def save_figure(fig, path: Path, dpi: int) -> None:
    """Lay ``fig`` out, write it to ``path`` at ``dpi`` and close it.

    Parameters
    ----------
    fig
        A matplotlib figure; one without a layout engine of its own is laid out tight.
    path
        The file; its suffix gives the format.
    dpi
        Raster resolution [dots per inch].
    """
    import matplotlib.pyplot as plt

    if fig.get_layout_engine() is None:  # the link panels lay themselves out
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def make_figures(bag: Path | str, out: Path | str, *, fmt: str = 'png',
                 dpi: int = 120, progress=None) -> FigureReport:
    """Draw every figure the recording has data for into ``out``; see the module docstring.

    Parameters
    ----------
    bag
        The recording (rosbag2 folder or ``.mcap`` file).
    out
        The figure folder (made if missing).
    fmt
        ``png``, ``pdf`` or ``svg``.
    dpi
        Raster resolution.
    progress
        Called with a line per step (``reading BAG...``, ``drawing yaw.png (4/6)``); None:
        silent.

    Returns
    -------
    FigureReport
        The figures written and those skipped. BagError (and nothing written) if the bag cannot
        be read; OSError if ``out`` cannot be written.
    """
    series = load_series(bag, progress)  # first: a bad bag is refused before matplotlib loads

    import matplotlib

    matplotlib.use('Agg')

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = figure_plan(series)
    report = FigureReport(skipped=plan.skipped)
    for k, (name, draw) in enumerate(plan.todo, start=1):
        path = out / f'{name}.{fmt}'
        if progress is not None:
            progress(f'drawing {path.name} ({k}/{len(plan.todo)})')
        save_figure(draw(), path, dpi)
        report.written.append(path)
    return report


def default_out(bag: Path) -> Path:
    """``<BAG>-figures`` next to the bag (``.`` and ``..`` are resolved to a name first)."""
    if bag.name in ('', '.', '..'):
        bag = bag.resolve()
    return bag.with_name(bag.name + '-figures')


class Progress:
    """Progress lines on stderr (stdout carries only the figures' paths), from ``after`` wall
    seconds into the work on: a bag refused at once (damaged, not a bag) gets its one error
    line alone, a long read says how far it got."""

    #: Wall seconds of work before the first progress line.
    AFTER_S = 1.0

    def __init__(self, after: float | None = None):
        self.start = time.monotonic()
        self.after = self.AFTER_S if after is None else after

    def __call__(self, line: str) -> None:
        """Print ``line`` once the work has taken ``after`` seconds."""
        if time.monotonic() - self.start >= self.after:
            print(f'auv-plot: {line}', file=sys.stderr, flush=True)


@pipe_safe  # `auv-plot BAG | head -1` ends quietly
@interruptible('auv-plot')  # Ctrl-C or SIGTERM: one line, 130 or 143
def main(args=None) -> int:
    """Run ``auv-plot`` on ``args``: draw the figures and print their paths.

    Returns 0, or 2 with one line on stderr if the bag cannot be read or a figure written.
    """
    ap = argparse.ArgumentParser(prog='auv-plot', description=__doc__.split('\n')[0])
    ap.add_argument('bag', type=Path, help='rosbag2 folder (MCAP), or one .mcap file')
    ap.add_argument('--out', type=Path, help='figure folder (default <BAG>-figures)')
    ap.add_argument('--format', default='png', choices=['png', 'pdf', 'svg'])
    ap.add_argument('--dpi', type=int, default=120, help='raster resolution (default 120)')
    opts = ap.parse_args(args)
    out = opts.out or default_out(opts.bag)
    try:
        report = make_figures(opts.bag, out, fmt=opts.format, dpi=opts.dpi,
                              progress=Progress())
    except BagError as exc:
        print(f'auv-plot: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:  # the figure folder (or a figure in it) cannot be written
        print(f'auv-plot: {exc.filename or out}: cannot write ({exc.strerror or exc})',
              file=sys.stderr)
        return 2
    for path in report.written:
        print(path)
    for name, why in report.skipped.items():
        print(f'auv-plot: skipped {name}: {why}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
