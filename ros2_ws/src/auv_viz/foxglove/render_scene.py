"""Draws a recording's ``/scene`` with matplotlib as the 3D panel would show it: frame ``map``
(z up), through the recorded frame tree (``/tf_static`` map -> map_ned, ``/tf`` map_ned -> each
body frame). Not Foxglove: a stand-in picture made from the same messages.

    python render_scene.py BAG [-o scene.png] [--at SECONDS]

Left, the whole mission: planned paths, obstacles inside their safety shells, goal slots and the
vehicles. Right, a close-up of the fleet at that time: hulls of their real length and diameter
along each body x axis, names, current slots.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

TS = get_typestore(Stores.ROS2_JAZZY)
NS = 1e-9


def rotation(q) -> np.ndarray:
    """The (3, 3) rotation matrix of a unit quaternion message (x, y, z, w)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def transform(tf) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), t (3,) [m]) of a TransformStamped: ``p_parent = R p_child + t``."""
    t = tf.transform.translation
    return rotation(tf.transform.rotation), np.array([t.x, t.y, t.z])


def stamp(header) -> int:
    """A header's stamp in integer nanoseconds."""
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def read(bag: Path, at: float | None):
    """(map <- map_ned, {body frame: map_ned <- body}, the /scene message, its time [s]); the
    body frames at the scene's stamp (a viewer moves frame-locked hulls on with /tf)."""
    with Reader(bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        start = reader.start_time
        when = start + (at / NS if at is not None else 0.45 * (reader.end_time - start))
        static, scene, scene_t = None, None, 0
        frames: dict[tuple[str, int], tuple] = {}       # (body frame, stamp) -> transform
        wanted = [conns[t] for t in ('/tf_static', '/tf', '/scene')]
        for c, t, raw in reader.messages(connections=wanted):
            if t > when and static is not None and scene is not None:
                break
            msg = TS.deserialize_cdr(raw, c.msgtype)
            if c.topic == '/scene':
                scene, scene_t = msg, t
            else:
                for tf in msg.transforms:
                    if c.topic == '/tf_static':
                        static = (tf.header.frame_id, tf.child_frame_id, transform(tf))
                    else:
                        frames[(tf.child_frame_id, stamp(tf.header))] = transform(tf)
    assert static is not None and static[:2] == ('map', 'map_ned'), static
    at_ns = stamp(scene.markers[0].header)
    bodies = {frame: tf for (frame, t), tf in frames.items() if t == at_ns}
    return static[2], bodies, scene, (scene_t - start) * NS


def to_map(marker, static, bodies) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) taking the marker's frame to map."""
    R0, t0 = static
    if marker.header.frame_id == 'map_ned':
        return R0, t0
    R1, t1 = bodies[marker.header.frame_id]
    return R0 @ R1, R0 @ t1 + t0


def position(marker, frame) -> np.ndarray:
    """A marker's position in map (3,) [m], ``frame`` being its (R, t) to map."""
    R, t = frame
    p = marker.pose.position
    return R @ np.array([p.x, p.y, p.z]) + t


def sphere(ax, center, radius, colour, alpha, wire=False):
    """Draw a sphere, ``center`` (3,) [m] and ``radius`` [m], as a surface or a wireframe."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    x = center[0] + radius * np.cos(u) * np.sin(v)
    y = center[1] + radius * np.sin(u) * np.sin(v)
    z = center[2] + radius * np.cos(v)
    if wire:
        ax.plot_wireframe(x, y, z, color=colour, alpha=alpha, linewidth=0.4)
    else:
        ax.plot_surface(x, y, z, color=colour, alpha=alpha, linewidth=0, shade=True)


def hull(ax, marker, frame, colour):
    """The arrow as a cylinder of its length and shaft diameter, plus a dot at the bow."""
    R, t = frame
    p = marker.pose.position
    tail = R @ np.array([p.x, p.y, p.z]) + t
    axis = R @ rotation(marker.pose.orientation) @ np.array([1.0, 0.0, 0.0])
    length, radius = marker.scale.x, marker.scale.y / 2
    a = np.cross(axis, [0.0, 0.0, 1.0])
    a = a / np.linalg.norm(a) if np.linalg.norm(a) > 1e-9 else np.array([1.0, 0.0, 0.0])
    b = np.cross(axis, a)
    s, phi = np.meshgrid(np.linspace(0, length, 2), np.linspace(0, 2 * np.pi, 20))
    pts = (tail[:, None, None] + axis[:, None, None] * s
           + radius * (a[:, None, None] * np.cos(phi) + b[:, None, None] * np.sin(phi)))
    ax.plot_surface(*pts, color=colour, alpha=1.0, linewidth=0, shade=True)
    bow = tail + length * axis
    ax.scatter(*bow, color='k', s=6)


def rgba(marker) -> tuple[float, float, float, float]:
    """A marker's colour (r, g, b, a), each in 0-1."""
    c = marker.color
    return c.r, c.g, c.b, c.a


