"""Polyline helpers of the planner that need numpy only.

A module of its own so that a vehicle's re-planner (:mod:`auv_planner.replan`) resamples
paths without importing scipy, which the roadmap's graph search needs and which costs a
process about 0.9 CPU s to import.
"""

from __future__ import annotations

import numpy as np


def resample(path: np.ndarray, n_interior: int) -> np.ndarray:
    """(P, 3) polyline -> (n_interior + 2, 3) points equally spaced along its arc length."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.linspace(0.0, s[-1], n_interior + 2)
    return np.stack([np.interp(q, s, path[:, c]) for c in range(3)], axis=1)


def resample_batch(paths: np.ndarray, n_points: int) -> np.ndarray:
    """(S, M, 3) polylines -> (S, n_points, 3) points at equal fractions of each one's arc
    length, both ends included: :func:`resample` for a whole population at once (a
    re-planner's cost evaluates one per candidate); n_points >= 2."""
    seg = np.linalg.norm(np.diff(paths, axis=1), axis=-1)               # (S, M-1)
    cum = np.concatenate([np.zeros((len(paths), 1)), np.cumsum(seg, axis=1)], axis=1)
    arc = np.linspace(0.0, 1.0, n_points)[None, :] * cum[:, -1:]         # (S, Q)
    idx = np.clip((cum[:, None, 1:-1] <= arc[:, :, None]).sum(axis=2), 0, paths.shape[1] - 2)
    rows = np.arange(len(paths))[:, None]
    a, b = paths[rows, idx], paths[rows, idx + 1]                        # (S, Q, 3)
    length = seg[rows, idx]
    f = np.divide(arc - cum[rows, idx], length, out=np.zeros_like(arc), where=length > 0)
    return a + f[..., None] * (b - a)
