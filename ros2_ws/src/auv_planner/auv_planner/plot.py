"""Figures of plans: 3D paths among the obstacles (the paper's Figs 6, 8, 10) and convergence
curves (Figs 7, 9, 11). matplotlib with the Agg backend, written straight to PNG files.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_paths(scenario, paths: Sequence[tuple[str, np.ndarray]], file: str | Path, *,
               title: str = '') -> Path:
    """Draw (label, (M, 3) waypoints) paths with the scenario's spheres, start and goal.

    Axes in metres, map_ned: the z axis (depth) points down. Returns the file written.
    """
    plt = _pyplot()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection='3d')
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    pts = [np.asarray(scenario.start)[None], np.asarray(scenario.goal)[None]]
    for c, r in zip(scenario.centers, scenario.radii, strict=True):
        x, y, z = c[:, None, None] + r * sphere
        ax.plot_surface(x, y, z, color='tab:gray', alpha=0.25, linewidth=0)
        pts.append(np.stack([c - r, c + r]))
    for label, w in paths:
        w = np.asarray(w)
        ax.plot(w[:, 0], w[:, 1], w[:, 2], marker='.', label=label)
        pts.append(w)
    ax.scatter(*scenario.start, color='tab:green', marker='o', s=40, label='start')
    ax.scatter(*scenario.goal, color='tab:red', marker='s', s=40, label='goal')
    allp = np.concatenate(pts)
    lo = np.maximum(allp.min(axis=0) - 10, scenario.lower)
    hi = np.minimum(allp.max(axis=0) + 10, scenario.upper)
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1), zoom=0.85)
    ax.invert_zaxis()                      # z is depth, positive down
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z, depth [m]')
    ax.set_title(title or scenario.name)
    ax.legend(loc='upper left', fontsize='small')
    file = Path(file)
    fig.savefig(file, dpi=110, bbox_inches='tight')
    plt.close(fig)
    return file


def plot_histories(curves: Sequence[tuple[str, np.ndarray]], file: str | Path, *,
                   title: str = '', ylabel: str = 'best cost') -> Path:
    """Best cost against iteration for (label, (S, T) or (T,) histories).

    With several runs per label, the median is drawn and the inter-quartile range shaded.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, h in curves:
        h = np.atleast_2d(np.asarray(h, dtype=float))
        it = np.arange(h.shape[1])
        q1, med, q3 = np.percentile(h, [25, 50, 75], axis=0)
        (line,) = ax.plot(it, med, label=f'{label} (median of {len(h)})' if len(h) > 1
                          else label)
        if len(h) > 1:
            ax.fill_between(it, q1, q3, color=line.get_color(), alpha=0.2)
    ax.set_xlabel('iteration (generation)')
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    file = Path(file)
    fig.savefig(file, dpi=110, bbox_inches='tight')
    plt.close(fig)
    return file