def draw(ax, scene, static, bodies, *, close: np.ndarray | None, span: float) -> None:
    """Draw the markers of a ``/scene`` message in map, the whole mission or a close-up.

    ``close`` None draws the whole mission: paths, obstacles, safety shells, goal slots and a
    dot per vehicle. Otherwise only what lies within ``span`` m of ``close`` (3,) [m] in map,
    with hulls as cylinders, labels and current slots (paths are always drawn whole).
    """
    for m in scene.markers:
        if not m.ns:
            continue
        frame = to_map(m, static, bodies)
        colour = rgba(m)
        if m.ns == 'paths':
            R, t = frame
            pts = np.array([R @ np.array([p.x, p.y, p.z]) + t for p in m.points])
            ax.plot(*pts.T, color=colour[:3], linewidth=1.2)
        elif m.ns in ('obstacles', 'safety', 'goal_slots', 'slots'):
            c = position(m, frame)
            r = m.scale.x / 2
            if close is not None and np.linalg.norm(c - close) > span + r:
                continue
            if m.ns == 'safety':
                sphere(ax, c, r, 'tab:red', 0.25, wire=True)
            elif m.ns == 'obstacles':
                sphere(ax, c, r, colour[:3], 0.85)
            elif m.ns == 'slots' and close is not None:
                sphere(ax, c, max(r, 1.0), colour[:3], 0.7, wire=True)
            elif m.ns == 'goal_slots' and close is None:
                sphere(ax, c, max(r, 4.0), colour[:3], 0.5)
        elif m.ns == 'hulls':
            if close is not None:
                hull(ax, m, frame, colour[:3])
            else:
                ax.scatter(*position(m, frame), color=colour[:3], s=25, depthshade=False)
        elif m.ns == 'labels' and close is not None:
            ax.text(*position(m, frame), m.text, fontsize=8, ha='center')


def limits(ax, centre: np.ndarray, span: float) -> None:
    """Make the axes a cube ``centre`` (3,) +- ``span`` [m] in map, labelled with map's axes."""
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - span, c + span)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel('x east [m]')
    ax.set_ylabel('y north [m]')
    ax.set_zlabel('z up [m]')


def render(bag: Path, out: Path, at: float | None = None) -> None:
    """Draw ``bag``'s scene at ``at`` s into the recording (None: 45 %) and save it to ``out``."""
    static, bodies, scene, t = read(bag, at)
    fig = plt.figure(figsize=(11, 5.2), dpi=80)
    whole = fig.add_subplot(1, 2, 1, projection='3d')
    draw(whole, scene, static, bodies, close=None, span=0.0)
    limits(whole, np.array([250.0, 250.0, -250.0]), 260.0)
    whole.set_title('the mission in map (z up): paths, obstacles in their safety shells',
                    fontsize=9)
    leader = next(m for m in scene.markers if m.ns == 'hulls' and m.id == 0)
    centre = position(leader, to_map(leader, static, bodies))
    near = fig.add_subplot(1, 2, 2, projection='3d')
    span = 16.0
    draw(near, scene, static, bodies, close=centre, span=span)
    limits(near, centre, span)
    near.set_title(f'the fleet at t = {t:.1f} s: hulls {leader.scale.x:g} m long, slots',
                   fontsize=9)
    fig.suptitle(f'matplotlib rendering of /scene, /tf and /tf_static from {bag.name} '
                 '(not Foxglove itself)', fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=80)


def main(argv: list[str] | None = None) -> int:
    """Render a bag's scene as the command line asks; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('bag', type=Path)
    ap.add_argument('-o', '--output', type=Path, default=Path('scene.png'))
    ap.add_argument('--at', type=float, help='seconds into the recording (default 45 %%)')
    opts = ap.parse_args(argv)
    render(opts.bag, opts.output, opts.at)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
