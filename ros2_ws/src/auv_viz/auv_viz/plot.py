"""``auv-plot``: the paper's figures from a recording alone (matplotlib, Agg, PNG).

    auv-plot BAG [--out DIR] [--format png|pdf|svg] [--dpi N]

Figures (file names in ``DIR``, default ``<BAG>-figures``):

- ``paths_3d.png``, ``paths_top.png`` (paper Figs 12-13): planned paths (``/<ns>/path``, dashed)
  and flown tracks (``/<ns>/odom``, solid) with the obstacle spheres of ``/obstacles``; the z axis
  (depth, positive down in ``map_ned``) is inverted so down is down.
- ``tracking_error.png`` (Figs 14-15): x, y, z tracking errors against time per vehicle, from
  ``/<ns>/control/error`` (JointState names x, y, z, yaw; position = error).
- ``yaw.png`` (Fig 16): yaw from odometry with the reference yaw (``/<ns>/reference``), and the
  yaw error from ``control/error``.
- ``formation_error.png``: for each follower i, ``|(p_i(t) - p_L(t)) - d_i|`` with ``d_i`` the
  desired offset to the leader, taken as the difference of the planned paths' final points
  (``path_i[-1] - path_L[-1]``: the goal slots). The leader is the first vehicle namespace in
  natural order (``auv0``), as in the mission contract (K = 0 leads). Positions are joined on
  their header stamps (lockstep: the same step k for every vehicle).
- ``link_stats.png``: per directed link of ``/comms/stats`` (one status ``comms: a -> b`` per
  link, cumulative values delivered/dropped/out_of_range): delivery ratio over each stats period
  and cumulative losses.

A figure whose topics are missing is skipped with a note. Messages are read with auv_bag (every
chunk's CRC checked) and deserialised with rosbags' Jazzy typestore; times are header stamps
(simulated seconds).

Exit status: 0 the figures were drawn; 2 a bag that is missing, cut short, damaged or not a bag
(nothing is drawn), or a figure folder that cannot be written: one line on stderr naming the file
and the problem. ``auv-bag recover BAG`` keeps what is sound of a damaged bag.
"""

from __future__ import annotations

import argparse
import re
import struct
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from auv_bag import BagError, BagMessage, bag_info, read_messages
from auv_common.cli import pipe_safe
from auv_common.geometry import yaw_from_quaternion
from auv_viz import metrics

ODOM = re.compile(r'^/(?P<ns>[^/]+)/odom$')
NS_TOPICS = ('odom', 'path', 'control/error', 'reference')


def natural_key(name: str):
    """Sort key that orders ``auv2`` before ``auv10`` (digit runs compare as integers)."""
    return [int(p) if p.isdigit() else p for p in re.split(r'(\d+)', name)]


@dataclass
class Vehicle:
    """Time series of one vehicle; times in s (header stamps), positions in m, angles in rad."""

    name: str
    path: np.ndarray | None = None  # (P, 3)
    odom_t: np.ndarray | None = None  # (N,)
    odom_stamp_ns: np.ndarray | None = None  # (N,) int
    odom_p: np.ndarray | None = None  # (N, 3)
    odom_yaw: np.ndarray | None = None  # (N,)
    err_t: np.ndarray | None = None
    err: np.ndarray | None = None  # (M, 4): x, y, z, yaw
    ref_t: np.ndarray | None = None
    ref_yaw: np.ndarray | None = None


@dataclass
class MissionSeries:
    """Everything the figures need, from one bag."""

    vehicles: dict[str, Vehicle]
    obstacles: np.ndarray | None = None  # (O, 4): x, y, z, radius
    links: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # name -> t, values

    @property
    def leader(self) -> str | None:
        """The leader: the first vehicle in natural order (``auv0``); None without vehicles."""
        return min(self.vehicles, key=natural_key) if self.vehicles else None


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def load_series(path: Path | str) -> MissionSeries:
    """Deserialise the topics the figures use (rosbags typestore); BagError naming the file
    and the problem if the bag is missing, damaged or not a bag."""
    from rosbags.typesys import Stores, get_typestore

    info = bag_info(path)  # a missing, cut or unlisted bag: BagError before anything is read
    names = sorted({m['ns'] for t in info.topics if (m := ODOM.match(t.name))} |
                   {t.name.split('/')[1] for t in info.topics
                    if t.name.endswith('/path') and t.name.count('/') == 2}, key=natural_key)
    vehicles = {n: Vehicle(n) for n in names}
    wanted = {f'/{n}/{s}': (n, s) for n in names for s in NS_TOPICS}
    store = get_typestore(Stores.ROS2_JAZZY)
    raw: dict[tuple[str, str], list] = defaultdict(list)
    obstacles = None
    links: dict[str, dict[str, list]] = {}
    # Every message is read, not only the figures' topics: a chunk that fails its CRC refuses
    # the bag wherever it is (as in every bag tool), and a recording's chunks hold every topic
    # anyway. auv_bag's reader says which file and what, where rosbags' raises mid-iteration.
    for record in read_messages(info.path, info=info):
        topic = record.topic
        if topic not in wanted and topic not in ('/obstacles', '/comms/stats'):
            continue
        msg = _deserialize(store, record, info.path)
        if topic == '/obstacles':
            obstacles = _spheres(msg)  # latched: the last one holds
        elif topic == '/comms/stats':
            _add_stats(links, msg)
        else:
            raw[wanted[topic]].append(msg)
    for (name, kind), msgs in raw.items():
        v = vehicles[name]
        if kind == 'path' and msgs:
            poses = msgs[-1].poses
            v.path = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                               for p in poses]).reshape(-1, 3)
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
    return MissionSeries(vehicles=vehicles, obstacles=obstacles,
                         links={k: {f: np.asarray(a) for f, a in d.items()}
                                for k, d in links.items()})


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


