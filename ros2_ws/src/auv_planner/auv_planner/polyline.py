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