@dataclass
class FigureReport:
    """What ``make_figures`` did: the files written, and each figure skipped with the reason."""
    written: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def _sphere_mesh(x, y, z, r, n=12):
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    return (x + r * np.cos(u) * np.sin(w), y + r * np.sin(u) * np.sin(w), z + r * np.cos(w))


def fig_paths_3d(series: MissionSeries):
    """Figure: planned paths (dashed), flown tracks (solid) and obstacles in 3D, depth downward."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection='3d')
    for k, (name, v) in enumerate(series.vehicles.items()):
        color = f'C{k % 10}'
        if v.path is not None and len(v.path):
            ax.plot(*v.path.T, '--', color=color, lw=1, label=f'{name} path')
            ax.scatter(*v.path[0], color=color, marker='o', s=20)
            ax.scatter(*v.path[-1], color=color, marker='*', s=60)
        if v.odom_p is not None and len(v.odom_p):
            ax.plot(*v.odom_p.T, '-', color=color, lw=1.5, label=f'{name} flown')
    if series.obstacles is not None:
        for x, y, z, r in series.obstacles:
            ax.plot_surface(*_sphere_mesh(x, y, z, r), color='0.5', alpha=0.25, linewidth=0)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z (depth) [m]')
    ax.invert_zaxis()  # NED: depth grows downwards
    ax.set_title('Planned paths (dashed) and flown tracks (solid)')
    ax.legend(fontsize=7, loc='upper left', ncol=2)
    return fig


def fig_paths_top(series: MissionSeries):
    """Figure: planned paths and flown tracks from above (x-y [m]), obstacles as circles."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(7, 6))
    for k, (name, v) in enumerate(series.vehicles.items()):
        color = f'C{k % 10}'
        if v.path is not None and len(v.path):
            ax.plot(v.path[:, 0], v.path[:, 1], '--', color=color, lw=1, label=f'{name} path')
        if v.odom_p is not None and len(v.odom_p):
            ax.plot(v.odom_p[:, 0], v.odom_p[:, 1], '-', color=color, lw=1.5,
                    label=f'{name} flown')
    if series.obstacles is not None:
        for x, y, _, r in series.obstacles:
            ax.add_patch(Circle((x, y), r, color='0.5', alpha=0.3))
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_aspect('equal', adjustable='datalim')
    ax.set_title('Top view (x-y)')
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, alpha=0.3)
    return fig


def fig_tracking_error(series: MissionSeries):
    """Figure: x, y, z tracking errors [m] against time [s], a panel each, a line per vehicle."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    for k, (name, v) in enumerate(series.vehicles.items()):
        if v.err is None:
            continue
        for row in range(3):
            axes[row].plot(v.err_t, v.err[:, row], color=f'C{k % 10}', lw=1, label=name)
    for row, axis in enumerate('xyz'):
        axes[row].set_ylabel(f'e_{axis} [m]')
        axes[row].grid(True, alpha=0.3)
    axes[-1].set_xlabel('time [s]')
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title('Tracking errors')
    return fig


def fig_yaw(series: MissionSeries):
    """Figure: yaw and reference yaw above, yaw error below, in degrees against time [s]."""
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for k, (name, v) in enumerate(series.vehicles.items()):
        color = f'C{k % 10}'
        if v.odom_yaw is not None:
            a0.plot(v.odom_t, np.degrees(np.unwrap(v.odom_yaw)), color=color, lw=1.2,
                    label=f'{name} yaw')
        if v.ref_yaw is not None and len(v.ref_yaw):
            a0.plot(v.ref_t, np.degrees(np.unwrap(v.ref_yaw)), '--', color=color, lw=1,
                    label=f'{name} reference')
        if v.err is not None:
            a1.plot(v.err_t, np.degrees(v.err[:, 3]), color=color, lw=1, label=name)
    a0.set_ylabel('yaw psi [deg]')
    a1.set_ylabel('yaw error e_psi [deg]')
    a1.set_xlabel('time [s]')
    for a in (a0, a1):
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:  # without control/error a1 has no lines
            a.legend(fontsize=7, ncol=3)
    a0.set_title('Yaw and yaw error')
    return fig


def fig_formation(errors: dict[str, tuple[np.ndarray, np.ndarray]], leader: str):
    """Figure: each follower's formation error [m] against time [s].

    Parameters
    ----------
    errors
        Follower -> (t (N,) [s], error (N,) [m]), as :func:`formation_error` returns them.
    leader
        The leader's name, for the title.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, (name, (t, e)) in enumerate(errors.items()):
        ax.plot(t, e, color=f'C{(k + 1) % 10}', lw=1.2, label=name)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('formation error [m]')
    ax.set_title(f'|(p_i - p_{leader}) - d_i|, d_i = final path points difference')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    return fig


def fig_links(links: dict[str, dict[str, np.ndarray]], max_legend: int = 12):
    """Figure: per directed link, delivery ratio per stats period and cumulative losses.

    Losses are dropped plus out-of-range packets; the first ``max_legend`` links (in natural
    order) are named in the legend.
    """
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for k, (name, d) in enumerate(sorted(links.items(), key=lambda kv: natural_key(kv[0]))):
        t = d['t']
        lost = d['dropped'] + np.nan_to_num(d['out_of_range'])
        sent = d['delivered'] + lost
        d_sent = np.diff(sent, prepend=0.0)
        d_ok = np.diff(d['delivered'], prepend=0.0)
        with np.errstate(invalid='ignore', divide='ignore'):
            ratio = np.where(d_sent > 0, d_ok / d_sent, np.nan)
        label = name if k < max_legend else None
        a0.step(t, ratio, where='post', lw=1, label=label)
        a1.plot(t, lost, lw=1, label=label)
    a0.set_ylabel('delivery ratio per period [-]')
    a0.set_ylim(-0.05, 1.05)
    a1.set_ylabel('lost packets (cumulative) [-]')
    a1.set_xlabel('time [s]')
    for a in (a0, a1):
        a.grid(True, alpha=0.3)
    a0.legend(fontsize=7, ncol=4)
    a0.set_title('Communication links (/comms/stats)')
    return fig


def make_figures(bag: Path | str, out: Path | str, *, fmt: str = 'png',
                 dpi: int = 120) -> FigureReport:
    """Draw every figure the recording has data for into ``out``; see the module docstring.
    BagError (and nothing written) if the bag cannot be read; OSError if ``out`` cannot be."""
    series = load_series(bag)  # first: a bad bag is refused before matplotlib loads

    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = FigureReport()
    vs = list(series.vehicles.values())

    def save(name, fig):
        path = out / f'{name}.{fmt}'
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        report.written.append(path)

    if any(v.path is not None or v.odom_p is not None for v in vs):
        save('paths_3d', fig_paths_3d(series))
        save('paths_top', fig_paths_top(series))
        if series.obstacles is None:
            report.skipped['obstacles'] = 'no /obstacles topic: paths drawn without obstacles'
    else:
        report.skipped['paths_3d'] = 'no /<ns>/path or /<ns>/odom topics'
    if any(v.err is not None for v in vs):
        save('tracking_error', fig_tracking_error(series))
    else:
        report.skipped['tracking_error'] = 'no /<ns>/control/error topics'
    if any(v.odom_yaw is not None or v.err is not None for v in vs):
        save('yaw', fig_yaw(series))
    else:
        report.skipped['yaw'] = 'no /<ns>/odom or /<ns>/control/error topics'
    errors = formation_error(series)
    if errors:
        save('formation_error', fig_formation(errors, series.leader or ''))
    else:
        report.skipped['formation_error'] = ('needs /<ns>/path and /<ns>/odom of the leader '
                                             'and at least one follower')
    if series.links:
        save('link_stats', fig_links(series.links))
    else:
        report.skipped['link_stats'] = 'no /comms/stats topic (or no link statuses)'
    return report


def default_out(bag: Path) -> Path:
    """``<BAG>-figures`` next to the bag (``.`` and ``..`` are resolved to a name first)."""
    if bag.name in ('', '.', '..'):
        bag = bag.resolve()
    return bag.with_name(bag.name + '-figures')


@pipe_safe  # `auv-plot BAG | head -1` ends quietly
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
        report = make_figures(opts.bag, out, fmt=opts.format, dpi=opts.dpi)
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
